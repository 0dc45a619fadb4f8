//! Message types and topic names shared by every mb2c process.
//!
//! Every message carries a [`Stamp`] (run id, step index, simulated time). Payloads travel on the
//! bus as bincode (see `mb2c-codec`), and are recorded to MCAP exactly as sent; the JSON Schema of
//! each type (from `schemars`) is written beside them so that a recording documents itself.
//!
//! Step convention (one control step = `BuildingInfo::step_seconds`, 15 minutes by default):
//! - `Observation` with step `t` is the building at time `t` (the end of step `t - 1`): zone
//!   states now, energies and environment *over the step just ended*, and the setpoints that were
//!   applied during it. Step 0 is the initial state, before any action.
//! - `Action` with step `t` holds the setpoints applied during `[t, t + 1)`.
//! - `Forecast` with step `t` holds the environment of steps `t, t + 1, …, t + H - 1`, so
//!   `forecast.steps[0]` is exactly what `Observation` `t + 1` will report as its environment.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize, de::DeserializeOwned};

pub mod layout;
pub mod rollout;
pub use layout::{CLOCK_VARIABLES, ENVIRONMENT_VARIABLES, Layout, ZONE_STATE_VARIABLES};
pub use rollout::{RolloutHeader, RolloutLayout, rollout_flags, rollout_status};

/// Identifies a message in a run: which run, which control step, which simulated instant.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize, JsonSchema)]
pub struct Stamp {
    /// The run's id (also the iceoryx2 domain prefix and the recording's name).
    pub run_id: String,
    /// Control step index within the episode (0 = initial state).
    pub step: u64,
    /// Simulated time, seconds since 1 January 00:00 (local standard time) of the episode's first year.
    pub sim_time_s: u64,
}

/// A message type with its topic. The topic name is also the iceoryx2 service name (under the run's
/// domain) and, with a leading '/', the MCAP channel topic.
pub trait Message: Serialize + DeserializeOwned + JsonSchema + Clone + Send + 'static {
    /// Topic name, e.g. `obs`.
    const TOPIC: &'static str;
    /// Stable type name written to service attributes and MCAP schema names.
    const TYPE_NAME: &'static str;
    /// Bumped on any change of the serialised layout (bincode is positional).
    const SCHEMA_VERSION: u16;
    /// The schema version before [`Self::SCHEMA_VERSION`] that recordings may still hold and this
    /// build still reads, as [`Self::Previous`] converted; `None` if there is none.
    const PREVIOUS_VERSION: Option<u16>;
    /// The layout of [`Self::PREVIOUS_VERSION`] (`Self` when there is none). Bincode is positional,
    /// so a field added at the end cannot default when an old payload is read as the new type.
    type Previous: DeserializeOwned + Into<Self>;
    fn stamp(&self) -> &Stamp;
}

macro_rules! message {
    (@impl $ty:ident, $topic:literal, $version:literal, $previous:ty, $previous_version:expr) => {
        impl Message for $ty {
            const TOPIC: &'static str = $topic;
            const TYPE_NAME: &'static str = concat!("mb2c_msgs::", stringify!($ty));
            const SCHEMA_VERSION: u16 = $version;
            const PREVIOUS_VERSION: Option<u16> = $previous_version;
            type Previous = $previous;
            fn stamp(&self) -> &Stamp {
                &self.stamp
            }
        }
    };
    ($ty:ident, $topic:literal, $version:literal) => {
        message!(@impl $ty, $topic, $version, $ty, None);
    };
    ($ty:ident, $topic:literal, $version:literal, reads $previous:ty as $previous_version:literal) => {
        message!(@impl $ty, $topic, $version, $previous, Some($previous_version));
    };
}

/// Static description of a zone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ZoneInfo {
    pub name: String,
    pub floor_area_m2: f64,
    pub volume_m3: f64,
    /// Design number of people (peak of the People object).
    pub design_occupants: f64,
}

