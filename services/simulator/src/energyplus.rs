//! EnergyPlus 25.2 in-process through its C API, loaded at run time.
//!
//! [`EnergyPlusBackend`] runs the official engine on the same building as the embedded model and
//! reports the same [`Observation`]s, so that a controller cannot tell which backend it drives.
//! Nothing here needs EnergyPlus at build time: `libenergyplusapi.so` is opened when a backend is
//! created, from the directory `scripts/setup-energyplus.sh` installs and records (see
//! [`locate_engine`]).
//!
//! One episode = one EnergyPlus run = one fresh EnergyPlus state on its own thread, with its own
//! output directory holding the per-run copy of the building (`in.epJSON`, with the episode's
//! RunPeriod) and EnergyPlus's output files. [`Backend::step`] hands the setpoints to that thread,
//! which applies them in the step's first callback, lets EnergyPlus simulate the 15 minutes and
//! hands back the observation (see `engine.rs` for the callbacks). Forecasts come from the same EPW
//! file (via `mb2c-weather`) and the building's People schedules, evaluated ahead of time.
//!
//! How to install, how it works and what was measured: `services/simulator/ENERGYPLUS.md`.

mod api;
mod calendar;
mod engine;
mod forecast;
mod handoff;
mod input;
pub mod output;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, ThreadId};

use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{BuildingInfo, EnvironmentStep, Forecast, Observation, SetpointBounds, Setpoints, Stamp, ZoneState};

use crate::{Backend, Period, SimError};
pub use api::{ENGINE_DIR_VAR, ENGINE_PATH_FILE, EngineLocation, EngineSource, INSTALL_HINT, locate_engine};
use engine::{Command, RunEnd, RunSpec, Shared, Slot, WarmupSetpoints};
pub use input::{CHECK_VARIABLES, HVAC_ELECTRICITY_METER};

/// Default of [`EnergyPlusConfig::spin_iterations`].
pub const DEFAULT_SPIN_ITERATIONS: u32 = 400;

/// Name of the per-run copy of the building inside the output directory.
pub const RUN_INPUT_FILE: &str = "in.epJSON";

/// Everything that can go wrong with the EnergyPlus backend.
#[derive(Debug, thiserror::Error)]
pub enum EnergyPlusError {
    #[error("EnergyPlus 25.2 is not installed: looked at {}; {INSTALL_HINT}", searched.join(", "))]
    NotInstalled { searched: Vec<String> },
    #[error("{what} ({}) is not an EnergyPlus engine directory: {missing} missing; {INSTALL_HINT}", dir.display())]
    EngineDirectory { dir: PathBuf, what: String, missing: String },
    #[error("cannot load EnergyPlus from {}: {message}", path.display())]
    Load { path: PathBuf, message: String },
    #[error("building {}: {message}", path.display())]
    Building { path: PathBuf, message: String },
    #[error(transparent)]
    BuildingFile(#[from] mb2c_building::epjson::BuildingError),
    #[error("weather {}: {message}", path.display())]
    Weather { path: PathBuf, message: String },
    #[error("invalid period: {0}")]
    Period(String),
    #[error("output directory {}: {message}", path.display())]
    OutputDirectory { path: PathBuf, message: String },
    #[error("EnergyPlus output {}: {message}", path.display())]
    Output { path: PathBuf, message: String },
    #[error("EnergyPlus run failed: {0}")]
    Run(String),
}

impl From<EnergyPlusError> for SimError {
    fn from(e: EnergyPlusError) -> Self {
        SimError::Backend(e.to_string())
    }
}

/// Setpoints during EnergyPlus's warm-up days, before step 0 (they shape the initial state).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum WarmupPolicy {
    /// The rule-based policy (`mb2c_control::rule_based::RuleBased`) on each zone's occupancy
    /// in the current step: what the reference runs did, and what a building under that policy
    /// would have lived through before the episode.
    #[default]
    RuleBased,
    /// The same setpoints in every zone at every warm-up step.
    Constant { heating_c: f64, cooling_c: f64 },
    /// The building file's own thermostat schedules.
    BuildingSchedules,
}

