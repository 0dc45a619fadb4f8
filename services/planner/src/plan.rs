//! What every planner takes and returns, and the errors it reports.

use mb2c_msgs::{
    EnvironmentStep, Forecast, Latency, Layout, Observation, Plan, PlanDisagreement, SetpointBounds, SetpointError,
    Setpoints, Stamp,
};

use crate::rollout::{RolloutDims, RolloutError, RolloutModel};

/// A monotonic clock in nanoseconds, supplied by the caller (the core never reads the wall clock).
pub type Clock<'a> = &'a dyn Fn() -> u64;

/// One planning problem: the building now and the forecast ahead.
#[derive(Clone, Copy)]
pub struct PlanInput<'a> {
    /// Control step being planned (seeds the sampling noise; consecutive steps shift the warm start).
    pub step: u64,
    /// Current state vector (`Layout::state_dim` values).
    pub state: &'a [f32],
    /// Environment of the next steps, occupancy flags included: `h × environment` values, one row
    /// per step. The planning horizon is the configured one, or `h` if the forecast is shorter.
    pub forecast_env: &'a [f32],
    /// Occupancy of each zone during each forecast step: `h × zones`, step-major.
    pub occupied: &'a [bool],
    pub bounds: SetpointBounds,
    pub zones: usize,
    /// Optional monotonic clock for the model/selection time split.
    pub clock: Option<Clock<'a>>,
}

impl std::fmt::Debug for PlanInput<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanInput")
            .field("step", &self.step)
            .field("state", &self.state)
            .field("forecast_env", &self.forecast_env)
            .field("occupied", &self.occupied)
            .field("bounds", &self.bounds)
            .field("zones", &self.zones)
            .field("clock", &self.clock.is_some())
            .finish()
    }
}

/// Reusable buffers that turn an [`Observation`] and a [`Forecast`] into a [`PlanInput`] in the
/// project's flat layout (allocation-free once they have seen the largest forecast).
#[derive(Debug, Clone, Default)]
pub struct PlanInputBuffers {
    pub state: Vec<f32>,
    pub forecast_env: Vec<f32>,
    pub occupied: Vec<bool>,
}

impl PlanInputBuffers {
    /// Fills the buffers from `obs` and the first `horizon` steps of `forecast` (steps of
    /// `step_seconds`, which place each forecast step in the day).
    pub fn fill(
        &mut self,
        layout: Layout,
        step_seconds: u32,
        obs: &Observation,
        forecast: &Forecast,
        horizon: usize,
    ) -> Result<(), PlanError> {
        let zones = layout.zones;
        if obs.zones.len() != zones {
            return Err(PlanError::input("observation.zones", format!("{} zones, expected {zones}", obs.zones.len())));
        }
        self.state.clear();
        self.state.resize(layout.state_dim(), 0.0);
        layout.write_state(&obs.zones, &mut self.state);
        let steps = &forecast.steps[..forecast.steps.len().min(horizon)];
        self.forecast_env.clear();
        self.occupied.clear();
        for (t, step) in steps.iter().enumerate() {
            let start_s = forecast.stamp.sim_time_s + t as u64 * u64::from(step_seconds);
            push_environment(step, layout, t, start_s, &mut self.forecast_env, &mut self.occupied)?;
        }
        Ok(())
    }

    pub fn input<'a>(&'a self, step: u64, bounds: SetpointBounds, zones: usize) -> PlanInput<'a> {
        PlanInput {
            step,
            state: &self.state,
            forecast_env: &self.forecast_env,
            occupied: &self.occupied,
            bounds,
            zones,
            clock: None,
        }
    }
}

fn push_environment(
    step: &EnvironmentStep,
    layout: Layout,
    t: usize,
    start_s: u64,
    env: &mut Vec<f32>,
    occupied: &mut Vec<bool>,
) -> Result<(), PlanError> {
    let zones = layout.zones;
    if step.occupied.len() != zones {
        return Err(PlanError::input(
            "forecast.steps[].occupied",
            format!("step {t} has {} occupancy flags, expected {zones}", step.occupied.len()),
        ));
    }
    let start = env.len();
    env.resize(start + layout.environment_dim(), 0.0);
    layout.write_environment(step, start_s, &mut env[start..]);
    occupied.extend_from_slice(&step.occupied);
    Ok(())
}

