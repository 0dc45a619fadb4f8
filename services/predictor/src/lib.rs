//! The predictor service: the learned ensemble behind the planner's rollouts.
//!
//! - [`PredictorCore`] (pure: no IPC, no clock) holds the [`Ensemble`] and its
//!   [`EnsembleWeighter`]. After every real step it compares each member's one-step prediction
//!   of the state just observed with the observation and updates the weights (the paper's
//!   weighting, `weighted` or `uniform`); it answers rollout requests by running
//!   [`Ensemble::rollout_into`] straight into the caller's (shared-memory) output slice (with the
//!   members' disagreement appended, [`Ensemble::rollout_with_disagreement_into`], when the
//!   request's header asks for it); and it
//!   swaps in a new model at a step boundary, restarting the weighting history.
//! - [`order::StepOrder`] feeds it the observations, forecasts and actions in step order however
//!   they arrived, and counts any step that gets no `weights` or `prediction`.
//! - [`shell`] is the bus around it: `obs`/`forecast`/`action`/`model` in, `weights` and
//!   `prediction` out, and the `rollout` batch service.
//!
//! # Which prediction is scored
//! The error of step t → t+1 is that of the prediction from s_t with the action actually applied
//! during step t (`Observation::applied` of step t+1, which differs from the planner's action
//! when the simulator fell back) under the environment of step t (`Observation::environment` of
//! step t+1, equal to `Forecast::steps[0]` of step t). The members are deterministic, so this is
//! exactly the prediction published at step t whenever the planner's action was applied.

pub mod arrival;
pub mod bias;
pub mod order;
pub mod shell;

use arrival::{ArrivalConfig, ArrivalPmv};
use bias::{BiasConfig, HorizonBias};

use mb2c_model::{
    Ensemble, EnsembleMode, EnsembleWeighter, LayoutMismatch, ModelFileError, VariableNames, WeightingConfig,
};
use mb2c_msgs::{
    Action, BuildingInfo, EnsembleWeights, Forecast, Layout, Observation, Prediction, RolloutHeader, RolloutLayout,
    rollout_flags, rollout_status,
};
use mb2c_scenario::{Scenario, Weighting};

/// How the members are weighted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictorSettings {
    /// `Weighted` (the paper) or `Uniform`; a single-network model is always `SingleNetwork`.
    pub mode: EnsembleMode,
    /// History C and discount φ.
    pub weighting: WeightingConfig,
    /// Shares per pool thread of a large rollout (`Ensemble::set_rollout_parts_per_thread`);
    /// `None` keeps the model library's default. The results do not depend on it.
    pub rollout_parts_per_thread: Option<usize>,
    /// The online correction of the rollouts' systematic error ([`bias`]) over this many steps
    /// ahead; `None`: the model's rollouts as they are.
    pub bias: Option<(BiasConfig, usize)>,
    /// The zones' PMV at the start of occupancy from an online comfort map ([`arrival`]);
    /// `None`: the ensemble's PMV everywhere.
    pub arrival: Option<ArrivalConfig>,
}

impl PredictorSettings {
    /// `model.weighting`, `model.weight_history` and `model.weight_discount` of the scenario.
    pub fn from_scenario(scenario: &Scenario) -> Self {
        let mode = match scenario.model.weighting {
            Weighting::Weighted => EnsembleMode::Weighted,
            Weighting::Uniform => EnsembleMode::Uniform,
        };
        Self {
            mode,
            weighting: WeightingConfig {
                history: scenario.model.weight_history,
                discount: scenario.model.weight_discount,
            },
            rollout_parts_per_thread: None,
            bias: (scenario.model.bias_half_life_days > 0.0).then(|| {
                let config = BiasConfig {
                    half_life_days: scenario.model.bias_half_life_days,
                    prior_samples: scenario.model.bias_prior_samples,
                };
                (config, scenario.controller.horizon)
            }),
            arrival: (scenario.model.arrival_pmv_steps > 0).then_some(ArrivalConfig {
                steps: scenario.model.arrival_pmv_steps,
                half_life_days: scenario.model.arrival_pmv_half_life_days,
            }),
        }
    }

    fn split(&self, model: &mut Ensemble) {
        if let Some(parts) = self.rollout_parts_per_thread {
            model.set_rollout_parts_per_thread(parts);
        }
    }
}

