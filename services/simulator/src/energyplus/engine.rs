//! The EnergyPlus thread: one `energyplus()` run per episode, driven step by step from callbacks.
//!
//! Per 15-minute step `k` of the run period (after sizing and warm-up):
//! - `callbackBeginZoneTimeStepAfterInitHeatBalance`: wait for the controller's setpoints for step
//!   `k` and write them to the `Zone Temperature Control` actuators (they act in this same step);
//! - `callbackEndOfSystemTimeStepAfterHVACReporting` (once per HVAC sub-step): sum the zone
//!   energies and time-weight the zone air temperature and humidity, which are HVAC-level values
//!   (reading them once at the end of the zone step would keep only the last sub-step);
//! - `callbackEndOfZoneTimeStepAfterZoneReporting`: assemble observation `k + 1` and hand it over.
//!
//! Callbacks carry no user pointer, so the run's context lives in a thread-local pointer set for
//! the duration of the `energyplus()` call. No panic crosses the C boundary: every callback body
//! runs under `catch_unwind`, and any failure is stored, reported and ends the run with
//! `stopSimulation`.

use std::cell::Cell;
use std::ffi::{CStr, CString, c_char, c_int};
use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use mb2c_msgs::{Environment, Observation, Setpoints};

use super::api::{self, Api, State};
use super::calendar::Calendar;
use super::handoff::Signal;
use super::input::{HVAC_ELECTRICITY_METER, PeopleObject};
use super::output;

/// What the controller asks of the engine for the coming step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Command {
    None,
    /// Apply `Slot::setpoints` for one step.
    Step {
        fallback: bool,
    },
    /// End the run now (`stopSimulation`).
    Stop,
}

/// How the engine thread ended.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum RunEnd {
    /// Every step of the episode ran and EnergyPlus finished normally.
    Completed,
    /// Stopped on request before the end.
    Stopped {
        steps: u64,
    },
    Failed(String),
}

/// The exchange area, guarded by a mutex that is never contended (the two sides alternate; the
/// signals say whose turn it is).
pub(crate) struct Slot {
    /// Engine → controller: the newest observation, swapped (not copied) in and out.
    pub observation: Observation,
    pub observation_step: Option<u64>,
    /// Controller → engine.
    pub setpoints: Setpoints,
    pub command: Command,
    /// Set once, when the engine thread is about to exit.
    pub end: Option<RunEnd>,
}

pub(crate) struct Shared {
    pub to_engine: Signal,
    pub to_controller: Signal,
    pub slot: Mutex<Slot>,
}

impl Shared {
    pub(crate) fn lock(&self) -> std::sync::MutexGuard<'_, Slot> {
        self.slot.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Setpoints during EnergyPlus's warm-up days (before step 0).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum WarmupSetpoints {
    /// Leave the building's own thermostat schedules in force.
    Building,
    /// Per zone: (heating, cooling) when occupied, and when not.
    Occupancy { occupied: (f64, f64), unoccupied: (f64, f64) },
}

/// Everything the engine thread needs for one run.
pub(crate) struct RunSpec {
    pub api: &'static Api,
    pub input_file: PathBuf,
    pub weather_file: PathBuf,
    pub output_dir: PathBuf,
    pub idd_file: PathBuf,
    pub zones: Vec<String>,
    pub people: Vec<PeopleObject>,
    pub calendar: Calendar,
    pub warmup: WarmupSetpoints,
    pub spin_iterations: u32,
    /// A blank observation of the right shape (run id set) for the engine's staging buffer.
    pub template: Observation,
}

const SITE_VARIABLES: [&str; 7] = [
    "Site Outdoor Air Drybulb Temperature",
    "Site Outdoor Air Relative Humidity",
    "Site Diffuse Solar Radiation Rate per Area",
    "Site Direct Solar Radiation Rate per Area",
    "Site Solar Altitude Angle",
    "Site Wind Speed",
    "Site Wind Direction",
];
const ZONE_VARIABLES: [&str; 7] = [
    "Zone Air Temperature",
    "Zone Air Relative Humidity",
    "Zone Air System Sensible Heating Energy",
    "Zone Air System Sensible Cooling Energy",
    "Zone People Occupant Count",
    "Zone Thermostat Heating Setpoint Temperature",
    "Zone Thermostat Cooling Setpoint Temperature",
];
const PMV_VARIABLE: &str = "Zone Thermal Comfort Fanger Model PMV";
const SCHEDULE_VARIABLE: &str = "Schedule Value";
const SETPOINT_ACTUATOR: &str = "Zone Temperature Control";
const JOULES_PER_KWH: f64 = 3.6e6;

