//! A recording replayed into a recorder gives the same messages; re-running the same scenario and
//! seed gives the same messages.

use mb2c_e2e::{Scratch, Service, cleanup, run_mb2c, unique_domain};
use mb2c_recording::{RawMessage, Recording};
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

/// (topic, sequence, bytes) of every message, in log-time order.
fn content(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let rec = Recording::open(path).unwrap();
    rec.raw_messages(&[])
        .unwrap()
        .map(|m| {
            let m: RawMessage = m.unwrap();
            (m.topic().to_string(), u64::from(m.sequence), m.data)
        })
        .collect()
}

fn record(scratch: &Scratch, name: &str) -> std::path::PathBuf {
    let scenario = scratch.write("scenario.toml", "name = \"replay\"\nseed = 5\n[controller]\nkind = \"rule-based\"\n[simulator]\nstart = \"07-01\"\ndays = 1\nweather = \"fresno\"\n");
    let out = scratch.path(name);
    let result = run_mb2c(
        Path::new(EXE),
        &["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"],
        &scratch.0,
        Duration::from_secs(180),
    );
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    out
}

#[test]
fn a_replayed_recording_records_the_same_messages() {
    let scratch = Scratch::new("replay");
    let original = record(&scratch, "original.mcap");

    let domain = unique_domain("rp");
    let copy = scratch.path("copy.mcap");
    let scenario = scratch.path("scenario.toml");
    let mut recorder = Service::start(
        Path::new(EXE),
        "recorder",
        &[
            "--domain",
            &domain,
            "--run-id",
            "copy",
            "--scenario",
            scenario.to_str().unwrap(),
            "--out",
            copy.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    let out = run_mb2c(
        Path::new(EXE),
        &["replay", original.to_str().unwrap(), "--domain", &domain],
        &scratch.0,
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let status = recorder.wait(Duration::from_secs(60)).expect("the recorder stops at the replayed episode end");
    assert!(status.success());

    let a = content(&original);
    let b = content(&copy);
    assert!(!a.is_empty());
    // Per topic, the same messages in the same order (topics interleave by arrival time).
    for topic in mb2c_msgs::MESSAGE_TOPICS {
        let pick = |v: &[(String, u64, Vec<u8>)]| v.iter().filter(|m| m.0 == *topic).cloned().collect::<Vec<_>>();
        assert_eq!(pick(&a), pick(&b), "topic {topic}");
    }
    cleanup(&domain);
}

#[test]
fn the_same_scenario_and_seed_give_the_same_recording() {
    let scratch = Scratch::new("resim");
    let a = content(&record(&scratch, "a.mcap"));
    let b = content(&record(&scratch, "b.mcap"));
    // Plans carry wall-clock latencies; everything else must be byte-identical.
    let strip = |v: Vec<(String, u64, Vec<u8>)>| v.into_iter().filter(|m| m.0 != "plan").collect::<Vec<_>>();
    let (a, b) = (strip(a), strip(b));
    for topic in mb2c_msgs::MESSAGE_TOPICS {
        let pick = |v: &[(String, u64, Vec<u8>)]| v.iter().filter(|m| m.0 == *topic).cloned().collect::<Vec<_>>();
        assert_eq!(pick(&a), pick(&b), "topic {topic}");
    }
}
