//! Issue 15's reproductions: a killed launcher, a killed recorder, Ctrl-C and SIGTERM, planner
//! deadlines that cannot be met, and a sweep with a failing case.

use mb2c_bus::Bus;
use mb2c_e2e::{Scratch, Service, cleanup, read_all, run_mb2c, signal, unique_domain};
use mb2c_msgs::{EpisodeEvent, EpisodeEventKind, Observation, Plan};
use mb2c_recording::Recording;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");
const READY: Duration = Duration::from_secs(60);

fn rule_based(scratch: &Scratch, days: u32, deadline_ms: u64) -> PathBuf {
    scratch.write(
        "scenario.toml",
        &format!("name = \"rel\"\n[controller]\nkind = \"rule-based\"\n[simulator]\ndays = {days}\naction_deadline_ms = {deadline_ms}\n"),
    )
}

/// `mb2c run` as a child whose stderr lines arrive on a channel.
struct Launcher {
    child: Child,
    lines: Receiver<String>,
    log: Vec<String>,
}

impl Launcher {
    fn start(scratch: &Scratch, scenario: &Path, recording: &Path) -> Self {
        let mut child = Command::new(EXE)
            .args(["run", scenario.to_str().unwrap(), "--quiet", "--out", recording.to_str().unwrap()])
            .current_dir(&scratch.0)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        Self { child, lines, log: Vec::new() }
    }

    /// Reads the log until `service` was started; its pid and the run's domain.
    fn wait_for_start(&mut self, service: &str) -> (u32, String) {
        let until = Instant::now() + READY;
        let marker = format!("started service {service} pid=");
        while Instant::now() < until {
            let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) else { continue };
            self.log.push(line.clone());
            if let Some(rest) = line.split(&marker).nth(1) {
                let pid = rest.split_whitespace().next().and_then(|p| p.parse().ok()).unwrap();
                let domain = line.split("domain=").nth(1).unwrap().split(['}', ' ']).next().unwrap();
                return (pid, domain.to_string());
            }
        }
        panic!("{service} not started within {READY:?}:\n{}", self.log.join("\n"))
    }

    fn wait(&mut self, deadline: Duration) -> std::process::ExitStatus {
        let status = mb2c_e2e::wait_with_deadline(&mut self.child, deadline).expect("the launcher stops");
        // The reader thread ends with the pipe.
        let until = Instant::now() + Duration::from_secs(5);
        while let Ok(line) = self.lines.recv_timeout(until.saturating_duration_since(Instant::now())) {
            self.log.push(line);
        }
        status
    }
}

/// True while `pid` runs (a zombie nobody reaped counts as gone).
fn running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat
            .rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}

fn recorded_end(recording: &Path) -> EpisodeEvent {
    let rec = Recording::open(recording).unwrap_or_else(|e| panic!("{}: {e}", recording.display()));
    read_all::<EpisodeEvent>(&rec).pop().expect("an episode event")
}

fn leftovers(domain: &str) -> (Vec<PathBuf>, bool) {
    (mb2c_bus::domain_files(domain), std::env::temp_dir().join("mb2c").join(domain).exists())
}

/// kill -9 of the launcher: every service notices (parent-death signal), stops cleanly within
/// 2 s, and the recording is finished with the simulator's `episode` aborted (no service panics
/// writing its last log lines into the dead launcher's pipe).
#[test]
fn a_killed_launcher_leaves_no_service_and_a_finished_recording() {
    let scratch = Scratch::new("killed-launcher");
    let scenario = rule_based(&scratch, 365, 2000);
    let recording = scratch.path("run.mcap");
    let mut launcher = Launcher::start(&scratch, &scenario, &recording);
    let pids: Vec<(String, u32)> =
        ["recorder", "planner", "simulator"].iter().map(|s| (s.to_string(), launcher.wait_for_start(s).0)).collect();
    std::thread::sleep(Duration::from_millis(500));
    signal(launcher.child.id(), libc::SIGKILL);
    let killed = Instant::now();
    launcher.wait(Duration::from_secs(10));
    while pids.iter().any(|(_, p)| running(*p)) && killed.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let left: Vec<_> = pids.iter().filter(|(_, p)| running(*p)).collect();
    assert!(left.is_empty(), "services still running 2 s after the launcher's death: {left:?}");
    let end = recorded_end(&recording);
    assert_eq!(end.kind, EpisodeEventKind::Aborted, "{end:?}");
}

