//! How the processes of a run live and die together: a service follows its launcher (it stops
//! when the launcher dies, even by SIGKILL), nothing panics writing logs to a pipe nobody reads
//! any more, and each run's leftovers (shared memory, its temporary directory) are removed at its
//! end, or at the next start if the run was killed.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Set by the launcher in each service's environment: the launcher's pid.
pub const LAUNCHER_PID_ENV: &str = "MB2C_LAUNCHER_PID";

/// Called first thing in a service process the launcher started: asks the kernel for SIGTERM
/// when the launcher dies (`PR_SET_PDEATHSIG`), which the bus's signal latch turns into the
/// service's ordinary clean shutdown (the simulator publishes `episode` aborted, the recorder
/// finishes its file). If the launcher died before the request took effect, the shutdown is
/// requested at once. Nothing happens for a service started by hand (no [`LAUNCHER_PID_ENV`]).
pub fn follow_launcher() {
    let Some(launcher) = std::env::var(LAUNCHER_PID_ENV).ok().and_then(|v| v.parse::<libc::pid_t>().ok()) else {
        return;
    };
    // SAFETY: prctl(2) with PR_SET_PDEATHSIG only sets a flag of this process; getppid(2) reads.
    let set = unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) };
    // SAFETY: as above.
    let parent = unsafe { libc::getppid() };
    if set != 0 {
        tracing::warn!(error = %std::io::Error::last_os_error(), "cannot follow the launcher's death (prctl)");
    }
    if parent != launcher {
        tracing::warn!(launcher, parent, "the launcher is gone: stopping");
        mb2c_bus::request_termination();
    }
}

/// stderr for logs that never fails: once the reader is gone (a killed launcher), lines are
/// dropped instead of surfacing `EPIPE` — `tracing-subscriber` would report that with
/// `eprintln!`, which panics on the same closed pipe.
#[derive(Debug, Clone, Copy, Default)]
pub struct LogWriter;

impl Write for LogWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let _ = std::io::stderr().write_all(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LogWriter {
    type Writer = LogWriter;
    fn make_writer(&'a self) -> Self::Writer {
        LogWriter
    }
}

/// `eprintln!` that cannot panic (a closed stderr drops the line).
pub fn print_err(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}");
}

/// The directory under the system's temporary directory where runs keep their files, one
/// subdirectory per domain.
pub fn runs_dir() -> PathBuf {
    std::env::temp_dir().join("mb2c")
}

/// The pid inside a launcher's domain name (`mb2c_<pid>_<n>_`, see `launch::fresh_domain`).
fn domain_pid(domain: &str) -> Option<libc::pid_t> {
    domain.strip_prefix("mb2c_")?.split('_').next()?.parse().ok()
}

/// The launcher domain (`mb2c_<pid>_…_`) a shared-memory file belongs to: iceoryx2 names its
/// files `<domain><40 hex digits>_…`.
fn shm_domain(name: &str) -> Option<String> {
    if !name.starts_with("mb2c_") {
        return None;
    }
    let bytes = name.as_bytes();
    (0..bytes.len().saturating_sub(41)).find_map(|i| {
        let hex = &bytes[i + 1..i + 41];
        (bytes[i] == b'_' && bytes.get(i + 41) == Some(&b'_') && hex.iter().all(u8::is_ascii_hexdigit))
            .then(|| name[..=i].to_string())
    })
}

fn alive(pid: libc::pid_t) -> bool {
    // SAFETY: kill(2) with signal 0 only checks that the process exists.
    pid > 0
        && (unsafe { libc::kill(pid, 0) } == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// Everything one run leaves: its shared memory and its temporary directory. Nothing is removed
/// while a process of the domain is still alive (iceoryx2's own liveness check, which also sees
/// processes this one cannot signal).
pub fn remove_run_leftovers(domain: &str, work_dir: &Path) {
    match mb2c_bus::cleanup_domain(domain) {
        Ok(report) if report.alive_nodes > 0 => {
            tracing::warn!(domain, alive = report.alive_nodes, "processes of the run are still alive: its files stay");
            return;
        }
        Ok(_) => {}
        Err(e) => tracing::warn!(domain, error = %e, "cannot clean the run's shared memory up"),
    }
    if let Err(e) = std::fs::remove_dir_all(work_dir)
        && e.kind() != std::io::ErrorKind::NotFound
    {
        tracing::warn!(dir = %work_dir.display(), error = %e, "cannot remove the run's directory");
    }
}

/// Removes what runs killed before they could clean up left behind: the shared memory and the
/// temporary directory of every launcher domain whose launcher process is gone. Returns the
/// domains cleaned.
pub fn clean_stale_runs() -> Vec<String> {
    let mut domains: Vec<String> = Vec::new();
    if let Ok(entries) = std::fs::read_dir(runs_dir()) {
        domains.extend(entries.flatten().filter_map(|e| e.file_name().into_string().ok()));
    }
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        domains
            .extend(entries.flatten().filter_map(|e| e.file_name().into_string().ok()).filter_map(|n| shm_domain(&n)));
    }
    domains.sort();
    domains.dedup();
    let mut cleaned = Vec::new();
    for domain in domains {
        let Some(pid) = domain_pid(&domain) else { continue };
        // Our own pid is never stale: it names this process's domains.
        if alive(pid) || pid == std::process::id() as libc::pid_t {
            continue;
        }
        remove_run_leftovers(&domain, &runs_dir().join(&domain));
        if mb2c_bus::domain_files(&domain).is_empty() && !runs_dir().join(&domain).exists() {
            cleaned.push(domain);
        }
    }
    if !cleaned.is_empty() {
        tracing::info!(runs = cleaned.len(), "removed the leftovers of earlier runs that were killed");
    }
    cleaned
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains_name_their_launcher() {
        assert_eq!(domain_pid("mb2c_1234_567_"), Some(1234));
        assert_eq!(domain_pid("e2e_x_1_2_"), None);
        let file = "mb2c_12_3_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt";
        assert_eq!(shm_domain(file).as_deref(), Some("mb2c_12_3_"));
        assert_eq!(shm_domain("iox2_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_x"), None);
        assert!(alive(std::process::id() as libc::pid_t));
    }

    /// A killed run's directory and shared memory are removed by the next start; a live run's stay.
    #[test]
    fn stale_runs_are_cleaned_and_live_ones_kept() {
        // A pid that surely is not running: a child that has exited and been reaped.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = format!("mb2c_{dead}_1_");
        let live = format!("mb2c_{}_2_", std::process::id());
        for domain in [&stale, &live] {
            std::fs::create_dir_all(runs_dir().join(domain)).unwrap();
            std::fs::write(runs_dir().join(domain).join("scenario.toml"), "").unwrap();
        }
        // A node of the stale domain in shared memory, then "killed" (dropped without cleanup
        // is not possible in-process: its files stay until cleanup_domain sees no live node).
        let bus = mb2c_bus::Bus::new(&stale, "stale").unwrap();
        assert!(!mb2c_bus::domain_files(&stale).is_empty());
        drop(bus);
        let cleaned = clean_stale_runs();
        assert!(cleaned.contains(&stale), "{cleaned:?}");
        assert!(!runs_dir().join(&stale).exists());
        assert!(mb2c_bus::domain_files(&stale).is_empty(), "{:?}", mb2c_bus::domain_files(&stale));
        assert!(runs_dir().join(&live).exists(), "a live run's directory stays");
        std::fs::remove_dir_all(runs_dir().join(&live)).unwrap();
    }
}
