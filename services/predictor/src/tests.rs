use super::*;
use mb2c_model::{Mlp, MlpShape, Normalisation, TrainConfig, TrainingInfo};
use mb2c_msgs::{Environment, EnvironmentStep, Setpoints, Stamp, ZoneState};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub(crate) use mb2c_testkit::zone_names;

pub(crate) fn building(zones: usize) -> BuildingInfo {
    mb2c_testkit::building("embedded", zones)
}

/// Random members with statistics from plausible random rows (the tests only need consistent,
/// deterministic networks, not accurate ones).
fn members(names: &VariableNames, count: usize, seed: u64) -> (MlpShape, Normalisation, Vec<Mlp>) {
    mb2c_testkit::random_members(names, &[16], count, seed)
}

fn info() -> TrainingInfo {
    TrainingInfo { config: TrainConfig::default(), data_range: None, train_rows: 0, validation_rows: 0, metrics: None }
}

pub(crate) fn ensemble(zones: usize, count: usize, seed: u64) -> Ensemble {
    let names = VariableNames::for_zones(&zone_names(zones));
    let (shape, norm, members) = members(&names, count, seed);
    Ensemble::new(names, shape, norm, members, EnsembleMode::Weighted, info()).unwrap()
}

/// Three members: 0 and 1 equal to the "truth" network (1 slightly perturbed), 2 a deliberately
/// bad one (its output layer scaled up).
fn ensemble_with_a_bad_member(zones: usize) -> (Ensemble, Ensemble) {
    let names = VariableNames::for_zones(&zone_names(zones));
    let (shape, norm, mut members) = members(&names, 1, 3);
    let truth = members[0].clone();
    let mut close = truth.clone();
    for p in close.parameters_mut().iter_mut() {
        *p *= 1.001;
    }
    let mut bad = truth.clone();
    for p in bad.parameters_mut().iter_mut() {
        *p *= 3.0;
    }
    members.push(close);
    members.push(bad);
    let truth_model =
        Ensemble::new(names.clone(), shape.clone(), norm.clone(), vec![truth], EnsembleMode::Weighted, info()).unwrap();
    let model = Ensemble::new(names, shape, norm, members, EnsembleMode::Weighted, info()).unwrap();
    (model, truth_model)
}

fn zone_states(state: &[f32]) -> Vec<ZoneState> {
    state
        .chunks_exact(5)
        .map(|c| ZoneState {
            air_temperature_c: c[0] as f64,
            relative_humidity_pct: c[1] as f64,
            pmv: c[2] as f64,
            heating_kwh: c[3] as f64,
            cooling_kwh: c[4] as f64,
        })
        .collect()
}

fn env_step(rng: &mut ChaCha8Rng, zones: usize) -> EnvironmentStep {
    let mut v = || rng.random_range(0.0..30.0);
    EnvironmentStep {
        environment: Environment {
            outdoor_temperature_c: v(),
            outdoor_relative_humidity_pct: v(),
            diffuse_solar_w_m2: v(),
            direct_solar_w_m2: v(),
            solar_altitude_deg: v(),
            wind_speed_m_s: v(),
            wind_direction_deg: v(),
        },
        occupied: (0..zones).map(|z| z % 2 == 0).collect(),
    }
}

fn observation(step: u64, state: &[f32], env: EnvironmentStep, applied: Setpoints) -> Observation {
    let zones = state.len() / 5;
    Observation {
        stamp: Stamp { run_id: "t".into(), step, sim_time_s: step * 900 },
        zones: zone_states(state),
        environment: env,
        occupants: vec![0.0; zones],
        hvac_electricity_kwh: 0.0,
        applied,
        fallback: false,
    }
}