/// Minimum, mean and maximum of the sampled costs (finite ones only).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CostStats {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

/// Where a plan's time went. Times are present only when the input carried a clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Timing {
    /// Rollout calls made (one per iteration for the sampling planners).
    pub rollout_calls: u32,
    /// Inside the rollout model (loaning the request, then sending it and waiting for the answer).
    pub model_ns: Option<u64>,
    /// Everything else: sampling, projection, costing, weighting, updating.
    pub selection_ns: Option<u64>,
    /// Bus time inside `model_ns`, summed over calls, if the model measured it.
    pub bus_ns: Option<u64>,
    pub total_ns: Option<u64>,
}

/// A plan: the setpoints to apply now, the sequence they start, and how they were found.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanOutput {
    pub planner: &'static str,
    pub step: u64,
    /// The action to apply now (the first of `sequence`); passes `SetpointBounds::validate`.
    pub setpoints: Setpoints,
    /// `horizon × action` values, zone-major (heating, cooling) within a step.
    pub sequence: Vec<f64>,
    pub horizon: usize,
    /// Samples rolled out per iteration (0 for the rule-based planner).
    pub samples: usize,
    pub iterations: u32,
    /// Costs of the last iteration's samples; `None` if nothing was evaluated.
    pub cost: Option<CostStats>,
    /// MPPI: (Σω)²/Σω² of the last iteration; CEM: the elite count; RS: 1; rule-based: 0.
    pub effective_sample_size: f64,
    /// MPPI: the temperature λ of the last iteration (the configured one, or the one adapted to
    /// the target effective sample size); `None` for the other planners.
    pub temperature: Option<f64>,
    /// Samples of the last iteration whose cost was not finite (given zero weight).
    pub invalid_samples: usize,
    pub model_version: u64,
    /// Seed of this step's sampling noise (regenerates every sample bit for bit).
    pub noise_seed: u64,
    /// The members' disagreement along the last iteration's samples, when the cost penalised it
    /// (zero from a model without members); `None` otherwise.
    pub disagreement: Option<PlanDisagreement>,
    pub timing: Timing,
}

impl PlanOutput {
    /// The sequence as setpoints, one per horizon step.
    pub fn sequence_setpoints(&self) -> Vec<Setpoints> {
        let action = 2 * self.setpoints.zones();
        if action == 0 {
            return Vec::new();
        }
        self.sequence
            .chunks_exact(action)
            .map(|row| Setpoints {
                heating_c: row.chunks_exact(2).map(|p| p[0]).collect(),
                cooling_c: row.chunks_exact(2).map(|p| p[1]).collect(),
            })
            .collect()
    }

    /// The `plan` message for this output. Latency comes from [`Timing`] (zero where unmeasured).
    pub fn to_plan(&self, stamp: Stamp) -> Plan {
        let ms = |ns: Option<u64>| ns.map_or(0.0, |n| n as f64 / 1e6);
        let cost = self.cost.unwrap_or(CostStats { min: f64::NAN, mean: f64::NAN, max: f64::NAN });
        Plan {
            stamp,
            planner: self.planner.to_string(),
            sequence: self.sequence_setpoints(),
            iterations: self.iterations,
            samples: self.samples as u32,
            cost_min: cost.min,
            cost_mean: cost.mean,
            cost_max: cost.max,
            effective_sample_size: self.effective_sample_size,
            model_version: self.model_version,
            latency: Latency {
                inference_ms: ms(self.timing.model_ns),
                selection_ms: ms(self.timing.selection_ns),
                bus_ms: ms(self.timing.bus_ns),
                total_ms: ms(self.timing.total_ns),
            },
            noise_seed: self.noise_seed,
            fallback: None,
            disagreement: self.disagreement,
        }
    }

    /// The `plan` message of a step the planner sent no action for, saying why (the simulator
    /// applies its rule-based fallback at the deadline).
    pub fn fallback_plan(planner: &str, stamp: Stamp, reason: String, total_ms: f64) -> Plan {
        Plan {
            stamp,
            planner: planner.to_string(),
            sequence: Vec::new(),
            iterations: 0,
            samples: 0,
            cost_min: f64::NAN,
            cost_mean: f64::NAN,
            cost_max: f64::NAN,
            effective_sample_size: 0.0,
            model_version: 0,
            latency: Latency { total_ms, ..Latency::default() },
            noise_seed: 0,
            fallback: Some(reason),
            disagreement: None,
        }
    }

