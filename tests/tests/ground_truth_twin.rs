//! Ground-truth rollouts against the simulator they are the twin of: the twin stays in lockstep
//! over a day, rollouts of the setpoints the simulator applied reproduce its next observations,
//! and a twin that is not the simulator is refused with the step and zone.

use mb2c_msgs::layout::zone_state_values;
use mb2c_msgs::{Layout, Observation, Setpoints};
use mb2c_planner::{GroundTruthRollouts, RolloutModel, RolloutRequest};
use mb2c_scenario::Scenario;
use mb2c_simulator::episode::EpisodeRunner;

const RUN: &str = "ground-truth-test";

/// A January weekday with seeded late stays (the twin must draw the same ones as the simulator).
fn scenario() -> Scenario {
    Scenario::from_toml(
        "seed = 5\n[simulator]\nstart = \"01-11\"\ndays = 1\nlate_occupancy_probability = 0.5\n\
         [controller]\nkind = \"mppi\"\nrollouts = \"ground-truth\"\nsamples = 8\nhorizon = 4\n[controller.cem]\nelites = 4\n",
        "<test>",
    )
    .unwrap()
}

fn runner(s: &Scenario) -> EpisodeRunner {
    let backend = mb2c_simulator::factory::backend(s, RUN).unwrap();
    EpisodeRunner::new(backend, s.simulator.forecast_steps).unwrap()
}

/// The rule-based setpoints rounded through f32, as a planner's f32 samples are, so that a
/// rollout of them applies exactly what the simulator applied.
fn rule_based_f32(runner: &mut EpisodeRunner) -> Setpoints {
    let mut sp = runner.fallback_setpoints().clone();
    for v in sp.heating_c.iter_mut().chain(sp.cooling_c.iter_mut()) {
        *v = f64::from(*v as f32);
    }
    sp
}

/// A day of rule-based control, with every observation.
fn rule_based_day(s: &Scenario) -> Vec<Observation> {
    let mut runner = runner(s);
    let mut observations = vec![runner.observation().clone()];
    while !runner.is_done() {
        let sp = rule_based_f32(&mut runner);
        runner.advance(Some(&sp)).unwrap();
        observations.push(runner.observation().clone());
    }
    observations
}

#[test]
fn the_twin_stays_in_lockstep_over_a_day_of_rule_based_control() {
    let s = scenario();
    let mut runner = runner(&s);
    let mut ground_truth = GroundTruthRollouts::for_scenario(&s, RUN).unwrap();
    ground_truth.check_building(runner.backend().info()).unwrap();
    let mut steps = 0;
    loop {
        ground_truth.observe(runner.observation()).unwrap();
        // Observing the same step again only checks it.
        ground_truth.observe(runner.observation()).unwrap();
        assert_eq!(ground_truth.twin().observation(), runner.observation(), "step {steps}");
        if runner.is_done() {
            break;
        }
        // Every 10th step the fallback (no action): the twin applies what was applied.
        let action = (steps % 10 != 3).then(|| runner.fallback_setpoints().clone());
        runner.advance(action.as_ref()).unwrap();
        steps += 1;
    }
    assert_eq!(steps, 96);
}

#[test]
fn rollouts_of_the_applied_setpoints_reproduce_the_next_observations() {
    let s = scenario();
    let observations = rule_based_day(&s);
    let mut ground_truth = GroundTruthRollouts::for_scenario(&s, RUN).unwrap();
    let layout = Layout::new(5);
    let (a, sd) = (layout.action_dim(), layout.state_dim());
    let (samples, horizon) = (3, 6);
    let mut checked = 0;
    for (t, obs) in observations.iter().enumerate() {
        ground_truth.observe(obs).unwrap();
        if t % 7 != 0 || t + horizon >= observations.len() {
            continue;
        }
        // Observation t + 1 + j carries the setpoints applied during step t + j.
        let mut sequence = vec![0.0f32; horizon * a];
        for (j, action) in sequence.chunks_exact_mut(a).enumerate() {
            let applied = &observations[t + 1 + j].applied;
            for z in 0..5 {
                action[2 * z] = applied.heating_c[z] as f32;
                action[2 * z + 1] = applied.cooling_c[z] as f32;
            }
        }
        let actions = sequence.repeat(samples);
        let state: Vec<f32> = obs.zones.iter().flat_map(zone_state_values).map(|v| v as f32).collect();
        let env = vec![0.0f32; horizon * layout.environment_dim()];
        let request =
            RolloutRequest { initial_state: &state, environment: &env, samples, horizon, step: t as u64, iteration: 0 };
        let mut predicted = vec![0.0f32; samples * horizon * sd];
        ground_truth.rollout_copy(&request, &actions, &mut predicted).unwrap();
        for (k, trajectory) in predicted.chunks_exact(horizon * sd).enumerate() {
            for (j, predicted) in trajectory.chunks_exact(sd).enumerate() {
                let truth: Vec<f32> =
                    observations[t + 1 + j].zones.iter().flat_map(zone_state_values).map(|v| v as f32).collect();
                assert_eq!(predicted, truth.as_slice(), "step {t}, sample {k}, horizon step {j}");
            }
        }
        checked += 1;
    }
    assert!(checked >= 12, "{checked}");
}

