//! `mb2c frontier` end to end: two short rule-based runs (the paper's policy and one with the
//! occupied heating setpoint raised) through the real processes, in parallel; the table, the plot
//! and the summary; a failing case reported and skipped without losing the finished ones; and a
//! re-run served from the cache.

use mb2c_e2e::{Scratch, run_mb2c};
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

#[test]
fn a_frontier_of_two_short_runs_is_tabulated_plotted_and_cached() {
    let scratch = Scratch::new("frontier");
    let scenario = scratch.write("base.toml", "name = \"fr\"\n[simulator]\naction_deadline_ms = 10000\n");
    let args = |families: &str, knob: &str| {
        vec![
            "frontier".to_string(),
            "--scenario".into(),
            scenario.display().to_string(),
            "--weather".into(),
            "chicago".into(),
            "--months".into(),
            "1".into(),
            "--days".into(),
            "1".into(),
            "--families".into(),
            families.into(),
            "--heating-offsets".into(),
            "0,0.5".into(),
            "--cooling-offsets".into(),
            "0".into(),
            "--leads".into(),
            "0".into(),
            "--knob".into(),
            knob.into(),
            "--work".into(),
            "work".into(),
            "--jobs".into(),
            "2".into(),
        ]
    };
    let run = |a: Vec<String>| {
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        let out = run_mb2c(Path::new(EXE), &refs, &scratch.0, Duration::from_secs(300));
        (
            out.status,
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };

    // The GT-MPPI case has an invalid ρ: it fails, is reported, and the two rule-based runs stand.
    let (status, stdout, stderr) = run(args("rule-based,gt-mppi", "rho:-1"));
    assert_eq!(status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(stdout.contains("GT-MPPI ρ = -1 FAILED") && stdout.contains("reward.rho_occupied"), "{stdout}\n{stderr}");
    assert!(stdout.contains("3 runs: 2 run now, 0 from the cache; 1 failed"), "{stdout}");
    let cached: Vec<_> = std::fs::read_dir(scratch.path("work/runs")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(cached.len(), 2, "{cached:?}");

    let table = std::fs::read_to_string(scratch.path("work/report/frontier-embedded-chicago-m01.md")).unwrap();
    assert!(table.contains("| rule-based | 21.1 / 23.3 °C, lead 0 min |"), "{table}");
    assert!(table.contains("| rule-based | 21.6 / 23.3 °C, lead 0 min |"), "{table}");
    assert!(table.contains("frontier-embedded-chicago-m01.svg"), "{table}");
    // The raised heating setpoint uses more energy than the paper's policy.
    let row = table.lines().find(|l| l.contains("21.6 / 23.3")).unwrap();
    let delta: f64 = row.split('|').nth(4).unwrap().trim().trim_end_matches(" %").parse().unwrap();
    assert!(delta > 0.0, "{row}");
    let svg = std::fs::read_to_string(scratch.path("work/report/frontier-embedded-chicago-m01.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("rule-based frontier") && svg.contains("violation rate"),
        "{svg:.300}"
    );
    let summary = std::fs::read_to_string(scratch.path("work/report/frontier-embedded.md")).unwrap();
    assert!(summary.contains("Sweep wall time"), "{summary}");

    // Each recording says what it optimised and against which baseline: the scenario in its metadata.
    let raised = std::fs::read_dir(scratch.path("work/recordings"))
        .unwrap()
        .map(|e| {
            mb2c_recording::Recording::open(e.unwrap().path()).unwrap().run_metadata().unwrap().unwrap().scenario_toml
        })
        .find(|toml| toml.contains("occupied_heating_c = 21.6"));
    let raised = raised.expect("a recording of the raised heating setpoint");
    assert!(
        raised.contains("[reward]") && raised.contains("rho_occupied = 4.0") && raised.contains("pmv_limit = 0.7"),
        "{raised}"
    );

    // A re-run runs nothing new.
    let (status, stdout, stderr) = run(args("rule-based", "rho:4"));
    assert!(status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("2 runs: 0 run now, 2 from the cache; 0 failed"), "{stdout}");
    let recordings = std::fs::read_dir(scratch.path("work/recordings")).unwrap().count();
    assert_eq!(recordings, 2);
}
