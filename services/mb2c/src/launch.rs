//! `mb2c run`: one scenario, its services as processes in a fresh iceoryx2 domain, a progress
//! bar, the KPI table at the end, and a clean stop on Ctrl-C or on any service's failure.

use crate::lifecycle;
use crate::supervisor::{ChildEvent, Supervisor, describe_status};
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mb2c_bus::{Bus, Wake};
use mb2c_msgs::{BuildingInfo, EpisodeEvent, EpisodeEventKind, EpisodeKpis, Observation};
use mb2c_scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What `mb2c run` was asked to do.
#[derive(Debug, Clone)]
pub struct RunRequest {
    pub scenario: Scenario,
    /// Where to write the recording; default `<recording.dir>/<run id>_<UTC time>.mcap`.
    pub recording: Option<PathBuf>,
    /// No progress bar (logs only).
    pub quiet: bool,
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub run_id: String,
    pub domain: String,
    pub recording: PathBuf,
    pub kpis: EpisodeKpis,
    /// Zone names from the simulator's `building` message (for the KPI table).
    pub zone_names: Vec<String>,
    pub aborted: Option<String>,
}

pub use crate::names::run_id;

/// A domain no other run on this machine uses: pid, a per-process counter (runs started at once
/// from several threads, as `mb2c frontier` does) and a clock-derived suffix.
pub fn fresh_domain() -> String {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    format!("mb2c_{}_{n}_{}_", std::process::id(), nanos % 1_000_000)
}

