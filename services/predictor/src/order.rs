//! Step order of the predictor's inputs: observations, forecasts and actions arrive on three
//! topics and, after the predictor was descheduled, several steps of each can be waiting at
//! once. [`StepOrder`] feeds them to the [`PredictorCore`] as the steps happened (obs t,
//! action t, obs t+1, …) and hands out what to publish, so that
//! - every observation gives exactly one `weights` message, in step order;
//! - every action that arrives before the next step's observation is handled gives exactly one
//!   `prediction` (of the state it leads to), in step order;
//! - anything else (a step missing from the observations, an action without its forecast or
//!   for a step already past) is a *gap*: logged as a warning and counted in [`StepCounts`],
//!   never lost silently.
//!
//! Nothing is dropped for lack of room: the queues hold what the bus delivered (at most the
//! topics' subscriber buffers) and are emptied every time the shell turns.

use crate::PredictorCore;
use mb2c_msgs::{Action, EnsembleWeights, Forecast, Observation, Prediction};
use std::collections::VecDeque;

/// A message for the shell to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    Weights(EnsembleWeights),
    Prediction(Prediction),
}

/// What went through, and every gap; the shell logs them at the end of the episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepCounts {
    pub observations: u64,
    pub weights: u64,
    pub actions: u64,
    pub predictions: u64,
    /// Steps missing between consecutive observations (e.g. obs 4 after obs 2 counts 1), plus
    /// observations that repeat or go back in time.
    pub observation_gaps: u64,
    /// Observations the core refused (malformed; logged as errors).
    pub observations_refused: u64,
    /// Actions that got no prediction: no forecast of their step, a step already past, or a
    /// prediction error.
    pub predictions_missed: u64,
}

impl StepCounts {
    /// True if nothing was missed: one weights per observation, one prediction per action.
    pub fn is_complete(&self) -> bool {
        self.observation_gaps == 0
            && self.observations_refused == 0
            && self.predictions_missed == 0
            && self.weights == self.observations
            && self.predictions == self.actions
    }
}

/// The queues between the bus and the core (see the module docs).
#[derive(Debug, Default)]
pub struct StepOrder {
    pending_obs: VecDeque<Observation>,
    /// Forecasts of steps whose action may still come (older ones are pruned at each observation).
    forecasts: VecDeque<Forecast>,
    last_observed: Option<u64>,
    counts: StepCounts,
}

impl StepOrder {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn counts(&self) -> StepCounts {
        self.counts
    }

    /// The step of the last observation handed to the core.
    pub fn last_observed(&self) -> Option<u64> {
        self.last_observed
    }

    /// Queues an observation; it is used once every action of an earlier step that is already
    /// there has been (see [`Self::action`] and [`Self::flush`]).
    pub fn observation(&mut self, obs: Observation) {
        self.counts.observations += 1;
        self.pending_obs.push_back(obs);
    }

    /// Keeps a forecast for the action of its step.
    pub fn forecast(&mut self, forecast: Forecast) {
        self.forecasts.push_back(forecast);
    }

    /// Handles an action: first the queued observations up to its step, then its prediction.
    pub fn action<E>(
        &mut self,
        core: &mut PredictorCore,
        action: &Action,
        publish: &mut impl FnMut(Output) -> Result<(), E>,
    ) -> Result<(), E> {
        self.counts.actions += 1;
        let step = action.stamp.step;
        while self.pending_obs.front().is_some_and(|o| o.stamp.step <= step) {
            let obs = self.pending_obs.pop_front().expect("checked");
            self.observe(core, &obs, publish)?;
        }
        let Some(at) = self.forecasts.iter().position(|f| f.stamp.step == step) else {
            self.counts.predictions_missed += 1;
            tracing::warn!(
                step,
                missed = self.counts.predictions_missed,
                "no forecast of this action's step: no prediction"
            );
            return Ok(());
        };
        let forecast = self.forecasts.remove(at).expect("found");
        match core.predict(&forecast, action) {
            Ok(Some(prediction)) => {
                self.counts.predictions += 1;
                publish(Output::Prediction(prediction))?;
            }
            Ok(None) => {
                self.counts.predictions_missed += 1;
                tracing::warn!(step, observed = ?self.last_observed, missed = self.counts.predictions_missed, "action for a step already past: no prediction");
            }
            Err(e) => {
                self.counts.predictions_missed += 1;
                tracing::error!(error = %e, missed = self.counts.predictions_missed, "no prediction");
            }
        }
        Ok(())
    }

    /// Uses every queued observation (no action of an earlier step is waiting any more).
    pub fn flush<E>(
        &mut self,
        core: &mut PredictorCore,
        publish: &mut impl FnMut(Output) -> Result<(), E>,
    ) -> Result<(), E> {
        while let Some(obs) = self.pending_obs.pop_front() {
            self.observe(core, &obs, publish)?;
        }
        Ok(())
    }

    fn observe<E>(
        &mut self,
        core: &mut PredictorCore,
        obs: &Observation,
        publish: &mut impl FnMut(Output) -> Result<(), E>,
    ) -> Result<(), E> {
        let step = obs.stamp.step;
        if let Some(last) = self.last_observed
            && step != last + 1
        {
            // A lost or reordered observation: the core then only records the state (no score).
            let missing = if step > last { step - last - 1 } else { 1 };
            self.counts.observation_gaps += missing;
            tracing::warn!(after = last, step, gaps = self.counts.observation_gaps, "observations are not consecutive");
        }
        self.last_observed = Some(step);
        // Forecasts of earlier steps can only serve actions that are now too late.
        while self.forecasts.front().is_some_and(|f| f.stamp.step < step) {
            self.forecasts.pop_front();
        }
        match core.observe(obs) {
            Ok(weights) => {
                self.counts.weights += 1;
                publish(Output::Weights(weights))
            }
            Err(e) => {
                self.counts.observations_refused += 1;
                tracing::error!(error = %e, "observation not used");
                Ok(())
            }
        }
    }
}
