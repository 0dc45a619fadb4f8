//! The embedded building model (pure Rust, no IPC, no clock): the 5-zone office of the epJSON as a
//! resistance–capacitance network with its VAV system, driven by EPW weather.
//!
//! - [`building`]: the epJSON read into a typed description (zones, surfaces, windows, shades,
//!   constructions, gains, infiltration, schedules, the air loop with its hard-sized values).
//! - [`constructions`]: layer resistances/capacities and glazing optics; [`geometry`]; [`schedules`].
//! - [`zone`]: the RC network and its sub-step integration; [`hvac`]: terminals, thermostat and the
//!   central system; [`moisture`]; [`solar_gains`]; [`occupancy`].
//! - [`EmbeddedSimulator`]: one episode, with the methods of the simulator service's `Backend`
//!   interface; [`from_scenario`] builds the one a scenario describes.
//! - [`reference`]: the rule-based reference figures of EnergyPlus the model is calibrated against.
//!
//! # A control step (15 min) of [`EmbeddedSimulator`]
//! 1. Weather at the step's midpoint (`Epw::sample`, EnergyPlus's interpolation), sun, solar gains,
//!    internal gains from the schedules and the occupancy of the step, infiltration.
//! 2. `substeps` sub-steps (default 4, 225 s): faces and stars eliminated, the conditioned zones'
//!    loads → supply-air setpoint → central system → each zone's terminal under its thermostat
//!    (implicit air node) → plenum (return air) → explicit mass nodes → humidity.
//! 3. The observation: step-mean air temperature and humidity (as EnergyPlus's zone means), PMV from
//!    them with the mean radiant temperature, energies summed over the sub-steps.
//!
//! The simulator is `Clone` (the static model is shared behind an `Arc`, the state is a few
//! vectors), and [`EmbeddedSimulator::snapshot`]/[`EmbeddedSimulator::restore`] save and restore the
//! full dynamic state without allocating, for planners that roll the true dynamics forward.

pub mod building;
pub mod calendar;
pub mod constructions;
pub mod epjson;
pub mod geometry;
pub mod hvac;
pub mod moisture;
pub mod occupancy;
mod period;
pub mod reference;
pub mod scenario;
pub mod schedules;
mod setup;
pub mod solar_gains;
mod step;
pub mod zone;

use std::sync::Arc;

use mb2c_comfort::psychrometrics as psy;
use mb2c_comfort::{ComfortError, PmvInputs, PmvResult, pmv_ppd};
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{BuildingInfo, Environment, EnvironmentStep, Forecast, Observation, SetpointBounds, Setpoints};
use mb2c_weather::{Epw, WeatherSample};

use building::Clothing;
pub use building::{Building, BuildingSource};
use calendar::{PeriodError, SimDay};
use epjson::BuildingError;
pub use hvac::CentralTotals;
use hvac::{AirSystem, TerminalResult};
pub use occupancy::LateStay;
pub use period::{Period, SimError};
pub use scenario::{ScenarioError, from_scenario};
use solar_gains::{SolarModel, SolarScratch};
use zone::{AirBalance, Network, Scratch, StepInputs, Thermal};

/// Whether the air system runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HvacMode {
    /// As the building file schedules it (always on in the 5-zone office).
    #[default]
    Normal,
    /// Fan, coils and terminals off: the building floats (the setpoints are still validated).
    Off,
}

/// How the building is brought to a realistic state before the episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WarmupMode {
    /// Repeat the episode's first day, as EnergyPlus's warm-up does.
    #[default]
    RepeatFirstDay,
    /// Simulate the calendar days before the episode.
    PrecedingDays,
}

/// Everything that defines an episode of the embedded building.
#[derive(Debug, Clone)]
pub struct EmbeddedConfig {
    pub building: BuildingSource,
    pub weather: Epw,
    pub period: Period,
    /// Seeds the irregular occupancy (and nothing else: the physics is deterministic).
    pub seed: u64,
    pub run_id: String,
    /// Seeded evenings of working late; `None` (default) for the schedule alone.
    pub late_stay: Option<LateStay>,
    pub bounds: SetpointBounds,
    /// Warm-up days under the rule-based policy before step 0 (EnergyPlus ran 6 for this building).
    pub warmup_days: u32,
    pub warmup: WarmupMode,
    pub warmup_policy: RuleBased,
    pub hvac: HvacMode,
    pub step_seconds: u32,
    /// Sub-steps per control step (default 4, 225 s: within the stability limit of the mass nodes,
    /// about 300 s for this building; monthly results move by < 0.2 % between 3 and 15 sub-steps).
    pub substeps: u32,
    /// Temperature of every node before the warm-up (°C).
    pub initial_temperature_c: f64,
}