fn utc_stamp() -> String {
    // Seconds since the epoch → YYYYmmddTHHMMSSZ, without a date crate.
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!("{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// Howard Hinnant's days → civil date.
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The services a scenario needs, in start order (each is ready before the next starts; the
/// simulator is last, so nothing it publishes is missed).
pub fn services_for(scenario: &Scenario) -> Vec<&'static str> {
    let mut services = vec!["recorder"];
    // The in-situ trainer only matters to a controller that uses the model it publishes.
    if scenario.retrains_in_situ() {
        services.push("trainer");
    }
    // The learned model's rollouts come from the predictor, which must serve before the planner asks.
    if scenario.uses_learned_model() {
        services.push("predictor");
    }
    services.extend(["planner", "simulator"]);
    services
}

/// Errors (before anything is started) if the scenario's controller needs a learned model that
/// the run cannot provide yet.
pub fn check_model_source(scenario: &Scenario) -> anyhow::Result<()> {
    let c = &scenario.controller;
    if c.kind.needs_model() && c.rollouts == mb2c_scenario::RolloutSource::Learned && scenario.model.path.is_none() {
        bail!("controller `{}`: model-based controllers need model.path (train one with mb2c train)", c.kind.name());
    }
    // A policy file that cannot be read is named before anything starts (the planner checks it
    // against the building again once the simulator has described it).
    if c.kind == mb2c_scenario::ControllerKind::Ppo {
        let path = c.policy.as_deref().context("controller `ppo` needs controller.policy")?;
        let bytes =
            std::fs::read(path).with_context(|| format!("controller.policy: cannot read {}", path.display()))?;
        mb2c_ppo::PolicyFile::from_bytes(&bytes).with_context(|| format!("controller.policy {}", path.display()))?;
    }
    // The planner's twin is an embedded simulator: it can only be the ground truth of one.
    if c.kind.needs_model()
        && c.rollouts == mb2c_scenario::RolloutSource::GroundTruth
        && scenario.simulator.backend != mb2c_scenario::BackendKind::Embedded
    {
        bail!(
            "controller `{}`: controller.rollouts = \"ground-truth\" needs simulator.backend = \"embedded\" (the planner \
             rolls out clones of the embedded simulator, which is not the EnergyPlus building)",
            c.kind.name()
        );
    }
    Ok(())
}

/// Runs a scenario end to end; see the module docs.
pub fn run(request: &RunRequest) -> anyhow::Result<RunOutcome> {
    let scenario = &request.scenario;
    check_model_source(scenario)?;
    let run_id = run_id(scenario);
    lifecycle::clean_stale_runs();
    let domain = fresh_domain();
    let work_dir = lifecycle::runs_dir().join(&domain);
    // Declared before the bus and the services, so dropped after them: the run's shared memory
    // and directory go at the end of every run, failed ones included.
    let _leftovers = Leftovers { domain: domain.clone(), work_dir: work_dir.clone() };
    std::fs::create_dir_all(&work_dir).with_context(|| format!("cannot create {}", work_dir.display()))?;
    let scenario_path = work_dir.join("scenario.toml");
    std::fs::write(&scenario_path, scenario.to_toml())
        .with_context(|| format!("cannot write {}", scenario_path.display()))?;
    let recording = recording_path(request, &run_id)?;
    let span = tracing::info_span!("run", run = %run_id, domain = %domain);
    let _guard = span.enter();

    // The launcher listens too: progress from `obs`, KPIs from `episode`.
    let bus = Bus::new(&domain, "launcher")?;
    let obs_sub = bus.subscriber::<Observation>()?;
    let episode_sub = bus.subscriber::<EpisodeEvent>()?;
    let building_sub = bus.subscriber::<BuildingInfo>()?;
    let mut zone_names = Vec::new();

    let common = vec![
        "--domain".to_string(),
        domain.clone(),
        // `=`: an id is never parsed as an option, whatever it starts with.
        format!("--run-id={run_id}"),
        "--scenario".to_string(),
        scenario_path.display().to_string(),
    ];
    let mut supervisor = Supervisor::new()?;
    let progress = progress_bar(request, &run_id);
    start_services(&mut supervisor, scenario, &common, &recording, &progress)?;

    let mut kpis = None;
    let mut aborted = None;
    let mut episode_over = false;
    let mut stragglers: Option<Stragglers> = None;
    let waiter = bus.waiter()?;
    let mut set = waiter.attach(&[&obs_sub, &episode_sub, &building_sub])?;
    let result: anyhow::Result<()> = loop {
        while let Some(event) = supervisor.next_event(Duration::ZERO) {
            // A service that exits after the end published the end first: read it before judging
            // the exit (under load the exit can be seen before the bus wakes us for the end).
            if let ChildEvent::Exited { service, status } = &event {
                if !episode_over {
                    episode_over = read_episode(&episode_sub, &mut kpis, &mut aborted)?;
                }
                // The simulator exits 0 only after publishing the episode's end (or abort), which
                // this process's subscriber loses when the whole episode takes milliseconds: it
                // maps a publisher's segment only when it first reads from it, and that segment is
                // gone once the simulator has exited (crate docs of mb2c_bus, "Connections"). The
                // KPIs then come from the recording.
                episode_over |= service == "simulator" && status.success();
            }
            if let Err(e) = handle_child_event(event, episode_over, &progress) {
                break_with_shutdown(&mut supervisor, &progress);
                return Err(e);
            }
        }
        if episode_over && supervisor.running().is_empty() {
            break Ok(());
        }
        if episode_over {
            // A service that missed the end would wait for ever: name it, then stop it.
            let watch = stragglers.get_or_insert_with(Stragglers::since_now);
            if let Err(e) = watch.check(watch.since.elapsed(), &supervisor.running()) {
                break_with_shutdown(&mut supervisor, &progress);
                return Err(e);
            }
        }
        match set.wait(Duration::from_millis(100))? {
            Wake::Ready(_) => {
                while let Some(obs) = obs_sub.try_receive()? {
                    progress.set_position(obs.stamp.step);
                }
                while let Some(info) = building_sub.try_receive()? {
                    zone_names = info.zones.iter().map(|z| z.name.clone()).collect();
                }
                episode_over |= read_episode(&episode_sub, &mut kpis, &mut aborted)?;
            }
            Wake::Timeout => {}
            Wake::TerminationRequested => {
                let signal = mb2c_bus::termination_signal().map_or("a termination request", signal_name);
                progress.println(format!("{signal}: stopping every service"));
                for event in supervisor.shutdown_simulator_first(Duration::from_secs(10)) {
                    if let ChildEvent::Log { service, line } = event {
                        relay(&progress, &service, &line);
                    }
                }
                // The simulator's `episode` aborted carries the KPIs of the steps it took.
                read_episode(&episode_sub, &mut kpis, &mut aborted)?;
                aborted = Some(format!("interrupted by {signal}"));
                break Ok(());
            }
        }
    };
    result?;
    // Everyone exits on their own after the episode end; give them a bounded time to flush.
    for event in supervisor.wait_all(Duration::from_secs(30)) {
        handle_child_event(event, true, &progress)?;
    }
    progress.finish_and_clear();
    if kpis.is_none() && aborted.is_none() {
        tracing::info!("the episode's end did not reach the launcher on the bus: read from the recording");
        (kpis, aborted) = end_of_recording(&recording)?;
    }
    let kpis = match (kpis, &aborted) {
        (Some(kpis), _) => kpis,
        // Cut short before the simulator could say how far it got.
        (None, Some(_)) => EpisodeKpis::default(),
        (None, None) => bail!("the simulator ended without reporting KPIs"),
    };
    Ok(RunOutcome { run_id, domain, recording, kpis, zone_names, aborted })
}

/// Where the run records to (`request.recording`, or a stamped name in the scenario's recording
/// directory), its directory created.
fn recording_path(request: &RunRequest, run_id: &str) -> anyhow::Result<PathBuf> {
    let recording = match &request.recording {
        Some(p) => p.clone(),
        None => request.scenario.recording.dir.join(format!("{run_id}_{}.mcap", utc_stamp())),
    };
    crate::names::check_file_name(&recording)?;
    if let Some(dir) = recording.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    Ok(recording)
}

/// The run's progress over its steps (hidden when quiet).
fn progress_bar(request: &RunRequest, run_id: &str) -> ProgressBar {
    let steps = u64::from(request.scenario.simulator.days) * 96;
    let progress = if request.quiet { ProgressBar::hidden() } else { ProgressBar::new(steps) };
    progress.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:40}] {pos}/{len} steps ({per_sec}, eta {eta})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    progress.set_message(run_id.to_string());
    progress
}

