//! Starts the services of a run as child processes, relays their logs, notices when one dies and
//! stops the others cleanly.
//!
//! Each child is started as `<this executable> service <name> …`, so one binary carries every
//! service and `cargo run -p mb2c` builds everything a run needs. A thread per child waits on it
//! and reports its exit on a channel: the launcher never polls.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What happened to a child.
#[derive(Debug)]
pub enum ChildEvent {
    Exited {
        service: String,
        status: ExitStatus,
    },
    /// The service printed [`mb2c_scenario::READY_LINE`]: all its ports exist.
    Ready {
        service: String,
    },
    Log {
        service: String,
        line: String,
    },
}

/// Human-readable exit status: "exit code 3", "signal 9 (SIGKILL)".
pub fn describe_status(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(code) = status.code() {
        return format!("exit code {code}");
    }
    match status.signal() {
        Some(sig) => format!("signal {sig} ({})", signal_name(sig)),
        None => "unknown status".into(),
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        _ => "signal",
    }
}

struct Running {
    pid: u32,
    child: Arc<Mutex<Option<Child>>>,
}

/// The set of child services of one run.
pub struct Supervisor {
    exe: PathBuf,
    children: BTreeMap<String, Running>,
    exited: BTreeMap<String, ExitStatus>,
    events_tx: Sender<ChildEvent>,
    events_rx: Receiver<ChildEvent>,
}

impl Supervisor {
    pub fn new() -> std::io::Result<Self> {
        let (events_tx, events_rx) = channel();
        Ok(Self {
            exe: std::env::current_exe()?,
            children: BTreeMap::new(),
            exited: BTreeMap::new(),
            events_tx,
            events_rx,
        })
    }

    /// Starts `<exe> service <name> <args…>`; its stderr lines come back as [`ChildEvent::Log`].
    pub fn spawn(&mut self, name: &str, args: &[String]) -> std::io::Result<u32> {
        let mut child = Command::new(&self.exe)
            .arg("service")
            .arg(name)
            .args(args)
            .env(crate::lifecycle::LAUNCHER_PID_ENV, std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let pid = child.id();
        let stderr = child.stderr.take().expect("stderr was piped");
        let stdout = child.stdout.take().expect("stdout was piped");
        let tx = self.events_tx.clone();
        let service = name.to_string();
        let stderr_reader = std::thread::Builder::new().name(format!("log-{name}")).spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(ChildEvent::Log { service: service.clone(), line }).is_err() {
                    break;
                }
            }
        })?;
        let tx = self.events_tx.clone();
        let service = name.to_string();
        let stdout_reader = std::thread::Builder::new().name(format!("out-{name}")).spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let event = if line.starts_with(mb2c_scenario::READY_LINE) {
                    ChildEvent::Ready { service: service.clone() }
                } else {
                    ChildEvent::Log { service: service.clone(), line }
                };
                if tx.send(event).is_err() {
                    break;
                }
            }
        })?;
        let child = Arc::new(Mutex::new(Some(child)));
        let waiter = child.clone();
        let tx = self.events_tx.clone();
        let service = name.to_string();
        std::thread::Builder::new().name(format!("wait-{name}")).spawn(move || {
            // Take the child out only to wait on it; `terminate` signals by pid meanwhile.
            let taken = waiter.lock().expect("child lock").take();
            if let Some(mut child) = taken
                && let Ok(status) = child.wait()
            {
                // Every line the service wrote (its own error above all) is relayed before
                // its exit is reported: the readers end with the pipes.
                let _ = stderr_reader.join();
                let _ = stdout_reader.join();
                let _ = tx.send(ChildEvent::Exited { service, status });
            }
        })?;
        self.children.insert(name.to_string(), Running { pid, child });
        Ok(pid)
    }

    pub fn pid(&self, name: &str) -> Option<u32> {
        self.children.get(name).map(|r| r.pid)
    }

    /// Names of the services still running.
    pub fn running(&self) -> Vec<String> {
        self.children.keys().filter(|k| !self.exited.contains_key(*k)).cloned().collect()
    }

    /// Next event, or `None` after `timeout`.
    pub fn next_event(&mut self, timeout: Duration) -> Option<ChildEvent> {
        match self.events_rx.recv_timeout(timeout) {
            Ok(event) => {
                if let ChildEvent::Exited { service, status } = &event {
                    self.exited.insert(service.clone(), *status);
                }
                Some(event)
            }
            Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => None,
        }
    }

    /// Sends SIGTERM to one running service.
    pub fn terminate(&self, name: &str) {
        if let Some(r) = self.children.get(name)
            && !self.exited.contains_key(name)
        {
            // SAFETY: plain kill(2) on the pid of a child we started and have not reaped.
            unsafe { libc::kill(r.pid as libc::pid_t, libc::SIGTERM) };
        }
    }

    /// SIGTERM to every running service, then waits up to `grace` for them, then SIGKILL.
    /// Returns the events (logs, exits) seen while waiting.
    pub fn shutdown(&mut self, grace: Duration) -> Vec<ChildEvent> {
        for name in self.running() {
            self.terminate(&name);
        }
        self.wait_all(grace)
    }

    /// Stops the simulator first and waits for it (up to `grace`), then the others: the
    /// simulator's last message, `episode` aborted, is then on the bus before the recorder is
    /// told to finish its file.
    pub fn shutdown_simulator_first(&mut self, grace: Duration) -> Vec<ChildEvent> {
        let until = Instant::now() + grace;
        let mut seen = Vec::new();
        self.terminate("simulator");
        while self.running().iter().any(|s| s == "simulator") && Instant::now() < until {
            if let Some(e) = self.next_event(Duration::from_millis(50)) {
                seen.push(e);
            }
        }
        seen.extend(self.shutdown(until.saturating_duration_since(Instant::now())));
        seen
    }

    /// Waits up to `deadline` for every child to exit; SIGKILLs the rest after it.
    pub fn wait_all(&mut self, deadline: Duration) -> Vec<ChildEvent> {
        let until = Instant::now() + deadline;
        let mut seen = Vec::new();
        while !self.running().is_empty() {
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                for name in self.running() {
                    if let Some(r) = self.children.get(&name) {
                        // SAFETY: as in `terminate`.
                        unsafe { libc::kill(r.pid as libc::pid_t, libc::SIGKILL) };
                    }
                }
                // The waiter threads report the kills promptly.
                let hard = Instant::now() + Duration::from_secs(5);
                while !self.running().is_empty() && Instant::now() < hard {
                    if let Some(e) = self.next_event(Duration::from_millis(100)) {
                        seen.push(e);
                    }
                }
                break;
            }
            if let Some(e) = self.next_event(left.min(Duration::from_millis(200))) {
                seen.push(e);
            }
        }
        seen
    }

    pub fn exit_status(&self, name: &str) -> Option<ExitStatus> {
        self.exited.get(name).copied()
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if !self.running().is_empty() {
            self.shutdown(Duration::from_secs(3));
        }
        // Make sure no child outlives us even if a waiter thread never ran.
        for r in self.children.values() {
            if let Ok(mut guard) = r.child.lock()
                && let Some(child) = guard.as_mut()
            {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}