#[derive(Debug, Clone, Copy)]
struct ZoneHandles {
    air_temperature: c_int,
    humidity: c_int,
    heating: c_int,
    cooling: c_int,
    /// `None` for a zone without People objects (EnergyPlus has no occupant count for it).
    occupants: Option<c_int>,
    heating_setpoint_variable: c_int,
    cooling_setpoint_variable: c_int,
    heating_actuator: c_int,
    cooling_actuator: c_int,
}

#[derive(Debug, Clone, Copy)]
struct PeopleHandles {
    pmv: c_int,
    schedule: c_int,
}

struct Handles {
    zones: Vec<ZoneHandles>,
    people: Vec<PeopleHandles>,
    site: [c_int; 7],
    hvac_electricity: c_int,
}

/// Sums over the HVAC sub-steps of one zone step.
#[derive(Debug, Clone, Copy, Default)]
struct ZoneSums {
    heating_j: f64,
    cooling_j: f64,
    temperature_hours: f64,
    humidity_hours: f64,
}

struct Engine {
    api: &'static Api,
    state: State,
    shared: Arc<Shared>,
    spec: RunSpec,
    handles: Option<Handles>,
    /// The run-period step about to begin or running.
    step: u64,
    /// Between the begin and the end callbacks of a run-period step.
    in_step: bool,
    sums: Vec<ZoneSums>,
    sum_hours: f64,
    staging: Observation,
    applied: Setpoints,
    fallback: bool,
    /// Per zone: occupied now, by the People schedules (for warm-up and step 0).
    scheduled_occupied: Vec<bool>,
    scheduled_occupants: Vec<f64>,
    engine_seen: u64,
    failure: Option<String>,
    stopping: bool,
}

thread_local! {
    /// The run this thread is executing (set only around the `energyplus()` call).
    static CURRENT: Cell<*mut Engine> = const { Cell::new(std::ptr::null_mut()) };
}

fn cstring(s: &str) -> CString {
    // Names come from the epJSON and our constants; an interior NUL cannot occur in either, but
    // a name with one would simply not be found.
    CString::new(s).unwrap_or_default()
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".into()
    }
}

/// Runs `body` on the current run, catching panics and turning errors into a stopped run.
fn with_engine(state: State, body: impl FnOnce(&mut Engine) -> Result<(), String>) {
    let engine = CURRENT.with(Cell::get);
    if engine.is_null() {
        return;
    }
    // SAFETY: `run` sets the pointer to its live, boxed Engine only for the duration of the
    // energyplus() call on this thread and does not touch the Engine meanwhile; EnergyPlus calls
    // back on this thread, never re-entrantly.
    let engine = unsafe { &mut *engine };
    if engine.state != state || engine.stopping {
        return;
    }
    match panic::catch_unwind(AssertUnwindSafe(|| body(&mut *engine))) {
        Ok(Ok(())) => {}
        Ok(Err(message)) => engine.fail(message),
        Err(payload) => engine.fail(format!("panic in an EnergyPlus callback: {}", panic_message(payload.as_ref()))),
    }
}

extern "C" fn on_begin_zone_timestep(state: State) {
    with_engine(state, Engine::begin_zone_timestep);
}
extern "C" fn on_end_system_timestep(state: State) {
    with_engine(state, Engine::end_system_timestep);
}
extern "C" fn on_end_zone_timestep(state: State) {
    with_engine(state, Engine::end_zone_timestep);
}
extern "C" fn on_message(message: *const c_char) {
    let _ = panic::catch_unwind(|| {
        if !message.is_null() {
            // SAFETY: EnergyPlus passes a NUL-terminated string valid for the call.
            let text = unsafe { CStr::from_ptr(message) }.to_string_lossy();
            tracing::trace!(target: "energyplus", "{}", text.trim_end());
        }
    });
}

