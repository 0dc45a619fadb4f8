//! Shadow evaluation of a recorded run: what would another model (and planner) have predicted
//! and chosen on the recorded days, while the recorded actions stay what drove the building.
//!
//! For each model evaluated (a candidate file, and the model that was in use: the run's model
//! file, then every model the `model` topic carries from its `apply_step` on, as the predictor
//! swapped them) a [`PredictorCore`] — the predictor service's own core — sees every recorded
//! observation in step order, so its ensemble weights evolve exactly as a predictor's would have.
//! At every evaluated step t it gives
//! - the **one-step** prediction of s_{t+1} from s_t with the action really applied during step t
//!   (`obs[t+1].applied`, which is the fallback's on a fallback step) under the environment of
//!   step t (`obs[t+1].environment`), scored against the observation of step t+1;
//! - the **H-step** prediction (an open-loop rollout from s_t through the applied actions and the
//!   real environments of steps t … t+H−1), scored against the observation of step t+H;
//! - optionally the **action** a planner (the run's settings with the shadow's controller) would
//!   have chosen from obs t and forecast t over this model's rollouts, beside the recorded one.
//!
//! The errors are the root mean square over zones of the zone air temperature (°C), the PMV and
//! the zones' heating and cooling energy per step (kWh), as `mb2c_trainer::evaluate` reports them.
//! For the model in use the shadow also re-computes each recorded `prediction` from the recorded
//! action and forecast: a faithful shadow gives the same numbers ([`PredictionCheck`]).
//!
//! # In process, over the services' pure cores
//! The DESIGN's replay feeds a recording back onto the bus; a shadow instead runs the predictor's
//! and the planner's cores in this process. They are the same code the services run (the bus
//! shells only move messages), a shadow must not depend on timing (the services' deadlines and
//! fallbacks would make a loaded machine change its answer), and nothing here may reach the
//! building, so there is no simulator to close the loop with. So the shadow is deterministic and
//! testable without processes, and runs as fast as the models allow.
//!
//! A shadow planner starts cold at the first evaluated step (no warm start from before it), so a
//! day other than the first differs from the run's planner for its first few steps.

use anyhow::{Context, bail};
use mb2c_model::Ensemble;
use mb2c_msgs::{
    Action, BuildingInfo, Forecast, Layout, Message, ModelUpdate, Observation, Prediction, RolloutHeader, Setpoints,
};
use mb2c_planner::controllers::ControlCore;
use mb2c_planner::{RolloutDims, RolloutError, RolloutIo, RolloutModel, RolloutRequest, RolloutStats};
use mb2c_predictor::bias::BiasConfig;
use mb2c_predictor::{PredictorCore, PredictorSettings};
use mb2c_recording::Recording;
use mb2c_scenario::{ControllerKind, Scenario};
use serde::Serialize;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use std::rc::Rc;

/// What a recording holds for a shadow evaluation, by step.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub run_id: String,
    /// The run's scenario (from the recording's run metadata).
    pub scenario: Scenario,
    pub building: BuildingInfo,
    pub observations: BTreeMap<u64, Observation>,
    pub forecasts: BTreeMap<u64, Forecast>,
    pub actions: BTreeMap<u64, Action>,
    pub predictions: BTreeMap<u64, Prediction>,
    /// The `model` topic's new models (refusals left out), in the order they were published.
    pub updates: Vec<ModelUpdate>,
}

fn by_step<M: Message>(recording: &Recording) -> anyhow::Result<BTreeMap<u64, M>> {
    let mut out = BTreeMap::new();
    for item in recording.messages::<M>()? {
        let (_, message) = item?;
        out.insert(message.stamp().step, message);
    }
    Ok(out)
}

impl Recorded {
    /// Reads everything a shadow needs from a finished recording.
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let recording = Recording::open(path)?;
        let meta = recording
            .run_metadata()?
            .with_context(|| format!("{}: no run metadata (not an mb2c run recording)", path.display()))?;
        let scenario =
            Scenario::from_recorded_toml(&meta.scenario_toml, &format!("{} (run metadata)", path.display()))?;
        let building = match recording.messages::<BuildingInfo>()?.next() {
            Some(first) => first?.1,
            None => bail!("{}: no `building` message", path.display()),
        };
        let mut updates = Vec::new();
        for item in recording.messages::<ModelUpdate>()? {
            let (_, update) = item?;
            if update.is_new_model() {
                updates.push(update);
            }
        }
        let observations: BTreeMap<u64, Observation> = by_step(&recording)?;
        if observations.len() < 2 {
            bail!("{}: {} observations, a shadow needs at least two", path.display(), observations.len());
        }
        Ok(Self {
            run_id: meta.run_id,
            scenario,
            building,
            observations,
            forecasts: by_step(&recording)?,
            actions: by_step(&recording)?,
            predictions: by_step(&recording)?,
            updates,
        })
    }

    /// Observation steps of simulated day `day` (0 = the first), with the observation that ends
    /// the day: `[day × steps_per_day, (day + 1) × steps_per_day)` as decision steps.
    pub fn day_steps(&self, day: u64) -> anyhow::Result<Range<u64>> {
        let per_day = self.building.steps_per_day();
        let last = *self.observations.keys().next_back().expect("checked on read");
        let start = day * per_day;
        if start >= last {
            bail!(
                "the recording has {} whole or partial days (steps 0–{last}); day {day} is not in it",
                last.div_ceil(per_day)
            );
        }
        Ok(start..(start + per_day).min(last))
    }

    /// Every decision step of the run.
    pub fn all_steps(&self) -> Range<u64> {
        let first = *self.observations.keys().next().expect("checked on read");
        let last = *self.observations.keys().next_back().expect("checked on read");
        first..last
    }
}