/// Limits every controller must act within (the paper's campus policy limits by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SetpointBounds {
    pub heating_min_c: f64,
    pub heating_max_c: f64,
    pub cooling_min_c: f64,
    pub cooling_max_c: f64,
    /// Heating must stay at least this far below cooling.
    pub min_deadband_k: f64,
}

impl Default for SetpointBounds {
    /// Heating 65–72 °F, cooling 72–80 °F (the paper), 0.5 K minimum deadband.
    fn default() -> Self {
        Self { heating_min_c: 18.3, heating_max_c: 22.2, cooling_min_c: 22.2, cooling_max_c: 26.7, min_deadband_k: 0.5 }
    }
}

/// Why a set of setpoints was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetpointError {
    #[error("expected {expected} zones of setpoints, got {heating} heating and {cooling} cooling values")]
    ZoneCount { expected: usize, heating: usize, cooling: usize },
    #[error("zone {zone}: heating setpoint {value} °C is not a finite number in [{min}, {max}]")]
    HeatingOutOfBounds { zone: usize, value: f64, min: f64, max: f64 },
    #[error("zone {zone}: cooling setpoint {value} °C is not a finite number in [{min}, {max}]")]
    CoolingOutOfBounds { zone: usize, value: f64, min: f64, max: f64 },
    #[error(
        "zone {zone}: heating setpoint {heating} °C must be at least {deadband} K below cooling setpoint {cooling} °C"
    )]
    Deadband { zone: usize, heating: f64, cooling: f64, deadband: f64 },
}

impl SetpointBounds {
    /// Checks setpoints for `zones` zones; never adjusts them silently.
    pub fn validate(&self, setpoints: &Setpoints, zones: usize) -> Result<(), SetpointError> {
        if setpoints.heating_c.len() != zones || setpoints.cooling_c.len() != zones {
            return Err(SetpointError::ZoneCount {
                expected: zones,
                heating: setpoints.heating_c.len(),
                cooling: setpoints.cooling_c.len(),
            });
        }
        // A tiny tolerance so that values rounded through f32 (the planner's samples) still pass.
        const TOL: f64 = 1e-4;
        for (zone, (&h, &c)) in setpoints.heating_c.iter().zip(&setpoints.cooling_c).enumerate() {
            if !(h.is_finite() && h >= self.heating_min_c - TOL && h <= self.heating_max_c + TOL) {
                return Err(SetpointError::HeatingOutOfBounds {
                    zone,
                    value: h,
                    min: self.heating_min_c,
                    max: self.heating_max_c,
                });
            }
            if !(c.is_finite() && c >= self.cooling_min_c - TOL && c <= self.cooling_max_c + TOL) {
                return Err(SetpointError::CoolingOutOfBounds {
                    zone,
                    value: c,
                    min: self.cooling_min_c,
                    max: self.cooling_max_c,
                });
            }
            if h > c - self.min_deadband_k + TOL {
                return Err(SetpointError::Deadband { zone, heating: h, cooling: c, deadband: self.min_deadband_k });
            }
        }
        Ok(())
    }

    /// Projects one zone's (heating, cooling) pair into the feasible set: clamp to the bounds, then
    /// restore the deadband by moving both setpoints apart symmetrically (within bounds). Bounds
    /// come from messages, so a min above its max (or NaN) must not panic as `f64::clamp` does:
    /// the result is then meaningless, and `validate` rejects it.
    pub fn project(&self, heating: f64, cooling: f64) -> (f64, f64) {
        let mut h = heating.max(self.heating_min_c).min(self.heating_max_c);
        let mut c = cooling.max(self.cooling_min_c).min(self.cooling_max_c);
        let gap = c - h;
        if gap < self.min_deadband_k {
            let short = self.min_deadband_k - gap;
            h -= short / 2.0;
            c += short / 2.0;
            if h < self.heating_min_c {
                c += self.heating_min_c - h;
                h = self.heating_min_c;
            }
            if c > self.cooling_max_c {
                h -= c - self.cooling_max_c;
                c = self.cooling_max_c;
            }
        }
        (h, c)
    }
}