impl Engine {
    fn fail(&mut self, message: String) {
        tracing::error!(step = self.step, "EnergyPlus run failed: {message}");
        if self.failure.is_none() {
            self.failure = Some(message);
        }
        self.in_step = false;
        if !self.stopping {
            self.stopping = true;
            // SAFETY: valid state; stopSimulation may be called from a callback.
            unsafe { (self.api.stop_simulation)(self.state) };
        }
    }

    fn variable(&self, handle: c_int) -> f64 {
        // SAFETY: the handle came from getVariableHandle on this state.
        unsafe { (self.api.get_variable_value)(self.state, handle) }
    }

    fn ready_for_run_period(&self) -> bool {
        // SAFETY: plain queries on a valid state.
        unsafe {
            (self.api.api_data_fully_ready)(self.state) != 0
                && (self.api.kind_of_sim)(self.state) == api::KIND_OF_SIM_RUN_PERIOD_WEATHER
        }
    }

    fn lookup_handles(&mut self) -> Result<(), String> {
        let (api, state) = (self.api, self.state);
        let variable = |name: &str, key: &str| -> Result<c_int, String> {
            let (n, k) = (cstring(name), cstring(key));
            // SAFETY: valid state and NUL-terminated strings.
            let h = unsafe { (api.get_variable_handle)(state, n.as_ptr(), k.as_ptr()) };
            if h < 0 {
                return Err(format!("EnergyPlus has no output variable \"{name}\" for key \"{key}\""));
            }
            Ok(h)
        };
        let actuator = |control: &str, zone: &str| -> Result<c_int, String> {
            let (c, t, k) = (cstring(SETPOINT_ACTUATOR), cstring(control), cstring(zone));
            // SAFETY: as above.
            let h = unsafe { (api.get_actuator_handle)(state, c.as_ptr(), t.as_ptr(), k.as_ptr()) };
            if h < 0 {
                return Err(format!(
                    "EnergyPlus has no actuator \"{SETPOINT_ACTUATOR}\" / \"{control}\" for zone \"{zone}\" (the zone needs a dual-setpoint thermostat)"
                ));
            }
            Ok(h)
        };
        let mut zones = Vec::with_capacity(self.spec.zones.len());
        for (index, zone) in self.spec.zones.iter().enumerate() {
            let has_people = self.spec.people.iter().any(|p| p.zone == index);
            zones.push(ZoneHandles {
                air_temperature: variable(ZONE_VARIABLES[0], zone)?,
                humidity: variable(ZONE_VARIABLES[1], zone)?,
                heating: variable(ZONE_VARIABLES[2], zone)?,
                cooling: variable(ZONE_VARIABLES[3], zone)?,
                occupants: if has_people { Some(variable(ZONE_VARIABLES[4], zone)?) } else { None },
                heating_setpoint_variable: variable(ZONE_VARIABLES[5], zone)?,
                cooling_setpoint_variable: variable(ZONE_VARIABLES[6], zone)?,
                heating_actuator: actuator("Heating Setpoint", zone)?,
                cooling_actuator: actuator("Cooling Setpoint", zone)?,
            });
        }
        let mut people = Vec::with_capacity(self.spec.people.len());
        for p in &self.spec.people {
            people.push(PeopleHandles {
                pmv: variable(PMV_VARIABLE, &p.name)?,
                schedule: variable(SCHEDULE_VARIABLE, &p.schedule_name)?,
            });
        }
        let mut site = [0; 7];
        for (h, name) in site.iter_mut().zip(SITE_VARIABLES) {
            *h = variable(name, "Environment")?;
        }
        let meter = cstring(HVAC_ELECTRICITY_METER);
        // SAFETY: as above.
        let hvac_electricity = unsafe { (api.get_meter_handle)(state, meter.as_ptr()) };
        if hvac_electricity < 0 {
            return Err(format!("EnergyPlus has no meter \"{HVAC_ELECTRICITY_METER}\""));
        }
        self.handles = Some(Handles { zones, people, site, hvac_electricity });
        Ok(())
    }