impl EmbeddedConfig {
    /// The built-in building, the rule-based policy for warm-up, defaults everywhere else.
    pub fn new(weather: Epw, period: Period) -> Self {
        Self {
            building: BuildingSource::Builtin,
            weather,
            period,
            seed: 0,
            run_id: "embedded".into(),
            late_stay: None,
            bounds: SetpointBounds::default(),
            warmup_days: 6,
            warmup: WarmupMode::RepeatFirstDay,
            warmup_policy: RuleBased::default(),
            hvac: HvacMode::Normal,
            step_seconds: 900,
            substeps: 4,
            initial_temperature_c: 21.0,
        }
    }
}

/// Why an embedded simulator could not be built.
#[derive(Debug, thiserror::Error)]
pub enum EmbeddedError {
    #[error(transparent)]
    Building(#[from] BuildingError),
    #[error("invalid period: {0}")]
    Period(#[from] PeriodError),
    #[error("invalid configuration: {0}")]
    Config(String),
}

/// Where a control step's heat went (J), for checking that the energy balance closes. Inputs are
/// positive into the building (zone air of every zone, plenum included, and all construction mass).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyBalance {
    /// Supply air enthalpy in minus return air out (sensible).
    pub hvac_j: f64,
    /// Sensible internal gains (people, lights, equipment).
    pub internal_j: f64,
    /// Solar absorbed (outer surfaces, glazing, inside surfaces).
    pub solar_j: f64,
    /// Infiltration (outdoor air replacing zone air).
    pub infiltration_j: f64,
    /// To the outdoor air through exterior films and windows (a loss when positive).
    pub envelope_loss_j: f64,
    pub ground_loss_j: f64,
    /// Increase of stored sensible heat.
    pub stored_j: f64,
}

impl EnergyBalance {
    pub fn inputs(&self) -> f64 {
        self.hvac_j + self.internal_j + self.solar_j + self.infiltration_j
    }
    pub fn residual(&self) -> f64 {
        self.inputs() - self.envelope_loss_j - self.ground_loss_j - self.stored_j
    }
    /// Residual relative to the largest flow term.
    pub fn relative_residual(&self) -> f64 {
        let scale = [
            self.hvac_j,
            self.internal_j,
            self.solar_j,
            self.infiltration_j,
            self.envelope_loss_j,
            self.ground_loss_j,
            self.stored_j,
        ]
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
        if scale > 0.0 { self.residual().abs() / scale } else { 0.0 }
    }
}

/// Per-zone comfort of the last step, unmasked (see [`EmbeddedSimulator::comfort`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ZoneComfort {
    pub pmv: f64,
    pub ppd: f64,
    pub mean_radiant_c: f64,
    pub clothing_clo: f64,
}

/// The static part of the model, shared by clones.
#[derive(Debug)]
struct Model {
    building: Building,
    net: Network,
    air: AirSystem,
    solar: SolarModel,
    weather: Epw,
    days: Vec<SimDay>,
    warmup_days: Vec<SimDay>,
    /// Late-stay window per (episode day, conditioned zone).
    late: Vec<Option<(f64, f64)>>,
    late_stay: Option<LateStay>,
    info: BuildingInfo,
    bounds: SetpointBounds,
    hvac: HvacMode,
    step_s: f64,
    steps_per_day: usize,
    substeps: usize,
    /// Per zone (all zones): ρ·c_p·V (J/K) and dry-air mass (kg).
    air_capacity: Vec<f64>,
    air_mass: Vec<f64>,
    /// Per zone: People, Lights, ElectricEquipment, infiltration object indices.
    zone_people: Vec<Vec<usize>>,
    zone_lights: Vec<Vec<usize>>,
    zone_equipment: Vec<Vec<usize>>,
    zone_infiltration: Vec<Vec<usize>>,
    /// Per face: its share of its zone's long-wave radiant gains (A·ε / Σ A·ε).
    long_wave_share: Vec<f64>,
    /// Local wind factor at each zone's centroid height (infiltration) and each exterior (films).
    zone_wind_factor: Vec<f64>,
    exterior_wind_factor: Vec<f64>,
    /// Per conditioned zone: whether a massless partition from another conditioned zone feeds it.
    refresh_after_primary: Vec<bool>,
    conditioned: Vec<usize>,
    plenum: Option<usize>,
}