impl Default for PredictorSettings {
    fn default() -> Self {
        Self {
            mode: EnsembleMode::Weighted,
            weighting: WeightingConfig::default(),
            rollout_parts_per_thread: None,
            bias: None,
            arrival: None,
        }
    }
}

/// Why the predictor refused a model or a message.
#[derive(Debug, thiserror::Error)]
pub enum PredictorError {
    #[error("model {origin}: {source}")]
    ModelFile {
        origin: String,
        #[source]
        source: ModelFileError,
    },
    #[error("model {origin} (version {version}) does not fit building `{building}`: {source}")]
    Layout {
        origin: String,
        version: u64,
        building: String,
        /// Boxed: keeps the error small on the `Result`s of the hot swap path.
        #[source]
        source: Box<LayoutMismatch>,
    },
    #[error("{message}: {field}")]
    Message { message: String, field: &'static str },
}

/// A rollout request that cannot be served, with the status answered to the client.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message} (status {status})")]
pub struct ServeError {
    pub status: u32,
    pub message: String,
}

impl ServeError {
    fn new(status: u32, message: String) -> Self {
        Self { status, message }
    }
}

/// Reads a model file's bytes and checks that it fits `info`'s building.
pub fn load_model(bytes: &[u8], origin: &str, version: u64, info: &BuildingInfo) -> Result<Ensemble, PredictorError> {
    let model =
        Ensemble::from_bytes(bytes).map_err(|source| PredictorError::ModelFile { origin: origin.into(), source })?;
    check_model(&model, origin, version, info)?;
    Ok(model)
}

/// Errors if `model` was trained for other variables than `info`'s building has.
pub fn check_model(model: &Ensemble, origin: &str, version: u64, info: &BuildingInfo) -> Result<(), PredictorError> {
    let expected = expected_names(info);
    model.names().check_matches(&expected).map_err(|source| PredictorError::Layout {
        origin: origin.into(),
        version,
        building: info.building.clone(),
        source: Box::new(source),
    })
}

fn expected_names(info: &BuildingInfo) -> VariableNames {
    let zones: Vec<String> = info.zones.iter().map(|z| z.name.clone()).collect();
    VariableNames::for_zones(&zones)
}

/// The state s_t of the last observation, kept for the next step's errors and the prediction.
#[derive(Debug, Clone)]
struct Observed {
    step: u64,
    /// Its simulated time (the bias correction's clock).
    sim_time_s: u64,
    state: Vec<f32>,
}

/// The ensemble, its weights and the one-step bookkeeping (see the crate docs).
pub struct PredictorCore {
    layout: Layout,
    info: BuildingInfo,
    settings: PredictorSettings,
    model: Ensemble,
    version: u64,
    weighter: EnsembleWeighter,
    /// A validated model waiting for its step: (model, version, first step it serves).
    staged: Option<(Ensemble, u64, u64)>,
    /// Largest rollout (samples) the buffers are prepared for.
    max_samples: usize,
    observed: Option<Observed>,
    bias: Option<HorizonBias>,
    arrival: Option<ArrivalPmv>,
    // Scratch of the per-step computations, sized once per model.
    next_state: Vec<f32>,
    action: Vec<f32>,
    environment: Vec<f32>,
    member_predictions: Vec<f32>,
    combined: Vec<f32>,
}

impl std::fmt::Debug for PredictorCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PredictorCore")
            .field("zones", &self.layout.zones)
            .field("version", &self.version)
            .field("members", &self.model.member_count())
            .field("staged", &self.staged.as_ref().map(|s| s.1))
            .finish()
    }
}

impl PredictorCore {
    /// A predictor for `info`'s building serving `model` (version `version`), with rollout
    /// buffers for up to `max_samples` samples per request prepared up front.
    pub fn new(
        info: &BuildingInfo,
        settings: PredictorSettings,
        mut model: Ensemble,
        version: u64,
        max_samples: usize,
    ) -> Result<Self, PredictorError> {
        check_model(&model, "in use", version, info)?;
        let layout = Layout::new(info.zones.len());
        settings.split(&mut model);
        model.prepare_rollouts(max_samples.max(1));
        let weighter = weighter_for(&model, &settings);
        let bias = match settings.bias {
            Some((config, horizon)) => {
                let bias = HorizonBias::new(config, horizon, layout.zones, info.step_seconds, layout.action_dim());
                Some(bias.map_err(|message| PredictorError::Message { message, field: "model.bias_half_life_days" })?)
            }
            None => None,
        };
        let arrival = match settings.arrival {
            Some(config) => Some(
                ArrivalPmv::new(config, layout.zones, info.step_seconds)
                    .map_err(|message| PredictorError::Message { message, field: "model.arrival_pmv_steps" })?,
            ),
            None => None,
        };
        let mut core = Self {
            layout,
            info: info.clone(),
            settings,
            model,
            version,
            weighter,
            staged: None,
            max_samples: max_samples.max(1),
            observed: None,
            bias,
            arrival,
            next_state: vec![0.0; layout.state_dim()],
            action: vec![0.0; layout.action_dim()],
            environment: vec![0.0; layout.environment_dim()],
            member_predictions: Vec::new(),
            combined: vec![0.0; layout.state_dim()],
        };
        core.apply_weights();
        Ok(core)
    }