/// A model to shadow.
#[derive(Debug, Clone)]
pub struct ShadowModel {
    /// How the report names it (`in use`, `candidate`).
    pub label: String,
    /// Where it came from (a file path).
    pub origin: String,
    pub model: Ensemble,
    pub version: u64,
    /// Swap in the recording's `model` updates at their steps (the model in use), or keep this
    /// one throughout (a candidate).
    pub follow_updates: bool,
    /// The predictor's bias correction for this model's rollouts instead of the run's setting.
    pub bias: Option<BiasConfig>,
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct ShadowOptions {
    /// Decision steps whose predictions (and actions) are evaluated.
    pub steps: Range<u64>,
    /// Steps of the open-loop prediction (the planner's horizon: 20 by default).
    pub horizon: usize,
    /// A planner to shadow too (the run's scenario settings with this controller), if any.
    pub controller: Option<ControllerKind>,
}

/// RMS errors of one prediction (or over many), per quantity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Errors {
    pub temperature_c: f64,
    pub pmv: f64,
    pub energy_kwh: f64,
}

/// Squared-error sums of [`Errors`] over many predictions.
#[derive(Debug, Clone, Copy, Default)]
struct ErrorSums {
    temperature: f64,
    pmv: f64,
    energy: f64,
    count: u64,
}

impl ErrorSums {
    fn add(&mut self, e: Errors) {
        self.temperature += e.temperature_c * e.temperature_c;
        self.pmv += e.pmv * e.pmv;
        self.energy += e.energy_kwh * e.energy_kwh;
        self.count += 1;
    }
    fn rms(&self) -> Errors {
        let n = self.count.max(1) as f64;
        Errors {
            temperature_c: (self.temperature / n).sqrt(),
            pmv: (self.pmv / n).sqrt(),
            energy_kwh: (self.energy / n).sqrt(),
        }
    }
}

/// The errors of predicted state vector `predicted` (the flat layout) against the observation.
pub fn state_errors(predicted: &[f64], actual: &Observation) -> Errors {
    let per = mb2c_msgs::ZONE_STATE_VARIABLES.len();
    let zones = actual.zones.len().max(1) as f64;
    let mut sums = [0.0f64; 3];
    for (zone, chunk) in actual.zones.iter().zip(predicted.chunks_exact(per)) {
        let truth = mb2c_msgs::layout::zone_state_values(zone);
        let d = |i: usize| chunk[i] - truth[i];
        use mb2c_msgs::layout::state_index::*;
        sums[0] += d(TEMPERATURE).powi(2);
        sums[1] += d(PMV).powi(2);
        sums[2] += d(HEATING).powi(2) + d(COOLING).powi(2);
    }
    Errors {
        temperature_c: (sums[0] / zones).sqrt(),
        pmv: (sums[1] / zones).sqrt(),
        energy_kwh: (sums[2] / (2.0 * zones)).sqrt(),
    }
}

/// Predicted minus recorded, of one zone.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct SignedError {
    pub temperature_c: f64,
    pub pmv: f64,
}

/// The signed errors of predicted state vector `predicted` (the flat layout) against the
/// observation, one per zone.
pub fn signed_errors(predicted: &[f64], actual: &Observation) -> Vec<SignedError> {
    use mb2c_msgs::layout::state_index::{PMV, TEMPERATURE};
    let per = mb2c_msgs::ZONE_STATE_VARIABLES.len();
    actual
        .zones
        .iter()
        .zip(predicted.chunks_exact(per))
        .map(|(zone, chunk)| {
            let truth = mb2c_msgs::layout::zone_state_values(zone);
            SignedError { temperature_c: chunk[TEMPERATURE] - truth[TEMPERATURE], pmv: chunk[PMV] - truth[PMV] }
        })
        .collect()
}

/// One evaluated step of one model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResult {
    pub step: u64,
    pub sim_time_s: u64,
    /// The model version that predicted (and planned) at this step.
    pub model_version: u64,
    /// Error of the one-step prediction of obs t+1 (absent at the recording's last step).
    pub one_step: Option<Errors>,
    /// Predicted air temperature of each zone at step t+1 (°C).
    pub predicted_temperature_c: Vec<f64>,
    /// Error of the `horizon`-step prediction of obs t+H (absent within H steps of the end).
    pub horizon: Option<Errors>,
    /// The same prediction's signed error per zone, predicted − recorded (empty within H steps of
    /// the end): the RMS says how far off a model is, this says which way, zone by zone.
    pub horizon_signed: Vec<SignedError>,
    /// The shadow planner's choice for step t.
    pub action: Option<Setpoints>,
}

/// The shadow planner's actions beside the recorded ones.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ActionComparison {
    /// Steps with both a shadow and a recorded action.
    pub steps: u64,
    /// Steps on which every setpoint agreed within 0.01 K.
    pub same_steps: u64,
    /// Mean over zones and steps of |shadow − recorded| (K).
    pub mean_abs_heating_k: f64,
    pub mean_abs_cooling_k: f64,
}