/// The dynamic state: everything `snapshot`/`restore` carry.
#[derive(Debug, Clone, PartialEq)]
struct State {
    th: Thermal,
    /// Humidity ratio per zone.
    w: Vec<f64>,
    /// Control steps taken in the episode.
    step: u64,
    /// Last sub-step's terminal flows (kg/s) per conditioned zone, total flow and outdoor fraction.
    flows: Vec<f64>,
    total_flow: f64,
    outdoor_fraction: f64,
    /// Last sub-step's mixed air (°C, kg/kg): the DX coil's inlet for the next step's capacities.
    mixed_c: f64,
    mixed_w: f64,
    /// Clothing of the current day (clo) and which day it was computed for.
    clothing: f64,
    clothing_day: i64,
}

/// Per-step working buffers (reused; never reallocated after construction).
#[derive(Debug, Clone, PartialEq)]
struct Work {
    sc: Scratch,
    inp: StepInputs,
    solar: SolarScratch,
    flux: Vec<f64>,
    balances: Vec<AirBalance>,
    loads: Vec<f64>,
    temps: Vec<f64>,
    occupants: Vec<f64>,
    occupied: Vec<bool>,
    latent: Vec<f64>,
    results: Vec<TerminalResult>,
    /// Per terminal this step: outdoor-air requirement schedule value and reheat capacity available.
    oa_schedule: Vec<f64>,
    reheat_capacity: Vec<f64>,
    heating_j: Vec<f64>,
    cooling_j: Vec<f64>,
    t_sum: Vec<f64>,
    w_sum: Vec<f64>,
    totals: CentralTotals,
    balance: EnergyBalance,
    /// Heat conducted from each face into what lies behind it over the last step (J).
    face_flux_j: Vec<f64>,
    /// PMV inputs of each zone at the last step (PMV itself is only computed for occupied zones
    /// there; [`EmbeddedSimulator::comfort`] computes the rest on demand).
    pmv_inputs: Vec<PmvInputs>,
    mean_radiant: Vec<f64>,
    /// The first occupied zone of the last step whose conditions the comfort model rejected.
    comfort_rejected: Option<(usize, ComfortError)>,
    /// The weather of the last step (its midpoint).
    sample: Option<WeatherSample>,
    setpoints: Setpoints,
    env: EnvironmentStep,
}

/// The embedded building for one episode.
#[derive(Debug, Clone)]
pub struct EmbeddedSimulator {
    model: Arc<Model>,
    state: State,
    work: Work,
    obs: Observation,
}

/// A saved dynamic state ([`EmbeddedSimulator::snapshot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    state: State,
    obs: Observation,
}

impl EmbeddedSimulator {
    pub fn new(config: EmbeddedConfig) -> Result<Self, EmbeddedError> {
        let building = Building::load(&config.building)?;
        Self::with_building(building, config)
    }

    /// As [`EmbeddedSimulator::new`] with an already-read building (`config.building` is ignored).
    pub fn with_building(building: Building, config: EmbeddedConfig) -> Result<Self, EmbeddedError> {
        setup::check_config(&config)?;
        let (t0, run_id) = (config.initial_temperature_c, config.run_id.clone());
        let model = Model::new(building, config)?;
        let state = State::initial(&model, t0);
        let work = Work::new(&model, t0);
        let obs = setup::initial_observation(run_id, model.conditioned.len());
        let mut sim = Self { model: Arc::new(model), state, work, obs };
        sim.warm_up();
        Ok(sim)
    }

