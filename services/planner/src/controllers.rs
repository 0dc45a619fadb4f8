//! Builds the controller a scenario asks for, and [`ControlCore`]: one decision from an
//! observation and a forecast, shared by the planner service and in-process runs.

use crate::cem::{Cem, CemConfig};
use crate::cost::RewardCost;
use crate::exploration::Exploration;
use crate::ground_truth::GroundTruthRollouts;
use crate::mppi::{Mppi, MppiConfig};
use crate::noise::NoiseStd;
use crate::plan::{Clock, PlanInputBuffers, PlanOutput, Planner};
use crate::ppo::PpoPlanner;
use crate::rollout::{NoModel, RolloutModel};
use crate::rule_based::RuleBased;
use crate::shooting::{RandomShooting, RandomShootingConfig};
use mb2c_control::{ExplorationConfig, Reward, RuleBased as CampusRule};
use mb2c_msgs::{Action, BuildingInfo, Forecast, Layout, Observation, SetpointBounds};
use mb2c_scenario::{ControllerKind, RolloutSource, Scenario};

/// The scenario's controller for this building.
pub fn build(scenario: &Scenario, info: &BuildingInfo) -> anyhow::Result<Box<dyn Planner + Send>> {
    let zones = info.zones.len();
    let horizon = scenario.controller.horizon;
    Ok(match scenario.controller.kind {
        ControllerKind::RuleBased => {
            let policy = baseline(scenario, info)?;
            Box::new(RuleBased::with_policy(zones, horizon, policy)?.with_optimal_start(policy.optimal_start_steps))
        }
        ControllerKind::Exploration => {
            // Perturbations around the baseline's setpoints, decided on the step about to start.
            let policy = CampusRule { optimal_start_steps: 0, ..baseline(scenario, info)? };
            let explorer = mb2c_control::Exploration::new(exploration_config(scenario), policy, info.bounds)?;
            Box::new(Exploration::new(zones, horizon, explorer)?)
        }
        ControllerKind::Mppi => Box::new(Mppi::new(mppi_config(scenario), zones, reward_cost(scenario)?)?),
        ControllerKind::RandomShooting => Box::new(RandomShooting::new(
            RandomShootingConfig {
                samples: scenario.controller.samples,
                horizon,
                seed: scenario.seed_for("random-shooting"),
            },
            zones,
            reward_cost(scenario)?,
        )?),
        ControllerKind::Cem => Box::new(Cem::new(cem_config(scenario), zones, reward_cost(scenario)?)?),
        ControllerKind::Ppo => {
            let path =
                scenario.controller.policy.as_deref().ok_or_else(|| anyhow::anyhow!("controller.policy is missing"))?;
            Box::new(PpoPlanner::load(path, info, horizon)?)
        }
    })
}

/// `controller.exploration`, seeded from the scenario.
pub fn exploration_config(scenario: &Scenario) -> ExplorationConfig {
    let e = &scenario.controller.exploration;
    ExplorationConfig {
        seed: scenario.seed_for("exploration"),
        probability: e.probability,
        amplitude_k: e.amplitude_k,
        min_hold_steps: e.min_hold_steps,
        max_hold_steps: e.max_hold_steps,
    }
}

/// The scenario's `[baseline]` rule-based policy, checked against the building's setpoint bounds.
fn baseline(scenario: &Scenario, info: &BuildingInfo) -> anyhow::Result<CampusRule> {
    let policy = CampusRule::from_scenario(&scenario.baseline);
    policy
        .check(&info.bounds)
        .map_err(|e| anyhow::anyhow!("[baseline] outside the building's setpoint bounds: {e}"))?;
    Ok(policy)
}

/// The scenario's `[reward]` as the cost (the paper's reward with the default normaliser unless
/// it says otherwise; a fitted normaliser arrives in the scenario, filled in by the launcher),
/// with `controller.disagreement_penalty`, its ρ scaled by `controller.comfort_weight`.
fn reward_cost(scenario: &Scenario) -> anyhow::Result<RewardCost> {
    let mut reward = Reward::from_scenario(&scenario.reward)?;
    reward.weights.occupied *= scenario.controller.comfort_weight;
    reward.weights.unoccupied *= scenario.controller.comfort_weight;
    let cost = RewardCost::new(&reward)?;
    Ok(cost.with_disagreement_penalty(scenario.controller.disagreement_penalty)?)
}

/// `controller.samples`, `horizon`, `mppi.sigma_c`, `mppi.lambda`, `mppi.iterations`; the noise
/// is seeded from the scenario's seed.
pub fn mppi_config(scenario: &Scenario) -> MppiConfig {
    let c = &scenario.controller;
    MppiConfig {
        samples: c.samples,
        horizon: c.horizon,
        noise_std: NoiseStd::Uniform(c.mppi.sigma_c),
        temperature: c.mppi.lambda,
        iterations: c.mppi.iterations,
        seed: scenario.seed_for("mppi"),
        projected_update: c.mppi.projected_update,
        noise_correlation: c.mppi.noise_correlation,
        // 0 in the scenario: off (the paper's fixed λ and σ).
        target_ess: (c.mppi.target_ess > 0.0).then_some(c.mppi.target_ess.min(c.samples as f64)),
        adapted_sigma_floor_c: (c.mppi.adapted_sigma_floor_c > 0.0).then_some(c.mppi.adapted_sigma_floor_c),
        ..MppiConfig::default()
    }
}