/// Starts the scenario's services in order, each with the `common` arguments (the recorder also
/// with the recording's path), waiting until each is ready before the next.
fn start_services(
    supervisor: &mut Supervisor,
    scenario: &Scenario,
    common: &[String],
    recording: &Path,
    progress: &ProgressBar,
) -> anyhow::Result<()> {
    let startup = Duration::from_millis(scenario.run.startup_timeout_ms);
    for service in services_for(scenario) {
        let mut args = common.to_vec();
        if service == "recorder" {
            args.extend(["--out".to_string(), recording.display().to_string()]);
        }
        let pid = supervisor.spawn(service, &args).with_context(|| format!("cannot start service {service}"))?;
        tracing::info!("started service {service} pid={pid}");
        wait_ready(supervisor, service, startup, progress)?;
    }
    Ok(())
}

/// Removes a run's shared memory and temporary directory when dropped.
struct Leftovers {
    domain: String,
    work_dir: PathBuf,
}

impl Drop for Leftovers {
    fn drop(&mut self) {
        lifecycle::remove_run_leftovers(&self.domain, &self.work_dir);
    }
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        libc::SIGINT => "SIGINT (Ctrl-C)",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// Reads the waiting `episode` events; true if one was the end (KPIs and any abort reason noted).
fn read_episode(
    sub: &mb2c_bus::Subscriber<EpisodeEvent>,
    kpis: &mut Option<EpisodeKpis>,
    aborted: &mut Option<String>,
) -> Result<bool, mb2c_bus::BusError> {
    let mut over = false;
    while let Some(event) = sub.try_receive()? {
        match event.kind {
            EpisodeEventKind::Start => {}
            EpisodeEventKind::End | EpisodeEventKind::Aborted => {
                if event.kind == EpisodeEventKind::Aborted {
                    *aborted = Some(event.reason.clone().unwrap_or_else(|| "aborted".into()));
                }
                *kpis = event.kpis;
                over = true;
            }
        }
    }
    Ok(over)
}

/// How long services may run on after the episode's end before the launcher names them, and
/// before it stops them (a retraining in progress finishes first, so this is generous).
const STRAGGLER_WARNING: Duration = Duration::from_secs(30);
const STRAGGLER_LIMIT: Duration = Duration::from_secs(600);

/// The services still running after the episode's end, watched from when it was seen.
struct Stragglers {
    since: Instant,
    warned: bool,
}

impl Stragglers {
    fn since_now() -> Self {
        Self { since: Instant::now(), warned: false }
    }