    /// Occupancy now from the People schedules (current already at the start of the zone step,
    /// unlike the zone occupant counts, which still hold the previous step there).
    fn read_scheduled_occupancy(&mut self) {
        let Some(h) = &self.handles else { return };
        self.scheduled_occupants.iter_mut().for_each(|o| *o = 0.0);
        for (p, ph) in self.spec.people.iter().zip(&h.people) {
            // SAFETY: handle from this state.
            let fraction = unsafe { (self.api.get_variable_value)(self.state, ph.schedule) };
            self.scheduled_occupants[p.zone] += p.design_count * fraction;
        }
        for (flag, &n) in self.scheduled_occupied.iter_mut().zip(&self.scheduled_occupants) {
            *flag = n > 0.0;
        }
    }

    fn apply_setpoints(&self) {
        let Some(h) = &self.handles else { return };
        for (zh, (&heat, &cool)) in h.zones.iter().zip(self.applied.heating_c.iter().zip(&self.applied.cooling_c)) {
            // SAFETY: actuator handles from this state.
            unsafe {
                (self.api.set_actuator_value)(self.state, zh.heating_actuator, heat);
                (self.api.set_actuator_value)(self.state, zh.cooling_actuator, cool);
            }
        }
    }

    fn begin_zone_timestep(&mut self) -> Result<(), String> {
        if !self.ready_for_run_period() {
            return Ok(());
        }
        if self.handles.is_none() {
            // SAFETY: plain query.
            let per_hour = unsafe { (self.api.num_timesteps_in_hour)(self.state) };
            if i64::from(per_hour) != i64::from(self.spec.calendar.steps_per_hour()) {
                return Err(format!(
                    "EnergyPlus runs {per_hour} time steps per hour, the building file says {}",
                    self.spec.calendar.steps_per_hour()
                ));
            }
            self.lookup_handles()?;
        }
        // SAFETY: plain query.
        if unsafe { (self.api.warmup_flag)(self.state) } != 0 {
            return self.warmup_timestep();
        }
        let episode_steps = self.spec.calendar.episode_steps();
        if self.step >= episode_steps {
            return Err(format!("EnergyPlus began a step after the episode's {episode_steps} steps"));
        }
        self.check_clock()?;
        if self.step == 0 {
            self.publish_initial_observation();
        }
        let seen = self.shared.to_engine.wait_past(self.engine_seen, self.spec.spin_iterations);
        self.engine_seen = seen;
        let command = {
            let mut slot = self.shared.lock();
            let command = std::mem::replace(&mut slot.command, Command::None);
            if let Command::Step { .. } = command {
                self.applied.heating_c.copy_from_slice(&slot.setpoints.heating_c);
                self.applied.cooling_c.copy_from_slice(&slot.setpoints.cooling_c);
            }
            command
        };
        match command {
            Command::Step { fallback } => {
                self.fallback = fallback;
                self.apply_setpoints();
                self.sums.iter_mut().for_each(|s| *s = ZoneSums::default());
                self.sum_hours = 0.0;
                self.in_step = true;
                Ok(())
            }
            Command::Stop => {
                self.stopping = true;
                // SAFETY: valid state; allowed from a callback.
                unsafe { (self.api.stop_simulation)(self.state) };
                Ok(())
            }
            Command::None => Err("internal error: the engine was woken without a command".into()),
        }
    }

    fn warmup_timestep(&mut self) -> Result<(), String> {
        if let WarmupSetpoints::Occupancy { occupied, unoccupied } = self.spec.warmup {
            self.read_scheduled_occupancy();
            for (zone, &occ) in self.scheduled_occupied.iter().enumerate() {
                let (h, c) = if occ { occupied } else { unoccupied };
                self.applied.heating_c[zone] = h;
                self.applied.cooling_c[zone] = c;
            }
            self.apply_setpoints();
        }
        Ok(())
    }