/// Observations of `steps` steps of a building whose dynamics are exactly `truth`.
fn trajectory(truth: &mut Ensemble, zones: usize, steps: u64, seed: u64) -> Vec<Observation> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let layout = Layout::new(zones);
    let mut state: Vec<f32> = (0..layout.state_dim()).map(|_| rng.random_range(0.0..30.0)).collect();
    let mut out = vec![observation(0, &state, env_step(&mut rng, zones), Setpoints::uniform(zones, 21.0, 24.0))];
    let mut env_row = vec![0.0f32; layout.environment_dim()];
    let mut next = vec![0.0f32; layout.state_dim()];
    for step in 1..=steps {
        let setpoints = Setpoints::uniform(zones, rng.random_range(18.5..21.5), rng.random_range(23.0..26.0));
        let mut action = vec![0.0f32; layout.action_dim()];
        layout.write_action(&setpoints, &mut action);
        let env = env_step(&mut rng, zones);
        layout.write_environment(&env, (step - 1) * 900, &mut env_row);
        truth.predict_into(&state, &action, &env_row, &mut next).unwrap();
        state.copy_from_slice(&next);
        out.push(observation(step, &state, env, setpoints));
    }
    out
}

#[test]
fn a_deliberately_bad_member_loses_its_weight() {
    let zones = 2;
    let (model, mut truth) = ensemble_with_a_bad_member(zones);
    let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 1, 8).unwrap();
    assert_eq!(core.weights(), &[1.0 / 3.0; 3], "uniform before any history");
    let observations = trajectory(&mut truth, zones, 6, 9);
    let first = core.observe(&observations[0]).unwrap();
    assert_eq!(first.weights, vec![1.0 / 3.0; 3]);
    assert_eq!(first.member_errors, vec![0.0; 3]);
    let mut last = first;
    for obs in &observations[1..] {
        last = core.observe(obs).unwrap();
        assert_eq!(last.stamp.step, obs.stamp.step);
        let e = &last.member_errors;
        assert!(e[0] < 1e-6 && e[0] < e[1] && e[1] < e[2], "errors follow the members' quality: {e:?}");
    }
    let w = &last.weights;
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!(w[0] > w[1] && w[2] == 0.0, "the exact member weighs most, the bad one nothing: {w:?}");
    // The ensemble's combined predictions use them.
    let used: Vec<f64> = core.model().member_weights().iter().map(|&v| f64::from(v)).collect();
    assert!(used.iter().zip(w).all(|(a, b)| (a - b).abs() < 1e-6), "{used:?} vs {w:?}");
}

#[test]
fn uniform_mode_reports_errors_but_keeps_equal_weights() {
    let zones = 2;
    let (model, mut truth) = ensemble_with_a_bad_member(zones);
    let settings = PredictorSettings { mode: EnsembleMode::Uniform, ..PredictorSettings::default() };
    let mut core = PredictorCore::new(&building(zones), settings, model, 1, 8).unwrap();
    let mut last = None;
    for obs in &trajectory(&mut truth, zones, 3, 4) {
        last = Some(core.observe(obs).unwrap());
    }
    let last = last.unwrap();
    assert_eq!(last.weights, vec![1.0 / 3.0; 3]);
    assert!(last.member_errors[2] > last.member_errors[0]);
}

#[test]
fn the_prediction_is_the_ensembles_and_scores_the_next_step() {
    let zones = 2;
    let (model, mut truth) = ensemble_with_a_bad_member(zones);
    let mut reference = model.clone();
    let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 7, 8).unwrap();
    let observations = trajectory(&mut truth, zones, 1, 5);
    core.observe(&observations[0]).unwrap();
    let step0 = &observations[0];
    let forecast = Forecast { stamp: step0.stamp.clone(), steps: vec![observations[1].environment.clone()] };
    let action =
        Action { stamp: step0.stamp.clone(), setpoints: observations[1].applied.clone(), controller: "mppi".into() };
    let prediction = core.predict(&forecast, &action).unwrap().expect("action of the observed step");
    assert_eq!(prediction.model_version, 7);
    assert_eq!(prediction.stamp.step, 0);
    let layout = Layout::new(zones);
    let mut state = vec![0.0f32; layout.state_dim()];
    layout.write_state(&step0.zones, &mut state);
    let mut a = vec![0.0f32; layout.action_dim()];
    layout.write_action(&action.setpoints, &mut a);
    let mut e = vec![0.0f32; layout.environment_dim()];
    layout.write_environment(&forecast.steps[0], forecast.stamp.sim_time_s, &mut e);
    let members = reference.predict_members(&state, &a, &e).unwrap();
    let mut combined = vec![0.0f32; layout.state_dim()];
    reference.predict_into(&state, &a, &e, &mut combined).unwrap();
    assert_eq!(prediction.member_predictions, members.iter().map(|&v| f64::from(v)).collect::<Vec<_>>());
    assert_eq!(prediction.predicted_state, combined.iter().map(|&v| f64::from(v)).collect::<Vec<_>>());
    // Member 0 is the truth: its published prediction is what step 1 then reports.
    let s = layout.state_dim();
    let mut actual = vec![0.0f32; s];
    layout.write_state(&observations[1].zones, &mut actual);
    for (p, y) in members[..s].iter().zip(&actual) {
        assert!((p - y).abs() < 1e-4, "{p} vs {y}");
    }
    // An action for a step that is not the last observed one gets no prediction.
    let late = Action { stamp: Stamp { step: 5, ..step0.stamp.clone() }, ..action };
    assert!(core.predict(&forecast, &late).unwrap().is_none());
}