#[test]
fn a_diverged_twin_names_the_step_and_zone() {
    let s = scenario();
    let observations = rule_based_day(&s);
    let mut ground_truth = GroundTruthRollouts::for_scenario(&s, RUN).unwrap();
    ground_truth.observe(&observations[0]).unwrap();
    let mut wrong = observations[1].clone();
    wrong.zones[2].air_temperature_c += 0.5;
    let err = ground_truth.observe(&wrong).unwrap_err().to_string();
    assert!(err.contains("the twin diverged at step 1 zone 2 (SPACE3-1) air_temperature_c: twin"), "{err}");
    assert!(err.contains("need the embedded backend"), "{err}");

    // Another scenario's simulator (other weather) is caught by its building, or at the first step.
    let mut other = s.clone();
    other.simulator.weather = "fresno".into();
    let fresno = runner(&other);
    let err = ground_truth.check_building(fresno.backend().info()).unwrap_err().to_string();
    assert!(err.contains("the simulator announced"), "{err}");
    let mut twin = GroundTruthRollouts::for_scenario(&s, RUN).unwrap();
    assert!(twin.observe(fresno.observation()).unwrap_err().to_string().contains("diverged at step 0"));
}

#[test]
fn missed_observations_and_stale_requests_are_errors() {
    let s = scenario();
    let observations = rule_based_day(&s);
    let mut ground_truth = GroundTruthRollouts::for_scenario(&s, RUN).unwrap();
    ground_truth.observe(&observations[0]).unwrap();
    let err = ground_truth.observe(&observations[2]).unwrap_err().to_string();
    assert!(err.contains("is at step 0 and received the observation of step 2"), "{err}");

    let layout = Layout::new(5);
    let state: Vec<f32> = observations[0].zones.iter().flat_map(zone_state_values).map(|v| v as f32).collect();
    let env = vec![0.0f32; layout.environment_dim()];
    let actions: Vec<f32> = (0..5).flat_map(|_| [20.0f32, 24.0]).collect();
    let mut predicted = vec![0.0f32; layout.state_dim()];
    let mut request =
        RolloutRequest { initial_state: &state, environment: &env, samples: 1, horizon: 1, step: 1, iteration: 0 };
    let err = ground_truth.rollout_copy(&request, &actions, &mut predicted).unwrap_err().to_string();
    assert!(err.contains("requested for step 1 but the twin is at step 0"), "{err}");
    request.step = 0;
    let other_state = vec![20.0f32; layout.state_dim()];
    request.initial_state = &other_state;
    let err = ground_truth.rollout_copy(&request, &actions, &mut predicted).unwrap_err().to_string();
    assert!(err.contains("not the twin's"), "{err}");
    request.initial_state = &state;
    ground_truth.rollout_copy(&request, &actions, &mut predicted).unwrap();
    // Setpoints the simulator refuses are an error naming the sample, not a panic.
    let bad: Vec<f32> = (0..5).flat_map(|_| [24.0f32, 20.0]).collect();
    let err = ground_truth.rollout_copy(&request, &bad, &mut predicted).unwrap_err().to_string();
    assert!(err.contains("ground-truth rollout of sample 0, horizon step 0"), "{err}");
}

#[test]
fn the_energyplus_backend_has_no_ground_truth_twin() {
    let mut s = scenario();
    s.simulator.backend = mb2c_scenario::BackendKind::Energyplus;
    let err = GroundTruthRollouts::for_scenario(&s, RUN).err().expect("refused").to_string();
    assert!(err.contains("needs simulator.backend = \"embedded\""), "{err}");
}