    /// EnergyPlus's clock must be where the step index says (this ties the forecast to the run).
    fn check_clock(&self) -> Result<(), String> {
        let expected = self.spec.calendar.step_time(self.step);
        let (api, s) = (self.api, self.state);
        // SAFETY: plain queries.
        let (month, day, hour, timestep) =
            unsafe { ((api.month)(s), (api.day_of_month)(s), (api.hour)(s), (api.zone_timestep_num)(s)) };
        let got = (month as i64, day as i64, hour as i64, timestep as i64);
        let want = (
            i64::from(expected.day.month),
            i64::from(expected.day.day),
            i64::from(expected.hour),
            i64::from(expected.timestep),
        );
        if got != want {
            return Err(format!(
                "EnergyPlus's clock is at month {month}, day {day}, hour {hour}, time step {timestep} where step {} of the episode \
                 should be {}-{:02}-{:02} hour {} time step {} (does the weather file or the building shift the calendar?)",
                self.step, expected.day.year, expected.day.month, expected.day.day, expected.hour, expected.timestep
            ));
        }
        Ok(())
    }

    fn read_environment(&self) -> Environment {
        let site = self.handles.as_ref().map(|h| h.site).unwrap_or([0; 7]);
        let v = |i: usize| self.variable(site[i]);
        Environment {
            outdoor_temperature_c: v(0),
            outdoor_relative_humidity_pct: v(1),
            diffuse_solar_w_m2: v(2),
            direct_solar_w_m2: v(3),
            solar_altitude_deg: v(4),
            wind_speed_m_s: v(5),
            wind_direction_deg: v(6),
        }
    }

    /// Per zone, the occupant-weighted Fanger PMV of its People objects, 0 when nobody is there.
    fn write_pmv(&mut self, occupied: &[bool]) {
        let Some(h) = &self.handles else { return };
        for (zone, state) in self.staging.zones.iter_mut().enumerate() {
            state.pmv = 0.0;
            if !occupied[zone] {
                continue;
            }
            let (mut weighted, mut weight, mut only, mut count) = (0.0, 0.0, 0.0, 0);
            for (p, ph) in self.spec.people.iter().zip(&h.people).filter(|(p, _)| p.zone == zone) {
                // SAFETY: handles from this state.
                let (pmv, fraction) = unsafe {
                    (
                        (self.api.get_variable_value)(self.state, ph.pmv),
                        (self.api.get_variable_value)(self.state, ph.schedule),
                    )
                };
                let w = p.design_count * fraction;
                weighted += w * pmv;
                weight += w;
                only = pmv;
                count += 1;
            }
            // One People object (the usual case): its PMV exactly, without the weighting's rounding.
            state.pmv = if count == 1 {
                only
            } else if weight > 0.0 {
                weighted / weight
            } else {
                0.0
            };
        }
    }

    fn publish_initial_observation(&mut self) {
        self.read_scheduled_occupancy();
        let Some(h) = &self.handles else { return };
        for (zone, zh) in h.zones.iter().enumerate() {
            let z = &mut self.staging.zones[zone];
            // SAFETY: handles from this state.
            unsafe {
                z.air_temperature_c = (self.api.get_variable_value)(self.state, zh.air_temperature);
                z.relative_humidity_pct = (self.api.get_variable_value)(self.state, zh.humidity);
                self.applied.heating_c[zone] = (self.api.get_variable_value)(self.state, zh.heating_setpoint_variable);
                self.applied.cooling_c[zone] = (self.api.get_variable_value)(self.state, zh.cooling_setpoint_variable);
            }
            z.heating_kwh = 0.0;
            z.cooling_kwh = 0.0;
        }
        let occupied = std::mem::take(&mut self.scheduled_occupied);
        self.write_pmv(&occupied);
        self.scheduled_occupied = occupied;
        self.staging.environment.environment = self.read_environment();
        self.staging.environment.occupied.copy_from_slice(&self.scheduled_occupied);
        self.staging.occupants.copy_from_slice(&self.scheduled_occupants);
        self.staging.hvac_electricity_kwh = 0.0;
        self.staging.applied.heating_c.copy_from_slice(&self.applied.heating_c);
        self.staging.applied.cooling_c.copy_from_slice(&self.applied.cooling_c);
        self.staging.fallback = false;
        self.staging.stamp.step = 0;
        self.staging.stamp.sim_time_s = self.spec.calendar.sim_time_s(0);
        self.publish(0);
    }

    fn publish(&mut self, step: u64) {
        {
            let mut slot = self.shared.lock();
            std::mem::swap(&mut slot.observation, &mut self.staging);
            slot.observation_step = Some(step);
        }
        self.shared.to_controller.notify();
    }