/// Ctrl-C (SIGINT) and SIGTERM of `mb2c run`: exit 130 / 143 with "cut short", `Aborted` in the
/// recording every time, and nothing of the run left in shared memory or the temporary
/// directory (the iceoryx2 management segment was left, mode 0666, after every run).
#[test]
fn interrupted_runs_exit_130_or_143_record_the_abort_and_leave_nothing() {
    let scratch = Scratch::new("interrupted");
    let scenario = rule_based(&scratch, 365, 2000);
    for round in 0..6 {
        let (sig, code) = if round % 2 == 0 { (libc::SIGINT, 130) } else { (libc::SIGTERM, 143) };
        let recording = scratch.path(&format!("run{round}.mcap"));
        let mut launcher = Launcher::start(&scratch, &scenario, &recording);
        let (_, domain) = launcher.wait_for_start("simulator");
        // Well into the episode (a year of rule-based steps takes several seconds).
        std::thread::sleep(Duration::from_millis(1000));
        signal(launcher.child.id(), sig);
        let status = launcher.wait(Duration::from_secs(30));
        let log = launcher.log.join("\n");
        assert_eq!(status.code(), Some(code), "round {round}, signal {sig}:\n{log}");
        assert!(log.contains("cut short"), "round {round}:\n{log}");
        let rec = Recording::open(&recording).unwrap();
        let events = read_all::<EpisodeEvent>(&rec);
        let end = events.last().cloned().unwrap_or_else(|| panic!("round {round}: no episode event recorded\n{log}"));
        assert_eq!(end.kind, EpisodeEventKind::Aborted, "round {round}: {end:?}\n{log}");
        assert!(end.kpis.is_some(), "round {round}: the abort carries the KPIs so far");
        assert_eq!(leftovers(&domain), (Vec::new(), false), "round {round}: the run left files");
    }
}

/// A failed run (a service that cannot start) leaves nothing behind either.
#[test]
fn a_failed_run_leaves_nothing() {
    let scratch = Scratch::new("failed-run");
    let scenario = scratch.write(
        "bad.toml",
        "name = \"bad\"\n[controller]\nkind = \"mppi\"\n[model]\npath = \"does-not-exist.enn\"\n[simulator]\ndays = 1\n",
    );
    let recording = scratch.path("run.mcap");
    let mut launcher = Launcher::start(&scratch, &scenario, &recording);
    let (_, domain) = launcher.wait_for_start("recorder");
    let status = launcher.wait(Duration::from_secs(60));
    let log = launcher.log.join("\n");
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("does-not-exist.enn"), "{log}");
    assert_eq!(leftovers(&domain), (Vec::new(), false), "{log}");
}

/// kill -9 of the recorder: the recovered file holds everything up to at most 2 s before the
/// kill (the writer closes a chunk every second).
#[test]
fn a_killed_recorder_loses_at_most_two_seconds() {
    let scratch = Scratch::new("recorder-loss");
    let domain = unique_domain("rl");
    let _cleanup = mb2c_e2e::CleanupOnDrop(domain.clone());
    // Steps paced by a slow-ish planner deadline would be idle time; rule-based runs flat out.
    let scenario = rule_based(&scratch, 365, 2000);
    let recording = scratch.path("run.mcap");
    let common = ["--domain", &domain, "--run-id", "rl", "--scenario", scenario.to_str().unwrap()];
    let exe = Path::new(EXE);
    let bus = Bus::new(&domain, "test").unwrap();
    let obs = bus.subscriber::<Observation>().unwrap();
    let mut recorder_args = common.to_vec();
    recorder_args.extend(["--out", recording.to_str().unwrap()]);
    let mut recorder = Service::start(exe, "recorder", &recorder_args, READY);
    let _planner = Service::start(exe, "planner", &common, READY);
    let _simulator = Service::start(exe, "simulator", &common, READY);
    // Let it record a while, then kill it while messages are flowing.
    let until = Instant::now() + Duration::from_millis(3500);
    let mut last_seen = Instant::now();
    while Instant::now() < until {
        if obs.receive_timeout(Duration::from_millis(100)).unwrap().is_some() {
            last_seen = Instant::now();
        }
    }
    assert!(last_seen.elapsed() < Duration::from_millis(500), "the run stopped publishing before the kill");
    let killed_ns = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos() as u64;
    signal(recorder.pid(), libc::SIGKILL);
    assert!(recorder.wait(Duration::from_secs(10)).is_some());
    drop(obs);

    let repaired = scratch.path("repaired.mcap");
    let out = run_mb2c(
        exe,
        &["recordings", "check", recording.to_str().unwrap(), "--out", repaired.to_str().unwrap()],
        &scratch.0,
        Duration::from_secs(60),
    );
    assert!(repaired.exists(), "{}", String::from_utf8_lossy(&out.stderr));
    let rec = Recording::open(&repaired).unwrap();
    let newest = rec.raw_messages(&[]).unwrap().map(|m| m.unwrap().log_time).max().expect("messages recovered");
    let lost_s = killed_ns.saturating_sub(newest) as f64 / 1e9;
    assert!(lost_s <= 2.0, "the recovered file ends {lost_s:.2} s before the kill");
    cleanup(&domain);
}

