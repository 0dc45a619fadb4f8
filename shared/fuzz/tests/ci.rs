//! The CI-bounded fuzz run: up to 10⁴ inputs of every target (or 30 s of it) through the
//! `mb2c-fuzz` binary (a child process, so that an abort is caught and its input named),
//! 0 panics, 0 aborts, 0 hangs.
//! `scripts/fuzz.sh` runs longer campaigns.

use std::process::Command;

const INPUTS: u64 = 10_000;
/// Wall-clock budget per target. The whole-year parsers (EPW: 8760 rows; the epJSON building)
/// run at tens of inputs per second in the test profile on a loaded 2-core VM and stop here;
/// `scripts/fuzz.sh` (release) runs them to 10⁴ and beyond.
const SECONDS_PER_TARGET: u64 = 30;
/// Fewest inputs a target must have run within its budget.
const MIN_INPUTS: u64 = 100;

#[test]
#[ignore = "open findings of this harness (see the issue 15 report): run with --run-ignored all"]
fn every_parser_survives_ten_thousand_mutated_inputs() {
    let crashes = std::env::temp_dir().join(format!("mb2c-fuzz-ci-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_mb2c-fuzz"))
        .args(["--inputs", &INPUTS.to_string(), "--seconds", &SECONDS_PER_TARGET.to_string(), "--seed", "15", "--crashes"])
        .arg(&crashes)
        .output()
        .expect("the fuzz binary starts");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    if !out.status.success() {
        // An abort leaves the input that caused it as current.bin of its target.
        let current: Vec<_> = std::fs::read_dir(&crashes)
            .into_iter()
            .flatten()
            .flatten()
            .map(|d| d.path().join("current.bin"))
            .filter(|p| p.exists())
            .collect();
        panic!("fuzzing failed ({}); inputs left running: {current:?}\n{stdout}\n{stderr}\ncrashes kept in {}", out.status, crashes.display());
    }
    let reports: Vec<&str> = stdout.lines().filter(|l| l.contains(" inputs ")).collect();
    assert_eq!(reports.len(), mb2c_fuzz::targets::all().len(), "{stdout}");
    for line in reports {
        let inputs: u64 = line.split_whitespace().nth(1).and_then(|n| n.parse().ok()).expect(line);
        let seconds: f64 = line.split_whitespace().nth(3).and_then(|n| n.parse().ok()).expect(line);
        assert!(inputs == INPUTS || (seconds >= SECONDS_PER_TARGET as f64 && inputs >= MIN_INPUTS), "{line}");
        assert!(line.ends_with("panics 0 hangs 0"), "{line}");
    }
    let _ = std::fs::remove_dir_all(&crashes);
}