    fn end_system_timestep(&mut self) -> Result<(), String> {
        if !self.in_step {
            return Ok(());
        }
        let Some(h) = &self.handles else { return Ok(()) };
        // SAFETY: plain query.
        let hours = unsafe { (self.api.system_timestep)(self.state) };
        for (sum, zh) in self.sums.iter_mut().zip(&h.zones) {
            // SAFETY: handles from this state.
            unsafe {
                sum.heating_j += (self.api.get_variable_value)(self.state, zh.heating);
                sum.cooling_j += (self.api.get_variable_value)(self.state, zh.cooling);
                sum.temperature_hours += hours * (self.api.get_variable_value)(self.state, zh.air_temperature);
                sum.humidity_hours += hours * (self.api.get_variable_value)(self.state, zh.humidity);
            }
        }
        self.sum_hours += hours;
        Ok(())
    }

    fn end_zone_timestep(&mut self) -> Result<(), String> {
        if !self.in_step {
            return Ok(());
        }
        self.in_step = false;
        let step_hours = 1.0 / f64::from(self.spec.calendar.steps_per_hour());
        if (self.sum_hours - step_hours).abs() > 1e-6 {
            return Err(format!(
                "the HVAC sub-steps of step {} cover {} h instead of {step_hours} h",
                self.step, self.sum_hours
            ));
        }
        let Some(h) = &self.handles else { return Err("internal error: no handles at the end of a step".into()) };
        let (api, state) = (self.api, self.state);
        for (zone, (zh, sum)) in h.zones.iter().zip(&self.sums).enumerate() {
            // SAFETY: handles from this state.
            let occupants = zh.occupants.map_or(0.0, |h| unsafe { (api.get_variable_value)(state, h) });
            self.staging.occupants[zone] = occupants;
            self.staging.environment.occupied[zone] = occupants > 0.0;
            let z = &mut self.staging.zones[zone];
            z.air_temperature_c = sum.temperature_hours / self.sum_hours;
            z.relative_humidity_pct = sum.humidity_hours / self.sum_hours;
            z.heating_kwh = sum.heating_j / JOULES_PER_KWH;
            z.cooling_kwh = sum.cooling_j / JOULES_PER_KWH;
        }
        // SAFETY: meter handle from this state. At the end of the zone step it holds the whole
        // step's total (summing it per HVAC sub-step would overcount).
        self.staging.hvac_electricity_kwh =
            unsafe { (api.get_meter_value)(state, h.hvac_electricity) } / JOULES_PER_KWH;
        let flags = std::mem::take(&mut self.staging.environment.occupied);
        self.write_pmv(&flags);
        self.staging.environment.occupied = flags;
        self.staging.environment.environment = self.read_environment();
        self.staging.applied.heating_c.copy_from_slice(&self.applied.heating_c);
        self.staging.applied.cooling_c.copy_from_slice(&self.applied.cooling_c);
        self.staging.fallback = self.fallback;
        // SAFETY: plain query.
        if unsafe { (api.api_error_flag)(state) } != 0 {
            // SAFETY: plain call.
            unsafe { (api.reset_error_flag)(state) };
            return Err(format!("the EnergyPlus API reported an error while reading step {}", self.step));
        }
        self.step += 1;
        self.staging.stamp.step = self.step;
        self.staging.stamp.sim_time_s = self.spec.calendar.sim_time_s(self.step);
        self.publish(self.step);
        Ok(())
    }
}

/// The body of the EnergyPlus thread: one run, start to end, then report how it ended.
pub(crate) fn run(spec: RunSpec, shared: Arc<Shared>) {
    let end = run_inner(spec, &shared);
    shared.lock().end = Some(end);
    shared.to_controller.notify();
}

/// One EnergyPlus run at a time per process. EnergyPlus 25.2 keeps some state outside its
/// `EnergyPlusState`: runs on several threads of one process at once gave slightly different
/// results (zone heating energies off by up to 0.4 % at single steps, varying from try to try),
/// while runs one after another, or in separate processes, are bit-identical.
static RUN_LOCK: Mutex<()> = Mutex::new(());