#[test]
fn a_model_for_another_building_is_refused_with_a_clear_error() {
    let four = ensemble(4, 2, 1);
    let err =
        PredictorCore::new(&building(5), PredictorSettings::default(), four.clone(), 3, 8).unwrap_err().to_string();
    assert!(err.contains("does not fit building `test`"), "{err}");
    assert!(err.contains("20 state variables") && err.contains("25"), "{err}");
    assert!(err.contains("version 3"), "{err}");

    // Same zone count, other zone names.
    let mut renamed = building(5);
    renamed.zones[2].name = "ATTIC".into();
    let err =
        PredictorCore::new(&renamed, PredictorSettings::default(), ensemble(5, 2, 1), 1, 8).unwrap_err().to_string();
    assert!(err.contains("SPACE3-1") && err.contains("ATTIC"), "{err}");

    // A hot swap to such a model is refused and the current model stays.
    let mut core = PredictorCore::new(&building(5), PredictorSettings::default(), ensemble(5, 2, 1), 1, 8).unwrap();
    let err = core.stage(four, 2, 0, "`model` message").unwrap_err().to_string();
    assert!(err.contains("`model` message") && err.contains("state variables"), "{err}");
    assert_eq!(core.staged_version(), None);
    assert_eq!(core.model_version(), 1);

    // Bytes that are not a model file name their origin.
    let err = load_model(b"definitely not a model", "models/x.enn", 1, &building(5)).unwrap_err().to_string();
    assert!(err.contains("models/x.enn") && err.contains("too short"), "{err}");
}

#[test]
fn a_model_without_the_time_of_day_is_refused_with_a_clear_error() {
    // The layout before the clock columns: weather, then the occupancy flags.
    let mut names = VariableNames::for_zones(&zone_names(5));
    names.environment.retain(|n| !mb2c_msgs::CLOCK_VARIABLES.contains(&n.as_str()));
    assert_eq!(names.environment.len(), 12);
    let (shape, norm, members) = members(&names, 2, 4);
    let old = Ensemble::new(names, shape, norm, members, EnsembleMode::Weighted, info()).unwrap();
    let err = load_model(&old.to_bytes().unwrap(), "models/old.M2.enn", 1, &building(5)).unwrap_err().to_string();
    assert!(err.contains("models/old.M2.enn") && err.contains("does not fit building `test`"), "{err}");
    assert!(err.contains("no environment input `time_of_day_sin`") && err.contains("train it again"), "{err}");
}

fn header_for(layout: &RolloutLayout) -> RolloutHeader {
    RolloutHeader {
        request_id: 1,
        step: 3,
        samples: layout.samples as u32,
        horizon: layout.horizon as u32,
        state_dim: layout.state_dim as u32,
        action_dim: layout.action_dim as u32,
        env_dim: layout.env_dim as u32,
        flags: if layout.disagreement { mb2c_msgs::rollout_flags::DISAGREEMENT } else { 0 },
        ..Default::default()
    }
}

pub(crate) fn random_request(layout: &RolloutLayout, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut request = vec![0.0f32; layout.request_len()];
    let (state, env, actions) = layout.split_request_mut(&mut request).unwrap();
    state.iter_mut().for_each(|v| *v = rng.random_range(0.0..30.0));
    env.iter_mut().for_each(|v| *v = rng.random_range(0.0..30.0));
    actions.iter_mut().for_each(|v| *v = rng.random_range(18.0..27.0));
    request
}