/// One model's shadow.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Track {
    pub label: String,
    pub origin: String,
    /// RMS over the evaluated steps.
    pub one_step: Errors,
    pub one_step_count: u64,
    pub horizon: Errors,
    pub horizon_count: u64,
    pub actions: Option<ActionComparison>,
    pub steps: Vec<StepResult>,
}

/// The in-use model's predictions against the recorded `prediction` topic.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PredictionCheck {
    /// Recorded predictions re-computed (those by the same model version).
    pub compared: u64,
    /// Largest |shadow − recorded| over every state value of them.
    pub max_abs_difference: f64,
}

/// A recorded action, for the report's plots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedAction {
    pub step: u64,
    pub sim_time_s: u64,
    pub controller: String,
    pub setpoints: Setpoints,
}

/// Everything a shadow evaluation found (written as JSON for the report).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShadowReport {
    pub run_id: String,
    pub zones: Vec<String>,
    pub steps: Range<u64>,
    pub horizon: usize,
    /// The shadow planner's controller, if one was shadowed.
    pub controller: Option<String>,
    pub recorded_actions: Vec<RecordedAction>,
    pub tracks: Vec<Track>,
    /// For the track that follows the recording's model updates, if any.
    pub prediction_check: Option<PredictionCheck>,
}

/// Runs the shadow of every model over `recorded` (see the module docs).
pub fn shadow(recorded: &Recorded, models: &[ShadowModel], options: &ShadowOptions) -> anyhow::Result<ShadowReport> {
    if options.horizon == 0 {
        bail!("the shadow's horizon must be at least one step");
    }
    let mut tracks = Vec::new();
    let mut prediction_check = None;
    for model in models {
        let (track, check) = run_track(recorded, model, options)
            .with_context(|| format!("shadow of the {} model {}", model.label, model.origin))?;
        tracks.push(track);
        if model.follow_updates {
            prediction_check = Some(check);
        }
    }
    let recorded_actions = recorded
        .actions
        .range(options.steps.clone())
        .map(|(&step, a)| RecordedAction {
            step,
            sim_time_s: a.stamp.sim_time_s,
            controller: a.controller.clone(),
            setpoints: a.setpoints.clone(),
        })
        .collect();
    Ok(ShadowReport {
        run_id: recorded.run_id.clone(),
        zones: recorded.building.zones.iter().map(|z| z.name.clone()).collect(),
        steps: options.steps.clone(),
        horizon: options.horizon,
        controller: options.controller.map(|c| c.name().to_string()),
        recorded_actions,
        tracks,
        prediction_check,
    })
}

/// The scenario a shadow planner plans with: the run's, with `controller`.
fn planner_scenario(recorded: &Recorded, controller: ControllerKind, horizon: usize) -> anyhow::Result<Scenario> {
    let mut scenario = recorded.scenario.clone();
    scenario.controller.kind = controller;
    scenario.controller.horizon = horizon;
    scenario.controller.rollouts = mb2c_scenario::RolloutSource::Learned;
    scenario.simulator.forecast_steps = scenario.simulator.forecast_steps.max(horizon);
    scenario.controller.cem.elites = scenario.controller.cem.elites.min(scenario.controller.samples);
    Ok(Scenario::from_toml(&scenario.to_toml(), "the shadow planner's scenario")?)
}