    pub fn model(&self) -> &Ensemble {
        &self.model
    }
    pub fn model_version(&self) -> u64 {
        self.version
    }
    pub fn member_count(&self) -> usize {
        self.model.member_count()
    }
    /// The weights in use (sum 1).
    pub fn weights(&self) -> &[f64] {
        self.weighter.weights()
    }
    /// Version of a model staged for the next step boundary, if any.
    pub fn staged_version(&self) -> Option<u64> {
        self.staged.as_ref().map(|s| s.1)
    }
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Queues `model` to replace the current one at the observation of `apply_step` (or the
    /// next one, if that step has passed): a step boundary, so every rollout of one step uses
    /// the same model, and a fixed one, so every run swaps at the same step. A model that does
    /// not fit the building is refused and the current one stays. A later stage replaces an
    /// earlier one.
    pub fn stage(
        &mut self,
        mut model: Ensemble,
        version: u64,
        apply_step: u64,
        origin: &str,
    ) -> Result<(), PredictorError> {
        check_model(&model, origin, version, &self.info)?;
        // Prepared here (on whichever thread stages it), not at the swap.
        self.settings.split(&mut model);
        model.prepare_rollouts(self.max_samples);
        if let Some((_, replaced, _)) = &self.staged {
            tracing::warn!(replaced, by = version, "a staged model is replaced before its step");
        }
        self.staged = Some((model, version, apply_step));
        Ok(())
    }

    /// Takes in the observation of step t+1: swaps a staged model in, scores every member's
    /// prediction of this state from the previous observation, updates the weights, and
    /// returns the `weights` message. The first observation (or one after a gap) only records
    /// the state: the weights are then those of an empty history.
    pub fn observe(&mut self, obs: &Observation) -> Result<EnsembleWeights, PredictorError> {
        let step = obs.stamp.step;
        if obs.zones.len() != self.layout.zones {
            return Err(PredictorError::Message {
                message: format!(
                    "observation of step {step} has {} zones, the building has {}",
                    obs.zones.len(),
                    self.layout.zones
                ),
                field: "obs.zones",
            });
        }
        if self.staged.as_ref().is_some_and(|s| step >= s.2) {
            let (model, version, apply_step) = self.staged.take().expect("checked above");
            if step > apply_step {
                tracing::warn!(step, apply_step, version, "model swapped in after its step");
            }
            tracing::info!(from = self.version, to = version, step, "new model in use");
            self.model = model;
            self.version = version;
            self.weighter = weighter_for(&self.model, &self.settings);
        }
        self.layout.write_state(&obs.zones, &mut self.next_state);
        let s = self.layout.state_dim();
        let scored = match &self.observed {
            Some(prev) if prev.step + 1 == step && step > 0 => {
                if obs.applied.zones() != self.layout.zones || obs.environment.occupied.len() != self.layout.zones {
                    return Err(PredictorError::Message {
                        message: format!(
                            "observation of step {step} has setpoints or occupancy for the wrong number of zones"
                        ),
                        field: "obs.applied / obs.environment.occupied",
                    });
                }
                self.layout.write_action(&obs.applied, &mut self.action);
                self.layout.write_environment(&obs.environment, prev.sim_time_s, &mut self.environment);
                self.member_predictions.resize(self.model.member_count() * s, 0.0);
                self.model
                    .predict_members_into(&prev.state, &self.action, &self.environment, &mut self.member_predictions)
                    .map_err(|e| PredictorError::Message { message: format!("step {step}: {e}"), field: "model" })?;
                self.weighter
                    .record_prediction(&self.member_predictions, &self.next_state, self.model.delta_std())
                    .map_err(|e| PredictorError::Message { message: format!("step {step}: {e}"), field: "weights" })?;
                true
            }
            _ => false,
        };
        if scored {
            self.apply_weights();
        }
        if let Some(bias) = &mut self.bias {
            bias.observe(
                &mut self.model,
                step,
                obs.stamp.sim_time_s,
                &self.next_state,
                &self.action,
                &self.environment,
            )
            .map_err(|e| PredictorError::Message { message: format!("step {step}: {e}"), field: "bias" })?;
        }
        if let Some(arrival) = &mut self.arrival {
            arrival.observe(obs);
        }
        let sim_time_s = obs.stamp.sim_time_s;
        match &mut self.observed {
            Some(o) => {
                (o.step, o.sim_time_s) = (step, sim_time_s);
                o.state.copy_from_slice(&self.next_state);
            }
            None => self.observed = Some(Observed { step, sim_time_s, state: self.next_state.clone() }),
        }
        Ok(EnsembleWeights {
            stamp: obs.stamp.clone(),
            model_version: self.version,
            weights: self.weighter.weights().to_vec(),
            member_errors: self.weighter.discounted_errors().to_vec(),
        })
    }

    /// The one-step prediction of s_{t+1} from the last observation s_t, the planner's action for
    /// step t and the environment of step t (`forecast.steps[0]`). `None` if the last
    /// observation is not of step t (the action came too late).
    pub fn predict(&mut self, forecast: &Forecast, action: &Action) -> Result<Option<Prediction>, PredictorError> {
        let step = action.stamp.step;
        let Some(prev) = self.observed.as_ref().filter(|o| o.step == step) else {
            return Ok(None);
        };
        if forecast.stamp.step != step {
            return Err(PredictorError::Message {
                message: format!("forecast of step {} paired with the action of step {step}", forecast.stamp.step),
                field: "forecast.stamp.step",
            });
        }
        let Some(env) = forecast.steps.first() else {
            return Err(PredictorError::Message {
                message: format!("forecast of step {step} is empty"),
                field: "forecast.steps",
            });
        };
        if action.setpoints.zones() != self.layout.zones || env.occupied.len() != self.layout.zones {
            return Err(PredictorError::Message {
                message: format!("step {step}: setpoints or occupancy for the wrong number of zones"),
                field: "action.setpoints / forecast.steps[0].occupied",
            });
        }
        self.layout.write_action(&action.setpoints, &mut self.action);
        self.layout.write_environment(env, forecast.stamp.sim_time_s, &mut self.environment);
        let s = self.layout.state_dim();
        self.member_predictions.resize(self.model.member_count() * s, 0.0);
        let model_err = |e: mb2c_model::ShapeError| PredictorError::Message {
            message: format!("step {step}: {e}"),
            field: "model",
        };
        self.model
            .predict_members_into(&prev.state, &self.action, &self.environment, &mut self.member_predictions)
            .map_err(model_err)?;
        self.model.predict_into(&prev.state, &self.action, &self.environment, &mut self.combined).map_err(model_err)?;
        Ok(Some(Prediction {
            stamp: forecast.stamp.clone(),
            model_version: self.version,
            predicted_state: self.combined.iter().map(|&v| f64::from(v)).collect(),
            member_predictions: self.member_predictions.iter().map(|&v| f64::from(v)).collect(),
        }))
    }

    /// Checks a rollout request's header against its payload length, the model and the
    /// capacity; returns its layout.
    pub fn check_request(&self, header: &RolloutHeader, payload_len: usize) -> Result<RolloutLayout, ServeError> {
        let layout = header.layout();
        let (s, a, e) = (self.model.state_dim(), self.model.action_dim(), self.model.environment_dim());
        if (layout.state_dim, layout.action_dim, layout.env_dim) != (s, a, e) {
            return Err(ServeError::new(
                rollout_status::BAD_REQUEST,
                format!(
                    "request {} dimensions (state {}, action {}, environment {}) do not match the model's ({s}, {a}, {e})",
                    header.request_id, layout.state_dim, layout.action_dim, layout.env_dim
                ),
            ));
        }
        if header.flags & !rollout_flags::KNOWN != 0 {
            return Err(ServeError::new(
                rollout_status::BAD_REQUEST,
                format!("request {}: unknown flags {:#x}", header.request_id, header.flags & !rollout_flags::KNOWN),
            ));
        }
        if layout.samples == 0 || layout.horizon == 0 {
            return Err(ServeError::new(
                rollout_status::BAD_REQUEST,
                format!(
                    "request {}: {} samples × {} steps is empty",
                    header.request_id, layout.samples, layout.horizon
                ),
            ));
        }
        if payload_len != layout.request_len() {
            return Err(ServeError::new(
                rollout_status::BAD_REQUEST,
                format!(
                    "request {}: payload has {payload_len} values, {} samples × {} steps need {}",
                    header.request_id,
                    layout.samples,
                    layout.horizon,
                    layout.request_len()
                ),
            ));
        }
        if header.model_version != 0 && header.model_version != self.version {
            tracing::debug!(wanted = header.model_version, serving = self.version, "request for another model version");
        }
        Ok(layout)
    }

    /// Serves one request: runs the rollout straight into `out` (the loaned response payload,
    /// `samples × horizon × S`, then `samples × horizon` of disagreement if the header asks for
    /// it: [`RolloutLayout`]). No allocation once the buffers fit the batch.
    pub fn serve(&mut self, header: &RolloutHeader, request: &[f32], out: &mut [f32]) -> Result<(), ServeError> {
        let layout = self.check_request(header, request.len())?;
        let out_len = out.len();
        let Some((out, disagreement)) = layout.split_response_mut(out) else {
            return Err(ServeError::new(
                rollout_status::CAPACITY,
                format!(
                    "request {}: response buffer has {out_len} values, needs {}",
                    header.request_id,
                    layout.response_len()
                ),
            ));
        };
        let (state, env, actions) = layout
            .split_request(request)
            .ok_or_else(|| ServeError::new(rollout_status::BAD_REQUEST, "payload does not split".into()))?;
        if layout.samples > self.max_samples {
            // Still served (the engine grows its buffers), but the sizing was wrong: say so once.
            tracing::warn!(samples = layout.samples, prepared = self.max_samples, "rollout larger than prepared for");
            self.max_samples = layout.samples;
        }
        let (samples, horizon) = (layout.samples, layout.horizon);
        let rolled_out = match disagreement {
            None => self.model.rollout_into(state, env, actions, samples, horizon, out),
            Some(d) => self.model.rollout_with_disagreement_into(state, env, actions, samples, horizon, out, d),
        };
        rolled_out
            .map_err(|e| ServeError::new(rollout_status::FAILED, format!("request {}: {e}", header.request_id)))?;
        let start_s = self.time_of(header.step);
        if let Some(bias) = &mut self.bias {
            bias.correct(start_s, env, out);
        }
        if let Some(arrival) = &self.arrival {
            arrival.correct(env, horizon, out);
        }
        // A broken model (or weights) must not reach the planner as numbers: say so here.
        if let Some(at) = out.iter().position(|v| !v.is_finite()) {
            let s = layout.state_dim;
            let (k, h, j) = (at / (layout.horizon * s), at / s % layout.horizon, at % s);
            return Err(ServeError::new(
                rollout_status::NON_FINITE,
                format!(
                    "request {} (step {}): model version {} predicted {} for sample {k}, step {h}, state variable {j}",
                    header.request_id, header.step, self.version, out[at]
                ),
            ));
        }
        Ok(())
    }

    /// The simulated time at which step `step` starts, from the last observation's.
    fn time_of(&self, step: u64) -> u64 {
        let (last, time) = self.observed.as_ref().map_or((0, 0), |o| (o.step, o.sim_time_s));
        let dt = u64::from(self.info.step_seconds);
        (time + step.saturating_sub(last) * dt).saturating_sub(last.saturating_sub(step) * dt)
    }

    fn apply_weights(&mut self) {
        // The weighter's weights are finite, ≥ 0 and sum to 1 by construction.
        if let Err(e) = self.model.set_member_weights(self.weighter.weights()) {
            tracing::error!(error = %e, "ensemble weights refused; keeping the previous ones");
        }
    }
}

fn weighter_for(model: &Ensemble, settings: &PredictorSettings) -> EnsembleWeighter {
    let mode = if model.mode() == EnsembleMode::SingleNetwork { EnsembleMode::SingleNetwork } else { settings.mode };
    EnsembleWeighter::new(mode, model.member_count(), settings.weighting)
}

#[cfg(test)]
mod tests;