#[test]
fn a_served_rollout_equals_the_in_process_one() {
    let zones = 2;
    let model = ensemble(zones, 3, 11);
    let mut reference = model.clone();
    let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 4, 100).unwrap();
    let l = Layout::new(zones);
    let layout = RolloutLayout::for_zones(l, 100, 6, false);
    let request = random_request(&layout, 2);
    let mut served = vec![f32::NAN; layout.response_len()];
    core.serve(&header_for(&layout), &request, &mut served).unwrap();
    let (state, env, actions) = layout.split_request(&request).unwrap();
    let mut expected = vec![0.0f32; layout.response_len()];
    reference.rollout_into(state, env, actions, layout.samples, layout.horizon, &mut expected).unwrap();
    assert_eq!(served, expected);
}

/// Cutting a rollout into more shares per thread (`MB2C_ROLLOUT_PARTS_PER_THREAD`) changes how
/// the work balances, never the response, on one thread or two.
#[test]
fn the_rollout_split_setting_does_not_change_the_response() {
    let zones = 2;
    let layout = RolloutLayout::for_zones(Layout::new(zones), 1000, 5, true);
    let request = random_request(&layout, 8);
    let serve = |parts: Option<usize>, threads: usize| {
        let settings = PredictorSettings { rollout_parts_per_thread: parts, ..PredictorSettings::default() };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut core = PredictorCore::new(&building(zones), settings, ensemble(zones, 3, 11), 4, 1000).unwrap();
            let parts_in_use = core.model().rollout_parts(1000);
            let mut first = vec![f32::NAN; layout.response_len()];
            core.serve(&header_for(&layout), &request, &mut first).unwrap();
            (first, parts_in_use)
        })
    };
    let (reference, default_parts) = serve(None, 2);
    // 1000 samples make at most 10 shares of 100 or more (two threads), whatever is asked for.
    assert_eq!(default_parts, 2 * mb2c_model::PARTS_PER_THREAD.min(4), "the library's default");
    for (parts, threads, shares) in [(Some(1), 1, 1), (Some(4), 1, 1), (Some(4), 2, 8), (Some(16), 2, 10)] {
        let (served, parts_in_use) = serve(parts, threads);
        assert_eq!(served, reference, "{parts:?} shares per thread on {threads} thread(s)");
        assert_eq!(parts_in_use, shares, "{parts:?} on {threads} thread(s)");
    }
}

/// With the header's flag the response carries the members' disagreement after the states,
/// exactly the in-process computation's; an unknown flag is refused, and a response buffer
/// without room for the disagreement is a capacity error.
#[test]
fn a_served_disagreement_equals_the_in_process_one() {
    let zones = 2;
    let model = ensemble(zones, 3, 11);
    let mut reference = model.clone();
    let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 4, 100).unwrap();
    let l = Layout::new(zones);
    let layout = RolloutLayout::for_zones(l, 100, 6, true);
    let request = random_request(&layout, 2);
    let mut served = vec![f32::NAN; layout.response_len()];
    core.serve(&header_for(&layout), &request, &mut served).unwrap();
    let (state, env, actions) = layout.split_request(&request).unwrap();
    let (k, h) = (layout.samples, layout.horizon);
    let (mut states, mut disagreement) = (vec![0.0f32; layout.predicted_len()], vec![0.0f32; k * h]);
    reference.rollout_with_disagreement_into(state, env, actions, k, h, &mut states, &mut disagreement).unwrap();
    let (served_states, served_disagreement) = layout.split_response(&served).unwrap();
    assert_eq!(served_states, &states[..]);
    assert_eq!(served_disagreement, Some(&disagreement[..]));
    assert!(disagreement.iter().all(|&d| d > 0.0), "random members disagree everywhere");

    let mut odd = header_for(&layout);
    odd.flags |= 4;
    let e = core.serve(&odd, &request, &mut served).unwrap_err();
    assert!(e.status == rollout_status::BAD_REQUEST && e.message.contains("flags"), "{e}");
    let short = &mut served[..layout.predicted_len()];
    assert_eq!(core.serve(&header_for(&layout), &request, short).unwrap_err().status, rollout_status::CAPACITY);
}

