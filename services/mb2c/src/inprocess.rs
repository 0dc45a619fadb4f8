//! The same cores as a multi-process run, in one process and one thread, without the bus:
//! simulator core → planner core → simulator core. The end-to-end tests compare a recording with
//! this; experiments use it to compare controllers quickly.

use anyhow::Context;
use mb2c_msgs::{Action, BuildingInfo, EpisodeKpis, Forecast, Observation};
use mb2c_planner::controllers::ControlCore;
use mb2c_scenario::Scenario;
use mb2c_simulator::episode::EpisodeRunner;

/// Everything the services would have published (minus timing), in order.
#[derive(Debug, Clone)]
pub struct InProcessRun {
    pub building: BuildingInfo,
    pub observations: Vec<Observation>,
    pub forecasts: Vec<Forecast>,
    pub actions: Vec<Action>,
    pub kpis: EpisodeKpis,
}

/// Runs `scenario` to the end in this thread, with the run id the launcher would use.
pub fn run(scenario: &Scenario, run_id: &str) -> anyhow::Result<InProcessRun> {
    let backend = mb2c_simulator::factory::backend(scenario, run_id).context("cannot build the simulator backend")?;
    let mut runner = EpisodeRunner::for_scenario(backend, scenario)?;
    let building = runner.backend().info().clone();
    // The ground-truth twin, if the controller plans over one (the learned model is the predictor
    // process's: model-based controllers over it do not run in-process).
    let model = match mb2c_planner::controllers::local_rollouts(scenario, run_id)? {
        Some(ground_truth) => {
            ground_truth.check_building(&building)?;
            Some(Box::new(ground_truth) as Box<dyn mb2c_planner::RolloutModel>)
        }
        None => None,
    };
    let mut core = ControlCore::new(scenario, &building, model)?;
    let mut observations = Vec::new();
    let mut forecasts = Vec::new();
    let mut actions = Vec::new();
    loop {
        observations.push(runner.observation().clone());
        if runner.is_done() {
            break;
        }
        let forecast = runner.forecast().clone();
        let (action, _) = core.decide(runner.observation(), &forecast, None)?;
        runner.advance(Some(&action.setpoints))?;
        forecasts.push(forecast);
        actions.push(action);
    }
    Ok(InProcessRun { building, observations, forecasts, actions, kpis: runner.kpis() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mppi_over_ground_truth_rollouts_controls_a_day_within_bounds() {
        let scenario = Scenario::from_toml(
            "seed = 4\n[simulator]\nstart = \"01-10\"\ndays = 1\n\
             [controller]\nkind = \"mppi\"\nrollouts = \"ground-truth\"\nsamples = 12\nhorizon = 4\n\
             [controller.cem]\nelites = 4\n",
            "<test>",
        )
        .unwrap();
        let out = run(&scenario, "in-process-ground-truth").unwrap();
        assert_eq!(out.actions.len(), 96);
        assert_eq!(out.observations.len(), 97);
        for (a, obs) in out.actions.iter().zip(&out.observations[1..]) {
            assert_eq!(a.controller, "mppi");
            out.building.bounds.validate(&a.setpoints, 5).unwrap_or_else(|e| panic!("step {}: {e}", a.stamp.step));
            assert!(!obs.fallback, "step {}", a.stamp.step);
            assert_eq!(obs.applied, a.setpoints, "step {}: the simulator applied the planner's action", a.stamp.step);
        }
        // MPPI plans: not all actions are the rule-based schedule's two setpoint pairs.
        let distinct =
            out.actions.iter().filter(|a| a.setpoints.heating_c.iter().any(|&h| h != 18.3 && h != 21.1)).count();
        assert!(distinct > 0, "every action was a rule-based setpoint");
    }
}