    /// Names the `running` services once past [`STRAGGLER_WARNING`] after the end (`elapsed`);
    /// an error naming them past [`STRAGGLER_LIMIT`]. Returns whether it warned now.
    fn check(&mut self, elapsed: Duration, running: &[String]) -> anyhow::Result<bool> {
        if elapsed >= STRAGGLER_LIMIT {
            bail!("services {running:?} still ran {} s after the episode's end", elapsed.as_secs());
        }
        let warn = elapsed >= STRAGGLER_WARNING && !self.warned;
        if warn {
            self.warned = true;
            tracing::warn!(services = ?running, seconds = elapsed.as_secs(), "still running after the episode's end");
        }
        Ok(warn)
    }
}

/// The KPIs and abort reason of the last `episode` end or abort in the finished recording: what
/// the launcher reports when its own subscriber missed the simulator's message.
fn end_of_recording(recording: &Path) -> anyhow::Result<(Option<EpisodeKpis>, Option<String>)> {
    let rec = mb2c_recording::Recording::open(recording)
        .with_context(|| format!("reading the episode's end from {}", recording.display()))?;
    let mut end = (None, None);
    for message in rec.messages::<EpisodeEvent>()? {
        let (_, event) = message?;
        match event.kind {
            EpisodeEventKind::Start => {}
            EpisodeEventKind::End => end = (event.kpis, None),
            EpisodeEventKind::Aborted => end = (event.kpis, Some(event.reason.unwrap_or_else(|| "aborted".into()))),
        }
    }
    Ok(end)
}

/// Relays a service's log line above the progress bar, or straight to stderr when the bar is
/// hidden (`--quiet`, or stderr not a terminal), where `ProgressBar::println` prints nothing.
fn relay(progress: &ProgressBar, service: &str, line: &str) {
    if progress.is_hidden() {
        eprintln!("[{service}] {line}");
    } else {
        progress.println(format!("[{service}] {line}"));
    }
}

fn break_with_shutdown(supervisor: &mut Supervisor, progress: &ProgressBar) {
    for event in supervisor.shutdown_simulator_first(Duration::from_secs(10)) {
        if let ChildEvent::Log { service, line } = event {
            relay(progress, &service, &line);
        }
    }
    progress.abandon();
}

/// Relays logs; turns an unexpected exit into an error naming the service and its status.
fn handle_child_event(event: ChildEvent, episode_over: bool, progress: &ProgressBar) -> anyhow::Result<()> {
    match event {
        ChildEvent::Log { service, line } => relay(progress, &service, &line),
        ChildEvent::Ready { .. } => {}
        ChildEvent::Exited { service, status } => {
            // After Ctrl-C in a terminal every service got the signal too and stops on its own.
            if !(status.success() && (episode_over || mb2c_bus::termination_requested())) {
                bail!("service {service} stopped unexpectedly ({})", describe_status(&status));
            }
        }
    }
    Ok(())
}

fn wait_ready(
    supervisor: &mut Supervisor,
    service: &str,
    timeout: Duration,
    progress: &ProgressBar,
) -> anyhow::Result<()> {
    let until = Instant::now() + timeout;
    loop {
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            bail!("service {service} did not become ready within {} ms", timeout.as_millis());
        }
        match supervisor.next_event(left) {
            Some(ChildEvent::Ready { service: s }) if s == service => return Ok(()),
            Some(ChildEvent::Ready { .. }) => {}
            Some(ChildEvent::Log { service, line }) => relay(progress, &service, &line),
            Some(ChildEvent::Exited { service, status }) => {
                bail!("service {service} stopped while starting ({})", describe_status(&status))
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the launcher reports when its own subscriber missed the episode's end: the recording's
    /// last end or abort, its KPIs and reason.
    #[test]
    fn the_episode_end_is_read_back_from_the_recording() {
        let dir = std::env::temp_dir().join(format!("mb2c-end-of-recording-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let event = |kind, step, reason: Option<&str>| EpisodeEvent {
            stamp: mb2c_msgs::Stamp { run_id: "t".into(), step, sim_time_s: step * 900 },
            kind,
            kpis: (kind != EpisodeEventKind::Start).then(|| EpisodeKpis {
                steps: step,
                reward: -1.5,
                ..Default::default()
            }),
            reason: reason.map(Into::into),
        };
        let write = |name: &str, events: &[EpisodeEvent]| {
            let path = dir.join(name);
            let run = mb2c_recording::RunMetadata { run_id: "t".into(), ..Default::default() };
            let mut writer = mb2c_recording::RecordingWriter::create(&path, &run).unwrap();
            for (i, e) in events.iter().enumerate() {
                writer.write(e, i as u64, i as u64 + 1, i as u64 + 1).unwrap();
            }
            writer.finish().unwrap();
            path
        };
        let ended =
            write("end.mcap", &[event(EpisodeEventKind::Start, 0, None), event(EpisodeEventKind::End, 192, None)]);
        let (kpis, aborted) = end_of_recording(&ended).unwrap();
        assert_eq!((kpis.map(|k| (k.steps, k.reward)), aborted), (Some((192, -1.5)), None));
        let cut = write(
            "abort.mcap",
            &[event(EpisodeEventKind::Start, 0, None), event(EpisodeEventKind::Aborted, 7, Some("why"))],
        );
        let (kpis, aborted) = end_of_recording(&cut).unwrap();
        assert_eq!((kpis.map(|k| k.steps), aborted.as_deref()), (Some(7), Some("why")));
        let started = write("start.mcap", &[event(EpisodeEventKind::Start, 0, None)]);
        assert_eq!(end_of_recording(&started).unwrap(), (None, None), "no end in it");
        let missing = end_of_recording(&dir.join("none.mcap")).unwrap_err();
        assert!(format!("{missing:#}").contains("none.mcap"), "{missing:#}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A service still running after the episode's end is named once after 30 s and stopped with
    /// an error naming it after 10 minutes, instead of the run waiting for ever.
    #[test]
    fn services_running_on_after_the_end_are_named_then_stopped() {
        let running = vec!["recorder".to_string()];
        let mut watch = Stragglers::since_now();
        let at = |s| Duration::from_secs(s);
        assert!(!watch.check(at(29), &running).unwrap(), "no warning before 30 s");
        assert!(watch.check(at(30), &running).unwrap(), "a warning at 30 s");
        assert!(!watch.check(at(31), &running).unwrap(), "only once");
        assert!(!watch.check(at(599), &running).unwrap(), "still waiting at 599 s");
        let err = watch.check(at(600), &running).unwrap_err().to_string();
        assert!(err.contains("recorder") && err.contains("600 s after the episode's end"), "{err}");
    }

    #[test]
    fn run_id_depends_only_on_the_scenario() {
        let s = Scenario::default();
        assert_eq!(run_id(&s), run_id(&s.clone()));
        assert_eq!(run_id(&s), "default-chicago-19910101-31d-mppi-s1");
        let mut t = s.clone();
        t.seed = 2;
        assert_ne!(run_id(&s), run_id(&t));
    }

    #[test]
    fn the_trainer_runs_only_for_model_based_controllers_that_retrain() {
        let has_trainer = |s: &Scenario| services_for(s).contains(&"trainer");
        let mut s = Scenario::default();
        s.controller.kind = mb2c_scenario::ControllerKind::RuleBased;
        assert!(!has_trainer(&s), "rule-based control uses no model");
        s.controller.kind = mb2c_scenario::ControllerKind::Mppi;
        let services = services_for(&s);
        let at = |name: &str| services.iter().position(|x| *x == name);
        assert!(at("recorder") < at("trainer") && at("trainer") < at("planner"), "{services:?}");
        s.trainer.retrain_every_days = 0;
        assert!(!has_trainer(&s));
    }

    #[test]
    fn learned_model_controllers_start_the_predictor_and_need_a_model_file() {
        let mut s = Scenario::default();
        s.controller.kind = mb2c_scenario::ControllerKind::RuleBased;
        assert!(!services_for(&s).contains(&"predictor"));
        assert!(check_model_source(&s).is_ok(), "rule-based control needs no model");
        for kind in [
            mb2c_scenario::ControllerKind::Mppi,
            mb2c_scenario::ControllerKind::Cem,
            mb2c_scenario::ControllerKind::RandomShooting,
        ] {
            s.controller.kind = kind;
            let services = services_for(&s);
            let at = |name: &str| services.iter().position(|x| *x == name);
            assert!(at("predictor").is_some() && at("predictor") < at("planner"), "{services:?}");
            let err = check_model_source(&s).unwrap_err().to_string();
            assert!(err.contains("model-based controllers need model.path (train one with mb2c train)"), "{err}");
        }
        s.model.path = Some("models/a.enn".into());
        assert!(check_model_source(&s).is_ok());
        s.controller.rollouts = mb2c_scenario::RolloutSource::GroundTruth;
        assert!(!services_for(&s).contains(&"predictor"), "ground-truth rollouts need no predictor");
        assert!(!services_for(&s).contains(&"trainer"), "nor a trainer");
    }

    #[test]
    fn ground_truth_rollouts_need_the_embedded_backend() {
        let mut s = Scenario::default();
        s.controller.kind = mb2c_scenario::ControllerKind::Mppi;
        s.controller.rollouts = mb2c_scenario::RolloutSource::GroundTruth;
        assert!(check_model_source(&s).is_ok(), "no model file needed");
        s.simulator.backend = mb2c_scenario::BackendKind::Energyplus;
        let err = check_model_source(&s).unwrap_err().to_string();
        assert!(err.contains("needs simulator.backend = \"embedded\""), "{err}");
    }

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_454), (2026, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    #[test]
    fn domains_are_fresh() {
        assert_ne!(fresh_domain(), {
            std::thread::sleep(Duration::from_millis(2));
            fresh_domain()
        });
    }
}
