//! The building as a PPO environment: the embedded simulator in process, one clone per
//! environment (the model is shared; a step allocates nothing).
//!
//! Training never sees the evaluation period: the environments simulate the `train_days` days
//! just before it (as the model-based controllers collect their data there). An episode starts at
//! a random day of that window, from the state the rule-based policy left the building in on that
//! day (snapshots taken once, in one rule-based pass over the window), and is truncated after
//! `episode_days` (the building goes on, so its value is bootstrapped). The reward is the paper's,
//! exactly as the KPIs compute it: the scenario's `[reward]` (`mb2c_control::reward::Reward`, the paper's by default).

use anyhow::Context;
use mb2c_building::{EmbeddedSimulator, Snapshot};
use mb2c_control::RuleBased;
use mb2c_control::reward::Reward;
use mb2c_msgs::{Forecast, Layout, Setpoints};
use mb2c_planner::PlanInputBuffers;
use mb2c_ppo::{Env, EnvError, EpisodeEnd, FeatureLayout, PolicyLayout, Transition, setpoints_from_action};
use mb2c_scenario::Scenario;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The building in the days before an evaluation period.
pub struct BuildingEnv {
    sim: EmbeddedSimulator,
    /// State at the start of each day of the window (rule-based history).
    days: Arc<Vec<Snapshot>>,
    steps_per_day: u64,
    episode_days: u32,
    end_step: u64,
    features: FeatureLayout,
    layout: Layout,
    forecast: Forecast,
    buffers: PlanInputBuffers,
    setpoints: Setpoints,
    action: Vec<f64>,
    reward: Reward,
}

/// The scenario of the `train_days` days before `evaluation`'s period (the collection window).
pub fn training_scenario(evaluation: &Scenario, train_days: u32) -> anyhow::Result<Scenario> {
    let mut s = evaluation.clone();
    s.model.collect_days = train_days;
    let mut window = crate::job::collection_scenario(&s)?;
    window.name = format!("{}-ppo-train", evaluation.name);
    Ok(window)
}

/// `n` environments over `window`'s period with episodes of `episode_days`, and the layout a
/// policy trained on them has.
pub fn building_envs(
    window: &Scenario,
    n: usize,
    episode_days: u32,
) -> anyhow::Result<(Vec<BuildingEnv>, PolicyLayout)> {
    let mut sim = mb2c_building::from_scenario(window, &crate::launch::run_id(window))?;
    let info = sim.info().clone();
    anyhow::ensure!(
        episode_days >= 1 && episode_days <= window.simulator.days,
        "episodes of {episode_days} days do not fit the {}-day training window",
        window.simulator.days
    );
    let zones = info.zones.len();
    let policy_layout = PolicyLayout::new(info.zones.iter().map(|z| z.name.clone()).collect(), info.bounds);
    let steps_per_day = info.steps_per_day();
    // One rule-based pass over the window, keeping the state at every day's start.
    let rule = RuleBased::default();
    let mut forecast = Forecast { stamp: sim.observation().stamp.clone(), steps: Vec::new() };
    let mut setpoints = Setpoints::uniform(zones, 0.0, 0.0);
    let mut days = Vec::with_capacity(window.simulator.days as usize);
    while !sim.is_done() {
        if sim.steps_taken() % steps_per_day == 0 {
            days.push(sim.snapshot());
        }
        sim.forecast_into(1, &mut forecast);
        rule.decide(&forecast.steps[0].occupied, &mut setpoints);
        sim.step(&setpoints, false).context("the rule-based pass over the training window")?;
    }
    let days = Arc::new(days);
    let features = policy_layout.features.clone();
    let env = BuildingEnv {
        sim,
        days,
        steps_per_day,
        episode_days,
        end_step: 0,
        action: vec![0.0; features.action_dim()],
        layout: Layout::new(zones),
        features,
        forecast,
        buffers: PlanInputBuffers::default(),
        setpoints,
        reward: Reward::from_scenario(&window.reward).map_err(|e| anyhow::anyhow!("[reward]: {e}"))?,
    };
    let envs = (0..n).map(|_| env.clone_env()).collect();
    Ok((envs, policy_layout))
}

impl BuildingEnv {
    fn clone_env(&self) -> Self {
        Self {
            sim: self.sim.clone(),
            days: self.days.clone(),
            steps_per_day: self.steps_per_day,
            episode_days: self.episode_days,
            end_step: self.end_step,
            features: self.features.clone(),
            layout: self.layout,
            forecast: self.forecast.clone(),
            buffers: self.buffers.clone(),
            setpoints: self.setpoints.clone(),
            action: self.action.clone(),
            reward: self.reward,
        }
    }

    /// The observation of the current step, as the PPO controller builds it from its plan input.
    fn observe(&mut self, out: &mut [f32]) -> Result<(), EnvError> {
        let steps = self.features.forecast_steps();
        // At the window's end no step is left to forecast; the terminal observation there only
        // bootstraps the value of the truncated episode, so it keeps the last step's forecast
        // (training never looks into the evaluation period).
        if !self.sim.is_done() {
            self.sim.forecast_into(steps, &mut self.forecast);
        }
        self.buffers.fill(self.layout, self.sim.info().step_seconds, self.sim.observation(), &self.forecast, steps)?;
        self.features.write_observation(&self.buffers.state, &self.buffers.forecast_env, out)?;
        Ok(())
    }
}

impl Env for BuildingEnv {
    fn observation_dim(&self) -> usize {
        self.features.observation_dim()
    }
    fn action_dim(&self) -> usize {
        self.features.action_dim()
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng, observation: &mut [f32]) -> Result<(), EnvError> {
        let starts = self.days.len() + 1 - self.episode_days as usize;
        let day = rng.random_range(0..starts);
        self.sim.restore(&self.days[day])?;
        self.end_step = (day as u64 + u64::from(self.episode_days)) * self.steps_per_day;
        self.observe(observation)
    }

    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> Result<Transition, EnvError> {
        setpoints_from_action(action, &self.sim.info().bounds, &mut self.action);
        for (z, pair) in self.action.chunks_exact(2).enumerate() {
            self.setpoints.heating_c[z] = pair[0];
            self.setpoints.cooling_c[z] = pair[1];
        }
        let obs = self.sim.step(&self.setpoints, false)?;
        let reward = self.reward.observation(obs);
        self.observe(observation)?;
        let end = if self.sim.steps_taken() >= self.end_step { EpisodeEnd::Truncated } else { EpisodeEnd::No };
        Ok(Transition { reward, end })
    }
}
