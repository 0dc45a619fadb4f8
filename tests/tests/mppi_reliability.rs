//! MPPI over the predictor when things go wrong, and when they go right twice:
//! - a model that predicts NaN: the predictor refuses the rollout (status "non-finite"), the
//!   planner falls back for that step and stays up (it used to exit);
//! - deadlines the rollouts cannot meet (150 ms with K = 1000, H = 20, and 1 ms): fallback steps,
//!   each with its reason in `plan`, and the planner up to the end (it used to stop at step 0);
//! - two runs of the same scenario, with in-situ retraining, record the same messages apart from
//!   the planner's latencies (MPPI diverged by 0.013 °C at single steps: the predictor could
//!   serve step t's rollout before it had taken in observation t).

use mb2c_e2e::{Scratch, read_all};
use mb2c_msgs::{EpisodeEvent, EpisodeEventKind, Latency, Observation, Plan};
use mb2c_recording::{RawMessage, Recording};
use std::path::{Path, PathBuf};
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

fn mppi_scenario(scratch: &Scratch, model: &Path, (samples, horizon): (usize, usize), extra: &str) -> PathBuf {
    let text = format!(
        "name = \"mppi-rel\"\nseed = 4\n\
         [controller]\nkind = \"mppi\"\nsamples = {samples}\nhorizon = {horizon}\n\
         [controller.cem]\nelites = 4\n\
         [model]\npath = \"{}\"\nmembers = 2\nhidden = [16]\nepochs = 30\nmin_steps = 0\nbatch_size = 64\n\
         {extra}",
        model.display()
    );
    scratch.write("scenario.toml", &text)
}

/// Runs the scenario; checks that the episode ended normally and that every `plan` that gave no
/// action says why and left its step on the fallback. Returns the observations and plans.
fn run_and_check_fallbacks(scratch: &Scratch, scenario: &Path, steps: usize) -> (Vec<Observation>, Vec<Plan>) {
    let recording = scratch.path("run.mcap");
    mb2c_e2e::run_scenario(Path::new(EXE), scratch, scenario, &recording, Duration::from_secs(300));
    let rec = Recording::open(&recording).unwrap();
    let observations = read_all::<Observation>(&rec);
    let plans = read_all::<Plan>(&rec);
    assert_eq!(observations.len(), steps + 1);
    let end = read_all::<EpisodeEvent>(&rec).pop().unwrap();
    assert_eq!(end.kind, EpisodeEventKind::End, "{end:?}");
    for p in plans.iter().filter(|p| p.fallback.is_some()) {
        let step = p.stamp.step as usize;
        assert!(observations[step + 1].fallback, "step {step} had no action ({:?}) yet did not fall back", p.fallback);
    }
    (observations, plans)
}

#[test]
fn a_model_predicting_nan_leaves_each_step_on_the_fallback() {
    let scratch = Scratch::new("nan-model");
    // Finite parameters (a model file with NaN in it is refused at load), so large that every
    // forward pass overflows: infinities of both signs meet, NaN comes out.
    let names = mb2c_model::VariableNames::for_zones(&mb2c_testkit::zone_names(5));
    let (shape, norm, mut members) = mb2c_testkit::random_members(&names, &[16], 2, 11);
    for member in &mut members {
        for (i, p) in member.parameters_mut().iter_mut().enumerate() {
            *p = if i % 2 == 0 { f32::MAX / 4.0 } else { -f32::MAX / 4.0 };
        }
    }
    let info = mb2c_model::TrainingInfo {
        config: mb2c_model::TrainConfig::default(),
        data_range: None,
        train_rows: 0,
        validation_rows: 0,
        metrics: None,
    };
    let model =
        mb2c_model::Ensemble::new(names, shape, norm, members, mb2c_model::EnsembleMode::Weighted, info).unwrap();
    let path = scratch.path("nan.enn");
    model.save(&path).unwrap();
    let scenario = mppi_scenario(
        &scratch,
        &path,
        (16, 4),
        "[simulator]\nstart = \"01-09\"\ndays = 1\naction_deadline_ms = 300\n[trainer]\nretrain_every_days = 0\n",
    );
    // The simulator waits each step's deadline out (no action comes): keep it short.
    let (observations, plans) = run_and_check_fallbacks(&scratch, &scenario, 96);
    assert!(observations[1..].iter().all(|o| o.fallback), "a NaN plan was applied");
    assert_eq!(plans.len(), 96, "one plan per step, every one a fallback");
    for p in &plans {
        let why = p.fallback.as_deref().unwrap_or_else(|| panic!("step {} planned over NaN: {p:?}", p.stamp.step));
        assert!(why.contains("non-finite"), "step {}: {why}", p.stamp.step);
    }
}

