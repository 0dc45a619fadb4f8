//! MB2C through the real processes: simulator + predictor + MPPI planner (+ recorder), with a
//! small ensemble trained here on a day of in-process simulator data. Small K and H keep it fast;
//! what is checked is the plumbing: every action valid and on time (no fallback), the weights
//! and one-step predictions published every step, the plans made over the predictor's model.

use mb2c_e2e::Scratch;
use mb2c_model::TrainConfig;
use mb2c_msgs::{Action, BuildingInfo, EnsembleWeights, Observation, Plan, Prediction};
use mb2c_recording::Recording;
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

#[test]
fn mppi_over_the_predictor_controls_a_day_without_fallback() {
    let scratch = Scratch::new("predictor");
    // A day of rule-based data from the in-process simulator, and a small two-member ensemble.
    let config =
        TrainConfig { members: 2, hidden: vec![32, 32], epochs: 4, batch_size: 32, seed: 3, ..TrainConfig::default() };
    let model_path = mb2c_e2e::small_model(&scratch, &config);

    let text = format!(
        "name = \"mb2c\"\nseed = 9\n\
         [simulator]\nstart = \"01-09\"\ndays = 1\naction_deadline_ms = 10000\n\
         [controller]\nkind = \"mppi\"\nsamples = 64\nhorizon = 4\n\
         [controller.cem]\nelites = 8\n\
         [model]\npath = \"{}\"\n\
         [trainer]\nretrain_every_days = 0\n",
        model_path.display()
    );
    let scenario_path = scratch.write("mppi.toml", &text);
    let recording = scratch.path("mppi.mcap");
    let (_, stderr) =
        mb2c_e2e::run_scenario(Path::new(EXE), &scratch, &scenario_path, &recording, Duration::from_secs(300));

    let rec = Recording::open(&recording).unwrap();
    let building = mb2c_e2e::read_all::<BuildingInfo>(&rec).pop().unwrap();
    let observations = mb2c_e2e::read_all::<Observation>(&rec);
    let actions = mb2c_e2e::read_all::<Action>(&rec);
    let plans = mb2c_e2e::read_all::<Plan>(&rec);
    let weights = mb2c_e2e::read_all::<EnsembleWeights>(&rec);
    let predictions = mb2c_e2e::read_all::<Prediction>(&rec);
    let steps = 96;
    assert_eq!(observations.len(), steps + 1);
    assert!(observations.iter().all(|o| !o.fallback), "a step fell back to the rule-based controller");
    assert_eq!(actions.len(), steps);
    for a in &actions {
        assert_eq!(a.controller, "mppi");
        building
            .bounds
            .validate(&a.setpoints, building.zones.len())
            .unwrap_or_else(|e| panic!("step {}: {e}", a.stamp.step));
    }
    assert_eq!(plans.len(), steps);
    assert!(plans.iter().all(|p| p.model_version == 1 && p.samples == 64 && p.latency.bus_ms > 0.0), "{:?}", plans[0]);

    // The predictor's contract (services/predictor/src/order.rs): exactly one `weights` per
    // observation (steps 0..=96; the first carries the weights of an empty history) and one
    // `prediction` per action that came in time (here all: steps 0..=95), in step order. It
    // handles everything it received before it stops at the episode's end.
    let published = |steps: Vec<u64>| format!("steps {steps:?}\nlauncher stderr:\n{stderr}");
    assert_eq!(
        weights.len(),
        observations.len(),
        "weights of {}",
        published(weights.iter().map(|w| w.stamp.step).collect())
    );
    for (i, w) in weights.iter().enumerate() {
        assert_eq!(w.stamp.step, i as u64);
        assert_eq!(w.weights.len(), 2);
        assert!((w.weights.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{w:?}");
    }
    assert!(weights.last().unwrap().member_errors.iter().all(|&e| e > 0.0 && e.is_finite()));
    assert_eq!(
        predictions.len(),
        actions.len(),
        "predictions of {}",
        published(predictions.iter().map(|p| p.stamp.step).collect())
    );
    for (i, p) in predictions.iter().enumerate() {
        assert_eq!(p.stamp.step, i as u64);
    }
    let state_dim = mb2c_msgs::Layout::new(building.zones.len()).state_dim();
    for p in &predictions {
        assert_eq!(p.predicted_state.len(), state_dim);
        assert_eq!(p.member_predictions.len(), 2 * state_dim);
        assert!(p.predicted_state.iter().all(|v| v.is_finite()));
    }
}