    fn warm_up(&mut self) {
        let model = Arc::clone(&self.model);
        let policy = RuleBased::default();
        for day in &model.warmup_days {
            for k in 0..model.steps_per_day {
                self.occupancy_into(day, None, k);
                let occupied = std::mem::take(&mut self.work.occupied);
                let mut sp = std::mem::take(&mut self.work.setpoints);
                policy.decide(&occupied, &mut sp);
                self.work.occupied = occupied;
                self.advance(day, None, k, &sp.heating_c, &sp.cooling_c);
                self.work.setpoints = sp;
            }
        }
        // Step 0: the state after warm-up, the environment of the step about to start.
        let day0 = model.days[0];
        let mut env = std::mem::take(&mut self.work.env);
        self.environment_of(0, &mut env);
        self.obs.environment.environment = env.environment;
        self.obs.environment.occupied.copy_from_slice(&env.occupied);
        self.work.occupied.copy_from_slice(&env.occupied);
        self.work.env = env;
        self.write_observation_state(&day0, 0, true);
        for z in &mut self.obs.zones {
            z.heating_kwh = 0.0;
            z.cooling_kwh = 0.0;
        }
        self.obs.hvac_electricity_kwh = 0.0;
        self.obs.occupants.iter_mut().for_each(|o| *o = 0.0);
        self.obs.applied.heating_c.copy_from_slice(&self.work.setpoints.heating_c);
        self.obs.applied.cooling_c.copy_from_slice(&self.work.setpoints.cooling_c);
        self.obs.stamp.step = 0;
        self.obs.stamp.sim_time_s = self.sim_time_s(0);
    }

    /// The building description the model was built from.
    pub fn building(&self) -> &Building {
        &self.model.building
    }

    /// The RC network (for inspection and tests).
    pub fn network(&self) -> &Network {
        &self.model.net
    }

    /// Electricity of the air system over the last step by component (J), and the DX coil's load.
    pub fn hvac_breakdown(&self) -> CentralTotals {
        self.work.totals
    }

    /// Energy bookkeeping of the last step.
    pub fn last_energy_balance(&self) -> EnergyBalance {
        self.work.balance
    }

    /// Unmasked PMV, PPD, mean radiant temperature and clothing of each zone at the last step
    /// (computed here from the step's conditions; PMV is NaN where they fall outside what the
    /// comfort model accepts).
    pub fn comfort(&self) -> Vec<ZoneComfort> {
        self.work
            .pmv_inputs
            .iter()
            .zip(&self.work.mean_radiant)
            .map(|(inputs, &mrt)| {
                let (pmv, ppd) = pmv_ppd(inputs).map_or((f64::NAN, f64::NAN), |r| (r.pmv, r.ppd));
                ZoneComfort { pmv, ppd, mean_radiant_c: mrt, clothing_clo: inputs.clothing_clo }
            })
            .collect()
    }