/// How to run one EnergyPlus episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EnergyPlusConfig {
    /// The building (epJSON).
    pub building: PathBuf,
    /// The weather (EPW): EnergyPlus's weather and the forecasts'.
    pub weather: PathBuf,
    pub period: Period,
    /// This run's own directory (created; must be empty if it exists): the per-run building copy
    /// and EnergyPlus's output files go there.
    pub output_dir: PathBuf,
    pub run_id: String,
    /// The engine directory; `None` = [`locate_engine`]'s search.
    pub engine_dir: Option<PathBuf>,
    pub bounds: SetpointBounds,
    pub warmup: WarmupPolicy,
    /// Also have EnergyPlus write the [`CHECK_VARIABLES`] and [`HVAC_ELECTRICITY_METER`] at
    /// time-step frequency to `eplusout.eso`, to check the backend against (costs a little time).
    pub check_outputs: bool,
    /// How long each side spins (pause instructions) waiting for the
    /// other before it parks (about 25 ns each here: the default, 400, is about 10 µs). Spinning
    /// longer saves little on a quiet machine and costs a core on a busy one (see ENERGYPLUS.md).
    pub spin_iterations: u32,
}

impl EnergyPlusConfig {
    pub fn new(
        building: impl Into<PathBuf>,
        weather: impl Into<PathBuf>,
        period: Period,
        output_dir: impl Into<PathBuf>,
    ) -> Self {
        Self {
            building: building.into(),
            weather: weather.into(),
            period,
            output_dir: output_dir.into(),
            run_id: "energyplus".into(),
            engine_dir: None,
            bounds: SetpointBounds::default(),
            warmup: WarmupPolicy::default(),
            check_outputs: false,
            spin_iterations: DEFAULT_SPIN_ITERATIONS,
        }
    }
}

/// How a finished run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub output_dir: PathBuf,
    pub steps: u64,
    /// Every step of the episode ran (false: stopped early on request).
    pub completed: bool,
}

/// Threads that created a live backend. Runs are serialised per process (see `engine::RUN_LOCK`),
/// so a thread that still holds one backend and creates another would wait for itself forever:
/// that is refused instead.
static CREATORS: Mutex<Vec<ThreadId>> = Mutex::new(Vec::new());

/// Registration of the creating thread in [`CREATORS`], undone on drop.
struct CreatorGuard(ThreadId);

impl CreatorGuard {
    fn register() -> Result<Self, EnergyPlusError> {
        let me = std::thread::current().id();
        let mut creators = CREATORS.lock().unwrap_or_else(|p| p.into_inner());
        if creators.contains(&me) {
            return Err(EnergyPlusError::Run(
                "this thread already holds a live EnergyPlus backend: EnergyPlus runs one at a time per process \
                 (concurrent runs in one process are not reproducible), so finish or drop that one first, \
                 or run episodes in separate processes"
                    .into(),
            ));
        }
        creators.push(me);
        Ok(Self(me))
    }
}

impl Drop for CreatorGuard {
    fn drop(&mut self) {
        let mut creators = CREATORS.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(i) = creators.iter().position(|t| *t == self.0) {
            creators.swap_remove(i);
        }
    }
}

/// EnergyPlus 25.2 behind the [`Backend`] interface.
///
/// One run at a time per process: a backend created while another one's EnergyPlus is still
/// running waits (in `new`) for that run to end. Separate processes run in parallel.
pub struct EnergyPlusBackend {
    info: BuildingInfo,
    observation: Observation,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    steps: u64,
    forecast: forecast::ForecastTable,
    output_dir: PathBuf,
    engine: EngineLocation,
    engine_version: String,
    spin_iterations: u32,
    controller_seen: u64,
    /// The run's end, once the engine thread has reported it.
    end: Option<RunEnd>,
    /// Declared last: released after the run has been stopped and joined, or as soon as
    /// EnergyPlus needs nothing more from this thread (the last step taken, or the run ended).
    creator: Option<CreatorGuard>,
}