/// `controller.samples`, `horizon`, `cem.iterations`, `cem.elites`; σ₀ = `mppi.sigma_c`.
pub fn cem_config(scenario: &Scenario) -> CemConfig {
    let c = &scenario.controller;
    CemConfig {
        samples: c.samples,
        horizon: c.horizon,
        elites: c.cem.elites,
        iterations: c.cem.iterations,
        initial_std: NoiseStd::Uniform(c.mppi.sigma_c),
        seed: scenario.seed_for("cem"),
        ..CemConfig::default()
    }
}

/// The rollouts the planner builds in its own process for the scenario's controller: the
/// ground-truth twin of the simulator (run `run_id`) when `controller.rollouts = "ground-truth"`;
/// `None` when the controller needs no model or the predictor serves it. Built before the run
/// starts (the twin's warm-up takes a moment), and checked against the simulator's `building`
/// with [`GroundTruthRollouts::check_building`] once that arrives.
pub fn local_rollouts(scenario: &Scenario, run_id: &str) -> anyhow::Result<Option<GroundTruthRollouts>> {
    if !scenario.controller.kind.needs_model() {
        return Ok(None);
    }
    match scenario.controller.rollouts {
        RolloutSource::Learned => Ok(None),
        RolloutSource::GroundTruth => Ok(Some(GroundTruthRollouts::for_scenario(scenario, run_id)?)),
    }
}

/// A planner, its rollout model and its input buffers: observation + forecast in, action out.
pub struct ControlCore {
    planner: Box<dyn Planner + Send>,
    /// Not `Send`: the bus client of the predictor's rollouts is single-threaded (iceoryx2 ports).
    model: Box<dyn RolloutModel>,
    buffers: PlanInputBuffers,
    layout: Layout,
    step_seconds: u32,
    bounds: SetpointBounds,
    horizon: usize,
}

impl ControlCore {
    /// The scenario's controller; model-based ones get `model`, the others [`NoModel`].
    pub fn new(scenario: &Scenario, info: &BuildingInfo, model: Option<Box<dyn RolloutModel>>) -> anyhow::Result<Self> {
        let layout = Layout::new(info.zones.len());
        Ok(Self {
            planner: build(scenario, info)?,
            model: model.unwrap_or_else(|| Box::new(NoModel::for_layout(layout))),
            buffers: PlanInputBuffers::default(),
            layout,
            step_seconds: info.step_seconds,
            bounds: info.bounds,
            horizon: scenario.controller.horizon,
        })
    }

    pub fn name(&self) -> &'static str {
        self.planner.name()
    }

    /// Shows the rollout model an observation (every one, in order, whether or not it is planned
    /// from: the ground-truth twin advances with them).
    pub fn observe(&mut self, obs: &Observation) -> anyhow::Result<()> {
        Ok(self.model.observe(obs)?)
    }

    /// Plans the step of `forecast` (whose observation is `obs`) and returns the action to send
    /// and the planner's output (for the `plan` message).
    pub fn decide(
        &mut self,
        obs: &Observation,
        forecast: &Forecast,
        clock: Option<Clock<'_>>,
    ) -> anyhow::Result<(Action, &PlanOutput)> {
        anyhow::ensure!(
            obs.stamp.step == forecast.stamp.step,
            "observation of step {} paired with the forecast of step {}",
            obs.stamp.step,
            forecast.stamp.step
        );
        // Idempotent for a model that has seen `obs` already (the service shell shows it each one).
        self.model.observe(obs)?;
        self.buffers.fill(self.layout, self.step_seconds, obs, forecast, self.horizon)?;
        let mut input = self.buffers.input(forecast.stamp.step, self.bounds, self.layout.zones);
        input.clock = clock;
        // The name first: the output borrows the planner.
        let controller = self.planner.name().to_string();
        let output = self.planner.plan(&input, self.model.as_mut())?;
        let action = Action { stamp: forecast.stamp.clone(), setpoints: output.setpoints.clone(), controller };
        Ok((action, output))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scenario_exploration_defaults_are_the_measured_ones() {
        let scenario = Scenario::default();
        let from_scenario = ExplorationConfig { seed: 0, ..exploration_config(&scenario) };
        assert_eq!(from_scenario, ExplorationConfig::default());
    }

    #[test]
    fn the_comfort_weight_scales_the_planners_comfort_term_and_not_their_energy() {
        use crate::cost::Cost;
        // One zone: T, RH, PMV, heating kWh, cooling kWh.
        let comfort_only = [21.0f32, 40.0, -0.75, 0.0, 0.0];
        let energy_only = [21.0f32, 40.0, 0.0, 1.1, 0.0];
        let cost = |weight: f64, state: &[f32], occupied: bool| {
            let mut scenario = Scenario::default();
            scenario.controller.comfort_weight = weight;
            reward_cost(&scenario).unwrap().step_cost(0, state, &[0.0; 2], &[occupied])
        };
        // The paper's reward: ρ · |PMV| / 3 = 4 · 0.25 occupied, 0.1 · 0.25 not; 1.1 / 2.2 kWh.
        assert!((cost(1.0, &comfort_only, true) - 1.0).abs() < 1e-6);
        assert!((cost(1.5, &comfort_only, true) - 1.5).abs() < 1e-6);
        assert!((cost(1.5, &comfort_only, false) - 0.0375).abs() < 1e-6);
        assert!((cost(1.5, &energy_only, true) - cost(1.0, &energy_only, true)).abs() < 1e-9);
        assert!((cost(1.0, &energy_only, true) - 0.5).abs() < 1e-6);
    }
}