/// Heating and cooling setpoints, one of each per zone (°C).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Setpoints {
    pub heating_c: Vec<f64>,
    pub cooling_c: Vec<f64>,
}

impl Setpoints {
    pub fn uniform(zones: usize, heating_c: f64, cooling_c: f64) -> Self {
        Self { heating_c: vec![heating_c; zones], cooling_c: vec![cooling_c; zones] }
    }
    pub fn zones(&self) -> usize {
        self.heating_c.len()
    }
}

/// Once per run, first message of the simulator: what is being controlled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BuildingInfo {
    pub stamp: Stamp,
    /// Simulator backend: `embedded` or `energyplus`.
    pub backend: String,
    /// Building model name (file stem of the epJSON).
    pub building: String,
    /// Weather file location (EPW header city).
    pub weather: String,
    pub zones: Vec<ZoneInfo>,
    pub bounds: SetpointBounds,
    pub step_seconds: u32,
    /// Number of control steps in the episode.
    pub episode_steps: u64,
    /// Calendar year, month and day of step 0.
    pub start_year: i32,
    pub start_month: u32,
    pub start_day: u32,
}
message!(BuildingInfo, "building", 1);

impl BuildingInfo {
    /// Control steps per simulated day (at least 1).
    pub fn steps_per_day(&self) -> u64 {
        (86_400 / u64::from(self.step_seconds.max(1))).max(1)
    }
}

/// Per-zone building state (the learned model's state variables).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct ZoneState {
    pub air_temperature_c: f64,
    pub relative_humidity_pct: f64,
    /// Fanger PMV; 0 when the zone is unoccupied (masked, as EnergyPlus computes it regardless).
    pub pmv: f64,
    /// Heating energy delivered to the zone over the step just ended (kWh, thermal).
    pub heating_kwh: f64,
    /// Cooling energy delivered to the zone over the step just ended (kWh, thermal).
    pub cooling_kwh: f64,
}

/// Environment (weather) over one step: the model's exogenous inputs, besides occupancy.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Environment {
    pub outdoor_temperature_c: f64,
    pub outdoor_relative_humidity_pct: f64,
    pub diffuse_solar_w_m2: f64,
    pub direct_solar_w_m2: f64,
    /// Solar altitude angle (degrees above the horizon; negative at night).
    pub solar_altitude_deg: f64,
    pub wind_speed_m_s: f64,
    pub wind_direction_deg: f64,
}

/// Environment and occupancy of one step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct EnvironmentStep {
    pub environment: Environment,
    /// Occupancy flag per zone.
    pub occupied: Vec<bool>,
}

/// The building at the start of step `stamp.step` (see the crate docs for the step convention).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Observation {
    pub stamp: Stamp,
    pub zones: Vec<ZoneState>,
    /// Environment and occupancy over the step just ended (for step 0: the step about to start).
    pub environment: EnvironmentStep,
    /// People present per zone over the step just ended.
    pub occupants: Vec<f64>,
    /// HVAC electricity over the step just ended (kWh): fans, DX compressor, reheat.
    pub hvac_electricity_kwh: f64,
    /// Setpoints that were in force during the step just ended.
    pub applied: Setpoints,
    /// True if no action arrived before the deadline and the rule-based fallback was applied.
    pub fallback: bool,
}
message!(Observation, "obs", 1);

/// Ground-truth environment for the next H steps, published with each observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Forecast {
    pub stamp: Stamp,
    /// `steps[k]` is the environment of step `stamp.step + k`. May be shorter than H near the episode end.
    pub steps: Vec<EnvironmentStep>,
}
message!(Forecast, "forecast", 1);