impl EnergyPlusBackend {
    /// Prepares the run, starts EnergyPlus and waits for the initial observation (after sizing
    /// and warm-up: about 0.3–0.4 s).
    pub fn new(config: EnergyPlusConfig) -> Result<Self, EnergyPlusError> {
        let creator = CreatorGuard::register()?;
        let engine = locate_engine(config.engine_dir.as_deref())?;
        let api = api::load(&engine.dir)?;
        let engine_version = api.version();
        let building = input::Building::load(&config.building)?;
        let calendar =
            calendar::Calendar::new(&config.period, building.steps_per_hour).map_err(EnergyPlusError::Period)?;
        let forecast = forecast::ForecastTable::build(&building, &calendar, &config.weather)?;
        let zones = building.zones.len();

        let out = &config.output_dir;
        let out_err = |message: String| EnergyPlusError::OutputDirectory { path: out.clone(), message };
        std::fs::create_dir_all(out).map_err(|e| out_err(format!("cannot create it: {e}")))?;
        if std::fs::read_dir(out).map_err(|e| out_err(format!("cannot list it: {e}")))?.next().is_some() {
            return Err(out_err("is not empty: every run needs its own directory".into()));
        }
        // Absolute paths: EnergyPlus resolves relative ones against its own notion of the current directory.
        let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        let output_dir = absolute(out);
        let input_file = output_dir.join(RUN_INPUT_FILE);
        std::fs::write(&input_file, building.run_copy(&calendar, config.check_outputs))
            .map_err(|e| out_err(format!("cannot write {RUN_INPUT_FILE}: {e}")))?;

        let first = calendar.first_day();
        let info = BuildingInfo {
            stamp: Stamp { run_id: config.run_id.clone(), step: 0, sim_time_s: calendar.sim_time_s(0) },
            backend: "energyplus".into(),
            building: building.name.clone(),
            weather: forecast.location().to_string(),
            zones: building.zones.clone(),
            bounds: config.bounds,
            step_seconds: 3600 / building.steps_per_hour,
            episode_steps: calendar.episode_steps(),
            start_year: first.year,
            start_month: first.month,
            start_day: first.day,
        };
        let template = Observation {
            stamp: info.stamp.clone(),
            zones: vec![ZoneState::default(); zones],
            environment: EnvironmentStep { environment: Default::default(), occupied: vec![false; zones] },
            occupants: vec![0.0; zones],
            hvac_electricity_kwh: 0.0,
            applied: Setpoints::uniform(zones, 0.0, 0.0),
            fallback: false,
        };
        let warmup = match config.warmup {
            WarmupPolicy::BuildingSchedules => WarmupSetpoints::Building,
            WarmupPolicy::Constant { heating_c, cooling_c } => {
                WarmupSetpoints::Occupancy { occupied: (heating_c, cooling_c), unoccupied: (heating_c, cooling_c) }
            }
            WarmupPolicy::RuleBased => {
                let rule = RuleBased::default();
                WarmupSetpoints::Occupancy { occupied: rule.occupied, unoccupied: rule.unoccupied }
            }
        };
        let shared = Arc::new(Shared {
            to_engine: Default::default(),
            to_controller: Default::default(),
            slot: Mutex::new(Slot {
                observation: template.clone(),
                observation_step: None,
                setpoints: Setpoints::uniform(zones, 0.0, 0.0),
                command: Command::None,
                end: None,
            }),
        });
        let spec = RunSpec {
            api,
            input_file,
            weather_file: absolute(&config.weather),
            output_dir: output_dir.clone(),
            idd_file: engine.dir.join(api::IDD_FILE),
            zones: building.zones.iter().map(|z| z.name.clone()).collect(),
            people: building.people.clone(),
            calendar,
            warmup,
            spin_iterations: config.spin_iterations,
            template: template.clone(),
        };
        let controller_seen = shared.to_controller.current();
        let thread_shared = shared.clone();
        let thread = std::thread::Builder::new()
            .name(format!("energyplus-{}", config.run_id))
            .spawn(move || engine::run(spec, thread_shared))
            .map_err(|e| EnergyPlusError::Run(format!("cannot start the EnergyPlus thread: {e}")))?;
        tracing::info!(
            engine = %engine.dir.display(), version = %engine_version, output = %output_dir.display(),
            steps = info.episode_steps, "EnergyPlus episode starting"
        );
        let mut backend = Self {
            info,
            observation: template,
            shared,
            thread: Some(thread),
            steps: 0,
            forecast,
            output_dir,
            engine,
            engine_version,
            spin_iterations: config.spin_iterations,
            controller_seen,
            end: None,
            creator: Some(creator),
        };
        backend.wait_for_observation(0).map_err(|e| match e {
            SimError::Backend(m) => EnergyPlusError::Run(m),
            other => EnergyPlusError::Run(other.to_string()),
        })?;
        Ok(backend)
    }

    /// This run's directory (per-run building copy and EnergyPlus's output files).
    pub fn output_dir(&self) -> &Path {
        &self.output_dir
    }
    /// Where the engine was found.
    pub fn engine(&self) -> &EngineLocation {
        &self.engine
    }
    /// The engine's own version string.
    pub fn engine_version(&self) -> &str {
        &self.engine_version
    }