fn run_track(
    recorded: &Recorded,
    model: &ShadowModel,
    options: &ShadowOptions,
) -> anyhow::Result<(Track, PredictionCheck)> {
    let mut settings = PredictorSettings::from_scenario(&recorded.scenario);
    if let Some(bias) = model.bias {
        settings.bias = Some((bias, options.horizon));
    }
    let samples = recorded.scenario.controller.samples;
    let core = PredictorCore::new(&recorded.building, settings, model.model.clone(), model.version, samples)?;
    let core = Rc::new(RefCell::new(core));
    let mut planner = match options.controller {
        Some(kind) => {
            let scenario = planner_scenario(recorded, kind, options.horizon)?;
            let rollouts = CoreRollouts::new(core.clone());
            let model: Box<dyn RolloutModel> = Box::new(rollouts);
            Some(ControlCore::new(&scenario, &recorded.building, Some(model))?)
        }
        None => None,
    };
    let mut updates = recorded.updates.iter().filter(|_| model.follow_updates).peekable();
    let mut horizon = HorizonBuffers::new(Layout::new(recorded.building.zones.len()), options.horizon);
    let (mut one_sums, mut horizon_sums) = (ErrorSums::default(), ErrorSums::default());
    let mut check = PredictionCheck::default();
    let mut actions = ActionSums::default();
    let mut steps = Vec::new();
    for (&step, obs) in recorded.observations.range(..options.steps.end) {
        while let Some(update) = updates.next_if(|u| u.apply_step <= step) {
            let loaded = Ensemble::from_bytes(&update.model_file)
                .with_context(|| format!("the `model` message of version {}", update.version))?;
            core.borrow_mut().stage(loaded, update.version, update.apply_step, "`model` message")?;
        }
        core.borrow_mut().observe(obs)?;
        if step < options.steps.start {
            continue;
        }
        let mut result = StepResult {
            step,
            sim_time_s: obs.stamp.sim_time_s,
            model_version: core.borrow().model_version(),
            one_step: None,
            predicted_temperature_c: Vec::new(),
            horizon: None,
            horizon_signed: Vec::new(),
            action: None,
        };
        if let Some(next) = recorded.observations.get(&(step + 1)) {
            let predicted = predict_applied(&mut core.borrow_mut(), obs, next)?;
            let errors = state_errors(&predicted, next);
            one_sums.add(errors);
            result.one_step = Some(errors);
            let per = mb2c_msgs::ZONE_STATE_VARIABLES.len();
            result.predicted_temperature_c = predicted.iter().step_by(per).copied().collect();
        }
        if model.follow_updates {
            compare_recorded(&mut core.borrow_mut(), recorded, step, &mut check)?;
        }
        if let Some((predicted, actual)) = horizon.rollout(&mut core.borrow_mut(), recorded, step)? {
            let errors = state_errors(&predicted, actual);
            horizon_sums.add(errors);
            result.horizon = Some(errors);
            result.horizon_signed = signed_errors(&predicted, actual);
        }
        if let (Some(planner), Some(forecast)) = (planner.as_mut(), recorded.forecasts.get(&step)) {
            let (action, _) = planner.decide(obs, forecast, None)?;
            if let Some(recorded) = recorded.actions.get(&step) {
                actions.add(&action.setpoints, &recorded.setpoints);
            }
            result.action = Some(action.setpoints);
        }
        steps.push(result);
    }
    let track = Track {
        label: model.label.clone(),
        origin: model.origin.clone(),
        one_step: one_sums.rms(),
        one_step_count: one_sums.count,
        horizon: horizon_sums.rms(),
        horizon_count: horizon_sums.count,
        actions: planner.is_some().then(|| actions.finish()),
        steps,
    };
    Ok((track, check))
}

/// The one-step prediction of `next` from `obs` with what was really applied and experienced.
fn predict_applied(core: &mut PredictorCore, obs: &Observation, next: &Observation) -> anyhow::Result<Vec<f64>> {
    let forecast = Forecast { stamp: obs.stamp.clone(), steps: vec![next.environment.clone()] };
    let action = Action { stamp: obs.stamp.clone(), setpoints: next.applied.clone(), controller: String::new() };
    match core.predict(&forecast, &action)? {
        Some(prediction) => Ok(prediction.predicted_state),
        None => bail!("step {}: the predictor core did not predict from its last observation", obs.stamp.step),
    }
}

/// Re-computes the recorded prediction of `step` (if it was made by the version in use now).
fn compare_recorded(
    core: &mut PredictorCore,
    recorded: &Recorded,
    step: u64,
    check: &mut PredictionCheck,
) -> anyhow::Result<()> {
    let (Some(prediction), Some(forecast), Some(action)) =
        (recorded.predictions.get(&step), recorded.forecasts.get(&step), recorded.actions.get(&step))
    else {
        return Ok(());
    };
    if prediction.model_version != core.model_version() {
        return Ok(());
    }
    if let Some(again) = core.predict(forecast, action)? {
        for (a, b) in again.predicted_state.iter().zip(&prediction.predicted_state) {
            check.max_abs_difference = check.max_abs_difference.max((a - b).abs());
        }
        check.compared += 1;
    }
    Ok(())
}

/// The open-loop rollout's request and response, sized once.
struct HorizonBuffers {
    layout: Layout,
    horizon: usize,
    request: Vec<f32>,
    out: Vec<f32>,
}

impl HorizonBuffers {
    fn new(layout: Layout, horizon: usize) -> Self {
        let (s, a, e) = (layout.state_dim(), layout.action_dim(), layout.environment_dim());
        Self { layout, horizon, request: vec![0.0; s + horizon * (e + a)], out: vec![0.0; horizon * s] }
    }

    /// The prediction of obs `step + horizon` from obs `step` through the applied actions and
    /// real environments, and that observation; `None` if the recording ends before it.
    fn rollout<'r>(
        &mut self,
        core: &mut PredictorCore,
        recorded: &'r Recorded,
        step: u64,
    ) -> anyhow::Result<Option<(Vec<f64>, &'r Observation)>> {
        let l = self.layout;
        let (s, a, e, h) = (l.state_dim(), l.action_dim(), l.environment_dim(), self.horizon);
        let mut later = Vec::with_capacity(h + 1);
        for k in 0..=h as u64 {
            match recorded.observations.get(&(step + k)) {
                Some(obs) => later.push(obs),
                None => return Ok(None),
            }
        }
        let (state, rest) = self.request.split_at_mut(s);
        let (environment, actions) = rest.split_at_mut(h * e);
        l.write_state(&later[0].zones, state);
        for (k, (now, next)) in later.iter().zip(&later[1..]).enumerate() {
            l.write_environment(&next.environment, now.stamp.sim_time_s, &mut environment[k * e..(k + 1) * e]);
            l.write_action(&next.applied, &mut actions[k * a..(k + 1) * a]);
        }
        let header = rollout_header(l, 1, h, step);
        core.serve(&header, &self.request, &mut self.out).map_err(|e| anyhow::anyhow!("step {step}: {e}"))?;
        let last = self.out[(h - 1) * s..].iter().map(|&v| f64::from(v)).collect();
        Ok(Some((last, later[h])))
    }
}

