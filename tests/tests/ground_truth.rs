//! MPPI over ground-truth rollouts through the real processes: the planner's embedded twin keeps
//! in lockstep with the simulator for a day (the planner would fail otherwise), no predictor is
//! started, every step is planned in time (no fallback), and the run matches an in-process one.

use mb2c_e2e::Scratch;
use mb2c_msgs::{Action, EpisodeEvent, EpisodeEventKind, Observation};
use mb2c_recording::Recording;
use mb2c_scenario::Scenario;
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

#[test]
fn a_day_of_mppi_over_ground_truth_rollouts_through_the_processes() {
    let scratch = Scratch::new("ground-truth");
    let scenario = Scenario::from_toml(
        "name = \"e2e-ground-truth\"\nseed = 7\n[simulator]\nstart = \"01-10\"\ndays = 1\nlate_occupancy_probability = 0.5\n\
         [controller]\nkind = \"mppi\"\nrollouts = \"ground-truth\"\nsamples = 16\nhorizon = 4\n\
         [controller.cem]\nelites = 4\n[run]\nbaseline = false\n",
        "<test>",
    )
    .unwrap();
    let scenario_path = scratch.write("ground-truth.toml", &scenario.to_toml());
    let recording = scratch.path("ground-truth.mcap");
    let (_, stderr) =
        mb2c_e2e::run_scenario(Path::new(EXE), &scratch, &scenario_path, &recording, Duration::from_secs(240));
    assert!(!stderr.contains("predictor"), "ground-truth rollouts start no predictor:\n{stderr}");

    let rec = Recording::open(&recording).unwrap();
    let observations: Vec<Observation> = mb2c_e2e::read_all::<Observation>(&rec);
    let actions: Vec<Action> = mb2c_e2e::read_all::<Action>(&rec);
    let episodes: Vec<EpisodeEvent> = mb2c_e2e::read_all::<EpisodeEvent>(&rec);
    assert_eq!(observations.len(), 97);
    assert_eq!(actions.len(), 96);
    for (i, obs) in observations.iter().enumerate() {
        assert_eq!(obs.stamp.step, i as u64);
        assert!(!obs.fallback, "step {i} used the fallback:\n{stderr}");
    }
    for a in &actions {
        assert_eq!(a.controller, "mppi");
    }
    assert_eq!(episodes.last().map(|e| e.kind), Some(EpisodeEventKind::End));

    // MPPI's result does not depend on the number of threads: the same as in one process.
    let reference = mb2c::inprocess::run(&scenario, &mb2c::launch::run_id(&scenario)).unwrap();
    assert_eq!(actions, reference.actions);
    assert_eq!(observations, reference.observations);
}