#[test]
fn rollouts_past_the_deadline_fall_back_and_the_planner_stays_up() {
    let scratch = Scratch::new("mppi-deadline");
    let path = scratch.path("random.enn");
    mb2c_testkit::random_ensemble(5, &[16], 2, 11).save(&path).unwrap();
    // The paper's K and H against a 150 ms deadline: on a loaded machine some decisions are late.
    let scenario = mppi_scenario(
        &scratch,
        &path,
        (1000, 20),
        "[simulator]\nstart = \"01-09\"\ndays = 1\naction_deadline_ms = 150\n[trainer]\nretrain_every_days = 0\n",
    );
    let (_, plans) = run_and_check_fallbacks(&scratch, &scenario, 96);
    assert!(plans.len() >= 96, "the planner stopped planning: {} plans", plans.len());
    // 1 ms: no rollout can come back in time, every step falls back and says so.
    let scenario = mppi_scenario(
        &scratch,
        &path,
        (64, 4),
        "[simulator]\nstart = \"01-09\"\ndays = 1\naction_deadline_ms = 1\n[trainer]\nretrain_every_days = 0\n",
    );
    let (observations, plans) = run_and_check_fallbacks(&scratch, &scenario, 96);
    // How many steps make it in 1 ms depends on the machine; the planner must plan to the end.
    assert!(plans.len() >= 96 && observations.len() == 97, "the planner stopped: {} plans", plans.len());
}

/// Every message but the planner's latencies, per topic in order.
fn content(path: &Path) -> Vec<(String, Vec<u8>)> {
    let rec = Recording::open(path).unwrap();
    let mut messages: Vec<(String, Vec<u8>)> = rec
        .raw_messages(&[])
        .unwrap()
        .map(|m| {
            let m: RawMessage = m.unwrap();
            let topic = m.topic().to_string();
            let data = if topic == "plan" {
                // Latencies are wall-clock: zero them, keep everything else bit for bit.
                let mut plan: Plan = mb2c_codec::decode(&m.data).unwrap();
                plan.latency = Latency::default();
                mb2c_codec::encode(&plan).unwrap()
            } else {
                m.data
            };
            (topic, data)
        })
        .collect();
    // Topics interleave by arrival time; each one's own order is what must repeat.
    messages.sort_by(|a, b| a.0.cmp(&b.0));
    messages
}

#[test]
fn two_mppi_runs_with_in_situ_retraining_record_the_same_messages() {
    let scratch = Scratch::new("mppi-determinism");
    let path = scratch.path("random.enn");
    // A random ensemble: the model trained on the run's data beats it, so it is swapped in.
    mb2c_testkit::random_ensemble(5, &[16], 2, 11).save(&path).unwrap();
    let scenario = mppi_scenario(
        &scratch,
        &path,
        (200, 8),
        "[simulator]\nstart = \"01-09\"\ndays = 3\naction_deadline_ms = 20000\n\
         [trainer]\nretrain_every_days = 1\nwindow_days = 2\napply_after_steps = 3\n",
    );
    let run = |name: &str| {
        let recording = scratch.path(name);
        mb2c_e2e::run_scenario(Path::new(EXE), &scratch, &scenario, &recording, Duration::from_secs(600));
        recording
    };
    let (a, b) = (run("a.mcap"), run("b.mcap"));
    let rec = Recording::open(&a).unwrap();
    assert!(
        read_all::<Observation>(&rec).iter().all(|o| !o.fallback),
        "a step fell back: the comparison would test timing"
    );
    let models = read_all::<mb2c_msgs::ModelUpdate>(&rec);
    assert!(
        models.iter().any(|m| m.is_new_model()),
        "no retrained model was swapped in: {:?}",
        models.iter().map(|m| &m.rejected).collect::<Vec<_>>()
    );
    let (a, b) = (content(&a), content(&b));
    for topic in mb2c_msgs::MESSAGE_TOPICS {
        let pick =
            |v: &[(String, Vec<u8>)]| v.iter().filter(|m| m.0 == *topic).map(|m| m.1.clone()).collect::<Vec<_>>();
        let (x, y) = (pick(&a), pick(&b));
        assert_eq!(x.len(), y.len(), "topic {topic}: message counts differ");
        if let Some(i) = x.iter().zip(&y).position(|(p, q)| p != q) {
            panic!("topic {topic} differs between two runs of the scenario at message {i}");
        }
    }
}