/// Action deadlines no planner can meet: 0 and 1 ms (the planner used to pair a queued forecast
/// with a newer observation and exit). Every step falls back, the planner stays up to the end,
/// and its `plan` messages say why.
#[test]
fn impossible_deadlines_fall_back_and_the_planner_stays_up() {
    for deadline_ms in [0, 1] {
        let scratch = Scratch::new("tight-deadline");
        let scenario = rule_based(&scratch, 2, deadline_ms);
        let recording = scratch.path("run.mcap");
        mb2c_e2e::run_scenario(Path::new(EXE), &scratch, &scenario, &recording, Duration::from_secs(120));
        let rec = Recording::open(&recording).unwrap();
        let observations = read_all::<Observation>(&rec);
        assert_eq!(observations.len(), 2 * 96 + 1, "deadline {deadline_ms} ms");
        let end = read_all::<EpisodeEvent>(&rec).pop().unwrap();
        assert_eq!(end.kind, EpisodeEventKind::End);
        let fallbacks = observations.iter().filter(|o| o.fallback).count() as u64;
        assert_eq!(end.kpis.unwrap().fallback_steps, fallbacks);
        // 0 ms leaves no time at all, yet the simulator looks once: if it was descheduled between
        // publishing the observation and looking (a loaded machine), the rule-based planner's
        // action may be there already (seen: 191 of 192). 1 ms is enough on most steps.
        if deadline_ms == 0 {
            assert!(fallbacks >= 2 * 96 * 9 / 10, "deadline 0 ms: only {fallbacks} of 192 steps fell back");
        }
        let plans = read_all::<Plan>(&rec);
        assert!(!plans.is_empty(), "the planner planned nothing");
        for p in plans.iter().filter(|p| p.fallback.is_some()) {
            assert!(p.sequence.is_empty() && !p.fallback.as_deref().unwrap().is_empty(), "{p:?}");
        }
    }
}

/// `mb2c compare` with a case that fails (a weather file that does not exist) reports it, goes
/// on with the other site, and writes that site's row.
#[test]
fn a_sweep_goes_on_after_a_failing_case_and_writes_the_finished_rows() {
    let scratch = Scratch::new("sweep");
    let out_file = scratch.path("compare.md");
    let out = run_mb2c(
        Path::new(EXE),
        &[
            "compare",
            "--weather",
            "missing.epw,chicago",
            "--months",
            "1",
            "--configs",
            "rule-based",
            "--days",
            "1",
            "--quiet",
            "--out",
            out_file.to_str().unwrap(),
        ],
        &scratch.0,
        Duration::from_secs(120),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("missing.epw") && stderr.contains("going on with the others"), "{stderr}");
    let written = std::fs::read_to_string(&out_file).unwrap();
    assert!(written.contains("| chicago | 01 | rule-based |"), "{written}");
    assert!(written.contains("1 case(s) failed") && written.contains("missing.epw"), "{written}");
}