/// Setpoints chosen by a controller for step `stamp.step`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Action {
    pub stamp: Stamp,
    pub setpoints: Setpoints,
    /// Which controller chose them (`rule-based`, `mppi`, …).
    pub controller: String,
}
message!(Action, "action", 1);

/// KPIs of one zone (or of the whole building when aggregated) over a period.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct ZoneKpis {
    pub heating_kwh: f64,
    pub cooling_kwh: f64,
    /// Occupied zone-steps counted in the comfort statistics.
    pub occupied_steps: u64,
    pub pmv_mean: f64,
    /// Population standard deviation over occupied zone-steps.
    pub pmv_std: f64,
    /// Share of occupied zone-steps with |PMV| > the scenario's `reward.pmv_limit` (0.7 by default).
    pub violation_rate: f64,
    /// Σ over occupied steps of max(0, |PMV| − `reward.pmv_limit`) × step hours.
    pub pmv_hours: f64,
    /// Σ over occupied steps of the air temperature's distance outside the applied setpoint band × step hours (K·h).
    pub discomfort_degree_hours: f64,
    /// Mean air temperature over occupied steps (°C).
    pub mean_occupied_temperature_c: f64,
}

/// KPIs of an episode (or a day): per zone, whole building, and the paper's cumulative reward.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct EpisodeKpis {
    pub steps: u64,
    pub zones: Vec<ZoneKpis>,
    pub building: ZoneKpis,
    pub hvac_electricity_kwh: f64,
    /// Σ over steps of the paper's reward (normalised with the run's normaliser).
    pub reward: f64,
    /// Steps on which the simulator applied the rule-based fallback.
    pub fallback_steps: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum EpisodeEventKind {
    Start,
    End,
    /// The episode was cut short (a service failed or the run was interrupted).
    Aborted,
}

/// Episode markers; `End` carries the KPIs computed by the simulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EpisodeEvent {
    pub stamp: Stamp,
    pub kind: EpisodeEventKind,
    pub kpis: Option<EpisodeKpis>,
    pub reason: Option<String>,
}
message!(EpisodeEvent, "episode", 1);

/// Time spent on one decision (ms), split as the paper reports it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Latency {
    /// Waiting for / computing rollouts of the dynamics model.
    pub inference_ms: f64,
    /// Sampling, costing and weighting in the planner.
    pub selection_ms: f64,
    /// Bus overhead inside the inference time (request send to server receive, response send to client receive).
    pub bus_ms: f64,
    pub total_ms: f64,
}

/// What the planner decided and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Plan {
    pub stamp: Stamp,
    pub planner: String,
    /// The chosen sequence, `horizon` steps of setpoints.
    pub sequence: Vec<Setpoints>,
    pub iterations: u32,
    pub samples: u32,
    pub cost_min: f64,
    pub cost_mean: f64,
    pub cost_max: f64,
    /// (Σw)² / Σw² of the importance weights (MPPI); the elite count for CEM; 1 for RS.
    pub effective_sample_size: f64,
    pub model_version: u64,
    pub latency: Latency,
    /// Seed of the sampling noise for this step (recordings keep this instead of the samples).
    pub noise_seed: u64,
    /// Why the planner sent no action for this step (the simulator then applies the rule-based
    /// fallback and marks its observation): a planning error, a rollout that came too late, a
    /// non-finite plan, or a step it could not reach in time. `None` for an ordinary plan.
    pub fallback: Option<String>,
    /// How much the ensemble's members disagreed about the sampled trajectories, when the planner
    /// penalised it (`controller.disagreement_penalty` > 0); `None` otherwise, and in recordings
    /// of schema version 2.
    pub disagreement: Option<PlanDisagreement>,
}
message!(Plan, "plan", 3, reads PlanV2 as 2);