fn run_inner(spec: RunSpec, shared: &Arc<Shared>) -> RunEnd {
    let api = spec.api;
    let _one_at_a_time = match RUN_LOCK.try_lock() {
        Ok(guard) => guard,
        Err(_) => {
            tracing::info!("waiting for the EnergyPlus run already going on in this process to end");
            RUN_LOCK.lock().unwrap_or_else(|p| p.into_inner())
        }
    };
    // SAFETY: creates a fresh, independent EnergyPlus state.
    let state = unsafe { (api.state_new)() };
    if state.is_null() {
        return RunEnd::Failed("EnergyPlus could not create a state (stateNew returned null)".into());
    }
    let zones = spec.zones.len();
    let args: Vec<CString> = [
        "energyplus".to_string(),
        "-d".into(),
        spec.output_dir.display().to_string(),
        "-w".into(),
        spec.weather_file.display().to_string(),
        "-i".into(),
        spec.idd_file.display().to_string(),
        spec.input_file.display().to_string(),
    ]
    .iter()
    .map(|a| cstring(a))
    .collect();
    let argv: Vec<*const c_char> = args.iter().map(|a| a.as_ptr()).collect();
    // SAFETY: valid state; the strings outlive the calls (requestVariable copies them).
    unsafe {
        (api.set_console_output_state)(state, 0);
        (api.register_std_out_callback)(state, on_message);
        let request = |name: &str, key: &str| {
            let (n, k) = (cstring(name), cstring(key));
            (api.request_variable)(state, n.as_ptr(), k.as_ptr());
        };
        for zone in &spec.zones {
            for v in ZONE_VARIABLES {
                request(v, zone);
            }
        }
        for p in &spec.people {
            request(PMV_VARIABLE, &p.name);
            request(SCHEDULE_VARIABLE, &p.schedule_name);
        }
        for v in SITE_VARIABLES {
            request(v, "Environment");
        }
        (api.callback_begin_zone_timestep_after_init_heat_balance)(state, on_begin_zone_timestep);
        (api.callback_end_of_system_timestep_after_hvac_reporting)(state, on_end_system_timestep);
        (api.callback_end_of_zone_timestep_after_zone_reporting)(state, on_end_zone_timestep);
    }
    let output_dir = spec.output_dir.clone();
    let episode_steps = spec.calendar.episode_steps();
    let mut staging = spec.template.clone();
    staging.zones.resize(zones, Default::default());
    let mut engine = Box::new(Engine {
        api,
        state,
        shared: shared.clone(),
        handles: None,
        step: 0,
        in_step: false,
        sums: vec![ZoneSums::default(); zones],
        sum_hours: 0.0,
        staging,
        applied: Setpoints::uniform(zones, 0.0, 0.0),
        fallback: false,
        scheduled_occupied: vec![false; zones],
        scheduled_occupants: vec![0.0; zones],
        engine_seen: shared.to_engine.current(),
        failure: None,
        stopping: false,
        spec,
    });
    CURRENT.with(|c| c.set(&mut *engine));
    // SAFETY: valid state and argv; blocks until the run ends, calling back on this thread.
    let code = unsafe { (api.energyplus)(state, argv.len() as c_int, argv.as_ptr()) };
    CURRENT.with(|c| c.set(std::ptr::null_mut()));
    // SAFETY: the run is over; nothing refers to the state any more.
    unsafe { (api.state_delete)(state) };
    let err_file = output_dir.join("eplusout.err");
    let quoted = || {
        let lines = output::severe_and_fatal_lines(&err_file, 20);
        if lines.is_empty() { String::new() } else { format!(":\n  {}", lines.join("\n  ")) }
    };
    if let Some(failure) = engine.failure.take() {
        return RunEnd::Failed(format!("{failure} (output in {}){}", output_dir.display(), quoted()));
    }
    if code != 0 {
        return RunEnd::Failed(format!(
            "EnergyPlus ended with code {code} (invalid building or weather?); {} says{}",
            err_file.display(),
            quoted()
        ));
    }
    if engine.stopping {
        return RunEnd::Stopped { steps: engine.step };
    }
    if engine.step != episode_steps {
        return RunEnd::Failed(format!(
            "EnergyPlus ran {} steps of the run period where the episode has {episode_steps} (see {})",
            engine.step,
            err_file.display()
        ));
    }
    RunEnd::Completed
}
