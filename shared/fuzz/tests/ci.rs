//! The CI-bounded fuzz run: 10⁴ inputs of every target through the `mb2c-fuzz` binary (child
//! processes, so that an abort is caught and its input named), 0 panics, 0 aborts, 0 hangs.
//! `scripts/fuzz.sh` runs longer campaigns.
//!
//! The whole-year EPW parser is the slow one (8760 rows per input: 10⁴ inputs took 231 s on a
//! 2-core AMD EPYC Zen 3 at load 6, as long as all the other targets together took there; 40 % less
//! CPU per input since 2026-12-24, when the mutator stopped listing every token of the file per
//! mutation), so it runs in a process of its own beside the others; `.config/nextest.toml` gives
//! this test 10 min.

use std::path::Path;
use std::process::{Command, Output};

const INPUTS: u64 = 10_000;
/// A guard, not a budget: every target must reach [`INPUTS`]; one that has not by then fails.
const SECONDS_PER_TARGET: u64 = 480;
const SLOW: &str = "epw";

fn fuzz(targets: &[&str], crashes: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mb2c-fuzz"))
        .args(["--inputs", &INPUTS.to_string(), "--seconds", &SECONDS_PER_TARGET.to_string(), "--seed", "15"])
        .arg("--targets")
        .arg(targets.join(","))
        .arg("--crashes")
        .arg(crashes)
        .output()
        .expect("the fuzz binary starts")
}

/// Panics with what the run printed, and the input an abort left running, if it failed.
fn check(out: &Output, crashes: &Path) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        let current: Vec<_> = std::fs::read_dir(crashes)
            .into_iter()
            .flatten()
            .flatten()
            .map(|d| d.path().join("current.bin"))
            .filter(|p| p.exists())
            .collect();
        panic!(
            "fuzzing failed ({}); inputs left running: {current:?}\n{stdout}\n{}\ncrashes kept in {}",
            out.status,
            String::from_utf8_lossy(&out.stderr),
            crashes.display()
        );
    }
    stdout
}

#[test]
fn every_parser_survives_ten_thousand_mutated_inputs() {
    let crashes = std::env::temp_dir().join(format!("mb2c-fuzz-ci-{}", std::process::id()));
    let names: Vec<&str> = mb2c_fuzz::targets::all().iter().map(|t| t.name).collect();
    let rest: Vec<&str> = names.iter().copied().filter(|&n| n != SLOW).collect();
    let slow_dir = crashes.join("slow");
    let slow = std::thread::spawn(move || {
        let out = fuzz(&[SLOW], &slow_dir);
        (out, slow_dir)
    });
    let rest_out = fuzz(&rest, &crashes.join("rest"));
    let (slow_out, slow_dir) = slow.join().expect("the EPW run");
    let stdout = check(&rest_out, &crashes.join("rest")) + &check(&slow_out, &slow_dir);
    println!("{stdout}");

    let reports: Vec<&str> = stdout.lines().filter(|l| l.contains(" inputs ")).collect();
    assert_eq!(reports.len(), names.len(), "{stdout}");
    for line in reports {
        let inputs: u64 = line.split_whitespace().nth(1).and_then(|n| n.parse().ok()).expect(line);
        assert_eq!(inputs, INPUTS, "{line}");
        assert!(line.ends_with("panics 0 hangs 0"), "{line}");
    }
    let _ = std::fs::remove_dir_all(&crashes);
}
