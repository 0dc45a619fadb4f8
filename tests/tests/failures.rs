//! What happens when things go wrong: a malformed scenario, a killed planner, a killed recorder.

use mb2c_bus::Bus;
use mb2c_e2e::{Scratch, Service, cleanup, run_mb2c, signal, unique_domain};
use mb2c_msgs::{EpisodeEvent, EpisodeEventKind, Observation};
use mb2c_recording::Recording;
use std::path::Path;
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");
const READY: Duration = Duration::from_secs(60);

#[test]
fn a_malformed_scenario_is_a_clear_error_naming_the_key() {
    let scratch = Scratch::new("bad-scenario");
    let path = scratch.write("bad.toml", "seed = 4\n\n[controller]\nkind = \"mppi\"\nhorizn = 20\n");
    let out =
        run_mb2c(Path::new(EXE), &["run", path.to_str().unwrap(), "--quiet"], &scratch.0, Duration::from_secs(30));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("horizn"), "{stderr}");
    assert!(stderr.contains("line 5"), "{stderr}");
    assert!(stderr.contains("bad.toml"), "{stderr}");
}

/// Waits until the simulator has published the observation of `step` (read on our own subscriber).
fn wait_for_step(obs: &mb2c_bus::Subscriber<Observation>, step: u64, deadline: Duration) {
    let until = Instant::now() + deadline;
    loop {
        let left = until.saturating_duration_since(Instant::now());
        assert!(!left.is_zero(), "step {step} not reached within {deadline:?}");
        if let Some(o) = obs.receive_timeout(left).unwrap()
            && o.stamp.step >= step
        {
            return;
        }
    }
}

fn scenario(scratch: &Scratch, days: u32, deadline_ms: u64) -> std::path::PathBuf {
    scratch.write(
        "scenario.toml",
        &format!("name = \"fail\"\n[controller]\nkind = \"rule-based\"\n[simulator]\ndays = {days}\naction_deadline_ms = {deadline_ms}\n"),
    )
}

/// A recorder, a planner and a simulator on a fresh domain, recording to `run.mcap`, and our own
/// subscriber to `obs`.
struct Run {
    domain: String,
    recording: std::path::PathBuf,
    obs: mb2c_bus::Subscriber<Observation>,
    recorder: Service,
    planner: Service,
    simulator: Service,
    _bus: Bus,
}

fn start_run(scratch: &Scratch, domain: &str, tag: &str, days: u32, deadline_ms: u64) -> Run {
    let domain = domain.to_string();
    let scenario = scenario(scratch, days, deadline_ms);
    let recording = scratch.path("run.mcap");
    let common = ["--domain", &domain, "--run-id", tag, "--scenario", scenario.to_str().unwrap()];
    let exe = Path::new(EXE);
    let bus = Bus::new(&domain, "test").unwrap();
    let obs = bus.subscriber::<Observation>().unwrap();
    let mut recorder_args = common.to_vec();
    recorder_args.extend(["--out", recording.to_str().unwrap()]);
    let recorder = Service::start(exe, "recorder", &recorder_args, READY);
    let planner = Service::start(exe, "planner", &common, READY);
    let simulator = Service::start(exe, "simulator", &common, READY);
    Run { domain, recording, obs, recorder, planner, simulator, _bus: bus }
}

