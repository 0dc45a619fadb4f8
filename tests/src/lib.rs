//! Support for the end-to-end tests in `tests/tests/`: unique domains and scratch directories,
//! services started as real processes with deadlines on every wait, and cleanup on drop.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// An iceoryx2 domain no other test (or test process) uses.
pub fn unique_domain(tag: &str) -> String {
    format!("e2e_{tag}_{}_{}_", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed))
}

/// A fresh scratch directory under the target directory's tmp (removed on drop).
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!(
            "mb2c-e2e-{tag}-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        Self(dir)
    }
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, text).expect("write scratch file");
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `mb2c <args>` to completion, killing it if it takes longer than `deadline`.
pub fn run_mb2c(exe: &Path, args: &[&str], cwd: &Path, deadline: Duration) -> Output {
    let mut child = Command::new(exe)
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn mb2c");
    let read = |stream: Box<dyn std::io::Read + Send>| {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || tx.send(std::io::read_to_string(stream).unwrap_or_default()));
        rx
    };
    let stdout = read(Box::new(child.stdout.take().unwrap()));
    let stderr = read(Box::new(child.stderr.take().unwrap()));
    let Some(status) = wait_with_deadline(&mut child, deadline) else {
        // What it said before it was killed, so that a hang can be told from a slow machine. A
        // service it started may still hold the pipe open: wait a little, not for ever.
        let said = stderr.recv_timeout(Duration::from_secs(5)).unwrap_or_else(|_| "(stderr still open)".into());
        let tail: Vec<&str> = said.lines().rev().take(40).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        panic!("mb2c {args:?} did not finish within {deadline:?}; the end of its stderr:\n{}", tail.join("\n"));
    };
    let collect = |rx: std::sync::mpsc::Receiver<String>| rx.recv().unwrap_or_default().into_bytes();
    Output { status, stdout: collect(stdout), stderr: collect(stderr) }
}

/// Runs `mb2c run <scenario> --out <recording> --quiet` in the scratch directory, asserts that it
/// succeeded (printing both streams if not), and returns (stdout, stderr).
pub fn run_scenario(
    exe: &Path,
    scratch: &Scratch,
    scenario: &Path,
    recording: &Path,
    deadline: Duration,
) -> (String, String) {
    let args = ["run", scenario.to_str().unwrap(), "--out", recording.to_str().unwrap(), "--quiet"];
    let out = run_mb2c(exe, &args, &scratch.0, deadline);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "mb2c run failed ({:?}):\n{stdout}\n{stderr}", out.status);
    (stdout, stderr)
}

/// Waits for `child` up to `deadline`; kills it and returns `None` if it is still running then.
pub fn wait_with_deadline(child: &mut Child, deadline: Duration) -> Option<ExitStatus> {
    let until = Instant::now() + deadline;
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return Some(status);
        }
        if Instant::now() >= until {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sends a signal to a process.
pub fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a pid we started.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

/// One service started with `mb2c service <name>`, killed on drop.
pub struct Service {
    pub name: String,
    pub child: Child,
    stderr_lines: Receiver<String>,
}

impl Service {
    /// Starts the service and waits (up to `deadline`) for its ready line.
    pub fn start(exe: &Path, name: &str, args: &[&str], deadline: Duration) -> Self {
        let mut child = Command::new(exe)
            .arg("service")
            .arg(name)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn service");
        let stdout = child.stdout.take().unwrap();
        let stderr = child.stderr.take().unwrap();
        let (ready_tx, ready_rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if line.starts_with(mb2c_scenario::READY_LINE) {
                    let _ = ready_tx.send(());
                }
            }
        });
        let (err_tx, err_rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = err_tx.send(line);
            }
        });
        let service = Self { name: name.into(), child, stderr_lines: err_rx };
        if ready_rx.recv_timeout(deadline).is_err() {
            let logs = service.logs();
            panic!("service {name} not ready within {deadline:?}; its log:\n{logs}");
        }
        service
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// What it wrote to stderr so far.
    pub fn logs(&self) -> String {
        self.stderr_lines.try_iter().collect::<Vec<_>>().join("\n")
    }

    /// Waits for it to exit by itself.
    pub fn wait(&mut self, deadline: Duration) -> Option<ExitStatus> {
        wait_with_deadline(&mut self.child, deadline)
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            signal(self.child.id(), libc::SIGTERM);
            if wait_with_deadline(&mut self.child, Duration::from_secs(5)).is_none() {
                let _ = self.child.kill();
            }
        }
    }
}

/// Removes what a test's domain left in shared memory.
pub fn cleanup(domain: &str) {
    let _ = mb2c_bus::cleanup_domain(domain);
}

/// Cleans the domain up when dropped, also when the test fails. Declare it before the test's
/// `Bus` and `Service`s, so that it drops after them: a domain is only removed once no node in
/// it is alive.
pub struct CleanupOnDrop(pub String);

impl Drop for CleanupOnDrop {
    fn drop(&mut self) {
        cleanup(&self.0);
    }
}

/// Every message of `M`'s topic in a recording, decoded, in order.
pub fn read_all<M: mb2c_msgs::Message>(rec: &mb2c_recording::Recording) -> Vec<M> {
    rec.messages::<M>()
        .unwrap_or_else(|e| panic!("{}: {e}", rec.path().display()))
        .map(|m| m.unwrap_or_else(|e| panic!("{e}")).1)
        .collect()
}

/// Transitions (s_t, applied a_t, e_t, s_{t+1}) of consecutive observations.
pub fn dataset(building: &mb2c_msgs::BuildingInfo, observations: &[mb2c_msgs::Observation]) -> mb2c_model::Dataset {
    let zones: Vec<String> = building.zones.iter().map(|z| z.name.clone()).collect();
    let layout = mb2c_msgs::Layout::new(zones.len());
    let mut data = mb2c_model::Dataset::new(mb2c_model::VariableNames::for_zones(&zones));
    let f32s = |v: Vec<f64>| v.into_iter().map(|x| x as f32).collect::<Vec<f32>>();
    let mut state = vec![0.0; layout.state_dim()];
    let mut next = vec![0.0; layout.state_dim()];
    let mut action = vec![0.0; layout.action_dim()];
    let mut env = vec![0.0; layout.environment_dim()];
    for pair in observations.windows(2) {
        let (now, then) = (&pair[0], &pair[1]);
        layout.write_state(&now.zones, &mut state);
        layout.write_state(&then.zones, &mut next);
        layout.write_action(&then.applied, &mut action);
        layout.write_environment(&then.environment, now.stamp.sim_time_s, &mut env);
        data.push(
            now.stamp.step,
            now.stamp.sim_time_s,
            &f32s(state.clone()),
            &f32s(action.clone()),
            &f32s(env.clone()),
            &f32s(next.clone()),
        )
        .unwrap();
    }
    data
}

/// A small ensemble trained with `config` on a day (8 January, Chicago) of rule-based data from
/// the in-process simulator, saved in `scratch`; its path.
pub fn small_model(scratch: &Scratch, config: &mb2c_model::TrainConfig) -> PathBuf {
    let text =
        "name = \"collect\"\nseed = 5\n[controller]\nkind = \"rule-based\"\n[simulator]\nstart = \"01-08\"\ndays = 1\n";
    let collect = mb2c_scenario::Scenario::from_toml(text, "<test>").unwrap();
    let run = mb2c::inprocess::run(&collect, "collect").unwrap();
    let model = mb2c_model::train(&dataset(&run.building, &run.observations), config, &|_| {}).unwrap();
    let path = scratch.path("model.enn");
    model.save(&path).unwrap();
    path
}
