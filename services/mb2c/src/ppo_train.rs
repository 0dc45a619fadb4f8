//! PPO training on the building with evaluation along the way: `mb2c learning-curve`'s PPO case
//! and `mb2c ppo train`.
//!
//! Evaluation runs the deterministic policy (the Gaussian's mean) over the evaluation period
//! through the planner's own controller core in process (`inprocess::run`, the same cores as the
//! services), so an evaluation point is exactly what `controller.kind = "ppo"` would do.

use crate::ppo_env::{building_envs, training_scenario};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use mb2c_msgs::EpisodeKpis;
use mb2c_ppo::{PolicyFile, Ppo, PpoConfig, UpdateStats, VecEnv};
use mb2c_scenario::{ControllerKind, Scenario};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How PPO trains for one evaluation period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoRun {
    pub config: PpoConfig,
    /// Environment steps of training.
    pub steps: u64,
    /// Evaluate after the rollout that crosses every multiple of this many steps.
    pub evaluate_every: u64,
    /// Days before the evaluation period that the environments simulate.
    pub train_days: u32,
    pub episode_days: u32,
}

impl Default for PpoRun {
    fn default() -> Self {
        Self { config: PpoConfig::default(), steps: 1_000_000, evaluate_every: 16_384, train_days: 60, episode_days: 7 }
    }
}

/// One evaluation of the policy after `steps` steps of training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub steps: u64,
    pub kpis: EpisodeKpis,
    /// Mean reward of the training episodes of the last rollout (raw, per episode); `None` before
    /// the first rollout (the untrained policy) or when no episode ended in it.
    pub training_episode_reward: Option<f64>,
}

/// The trained policy's file and its evaluations, in order of steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoOutcome {
    pub policy: PathBuf,
    pub evaluations: Vec<Evaluation>,
    pub train_wall_s: f64,
    /// Environment steps per second, training and evaluation included.
    pub steps_per_s: f64,
}

/// Trains PPO for `evaluation`'s period (the policy file goes to `policy_path`; `point` is called
/// with every evaluation as it finishes).
pub fn train(
    evaluation: &Scenario,
    run: &PpoRun,
    policy_path: &Path,
    quiet: bool,
    mut point: impl FnMut(&Evaluation),
) -> anyhow::Result<PpoOutcome> {
    let window = training_scenario(evaluation, run.train_days)?;
    let (envs, layout) = building_envs(&window, run.config.n_envs, run.episode_days)?;
    let mut envs = VecEnv::new(envs, run.config.seed).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut ppo =
        Ppo::new(run.config.clone(), envs.observation_dim(), envs.action_dim()).map_err(|e| anyhow::anyhow!(e))?;
    let trained_on = format!(
        "{} {} {}, {} days from {}-{}",
        window.simulator.weather,
        window.simulator.building,
        window.simulator.year,
        window.simulator.days,
        window.simulator.year,
        window.simulator.start
    );
    let bar = progress(quiet, run.steps);
    let started = std::time::Instant::now();
    let mut evaluations = Vec::new();
    // The untrained policy first (0 steps): whether parity needs any training at all.
    let mut next = 0;
    let mut evaluate = |ppo: &Ppo, steps: u64, episode_reward: f64| -> anyhow::Result<()> {
        if steps < next && steps < run.steps {
            return Ok(());
        }
        next = (steps / run.evaluate_every + 1) * run.evaluate_every;
        PolicyFile::from_trainer(ppo, layout.clone(), trained_on.clone()).save(policy_path)?;
        let kpis = evaluate_policy(evaluation, policy_path)?;
        let training_episode_reward = episode_reward.is_finite().then_some(episode_reward);
        let e = Evaluation { steps, kpis, training_episode_reward };
        if let Some(bar) = &bar {
            bar.set_position(steps);
            bar.set_message(format!("eval reward {:.0}", e.kpis.reward));
        }
        tracing::info!(
            steps = e.steps,
            reward = e.kpis.reward,
            violation = e.kpis.building.violation_rate,
            "ppo evaluation"
        );
        point(&e);
        evaluations.push(e);
        Ok(())
    };
    evaluate(&ppo, 0, f64::NAN)?;
    ppo.learn(&mut envs, run.steps, |ppo, stats: &UpdateStats| {
        evaluate(ppo, stats.steps, stats.episode_reward).map_err(|e| format!("{e:#}").into())
    })
    .map_err(|e| anyhow::anyhow!("PPO training for {}: {e}", evaluation.name))?;
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    let wall = started.elapsed().as_secs_f64();
    Ok(PpoOutcome {
        policy: policy_path.to_path_buf(),
        evaluations,
        train_wall_s: wall,
        steps_per_s: ppo.steps() as f64 / wall,
    })
}

/// KPIs of the policy in `policy` over `evaluation`'s period (in process, the planner's core).
pub fn evaluate_policy(evaluation: &Scenario, policy: &Path) -> anyhow::Result<EpisodeKpis> {
    let scenario = ppo_scenario(evaluation, policy)?;
    let run =
        crate::inprocess::run(&scenario, &crate::launch::run_id(&scenario)).context("evaluating the PPO policy")?;
    Ok(run.kpis)
}

/// `evaluation` controlled by the policy in `policy` (no model, no in-situ trainer, no baseline).
pub fn ppo_scenario(evaluation: &Scenario, policy: &Path) -> anyhow::Result<Scenario> {
    let mut s = evaluation.clone();
    s.controller.kind = ControllerKind::Ppo;
    s.controller.policy = Some(policy.to_path_buf());
    s.model.path = None;
    s.run.baseline = false;
    Ok(Scenario::from_toml(&s.to_toml(), "the PPO evaluation scenario")?)
}

fn progress(quiet: bool, steps: u64) -> Option<ProgressBar> {
    (!quiet).then(|| {
        let bar = ProgressBar::new(steps);
        bar.set_style(
            ProgressStyle::with_template("PPO {bar:40} {pos}/{len} steps {per_sec} ETA {eta} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    })
}