#[test]
fn bad_requests_get_an_error_status_not_a_panic() {
    let zones = 2;
    let mut core =
        PredictorCore::new(&building(zones), PredictorSettings::default(), ensemble(zones, 2, 1), 1, 10).unwrap();
    let l = Layout::new(zones);
    let layout = RolloutLayout::for_zones(l, 4, 3, false);
    let request = random_request(&layout, 1);
    let mut out = vec![0.0f32; layout.response_len()];

    let mut wrong_dims = header_for(&layout);
    wrong_dims.state_dim += 1;
    let e = core.serve(&wrong_dims, &request, &mut out).unwrap_err();
    assert_eq!(e.status, rollout_status::BAD_REQUEST);
    assert!(e.message.contains("do not match the model"), "{e}");

    let e = core.serve(&header_for(&layout), &request[1..], &mut out).unwrap_err();
    assert_eq!(e.status, rollout_status::BAD_REQUEST);
    assert!(e.message.contains("payload has"), "{e}");

    let mut empty = header_for(&layout);
    empty.samples = 0;
    assert_eq!(core.serve(&empty, &[], &mut []).unwrap_err().status, rollout_status::BAD_REQUEST);

    let e = core.serve(&header_for(&layout), &request, &mut out[1..]).unwrap_err();
    assert_eq!(e.status, rollout_status::CAPACITY);
}

#[test]
fn a_hot_swap_takes_effect_at_its_step_and_restarts_the_weighting() {
    let zones = 2;
    let (old, mut truth) = ensemble_with_a_bad_member(zones);
    let new = ensemble(zones, 2, 21);
    let (mut old_ref, mut new_ref) = (old.clone(), new.clone());
    let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), old, 1, 16).unwrap();
    let observations = trajectory(&mut truth, zones, 4, 8);
    // Staged for step 3: the observations of steps 0–2 are still handled by the old model.
    core.stage(new.clone(), 2, 3, "test").unwrap();
    for obs in &observations[..3] {
        assert_eq!(core.observe(obs).unwrap().model_version, 1);
    }
    assert_eq!(core.staged_version(), Some(2));
    assert_eq!(core.weights()[2], 0.0, "history built up with the old members");
    old_ref.set_member_weights(core.weights()).unwrap();

    let l = Layout::new(zones);
    let layout = RolloutLayout::for_zones(l, 16, 2, false);
    let request = random_request(&layout, 6);
    let (state, env, actions) = layout.split_request(&request).unwrap();
    let rollout = |m: &mut Ensemble| {
        let mut out = vec![0.0f32; layout.response_len()];
        m.rollout_into(state, env, actions, layout.samples, layout.horizon, &mut out).unwrap();
        out
    };
    let (expect_old, expect_new) = (rollout(&mut old_ref), rollout(&mut new_ref));
    assert_ne!(expect_old, expect_new);

    // Until the observation of step 3 every request is still served by the old model.
    let mut out = vec![0.0f32; layout.response_len()];
    core.serve(&header_for(&layout), &request, &mut out).unwrap();
    assert_eq!(out, expect_old);
    assert_eq!(core.model_version(), 1);

    // The step boundary: the new model, scored on this very transition with a fresh history.
    let weights = core.observe(&observations[3]).unwrap();
    assert_eq!(weights.model_version, 2);
    assert_eq!(weights.weights.len(), 2);
    assert!(weights.member_errors.iter().all(|&e| e > 0.0), "one step of the new members' errors: {weights:?}");
    assert_eq!(core.model_version(), 2);
    assert_eq!(core.staged_version(), None);
    new_ref.set_member_weights(&weights.weights).unwrap();
    let expect_new = rollout(&mut new_ref);
    core.serve(&header_for(&layout), &request, &mut out).unwrap();
    assert_eq!(out, expect_new);
    // The next step goes on without a gap.
    let next = core.observe(&observations[4]).unwrap();
    assert_eq!(next.stamp.step, 4);
    assert_eq!(next.model_version, 2);
}

/// Forecasts (one step long) and actions of a trajectory: the action of step t is what step t+1
/// reports as applied.
fn forecasts_and_actions(observations: &[Observation]) -> (Vec<Forecast>, Vec<Action>) {
    observations
        .windows(2)
        .map(|pair| {
            let stamp = pair[0].stamp.clone();
            (
                Forecast { stamp: stamp.clone(), steps: vec![pair[1].environment.clone()] },
                Action { stamp, setpoints: pair[1].applied.clone(), controller: "mppi".into() },
            )
        })
        .unzip()
}