    /// Sets `setpoints` and `sequence` from the first `horizon` rows of a flat sequence.
    pub(crate) fn set_sequence(&mut self, sequence: &[f64], horizon: usize, zones: usize) {
        let action = 2 * zones;
        self.horizon = horizon;
        self.sequence.clear();
        self.sequence.extend_from_slice(&sequence[..horizon * action]);
        self.setpoints.heating_c.clear();
        self.setpoints.cooling_c.clear();
        for pair in sequence[..action].chunks_exact(2) {
            self.setpoints.heating_c.push(pair[0]);
            self.setpoints.cooling_c.push(pair[1]);
        }
    }
}

/// Why no plan was produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("invalid planner configuration: {field}: {message}")]
    Config { field: &'static str, message: String },
    #[error("invalid plan input: {field}: {message}")]
    Input { field: &'static str, message: String },
    #[error("setpoint bounds admit no feasible action: {0}")]
    Bounds(String),
    #[error("rollout model dimensions {got:?} do not match the input (expected {expected:?})")]
    ModelDims { expected: RolloutDims, got: RolloutDims },
    #[error("cost cannot be evaluated: {0}")]
    Cost(String),
    #[error("rollout failed in iteration {iteration}: {source}")]
    Rollout { iteration: u32, source: RolloutError },
    #[error(
        "iteration {iteration}: all {samples} sampled trajectories have a non-finite cost (the model predicted NaN or infinity)"
    )]
    AllSamplesInvalid { iteration: u32, samples: usize },
    #[error("the planned action violates the bounds: {0}")]
    Infeasible(#[from] SetpointError),
}

impl PlanError {
    pub(crate) fn input(field: &'static str, message: String) -> Self {
        Self::Input { field, message }
    }
    pub(crate) fn config(field: &'static str, message: impl Into<String>) -> Self {
        Self::Config { field, message: message.into() }
    }
}