#[test]
fn a_killed_planner_leaves_the_simulator_on_the_fallback() {
    let scratch = Scratch::new("killed-planner");
    let kp_domain = unique_domain("kp");
    let _cleanup = mb2c_e2e::CleanupOnDrop(kp_domain.clone());
    let Run { domain, recording, obs, mut recorder, mut planner, mut simulator, _bus } =
        start_run(&scratch, &kp_domain, "kp", 2, 30);

    wait_for_step(&obs, 40, Duration::from_secs(60));
    signal(planner.pid(), libc::SIGKILL);
    assert!(planner.wait(Duration::from_secs(10)).is_some());
    // The simulator goes on alone: every remaining step on the fallback, then the episode ends.
    let status = simulator.wait(Duration::from_secs(120)).expect("the simulator finishes the episode");
    assert!(status.success(), "simulator: {status:?}\n{}", simulator.logs());
    assert!(recorder.wait(Duration::from_secs(30)).expect("the recorder stops after the episode").success());

    let rec = Recording::open(&recording).unwrap();
    let observations = mb2c_e2e::read_all::<Observation>(&rec);
    assert_eq!(observations.len(), 2 * 96 + 1);
    let first_fallback = observations.iter().position(|o| o.fallback).expect("fallback steps after the kill");
    assert!(first_fallback > 40, "fallbacks only after the kill, first at {first_fallback}");
    assert!(observations[first_fallback..].iter().all(|o| o.fallback), "every step after the kill used the fallback");
    let end = mb2c_e2e::read_all::<EpisodeEvent>(&rec).pop().unwrap();
    assert_eq!(end.kind, EpisodeEventKind::End);
    assert_eq!(end.kpis.unwrap().fallback_steps as usize, observations.len() - first_fallback);
    cleanup(&domain);
}

#[test]
fn the_launcher_names_a_killed_planner() {
    let scratch = Scratch::new("launcher-kill");
    let scenario = scenario(&scratch, 60, 2000);
    let exe = Path::new(EXE);
    let mut child = std::process::Command::new(exe)
        .args(["run", scenario.to_str().unwrap(), "--quiet", "--out", scratch.path("run.mcap").to_str().unwrap()])
        .current_dir(&scratch.0)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    // The launcher logs each service's pid when it starts it.
    let mut planner_pid = None;
    let mut log = Vec::new();
    let until = Instant::now() + Duration::from_secs(60);
    while planner_pid.is_none() && Instant::now() < until {
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) {
            if let Some(rest) = line.split("started service planner pid=").nth(1) {
                planner_pid = rest.split_whitespace().next().and_then(|p| p.parse::<u32>().ok());
            }
            log.push(line);
        }
    }
    let pid = planner_pid.unwrap_or_else(|| panic!("no planner pid in the launcher's log:\n{}", log.join("\n")));
    std::thread::sleep(Duration::from_millis(500));
    signal(pid, libc::SIGKILL);
    let status = mb2c_e2e::wait_with_deadline(&mut child, Duration::from_secs(60)).expect("the launcher stops");
    assert!(!status.success());
    // The reader ends with the launcher's stderr; its last lines may still be on their way.
    let until = Instant::now() + Duration::from_secs(5);
    while let Ok(line) = rx.recv_timeout(until.saturating_duration_since(Instant::now())) {
        log.push(line);
    }
    let log = log.join("\n");
    assert!(log.contains("service planner") && log.contains("SIGKILL"), "{log}");
}

#[test]
fn a_killed_recorder_leaves_a_recoverable_file() {
    let scratch = Scratch::new("killed-recorder");
    let kr_domain = unique_domain("kr");
    let _cleanup = mb2c_e2e::CleanupOnDrop(kr_domain.clone());
    let Run { domain, recording, obs, mut recorder, planner: _planner, simulator: _simulator, _bus } =
        start_run(&scratch, &kr_domain, "kr", 60, 2000);
    let exe = Path::new(EXE);

    wait_for_step(&obs, 300, Duration::from_secs(60));
    // Past the recorder's flush interval, so at least one chunk is on disk.
    std::thread::sleep(Duration::from_millis(2500));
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
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(repaired.exists(), "no repaired file; check said:\n{report}\n{}", String::from_utf8_lossy(&out.stderr));
    let rec = Recording::open(&repaired).unwrap();
    let observations = mb2c_e2e::read_all::<Observation>(&rec);
    assert!(observations.len() >= 100, "only {} observations recovered:\n{report}", observations.len());
    for (i, o) in observations.iter().enumerate() {
        assert_eq!(o.stamp.step, i as u64, "recovered observations are a prefix, in order");
    }
    cleanup(&domain);
}