#[test]
fn a_backlog_of_steps_gives_every_weights_and_prediction_once_in_step_order() {
    use crate::order::{Output, StepOrder};
    let zones = 2;
    let (model, mut truth) = ensemble_with_a_bad_member(zones);
    let observations = trajectory(&mut truth, zones, 20, 8);
    let (forecasts, actions) = forecasts_and_actions(&observations);
    // The reference: one step at a time, as an idle predictor sees them.
    let mut reference =
        PredictorCore::new(&building(zones), PredictorSettings::default(), model.clone(), 1, 8).unwrap();
    let mut expected = Vec::new();
    for (t, obs) in observations.iter().enumerate() {
        expected.push(Output::Weights(reference.observe(obs).unwrap()));
        if let (Some(f), Some(a)) = (forecasts.get(t), actions.get(t)) {
            expected.push(Output::Prediction(reference.predict(f, a).unwrap().unwrap()));
        }
    }
    // A predictor descheduled for the whole episode finds every message waiting at once, topic
    // by topic; one that wakes every few steps finds bursts. Both publish the same, in order.
    for burst in [observations.len(), 3, 1] {
        let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model.clone(), 1, 8).unwrap();
        let mut order = StepOrder::new();
        let mut published = Vec::new();
        let mut publish = |o: Output| -> Result<(), ()> {
            published.push(o);
            Ok(())
        };
        for start in (0..observations.len()).step_by(burst) {
            let end = (start + burst).min(observations.len());
            observations[start..end].iter().for_each(|o| order.observation(o.clone()));
            forecasts[start.min(forecasts.len())..end.min(forecasts.len())]
                .iter()
                .for_each(|f| order.forecast(f.clone()));
            for a in &actions[start.min(actions.len())..end.min(actions.len())] {
                order.action(&mut core, a, &mut publish).unwrap();
            }
            order.flush(&mut core, &mut publish).unwrap();
        }
        assert_eq!(published, expected, "bursts of {burst}");
        let counts = order.counts();
        assert!(counts.is_complete(), "{counts:?}");
        assert_eq!((counts.weights, counts.predictions), (21, 20));
    }
}

#[test]
fn a_missing_observation_or_forecast_is_counted_as_a_gap() {
    use crate::order::{Output, StepOrder};
    let zones = 2;
    let (model, mut truth) = ensemble_with_a_bad_member(zones);
    let observations = trajectory(&mut truth, zones, 6, 2);
    let (forecasts, actions) = forecasts_and_actions(&observations);
    let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 1, 8).unwrap();
    let mut order = StepOrder::new();
    let mut steps = Vec::new();
    let mut publish = |o: Output| -> Result<(), ()> {
        steps.push(match o {
            Output::Weights(w) => ('w', w.stamp.step),
            Output::Prediction(p) => ('p', p.stamp.step),
        });
        Ok(())
    };
    for t in 0..observations.len() {
        // Observation 3 and the forecast of step 1 never arrive.
        if t != 3 {
            order.observation(observations[t].clone());
        }
        if t < actions.len() {
            if t != 1 {
                order.forecast(forecasts[t].clone());
            }
            order.action(&mut core, &actions[t], &mut publish).unwrap();
        }
        order.flush(&mut core, &mut publish).unwrap();
    }
    let counts = order.counts();
    assert!(!counts.is_complete());
    assert_eq!(counts.observation_gaps, 1, "{counts:?}");
    // Step 1: no forecast; step 3: the core is still at observation 2.
    assert_eq!(counts.predictions_missed, 2, "{counts:?}");
    assert_eq!(
        steps,
        [('w', 0), ('p', 0), ('w', 1), ('w', 2), ('p', 2), ('w', 4), ('p', 4), ('w', 5), ('p', 5), ('w', 6)],
        "{counts:?}"
    );
}