fn rollout_header(layout: Layout, samples: usize, horizon: usize, step: u64) -> RolloutHeader {
    RolloutHeader {
        step,
        samples: samples as u32,
        horizon: horizon as u32,
        state_dim: layout.state_dim() as u32,
        action_dim: layout.action_dim() as u32,
        env_dim: layout.environment_dim() as u32,
        ..RolloutHeader::default()
    }
}

#[derive(Debug, Default)]
struct ActionSums {
    steps: u64,
    same: u64,
    heating: f64,
    cooling: f64,
    values: u64,
}

impl ActionSums {
    fn add(&mut self, shadow: &Setpoints, recorded: &Setpoints) {
        let mut same = true;
        for (pair, (&h, &c)) in shadow.heating_c.iter().zip(&shadow.cooling_c).enumerate() {
            let (dh, dc) = ((h - recorded.heating_c[pair]).abs(), (c - recorded.cooling_c[pair]).abs());
            same &= dh <= 0.01 && dc <= 0.01;
            self.heating += dh;
            self.cooling += dc;
            self.values += 1;
        }
        self.steps += 1;
        self.same += u64::from(same);
    }
    fn finish(&self) -> ActionComparison {
        let n = self.values.max(1) as f64;
        ActionComparison {
            steps: self.steps,
            same_steps: self.same,
            mean_abs_heating_k: self.heating / n,
            mean_abs_cooling_k: self.cooling / n,
        }
    }
}

/// A planner's rollouts served by a shadow's [`PredictorCore`], exactly as the predictor service
/// serves them (the same `serve`, with the weights of the observations seen so far).
struct CoreRollouts {
    core: Rc<RefCell<PredictorCore>>,
    request: Vec<f32>,
    predicted: Vec<f32>,
}

impl CoreRollouts {
    fn new(core: Rc<RefCell<PredictorCore>>) -> Self {
        Self { core, request: Vec::new(), predicted: Vec::new() }
    }
}

impl RolloutModel for CoreRollouts {
    fn dims(&self) -> RolloutDims {
        RolloutDims::for_layout(self.core.borrow().layout())
    }

    fn rollout(&mut self, request: &RolloutRequest<'_>, io: &mut dyn RolloutIo) -> Result<RolloutStats, RolloutError> {
        let dims = self.dims();
        request.check(dims)?;
        let layout = self.core.borrow().layout();
        let mut header = rollout_header(layout, request.samples, request.horizon, request.step);
        // A planner with a disagreement penalty gets the members' spread, as from the service.
        let disagreement = io.wants_disagreement();
        if disagreement {
            header.flags = mb2c_msgs::rollout_flags::DISAGREEMENT;
        }
        let fixed = dims.state + request.horizon * dims.environment;
        self.request.resize(fixed + request.action_len(dims), 0.0);
        self.request[..dims.state].copy_from_slice(request.initial_state);
        self.request[dims.state..fixed].copy_from_slice(request.environment);
        io.write_actions(&mut self.request[fixed..]);
        let spread = if disagreement { request.samples * request.horizon } else { 0 };
        self.predicted.resize(request.predicted_len(dims) + spread, 0.0);
        let mut core = self.core.borrow_mut();
        core.serve(&header, &self.request, &mut self.predicted).map_err(|e| RolloutError::Model(e.to_string()))?;
        let (predicted, spread) = self.predicted.split_at(request.predicted_len(dims));
        io.read_rollout(predicted, disagreement.then_some(spread));
        Ok(RolloutStats { model_version: core.model_version(), bus_ns: None })
    }
}