/// The sizes every planner needs: at least one zone, one step of horizon (`horizon` names the
/// planner's field) and, for sampling planners, one sample.
pub(crate) fn check_sizes(
    zones: usize,
    horizon: (&'static str, usize),
    samples: Option<(&'static str, usize)>,
) -> Result<(), PlanError> {
    if zones == 0 {
        return Err(PlanError::config("zones", "at least one zone"));
    }
    if let Some((field, 0)) = samples {
        return Err(PlanError::config(field, "at least one sample"));
    }
    if horizon.1 == 0 {
        return Err(PlanError::config(horizon.0, "at least one step"));
    }
    Ok(())
}

/// A controller: given the building now and the forecast, choose setpoints (all planners share
/// this interface, so the shell and the experiments treat them alike).
pub trait Planner {
    /// Stable name, as written in `Action::controller` and `Plan::planner`.
    fn name(&self) -> &'static str;
    /// Plans step `input.step`. The output is owned by the planner and reused on the next call
    /// (no allocation per step); clone it to keep it.
    fn plan(&mut self, input: &PlanInput<'_>, model: &mut dyn RolloutModel) -> Result<&PlanOutput, PlanError>;
    /// Forgets the warm start (new episode, or after a gap).
    fn reset(&mut self);
}

/// Checks that the bounds are finite, ordered and leave room for the deadband.
pub fn check_bounds(b: &SetpointBounds) -> Result<(), PlanError> {
    let values = [b.heating_min_c, b.heating_max_c, b.cooling_min_c, b.cooling_max_c, b.min_deadband_k];
    if values.iter().any(|v| !v.is_finite()) {
        return Err(PlanError::Bounds(format!("every limit must be finite: {b:?}")));
    }
    if b.heating_min_c > b.heating_max_c {
        return Err(PlanError::Bounds(format!(
            "heating_min_c {} > heating_max_c {}",
            b.heating_min_c, b.heating_max_c
        )));
    }
    if b.cooling_min_c > b.cooling_max_c {
        return Err(PlanError::Bounds(format!(
            "cooling_min_c {} > cooling_max_c {}",
            b.cooling_min_c, b.cooling_max_c
        )));
    }
    if b.min_deadband_k < 0.0 {
        return Err(PlanError::Bounds(format!("min_deadband_k {} is negative", b.min_deadband_k)));
    }
    if b.heating_min_c + b.min_deadband_k > b.cooling_max_c {
        return Err(PlanError::Bounds(format!(
            "heating_min_c {} + min_deadband_k {} exceeds cooling_max_c {}",
            b.heating_min_c, b.min_deadband_k, b.cooling_max_c
        )));
    }
    Ok(())
}

/// Checks an input against the model and the planner's maximum horizon; returns the planning
/// horizon (the configured one, shortened to the forecast near the end of an episode).
pub(crate) fn check_input(
    input: &PlanInput<'_>,
    dims: RolloutDims,
    zones: usize,
    max_horizon: usize,
) -> Result<usize, PlanError> {
    if input.zones != zones {
        return Err(PlanError::input("zones", format!("{} zones, the planner was built for {zones}", input.zones)));
    }
    let expected =
        RolloutDims { state: dims.state, action: 2 * zones, environment: Layout::new(zones).environment_dim() };
    if dims.action != expected.action || dims.environment != expected.environment {
        return Err(PlanError::ModelDims { expected, got: dims });
    }
    if input.state.len() != dims.state {
        return Err(PlanError::input(
            "state",
            format!("{} values, the model's state has {}", input.state.len(), dims.state),
        ));
    }
    if let Some(i) = input.state.iter().position(|v| !v.is_finite()) {
        return Err(PlanError::input("state", format!("value {i} is {}", input.state[i])));
    }
    let e = dims.environment;
    if input.forecast_env.is_empty() || !input.forecast_env.len().is_multiple_of(e) {
        return Err(PlanError::input(
            "forecast_env",
            format!("{} values is not a positive multiple of the environment size {e}", input.forecast_env.len()),
        ));
    }
    let available = input.forecast_env.len() / e;
    if let Some(i) = input.forecast_env.iter().position(|v| !v.is_finite()) {
        return Err(PlanError::input(
            "forecast_env",
            format!("step {} value {} is {}", i / e, i % e, input.forecast_env[i]),
        ));
    }
    if input.occupied.len() != available * zones {
        return Err(PlanError::input(
            "occupied",
            format!("{} flags for {available} forecast steps × {zones} zones", input.occupied.len()),
        ));
    }
    check_bounds(&input.bounds)?;
    Ok(available.min(max_horizon))
}

/// Projects every (heating, cooling) pair of a flat action sequence into the feasible set.
pub(crate) fn project_sequence(sequence: &mut [f64], bounds: &SetpointBounds) {
    for pair in sequence.chunks_exact_mut(2) {
        let (h, c) = bounds.project(pair[0], pair[1]);
        pair[0] = h;
        pair[1] = c;
    }
}

/// Time keeping with the caller's optional clock.
pub(crate) struct Stopwatch<'a> {
    clock: Option<Clock<'a>>,
    start: u64,
    model_ns: u64,
    bus_ns: Option<u64>,
    calls: u32,
}

impl<'a> Stopwatch<'a> {
    pub fn start(clock: Option<Clock<'a>>) -> Self {
        let start = clock.map_or(0, |c| c());
        Self { clock, start, model_ns: 0, bus_ns: None, calls: 0 }
    }
    pub fn now(&self) -> u64 {
        self.clock.map_or(0, |c| c())
    }
    pub fn clock(&self) -> Option<Clock<'a>> {
        self.clock
    }
    pub fn add_model_ns(&mut self, ns: u64) {
        self.model_ns += ns;
    }
    pub fn add_call(&mut self, bus_ns: Option<u64>) {
        self.calls += 1;
        if let Some(b) = bus_ns {
            *self.bus_ns.get_or_insert(0) += b;
        }
    }
    pub fn finish(&self) -> Timing {
        match self.clock {
            None => Timing { rollout_calls: self.calls, bus_ns: self.bus_ns, ..Timing::default() },
            Some(_) => {
                let total = self.now().saturating_sub(self.start);
                Timing {
                    rollout_calls: self.calls,
                    model_ns: Some(self.model_ns),
                    selection_ns: Some(total.saturating_sub(self.model_ns)),
                    bus_ns: self.bus_ns,
                    total_ns: Some(total),
                }
            }
        }
    }
}