/// The members' disagreement along a plan. Per step of a sample it is √v, v the mean over the
/// state variables of the members' W-weighted variance of their normalised Δstate predictions:
/// the members' spread in units of each variable's Δ standard deviation (0 for a model without
/// members, the ground truth). What `controller.disagreement_penalty` multiplies is the sum
/// over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct PlanDisagreement {
    /// Σ over the horizon, averaged over the last iteration's samples with the planner's weights
    /// (MPPI: the importance weights; CEM: the elites equally; random shooting: the chosen one).
    pub horizon_sum: f64,
    /// The same for the first step alone (the action applied now).
    pub first_step: f64,
}

/// [`Plan`] as schema version 2 recorded it (before [`Plan::disagreement`]): read from older
/// recordings and converted, with no disagreement.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PlanV2 {
    pub stamp: Stamp,
    pub planner: String,
    pub sequence: Vec<Setpoints>,
    pub iterations: u32,
    pub samples: u32,
    pub cost_min: f64,
    pub cost_mean: f64,
    pub cost_max: f64,
    pub effective_sample_size: f64,
    pub model_version: u64,
    pub latency: Latency,
    pub noise_seed: u64,
    pub fallback: Option<String>,
}

impl From<PlanV2> for Plan {
    fn from(p: PlanV2) -> Self {
        Plan {
            stamp: p.stamp,
            planner: p.planner,
            sequence: p.sequence,
            iterations: p.iterations,
            samples: p.samples,
            cost_min: p.cost_min,
            cost_mean: p.cost_mean,
            cost_max: p.cost_max,
            effective_sample_size: p.effective_sample_size,
            model_version: p.model_version,
            latency: p.latency,
            noise_seed: p.noise_seed,
            fallback: p.fallback,
            disagreement: None,
        }
    }
}

/// Ensemble weights in use after the update at `stamp.step`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EnsembleWeights {
    pub stamp: Stamp,
    pub model_version: u64,
    pub weights: Vec<f64>,
    /// Each member's discounted squared error over the last C steps.
    pub member_errors: Vec<f64>,
}
message!(EnsembleWeights, "weights", 1);

/// The predictor's one-step prediction of the next observation's state, for accuracy tracking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Prediction {
    pub stamp: Stamp,
    pub model_version: u64,
    /// Predicted state vector of step `stamp.step + 1` (layout: `Layout::state_names`).
    pub predicted_state: Vec<f64>,
    /// Per-member predictions, member-major.
    pub member_predictions: Vec<f64>,
}
message!(Prediction, "prediction", 1);

/// The version of the model a run starts with from `model.path`; the trainer numbers the models
/// it publishes on from here, so a retrained model never shares the file's version.
pub const FILE_MODEL_VERSION: u64 = 1;

/// The in-situ trainer's verdict on one retraining: a new model for the predictor, or the reason
/// the model in use stays. One is published for every scheduled retraining, so that the simulator
/// can hold back the observation of `apply_step` until it is out, and every run of a scenario
/// swaps models at the same steps however long the training took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ModelUpdate {
    /// The newest observation of the retraining's snapshot.
    pub stamp: Stamp,
    /// Which scheduled retraining this answers (1-based).
    pub retraining: u64,
    /// The first step whose observation the predictor handles with this model.
    pub apply_step: u64,
    /// This model's version (the version in use, unchanged, when `rejected`).
    pub version: u64,
    pub parent_version: u64,
    /// Why no model was published (`model_file` is then empty); `None` for a new model.
    pub rejected: Option<String>,
    /// Named validation metrics (e.g. `val_mse`).
    pub metrics: Vec<(String, f64)>,
    /// The model file's bytes (`mb2c-model` format).
    pub model_file: Vec<u8>,
}
message!(ModelUpdate, "model", 2);

impl ModelUpdate {
    /// Whether this verdict carries a new model.
    pub fn is_new_model(&self) -> bool {
        self.rejected.is_none()
    }
}