    /// Solar transmitted through each zone's windows in the last step (W, beam + diffuse), in
    /// conditioned-zone order.
    pub fn transmitted_solar_w(&self) -> impl Iterator<Item = f64> + '_ {
        self.model.conditioned.iter().map(|&z| self.work.solar.transmitted[z])
    }

    /// Heat conducted from each inside face (in [`Network::faces`] order) into the construction
    /// behind it over the last step (J; negative: into the zone).
    pub fn face_heat_flows_j(&self) -> &[f64] {
        &self.work.face_flux_j
    }

    /// Air temperature of every zone of the network (plenum included), °C, at the end of the last step.
    pub fn zone_air_temperatures(&self) -> &[f64] {
        &self.state.th.air
    }

    /// Every temperature of the network at the end of the last step (air, star, faces, mass nodes;
    /// see [`Network`] for the layout): the state behind the observation, for analyses such as
    /// how much of a learned model's error is the construction it cannot see.
    pub fn thermal_state(&self) -> &zone::Thermal {
        &self.state.th
    }

    /// Saves the full dynamic state.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot { state: self.state.clone(), obs: self.obs.clone() }
    }

    /// Restores a state saved by [`EmbeddedSimulator::snapshot`] of this simulator or a clone of it
    /// (reusing this simulator's buffers: no allocation). A snapshot of another building is refused.
    pub fn restore(&mut self, s: &Snapshot) -> Result<(), SimError> {
        if !same_shape(&s.state, &s.obs, &self.state, &self.obs) {
            return Err(SimError::Backend("the snapshot was taken from a simulator of another building".into()));
        }
        copy_state(&mut self.state, &s.state);
        copy_observation(&mut self.obs, &s.obs);
        Ok(())
    }

    /// Saves the full dynamic state into `out`, a snapshot of this simulator or a clone of it,
    /// reusing its buffers (no allocation; [`EmbeddedSimulator::snapshot`] allocates a new one).
    pub fn snapshot_into(&self, out: &mut Snapshot) -> Result<(), SimError> {
        if !same_shape(&out.state, &out.obs, &self.state, &self.obs) {
            return Err(SimError::Backend("the snapshot was taken from a simulator of another building".into()));
        }
        copy_state(&mut out.state, &self.state);
        copy_observation(&mut out.obs, &self.obs);
        Ok(())
    }

    fn sim_time_s(&self, step: u64) -> u64 {
        let m = &self.model;
        let spd = m.steps_per_day as u64;
        let (d, k) = ((step / spd) as usize, step % spd);
        let day = if d < m.days.len() { m.days[d] } else { m.days[m.days.len() - 1].next(m.info.start_year) };
        let day_offset = (day.days_since_year_start.max(0)) as u64;
        day_offset * 86_400 + k * m.step_s as u64
    }

    /// Occupancy of step `k` of `day` into `work.occupants` / `work.occupied`.
    fn occupancy_into(&mut self, day: &SimDay, day_index: Option<usize>, k: usize) {
        let m = &self.model;
        let minute = (k as f64 + 0.5) * m.step_s / 60.0;
        let nc = m.conditioned.len();
        for (ci, &z) in m.conditioned.iter().enumerate() {
            let window = day_index.and_then(|d| m.late.get(d * nc + ci).copied().flatten());
            let n = occupancy::occupants(&m.building, &m.zone_people[z], day, minute, window, m.late_stay.as_ref());
            self.work.occupants[ci] = n;
            self.work.occupied[ci] = n > 0.0;
        }
    }

    /// Environment and occupancy of episode step `step` (allocation-free once `out` has its size).
    fn environment_of(&self, step: u64, out: &mut EnvironmentStep) {
        let m = &self.model;
        let spd = m.steps_per_day as u64;
        let (d, k) = ((step / spd) as usize, (step % spd) as usize);
        let d = d.min(m.days.len() - 1);
        let day = &m.days[d];
        let sample = m.weather.sample(hour_of_year(day, (k as f64 + 0.5) * m.step_s));
        out.environment = environment(&sample);
        let minute = (k as f64 + 0.5) * m.step_s / 60.0;
        let nc = m.conditioned.len();
        out.occupied.resize(nc, false);
        for (ci, &z) in m.conditioned.iter().enumerate() {
            let window = m.late.get(d * nc + ci).copied().flatten();
            out.occupied[ci] =
                occupancy::occupants(&m.building, &m.zone_people[z], day, minute, window, m.late_stay.as_ref()) > 0.0;
        }
    }

    /// Writes the zone states (means of the step, PMV) into the observation.
    fn write_observation_state(&mut self, day: &SimDay, k: usize, initial: bool) {
        let model = Arc::clone(&self.model);
        let m = &*model;
        let b = &m.building;
        let minute = (k as f64 + 0.5) * m.step_s / 60.0;
        let p = match (initial, self.work.sample) {
            (false, Some(s)) => s.pressure_pa,
            _ => m.weather.sample(hour_of_year(day, (k as f64 + 0.5) * m.step_s)).pressure_pa,
        };
        let n = m.substeps as f64;
        for (ci, &z) in m.conditioned.iter().enumerate() {
            let (t, w) = if initial {
                (self.state.th.air[z], self.state.w[z])
            } else {
                (self.work.t_sum[z] / n, self.work.w_sum[z] / n)
            };
            let rh = psy::relative_humidity_from_humidity_ratio(t, w, p).clamp(0.0, 100.0);
            let mrt = m.net.mean_radiant(z, &self.state.th);
            let (mut met, mut air_speed, mut work_met, mut clo) = (1.0, 0.1, 0.0, self.state.clothing);
            if let Some(&pi) = m.zone_people[z].first() {
                let pe = &b.people[pi];
                // EnergyPlus's Fanger model takes W/person over a DuBois body surface area of 1.8 m².
                met = b.schedules.value(pe.activity, day, minute) / BODY_SURFACE_AREA_M2 / 58.15;
                air_speed = pe.air_velocity.map_or(0.1, |s| b.schedules.value(s, day, minute));
                work_met = pe.work_efficiency.map_or(0.0, |s| b.schedules.value(s, day, minute)) * met;
                if let Clothing::Schedule(s) = pe.clothing {
                    clo = b.schedules.value(s, day, minute);
                }
            }
            let inputs = PmvInputs {
                air_temperature_c: t,
                mean_radiant_temperature_c: mrt,
                air_speed_m_s: air_speed,
                relative_humidity_pct: rh,
                metabolic_rate_met: met,
                clothing_clo: clo,
                external_work_met: work_met,
            };
            self.work.pmv_inputs[ci] = inputs;
            self.work.mean_radiant[ci] = mrt;
            // The observation masks PMV in empty zones, so it is only needed where people are.
            let pmv = if self.work.occupied[ci] {
                // Never 0 for a rejected PMV: 0 reads as perfect comfort. NaN marks it
                // undefined, and the step fails naming the zone and the reason.
                pmv_ppd(&inputs)
                    .unwrap_or_else(|e| {
                        self.work.comfort_rejected.get_or_insert((ci, e));
                        PmvResult {
                            pmv: f64::NAN,
                            ppd: f64::NAN,
                            clothing_surface_temperature_c: f64::NAN,
                            iterations: 0,
                        }
                    })
                    .pmv
            } else {
                0.0
            };
            let zs = &mut self.obs.zones[ci];
            zs.air_temperature_c = t;
            zs.relative_humidity_pct = rh;
            zs.pmv = pmv;
            zs.heating_kwh = self.work.heating_j[ci] / 3.6e6;
            zs.cooling_kwh = self.work.cooling_j[ci] / 3.6e6;
            self.obs.occupants[ci] = self.work.occupants[ci];
        }
    }
}