/// A model whose rollouts overflow to NaN is refused with the "non-finite" status, naming where,
/// instead of handing NaN to the planner (which used to exit on it).
#[test]
fn a_rollout_that_predicts_nan_is_refused_with_its_own_status() {
    let zones = 2;
    let names = VariableNames::for_zones(&zone_names(zones));
    let (shape, norm, mut members) = members(&names, 2, 5);
    for member in &mut members {
        for (i, p) in member.parameters_mut().iter_mut().enumerate() {
            *p = if i % 2 == 0 { f32::MAX / 4.0 } else { -f32::MAX / 4.0 };
        }
    }
    let model = Ensemble::new(names, shape, norm, members, EnsembleMode::Weighted, info()).unwrap();
    let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 1, 10).unwrap();
    let l = Layout::new(zones);
    let layout = RolloutLayout::for_zones(l, 4, 3, false);
    let request = random_request(&layout, 1);
    let mut out = vec![0.0f32; layout.response_len()];
    let e = core.serve(&header_for(&layout), &request, &mut out).unwrap_err();
    assert_eq!(e.status, rollout_status::NON_FINITE, "{e}");
    assert!(e.message.contains("step 3") && e.message.contains("sample 0"), "{e}");
    assert!(rollout_status::describe(e.status).contains("non-finite"));
}

/// With `model.arrival_pmv_steps`, a served rollout's first occupied steps after an arrival carry
/// the PMV of the comfort map fitted on the observations, at the rollout's own temperature and
/// humidity; every other value is the ensemble's, and without the setting all of it is.
#[test]
fn served_rollouts_take_the_first_occupied_pmv_from_the_fitted_map() {
    let zones = 2;
    let model = ensemble(zones, 3, 11);
    let arrival = arrival::ArrivalConfig { steps: 2, half_life_days: 14.0 };
    let settings = PredictorSettings { arrival: Some(arrival), ..PredictorSettings::default() };
    let mut core = PredictorCore::new(&building(zones), settings, model.clone(), 4, 10).unwrap();
    let mut plain = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 4, 10).unwrap();
    // A day of occupied observations following PMV = −5 + 0.2·T + 0.01·RH in both zones, then an
    // empty one (PMV masked to 0): the request's step 0 comes after it.
    let law = |t: f32, rh: f32| -5.0 + 0.2 * t + 0.01 * rh;
    let env = |occupied: bool| EnvironmentStep { occupied: vec![occupied; zones], ..Default::default() };
    for step in 0..=60u64 {
        let occupied = step < 60;
        let state: Vec<f32> = (0..zones)
            .flat_map(|z| {
                let (t, rh) = (19.0 + ((step + z as u64) % 7) as f32 * 0.5, 30.0 + (step % 5) as f32 * 4.0);
                [t, rh, if occupied { law(t, rh) } else { 0.0 }, 0.0, 0.0]
            })
            .collect();
        let obs = observation(step, &state, env(occupied), Setpoints::uniform(zones, 21.0, 24.0));
        core.observe(&obs).unwrap();
        plain.observe(&obs).unwrap();
    }
    let layout = RolloutLayout::for_zones(Layout::new(zones), 3, 4, false);
    let mut request = random_request(&layout, 5);
    let (_, env_rows, _) = layout.split_request_mut(&mut request).unwrap();
    // Empty at step 0, occupied from step 1: an arrival at step 1 in both zones.
    for (h, row) in env_rows.chunks_exact_mut(layout.env_dim).enumerate() {
        row[Layout::OCCUPANCY_OFFSET..].fill(if h >= 1 { 1.0 } else { 0.0 });
    }
    let (mut mapped, mut raw) = (vec![0.0f32; layout.response_len()], vec![0.0f32; layout.response_len()]);
    core.serve(&header_for(&layout), &request, &mut mapped).unwrap();
    plain.serve(&header_for(&layout), &request, &mut raw).unwrap();
    let s = layout.state_dim;
    for (k, (m, r)) in mapped.chunks_exact(s).zip(raw.chunks_exact(s)).enumerate() {
        let h = k % layout.horizon;
        for z in 0..zones {
            let (mz, rz) = (&m[z * 5..z * 5 + 5], &r[z * 5..z * 5 + 5]);
            assert_eq!([mz[0], mz[1], mz[3], mz[4]], [rz[0], rz[1], rz[3], rz[4]], "only PMV changes");
            if h == 1 || h == 2 {
                assert!((mz[2] - law(rz[0], rz[1])).abs() < 1e-3, "step {h}: {} against {}", mz[2], law(rz[0], rz[1]));
            } else {
                assert_eq!(mz[2], rz[2], "step {h} is not among the first two occupied");
            }
        }
    }
}