/// Names of every topic carried as a bincode message, in a fixed order.
pub const MESSAGE_TOPICS: &[&str] = &[
    BuildingInfo::TOPIC,
    Observation::TOPIC,
    Forecast::TOPIC,
    Action::TOPIC,
    EpisodeEvent::TOPIC,
    Plan::TOPIC,
    EnsembleWeights::TOPIC,
    Prediction::TOPIC,
    ModelUpdate::TOPIC,
];

/// The JSON Schema of a message type, as text (written to MCAP schema records).
pub fn json_schema<M: Message>() -> String {
    let schema = schemars::schema_for!(M);
    serde_json::to_string(&schema).expect("a JSON Schema always serialises")
}

/// Calls `f` with each message type's topic, type name, schema version and JSON Schema.
pub fn for_each_message_type(mut f: impl FnMut(&'static str, &'static str, u16, String)) {
    fn one<M: Message>(f: &mut impl FnMut(&'static str, &'static str, u16, String)) {
        f(M::TOPIC, M::TYPE_NAME, M::SCHEMA_VERSION, json_schema::<M>());
    }
    one::<BuildingInfo>(&mut f);
    one::<Observation>(&mut f);
    one::<Forecast>(&mut f);
    one::<Action>(&mut f);
    one::<EpisodeEvent>(&mut f);
    one::<Plan>(&mut f);
    one::<EnsembleWeights>(&mut f);
    one::<Prediction>(&mut f);
    one::<ModelUpdate>(&mut f);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_are_unique_and_listed() {
        let mut seen = Vec::new();
        for_each_message_type(|topic, type_name, _, schema| {
            assert!(!seen.contains(&topic), "duplicate topic {topic}");
            assert!(type_name.starts_with("mb2c_msgs::"));
            assert!(schema.contains("\"properties\""), "{topic} schema has no properties");
            seen.push(topic);
        });
        assert_eq!(seen, MESSAGE_TOPICS);
    }

    #[test]
    fn bounds_validate_and_project() {
        let b = SetpointBounds::default();
        assert!(b.validate(&Setpoints::uniform(5, 21.1, 23.3), 5).is_ok());
        assert!(matches!(
            b.validate(&Setpoints::uniform(5, 23.0, 24.0), 5),
            Err(SetpointError::HeatingOutOfBounds { zone: 0, .. })
        ));
        assert!(matches!(
            b.validate(&Setpoints::uniform(4, 21.0, 24.0), 5),
            Err(SetpointError::ZoneCount { expected: 5, .. })
        ));
        assert!(matches!(b.validate(&Setpoints::uniform(5, 22.2, 22.3), 5), Err(SetpointError::Deadband { .. })));
        let mut nan = Setpoints::uniform(5, 21.0, 24.0);
        nan.cooling_c[3] = f64::NAN;
        assert!(matches!(b.validate(&nan, 5), Err(SetpointError::CoolingOutOfBounds { zone: 3, .. })));
        // Bounds from a message with min > max or NaN: no panic (f64::clamp would), and the
        // result does not validate.
        let crossed = SetpointBounds { heating_min_c: 25.0, heating_max_c: 15.0, ..b };
        let (h, c) = crossed.project(20.0, 24.0);
        assert!(crossed.validate(&Setpoints::uniform(1, h, c), 1).is_err());
        let _ = SetpointBounds { cooling_min_c: f64::NAN, ..b }.project(20.0, 24.0);
        for (h, c) in [(25.0, 10.0), (22.2, 22.2), (-5.0, 99.0), (21.0, 21.2), (18.0, 22.0)] {
            let (ph, pc) = b.project(h, c);
            let sp = Setpoints { heating_c: vec![ph], cooling_c: vec![pc] };
            assert!(b.validate(&sp, 1).is_ok(), "project({h}, {c}) = ({ph}, {pc})");
        }
        assert_eq!(b.project(21.0, 24.0), (21.0, 24.0));
    }
}