/// Body surface area EnergyPlus's Fanger routine divides the People activity level by (m², DuBois).
const BODY_SURFACE_AREA_M2: f64 = 1.8;

/// Hours since 1 January 00:00 of the (365-day) weather year at `seconds` into `day`.
fn hour_of_year(day: &SimDay, seconds: f64) -> f64 {
    f64::from(day.day_of_year - 1) * 24.0 + seconds / 3600.0
}

fn same_shape(a: &State, a_obs: &Observation, b: &State, b_obs: &Observation) -> bool {
    a.th.node.len() == b.th.node.len()
        && a.th.face.len() == b.th.face.len()
        && a.th.air.len() == b.th.air.len()
        && a_obs.zones.len() == b_obs.zones.len()
}

/// Copies a dynamic state into one of the same building, field by field: derived `clone_from`
/// would reallocate every vector.
fn copy_state(to: &mut State, from: &State) {
    to.th.air.clone_from_slice(&from.th.air);
    to.th.star.clone_from_slice(&from.th.star);
    to.th.face.clone_from_slice(&from.th.face);
    to.th.node.clone_from_slice(&from.th.node);
    to.w.clone_from_slice(&from.w);
    to.flows.clone_from_slice(&from.flows);
    to.step = from.step;
    to.total_flow = from.total_flow;
    to.outdoor_fraction = from.outdoor_fraction;
    to.mixed_c = from.mixed_c;
    to.mixed_w = from.mixed_w;
    to.clothing = from.clothing;
    to.clothing_day = from.clothing_day;
}

/// Copies an observation into one of the same building without reallocating.
fn copy_observation(to: &mut Observation, from: &Observation) {
    to.stamp.run_id.clone_from(&from.stamp.run_id);
    to.stamp.step = from.stamp.step;
    to.stamp.sim_time_s = from.stamp.sim_time_s;
    to.zones.clone_from_slice(&from.zones);
    to.environment.environment = from.environment.environment;
    to.environment.occupied.clone_from_slice(&from.environment.occupied);
    to.occupants.clone_from_slice(&from.occupants);
    to.hvac_electricity_kwh = from.hvac_electricity_kwh;
    to.applied.heating_c.clone_from_slice(&from.applied.heating_c);
    to.applied.cooling_c.clone_from_slice(&from.applied.cooling_c);
    to.fallback = from.fallback;
}