/// The report as a table: one row per model.
pub fn format_table(report: &ShadowReport) -> String {
    let mut out = format!(
        "shadow of {}, decision steps {}–{}, one-step and {}-step prediction errors (RMS over zones and steps)\n",
        report.run_id,
        report.steps.start,
        report.steps.end.saturating_sub(1),
        report.horizon
    );
    out.push_str(&format!(
        "{:<10} {:>9} | {:>9} {:>7} {:>10} | {:>9} {:>7} {:>10} | {}\n",
        "model",
        "versions",
        "1-step °C",
        "PMV",
        "energy kWh",
        format!("{}-step °C", report.horizon),
        "PMV",
        "energy kWh",
        report.controller.as_deref().map_or("actions: –".to_string(), |c| format!(
            "{c} actions vs recorded: same steps, mean |Δheat|, |Δcool| (K)"
        ))
    ));
    for track in &report.tracks {
        let mut versions: Vec<u64> = track.steps.iter().map(|s| s.model_version).collect();
        versions.dedup();
        let versions = versions.iter().map(u64::to_string).collect::<Vec<_>>().join("→");
        let actions = track.actions.map_or("–".to_string(), |a| {
            format!("{}/{}, {:.2}, {:.2}", a.same_steps, a.steps, a.mean_abs_heating_k, a.mean_abs_cooling_k)
        });
        out.push_str(&format!(
            "{:<10} {:>9} | {:>9.3} {:>7.3} {:>10.4} | {:>9.3} {:>7.3} {:>10.4} | {}\n",
            track.label,
            versions,
            track.one_step.temperature_c,
            track.one_step.pmv,
            track.one_step.energy_kwh,
            track.horizon.temperature_c,
            track.horizon.pmv,
            track.horizon.energy_kwh,
            actions
        ));
    }
    if let Some(check) = &report.prediction_check {
        out.push_str(&format!(
            "the in-use model re-computes {} recorded predictions, largest difference {:.2e}\n",
            check.compared, check.max_abs_difference
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use mb2c_msgs::{EnvironmentStep, Stamp, ZoneState};

    fn constant_delta_model(delta: [f32; 5]) -> Ensemble {
        mb2c_testkit::constant_delta_model(1, delta)
    }

    fn stamp(step: u64) -> Stamp {
        Stamp { run_id: "tiny".into(), step, sim_time_s: step * 900 }
    }

    /// Temperatures 20.0, 20.5, 21.5, 21.0, 21.0; heating 0.2 kWh per step, then 0.4 from step 3.
    const TEMPERATURES: [f64; 5] = [20.0, 20.5, 21.5, 21.0, 21.0];

    fn observation(step: u64) -> Observation {
        Observation {
            stamp: stamp(step),
            zones: vec![ZoneState {
                air_temperature_c: TEMPERATURES[step as usize],
                relative_humidity_pct: 40.0,
                pmv: -0.5 + 0.1 * step as f64,
                heating_kwh: if step >= 3 { 0.4 } else { 0.2 },
                cooling_kwh: 0.0,
            }],
            environment: EnvironmentStep { environment: Default::default(), occupied: vec![step >= 2] },
            occupants: vec![0.0],
            hvac_electricity_kwh: 0.5,
            applied: Setpoints::uniform(1, 21.1, 23.3),
            fallback: false,
        }
    }

    fn tiny_recording() -> Recorded {
        let mut building = mb2c_testkit::building("embedded", 1);
        building.episode_steps = 4;
        let observations = (0..5).map(|t| (t, observation(t))).collect();
        let forecasts =
            (0..4).map(|t| (t, Forecast { stamp: stamp(t), steps: vec![observation(t + 1).environment; 2] })).collect();
        let actions = (0..4)
            .map(|t| {
                let (h, c) = if t + 1 >= 2 { (21.1, 23.3) } else { (18.3, 26.7) };
                (t, Action { stamp: stamp(t), setpoints: Setpoints::uniform(1, h, c), controller: "rule-based".into() })
            })
            .collect();
        Recorded {
            run_id: "tiny".into(),
            scenario: Scenario::default(),
            building,
            observations,
            forecasts,
            actions,
            predictions: BTreeMap::new(),
            updates: Vec::new(),
        }
    }

    fn model(label: &str, model: Ensemble, follow_updates: bool) -> ShadowModel {
        ShadowModel {
            label: label.into(),
            origin: format!("{label}.enn"),
            model,
            version: 1,
            follow_updates,
            bias: None,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn a_candidates_errors_are_against_the_real_next_observations() {
        let recorded = tiny_recording();
        let candidate = model("candidate", constant_delta_model([0.5, 0.0, 0.0, 0.0, 0.0]), false);
        let options = ShadowOptions { steps: 0..4, horizon: 2, controller: None };
        let report = shadow(&recorded, &[candidate], &options).unwrap();
        let track = &report.tracks[0];
        assert_eq!(track.steps.len(), 4);
        // One step: predicted T_t + 0.5 against T_{t+1} = 20.5, 21.5, 21.0, 21.0.
        let one: Vec<f64> = track.steps.iter().map(|s| s.one_step.unwrap().temperature_c).collect();
        for (got, want) in one.iter().zip([0.0, 0.5, 1.0, 0.5]) {
            assert!(close(*got, want), "{one:?}");
        }
        // PMV rises 0.1 per step, predicted unchanged: 0.1 every step.
        assert!(track.steps.iter().all(|s| close(s.one_step.unwrap().pmv, 0.1)));
        // Heating 0.2 → 0.4 at step 3, predicted unchanged; cooling exact: sqrt((0.2² + 0) / 2) at step 2.
        let energy: Vec<f64> = track.steps.iter().map(|s| s.one_step.unwrap().energy_kwh).collect();
        for (got, want) in energy.iter().zip([0.0, 0.0, (0.02f64).sqrt(), 0.0]) {
            assert!(close(*got, want), "{energy:?}");
        }
        assert!(close(track.steps[1].predicted_temperature_c[0], 21.0));
        // Two steps: T_t + 1.0 = 21.0, 21.5, 22.5 against T_{t+2} = 21.5, 21.0, 21.0 (none from
        // step 3: the run ends).
        let two: Vec<Option<f64>> = track.steps.iter().map(|s| s.horizon.map(|e| e.temperature_c)).collect();
        assert!(close(two[0].unwrap(), 0.5) && close(two[1].unwrap(), 0.5) && close(two[2].unwrap(), 1.5), "{two:?}");
        assert_eq!(two[3], None);
        // Signed, per zone: predicted − recorded, 21.0 − 21.5 = −0.5, 21.5 − 21.0, 22.5 − 21.0; PMV
        // predicted unchanged against +0.2 in two steps.
        let signed: Vec<f64> = track.steps[..3].iter().map(|s| s.horizon_signed[0].temperature_c).collect();
        for (got, want) in signed.iter().zip([-0.5, 0.5, 1.5]) {
            assert!(close(*got, want), "{signed:?}");
        }
        assert!(track.steps[..3].iter().all(|s| s.horizon_signed.len() == 1 && close(s.horizon_signed[0].pmv, -0.2)));
        assert!(track.steps[3].horizon_signed.is_empty());
        // The summary is the RMS over the steps.
        let rms = ((0.0 + 0.25 + 1.0 + 0.25) / 4.0f64).sqrt();
        assert!(close(track.one_step.temperature_c, rms), "{:?}", track.one_step);
        assert_eq!((track.one_step_count, track.horizon_count), (4, 3));
        assert_eq!(report.recorded_actions.len(), 4);
        assert!(report.prediction_check.is_none(), "no track follows the model topic");
        assert!(format_table(&report).contains("candidate"));
    }

    #[test]
    fn a_candidate_can_be_shadowed_with_the_bias_correction() {
        let recorded = tiny_recording();
        let delta = constant_delta_model([0.5, 0.0, 0.0, 0.0, 0.0]);
        let bias = BiasConfig { half_life_days: 1e6, prior_samples: 0.0 };
        let corrected = ShadowModel { bias: Some(bias), ..model("corrected", delta.clone(), false) };
        let options = ShadowOptions { steps: 0..4, horizon: 1, controller: None };
        let report = shadow(&recorded, &[model("plain", delta, false), corrected], &options).unwrap();
        let errors = |track: &Track| track.steps.iter().map(|s| s.horizon.unwrap().temperature_c).collect::<Vec<_>>();
        // Predicted T_t + 0.5 against T_{t+1} = 20.5, 21.5, 21.0, 21.0.
        let plain = errors(&report.tracks[0]);
        // The residuals of steps 2 and 3 (+0.5, then −1.0, both occupied) correct the occupied
        // steps after them: +0.5 at step 2, their mean −0.25 at step 3; nothing seen before.
        let corrected = errors(&report.tracks[1]);
        for (got, want) in plain.iter().zip([0.0, 0.5, 1.0, 0.5]).chain(corrected.iter().zip([0.0, 0.5, 1.5, 0.25])) {
            assert!(close(*got, want), "{plain:?} {corrected:?}");
        }
    }

    #[test]
    fn the_model_in_use_changes_at_the_apply_step_and_reproduces_recorded_predictions() {
        let mut recorded = tiny_recording();
        let retrained = constant_delta_model([0.0, 0.0, 0.1, 0.2, 0.0]);
        recorded.updates.push(ModelUpdate {
            stamp: stamp(1),
            retraining: 1,
            apply_step: 2,
            version: 2,
            parent_version: 1,
            rejected: None,
            metrics: Vec::new(),
            model_file: retrained.to_bytes().unwrap(),
        });
        // What the predictor would have published: version 1 (+0.5 K) until step 2, then version 2.
        for t in 0..4u64 {
            let mut state: Vec<f64> = mb2c_msgs::layout::zone_state_values(&observation(t).zones[0]).to_vec();
            let version = if t >= 2 { 2 } else { 1 };
            let delta = if version == 1 { [0.5, 0.0, 0.0, 0.0, 0.0] } else { [0.0, 0.0, 0.1, 0.2, 0.0] };
            state.iter_mut().zip(delta).for_each(|(s, d)| *s += d);
            let prediction = Prediction {
                stamp: stamp(t),
                model_version: version,
                predicted_state: state,
                member_predictions: Vec::new(),
            };
            recorded.predictions.insert(t, prediction);
        }
        let in_use = model("in use", constant_delta_model([0.5, 0.0, 0.0, 0.0, 0.0]), true);
        let options = ShadowOptions { steps: 0..4, horizon: 1, controller: None };
        let report = shadow(&recorded, &[in_use], &options).unwrap();
        let versions: Vec<u64> = report.tracks[0].steps.iter().map(|s| s.model_version).collect();
        assert_eq!(versions, [1, 1, 2, 2]);
        // Version 2 predicts PMV + 0.1, as it rises: exact from step 2 on.
        assert!(report.tracks[0].steps[2..].iter().all(|s| close(s.one_step.unwrap().pmv, 0.0)));
        let check = report.prediction_check.unwrap();
        assert_eq!(check.compared, 4);
        assert!(check.max_abs_difference < 1e-5, "{check:?}");
    }

    #[test]
    fn a_shadow_planner_is_compared_with_the_recorded_actions() {
        let recorded = tiny_recording();
        let candidate = model("candidate", constant_delta_model([0.0; 5]), false);
        // The rule-based policy decides from the forecast's occupancy, as the recorded actions did.
        let options = ShadowOptions { steps: 0..4, horizon: 2, controller: Some(ControllerKind::RuleBased) };
        let report = shadow(&recorded, std::slice::from_ref(&candidate), &options).unwrap();
        let actions = report.tracks[0].actions.unwrap();
        assert_eq!((actions.steps, actions.same_steps), (4, 4), "{actions:?}");
        assert_eq!(actions.mean_abs_heating_k, 0.0);
        // MPPI over the model: setpoints within bounds for every step, compared with the recorded ones.
        let mut recorded = recorded;
        recorded.scenario.controller.samples = 16;
        recorded.scenario.controller.cem.elites = 4;
        let options = ShadowOptions { steps: 1..4, horizon: 2, controller: Some(ControllerKind::Mppi) };
        let report = shadow(&recorded, &[candidate], &options).unwrap();
        let track = &report.tracks[0];
        assert_eq!(track.actions.unwrap().steps, 3);
        for step in &track.steps {
            recorded.building.bounds.validate(step.action.as_ref().unwrap(), 1).unwrap();
        }
        assert_eq!(report.controller.as_deref(), Some("mppi"));
    }

    /// A shadow planner with the run's disagreement penalty gets the members' spread from the
    /// shadow's predictor core, as the service would serve it: over two members that agree only
    /// below 20 °C heating, the penalised plans stay there and differ from the unpenalised ones.
    #[test]
    fn a_shadow_planner_is_penalised_for_the_members_disagreement() {
        let heating = |penalty: f64| -> Vec<f64> {
            // Cold and occupied throughout, so that the reward asks for heat.
            let mut recorded = tiny_recording();
            for obs in recorded.observations.values_mut() {
                obs.zones[0].pmv = -2.0;
                obs.environment.occupied = vec![true];
            }
            for forecast in recorded.forecasts.values_mut() {
                forecast.steps.iter_mut().for_each(|e| e.occupied = vec![true]);
            }
            recorded.scenario.controller.samples = 64;
            recorded.scenario.controller.cem.elites = 8;
            recorded.scenario.controller.disagreement_penalty = penalty;
            // The paper's one-iteration MPPI, whose wide σ reaches the heating that the reward
            // asks for in one step; what is tested is the penalty, not the planner's convergence.
            let mppi = &mut recorded.scenario.controller.mppi;
            (mppi.iterations, mppi.target_ess, mppi.adapted_sigma_floor_c) = (1, 0.0, 0.0);
            let pair = model("pair", mb2c_testkit::disagreeing_pair(2.0), false);
            let options = ShadowOptions { steps: 0..4, horizon: 2, controller: Some(ControllerKind::Mppi) };
            let report = shadow(&recorded, &[pair], &options).unwrap();
            report.tracks[0].steps.iter().map(|s| s.action.as_ref().unwrap().heating_c[0]).collect()
        };
        let (free, penalised) = (heating(0.0), heating(50.0));
        println!("heating without the penalty {free:?}, with it {penalised:?}");
        assert!(free.iter().all(|&h| h > 20.5), "unpenalised heating {free:?}: the reward should ask for heat");
        assert!(penalised.iter().all(|&h| h <= 20.5), "penalised heating {penalised:?} (unpenalised {free:?})");
    }

    /// The report's section: a table row per model, the error plots, and per zone the predicted
    /// temperature and (with a shadow planner) the setpoints, each figure drawing its data.
    #[test]
    fn the_shadow_section_plots_every_model_and_zone() {
        let recorded = tiny_recording();
        let candidate = model("candidate", constant_delta_model([0.5, 0.0, 0.0, 0.0, 0.0]), false);
        let options = ShadowOptions { steps: 0..4, horizon: 2, controller: Some(ControllerKind::RuleBased) };
        let report = shadow(&recorded, &[candidate], &options).unwrap();
        let observations: Vec<Observation> = recorded.observations.values().cloned().collect();
        let html = crate::shadow_report::body(&report, &observations, 1991, 900).unwrap().unwrap();
        for (id, data_marks) in [
            ("shadow-temperature-error", 2),
            ("shadow-pmv-error", 2),
            ("shadow-zone-0-prediction", 2),
            ("shadow-zone-0-actions", 4),
        ] {
            let figure = format!("<figure class=\"plot\" id=\"{id}\" data-marks=\"{data_marks}\">");
            assert!(html.contains(&figure), "no {figure} in\n{html}");
        }
        assert_eq!(html.matches("<figure").count(), 4);
        // The summary row: the candidate's 1-step RMS temperature error (0.6124 °C, as above) and its
        // rule-based actions, all four as recorded.
        assert!(html.contains("<td>candidate</td>") && html.contains("0.612"), "{html}");
        assert!(html.contains("4 of 4"), "{html}");
        // Without a planner there are no action plots; with no model, no section.
        let report = shadow(
            &recorded,
            &[model("c", constant_delta_model([0.0; 5]), false)],
            &ShadowOptions { controller: None, ..options },
        )
        .unwrap();
        let html = crate::shadow_report::body(&report, &observations, 1991, 900).unwrap().unwrap();
        assert!(!html.contains("-actions\"") && html.matches("<figure").count() == 3, "{html}");
        let empty = ShadowReport { tracks: Vec::new(), ..report };
        assert!(crate::shadow_report::body(&empty, &observations, 1991, 900).unwrap().is_none());
    }

    #[test]
    fn days_are_ranges_of_decision_steps() {
        let mut recorded = tiny_recording();
        assert_eq!(recorded.all_steps(), 0..4);
        assert_eq!(recorded.day_steps(0).unwrap(), 0..4);
        assert!(recorded.day_steps(1).unwrap_err().to_string().contains("day 1 is not in it"));
        recorded.observations = (0..=200).map(|t| (t, observation(t % 5))).collect();
        assert_eq!(recorded.day_steps(1).unwrap(), 96..192);
        assert_eq!(recorded.day_steps(2).unwrap(), 192..200);
    }
}