    /// Waits for the engine to hand over observation `step`, or to end.
    fn wait_for_observation(&mut self, step: u64) -> Result<(), SimError> {
        loop {
            self.controller_seen = self.shared.to_controller.wait_past(self.controller_seen, self.spin_iterations);
            let mut slot = self.shared.lock();
            if slot.observation_step == Some(step) {
                std::mem::swap(&mut slot.observation, &mut self.observation);
                slot.observation_step = None;
                return Ok(());
            }
            if let Some(end) = slot.end.clone() {
                drop(slot);
                self.end = Some(end.clone());
                self.join();
                self.creator = None;
                return Err(SimError::Backend(match end {
                    RunEnd::Failed(m) => format!("EnergyPlus run failed: {m}"),
                    RunEnd::Completed | RunEnd::Stopped { .. } => {
                        format!("EnergyPlus ended before step {step} of {}", self.info.episode_steps)
                    }
                }));
            }
        }
    }

    fn join(&mut self) {
        if let Some(thread) = self.thread.take()
            && thread.join().is_err()
        {
            // The thread catches every panic of its callbacks; this would be a bug in run().
            tracing::error!("the EnergyPlus thread panicked");
            self.end.get_or_insert(RunEnd::Failed("the EnergyPlus thread panicked".into()));
        }
    }

    /// Ends the run (stopping EnergyPlus if steps remain), waits for EnergyPlus to finish writing
    /// its output files and says how it ended.
    pub fn finish(mut self) -> Result<RunSummary, EnergyPlusError> {
        self.stop_and_join();
        let steps = self.steps;
        match self.end.clone() {
            Some(RunEnd::Completed) => Ok(RunSummary { output_dir: self.output_dir.clone(), steps, completed: true }),
            Some(RunEnd::Stopped { .. }) => {
                Ok(RunSummary { output_dir: self.output_dir.clone(), steps, completed: false })
            }
            Some(RunEnd::Failed(m)) => Err(EnergyPlusError::Run(m)),
            None => Err(EnergyPlusError::Run("the EnergyPlus thread ended without a report".into())),
        }
    }

    fn stop_and_join(&mut self) {
        if self.thread.is_none() {
            return;
        }
        {
            let mut slot = self.shared.lock();
            if slot.end.is_none() {
                slot.command = Command::Stop;
            }
        }
        self.shared.to_engine.notify();
        self.join();
        if self.end.is_none() {
            self.end = self.shared.lock().end.clone();
        }
    }
}

impl Drop for EnergyPlusBackend {
    fn drop(&mut self) {
        self.stop_and_join();
    }
}

impl Backend for EnergyPlusBackend {
    fn info(&self) -> &BuildingInfo {
        &self.info
    }

    fn observation(&self) -> &Observation {
        &self.observation
    }

    fn forecast_into(&self, horizon: usize, out: &mut Forecast) {
        // Field by field: a derived `clone_from` would allocate a new run id every step.
        let stamp = &self.observation.stamp;
        out.stamp.run_id.clone_from(&stamp.run_id);
        out.stamp.step = stamp.step;
        out.stamp.sim_time_s = stamp.sim_time_s;
        self.forecast.write(self.steps, horizon, out);
    }

    fn step(&mut self, setpoints: &Setpoints, fallback: bool) -> Result<&Observation, SimError> {
        if self.steps >= self.info.episode_steps {
            return Err(SimError::EpisodeOver { steps: self.steps });
        }
        self.info
            .bounds
            .validate(setpoints, self.info.zones.len())
            .map_err(|source| SimError::Setpoints { step: self.steps, source })?;
        if let Some(end) = &self.end {
            return Err(SimError::Backend(match end {
                RunEnd::Failed(m) => format!("EnergyPlus run failed earlier: {m}"),
                _ => "the EnergyPlus run has ended".into(),
            }));
        }
        {
            let mut slot = self.shared.lock();
            slot.setpoints.heating_c.copy_from_slice(&setpoints.heating_c);
            slot.setpoints.cooling_c.copy_from_slice(&setpoints.cooling_c);
            slot.command = Command::Step { fallback };
        }
        self.shared.to_engine.notify();
        self.wait_for_observation(self.steps + 1)?;
        self.steps += 1;
        if self.steps == self.info.episode_steps {
            // EnergyPlus only finishes its files now: this thread may start another episode.
            self.creator = None;
        }
        Ok(&self.observation)
    }

    fn steps_taken(&self) -> u64 {
        self.steps
    }
}
