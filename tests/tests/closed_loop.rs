//! The real processes for two simulated days: the recording alone holds every step's observation
//! and action, in order, identical to an in-process run of the same cores with the same seed.

use mb2c_e2e::Scratch;
use mb2c_msgs::{Action, BuildingInfo, EpisodeEvent, EpisodeEventKind, Forecast, Observation};
use mb2c_recording::Recording;
use mb2c_scenario::Scenario;
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

fn two_day_scenario(seed: u64, weather: &str) -> Scenario {
    let text = format!(
        "name = \"e2e\"\nseed = {seed}\n[controller]\nkind = \"rule-based\"\n[simulator]\nweather = \"{weather}\"\nstart = \"01-09\"\ndays = 2\n"
    );
    Scenario::from_toml(&text, "<test>").unwrap()
}

fn run_and_check(scratch: &Scratch, scenario: &Scenario, file: &str) {
    let scenario_path = scratch.write(&format!("{file}.toml"), &scenario.to_toml());
    let recording = scratch.path(&format!("{file}.mcap"));
    let (stdout, _) =
        mb2c_e2e::run_scenario(Path::new(EXE), scratch, &scenario_path, &recording, Duration::from_secs(240));
    assert!(stdout.contains("recording:"), "no recording line in:\n{stdout}");

    let rec = Recording::open(&recording).unwrap();
    let observations: Vec<Observation> = mb2c_e2e::read_all::<Observation>(&rec);
    let actions: Vec<Action> = mb2c_e2e::read_all::<Action>(&rec);
    let forecasts: Vec<Forecast> = mb2c_e2e::read_all::<Forecast>(&rec);
    let buildings: Vec<BuildingInfo> = mb2c_e2e::read_all::<BuildingInfo>(&rec);
    let episodes: Vec<EpisodeEvent> = mb2c_e2e::read_all::<EpisodeEvent>(&rec);

    let steps = 2 * 96;
    assert_eq!(buildings.len(), 1);
    assert_eq!(observations.len(), steps + 1, "one observation per step plus the initial one");
    assert_eq!(actions.len(), steps);
    assert_eq!(forecasts.len(), steps);
    for (i, obs) in observations.iter().enumerate() {
        assert_eq!(obs.stamp.step, i as u64, "observations in order");
        assert!(!obs.fallback, "step {i} used the fallback");
    }
    for (i, a) in actions.iter().enumerate() {
        assert_eq!(a.stamp.step, i as u64, "actions in order");
    }
    assert_eq!(episodes.first().map(|e| e.kind), Some(EpisodeEventKind::Start));
    assert_eq!(episodes.last().map(|e| e.kind), Some(EpisodeEventKind::End));

    // The same cores in one process, same scenario and seed: identical messages.
    let run_id = mb2c::launch::run_id(scenario);
    let reference = mb2c::inprocess::run(scenario, &run_id).unwrap();
    assert_eq!(buildings[0], reference.building);
    assert_eq!(observations, reference.observations);
    assert_eq!(actions, reference.actions);
    assert_eq!(forecasts, reference.forecasts);
    assert_eq!(episodes.last().unwrap().kpis.as_ref(), Some(&reference.kpis));
}

#[test]
fn two_days_through_the_processes_match_an_in_process_run() {
    let scratch = Scratch::new("closed-loop");
    run_and_check(&scratch, &two_day_scenario(3, "chicago"), "run");
}

#[test]
fn two_runs_at_once_do_not_cross_talk() {
    let scratch = Scratch::new("two-runs");
    let a = two_day_scenario(11, "chicago");
    let b = two_day_scenario(12, "fresno");
    std::thread::scope(|s| {
        let ta = s.spawn(|| run_and_check(&scratch, &a, "a"));
        let tb = s.spawn(|| run_and_check(&scratch, &b, "b"));
        ta.join().expect("run a");
        tb.join().expect("run b");
    });
}