fn environment(w: &WeatherSample) -> Environment {
    Environment {
        outdoor_temperature_c: w.dry_bulb_c,
        outdoor_relative_humidity_pct: w.relative_humidity_pct,
        diffuse_solar_w_m2: w.diffuse_horizontal_w_m2.max(0.0),
        direct_solar_w_m2: w.direct_normal_w_m2.max(0.0),
        solar_altitude_deg: w.sun.altitude_deg,
        wind_speed_m_s: w.wind_speed_m_s,
        wind_direction_deg: w.wind_direction_deg,
    }
}

/// The simulator service's `Backend` interface, as inherent methods (the service implements its
/// trait with them; planners and trainers call them directly).
impl EmbeddedSimulator {
    /// Static description of the building, zones, bounds and episode length.
    pub fn info(&self) -> &BuildingInfo {
        &self.model.info
    }

    /// The observation of the current step (step 0 before any `step`).
    pub fn observation(&self) -> &Observation {
        &self.obs
    }

    /// Ground-truth environment for the next `horizon` steps, written into `out` (reused, so that
    /// the per-step path allocates nothing once warmed up). Shorter near the episode end.
    pub fn forecast_into(&self, horizon: usize, out: &mut Forecast) {
        out.stamp.run_id.clone_from(&self.obs.stamp.run_id);
        out.stamp.step = self.obs.stamp.step;
        out.stamp.sim_time_s = self.obs.stamp.sim_time_s;
        let total = self.model.info.episode_steps;
        let n = horizon.min(total.saturating_sub(self.state.step) as usize);
        out.steps.truncate(n);
        while out.steps.len() < n {
            out.steps.push(EnvironmentStep::default());
        }
        for (k, slot) in out.steps.iter_mut().enumerate() {
            self.environment_of(self.state.step + k as u64, slot);
        }
    }

    /// Applies `setpoints` for one control step and advances. Rejects invalid setpoints (bounds,
    /// deadband, zone count) with an error and leaves the state unchanged. `fallback` marks the
    /// step as driven by the rule-based fallback in the next observation.
    pub fn step(&mut self, setpoints: &Setpoints, fallback: bool) -> Result<&Observation, SimError> {
        let total = self.model.info.episode_steps;
        if self.state.step >= total {
            return Err(SimError::EpisodeOver { steps: self.state.step });
        }
        let zones = self.model.conditioned.len();
        self.model
            .bounds
            .validate(setpoints, zones)
            .map_err(|source| SimError::Setpoints { step: self.state.step, source })?;
        let spd = self.model.steps_per_day as u64;
        let d = (self.state.step / spd) as usize;
        let k = (self.state.step % spd) as usize;
        let day = self.model.days[d];
        self.advance(&day, Some(d), k, &setpoints.heating_c, &setpoints.cooling_c);
        self.write_observation_state(&day, k, false);
        let sample = match self.work.sample {
            Some(s) => s,
            None => self.model.weather.sample(hour_of_year(&day, (k as f64 + 0.5) * self.model.step_s)),
        };
        self.obs.environment.environment = environment(&sample);
        self.obs.environment.occupied.copy_from_slice(&self.work.occupied);
        self.obs.applied.heating_c.copy_from_slice(&setpoints.heating_c);
        self.obs.applied.cooling_c.copy_from_slice(&setpoints.cooling_c);
        self.obs.fallback = fallback;
        self.state.step += 1;
        self.obs.stamp.step = self.state.step;
        self.obs.stamp.sim_time_s = self.sim_time_s(self.state.step);
        if let Some((ci, reason)) = self.work.comfort_rejected.take() {
            let zone = self.model.info.zones[ci].name.clone();
            return Err(SimError::Comfort { step: self.state.step, zone, reason: reason.to_string() });
        }
        Ok(&self.obs)
    }

    /// Steps taken so far.
    pub fn steps_taken(&self) -> u64 {
        self.state.step
    }

    pub fn is_done(&self) -> bool {
        self.steps_taken() >= self.info().episode_steps
    }

    /// Convenience: an owned forecast.
    pub fn forecast(&self, horizon: usize) -> Forecast {
        let mut f = Forecast { stamp: self.observation().stamp.clone(), steps: Vec::new() };
        self.forecast_into(horizon, &mut f);
        f
    }
}
