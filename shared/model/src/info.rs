//! How and on what an ensemble was trained: the training configuration, the data and the
//! validation metrics. A model file keeps them ([`TrainingInfo`]); [`crate::train()`] fills them
//! in and [`crate::Ensemble`] carries them, so both modules depend on this one and not on each
//! other.

use crate::dataset::{DataRange, DatasetError};
use crate::mlp::AdamConfig;
use crate::weighting::EnsembleMode;
use serde::{Deserialize, Serialize};

/// How and on what an ensemble was trained (kept in the model file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    pub config: TrainConfig,
    /// Rows and times of the whole dataset (training and validation).
    pub data_range: Option<DataRange>,
    pub train_rows: u64,
    pub validation_rows: u64,
    pub metrics: Option<ValidationMetrics>,
}

impl TrainingInfo {
    /// The record of an ensemble that was not trained (built from given weights: tests, benches,
    /// test doubles).
    pub fn untrained() -> Self {
        Self { config: TrainConfig::default(), data_range: None, train_rows: 0, validation_rows: 0, metrics: None }
    }
}

/// Stop a member when its validation loss has not improved for `patience` epochs, and keep its
/// best weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EarlyStopping {
    pub patience: usize,
    /// An improvement smaller than this (relative) does not reset the patience (the best weights
    /// are still kept).
    pub min_relative_improvement: f64,
}

/// Longest multi-step loss (each step keeps a workspace of activations for the backward pass).
pub const MAX_ROLLOUT_STEPS: usize = 48;

/// Largest [`TrainConfig::min_steps`] (hours of training per member on any data).
pub const MAX_MIN_STEPS: usize = 1_000_000;

/// Hyper-parameters of training (defaults: the paper's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub members: usize,
    pub hidden: Vec<usize>,
    pub adam: AdamConfig,
    pub batch_size: usize,
    pub epochs: usize,
    /// At least this many Adam steps per member: when `epochs` passes over the training rows give
    /// fewer, the epochs grow to ⌈min_steps / batches per epoch⌉ (0: exactly `epochs`, the
    /// paper's). A fixed 40 epochs is 40 steps on a week of data and 2 200 on a year; the model
    /// file records the epochs trained.
    pub min_steps: usize,
    /// Share of rows held out for validation (seeded random split).
    pub validation_fraction: f64,
    pub seed: u64,
    /// Off by default (the paper trains a fixed 40 epochs).
    pub early_stopping: Option<EarlyStopping>,
    pub mode: EnsembleMode,
    /// Steps of the multi-step (rollout) loss: each training row starts a rollout of up to this
    /// many steps through the following rows, the member feeding its own predicted state back in,
    /// and the loss is ½‖ŝ − s‖² (in Δstate standard deviations) averaged over every step. 1 is
    /// the paper's one-step loss.
    pub rollout_steps: usize,
    /// Each member trains on its own bootstrap resample of the training rows (drawn with
    /// replacement from its own stream) instead of all of them in another order.
    pub bootstrap: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            members: 5,
            hidden: vec![200, 200],
            adam: AdamConfig::default(),
            batch_size: 512,
            epochs: 40,
            min_steps: 0,
            validation_fraction: 0.2,
            seed: 0,
            early_stopping: None,
            mode: EnsembleMode::Weighted,
            rollout_steps: 1,
            bootstrap: false,
        }
    }
}

impl TrainConfig {
    /// The epochs a member trains on `train_rows` rows: `epochs`, or more when that gives fewer
    /// than `min_steps` Adam steps (one step per batch; the last batch of an epoch may be short).
    pub fn epochs_for(&self, train_rows: usize) -> usize {
        let batches = train_rows.div_ceil(self.batch_size.clamp(1, train_rows.max(1))).max(1);
        self.epochs.max(self.min_steps.div_ceil(batches))
    }

    /// The "MB-DNN" baseline: one deterministic network.
    pub fn single_network() -> Self {
        Self { members: 1, mode: EnsembleMode::SingleNetwork, ..Self::default() }
    }

    /// Every field checked, with the field named.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |field: &'static str, reason: String| Err(TrainError::Config { field, reason });
        if self.members == 0 {
            return bad("members", "must be at least 1".into());
        }
        if self.mode == EnsembleMode::SingleNetwork && self.members != 1 {
            return bad("members", format!("is {}, but the single-network mode has exactly one", self.members));
        }
        if self.hidden.contains(&0) {
            return bad("hidden", format!("{:?} has a layer of width 0", self.hidden));
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1".into());
        }
        if self.epochs == 0 {
            return bad("epochs", "must be at least 1".into());
        }
        if self.min_steps > MAX_MIN_STEPS {
            return bad("min_steps", format!("{} is above {MAX_MIN_STEPS}", self.min_steps));
        }
        if !(1..=MAX_ROLLOUT_STEPS).contains(&self.rollout_steps) {
            return bad("rollout_steps", format!("{} is not within 1..={MAX_ROLLOUT_STEPS}", self.rollout_steps));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return bad("validation_fraction", format!("{} is not in [0, 1)", self.validation_fraction));
        }
        let AdamConfig { learning_rate, beta1, beta2, epsilon } = self.adam;
        if !(learning_rate.is_finite() && learning_rate > 0.0) {
            return bad("adam.learning_rate", format!("{learning_rate} is not a positive number"));
        }
        if !((0.0..1.0).contains(&beta1) && (0.0..1.0).contains(&beta2)) {
            return bad("adam.beta1/beta2", format!("{beta1}, {beta2} must be in [0, 1)"));
        }
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return bad("adam.epsilon", format!("{epsilon} is not a positive number"));
        }
        if let Some(es) = self.early_stopping {
            if self.validation_fraction == 0.0 {
                return bad("early_stopping", "needs a validation split (validation_fraction > 0)".into());
            }
            if es.patience == 0 {
                return bad("early_stopping.patience", "must be at least 1".into());
            }
        }
        Ok(())
    }
}

/// Why training could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    #[error("training configuration: `{field}` {reason}")]
    Config { field: &'static str, reason: String },
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("member {member} diverged in epoch {epoch}: the training loss is {loss}")]
    Diverged { member: usize, epoch: usize, loss: f64 },
    #[error("cannot assemble the ensemble: {0}")]
    Assemble(String),
}

/// Errors per state variable on the validation rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariableErrors {
    /// Mean squared error of the normalised Δstate.
    pub normalised_mse: Vec<f64>,
    /// Mean squared error of the next state in the variable's own units (squared): Δ errors
    /// de-normalised, which equal next-state errors because s is known.
    pub mse: Vec<f64>,
}

/// One member after training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemberMetrics {
    pub epochs_trained: usize,
    /// Training loss of the last epoch trained (normalised, ½‖·‖² per row).
    pub train_loss: f64,
    /// Validation loss of the weights kept (normalised, ½‖·‖² per row).
    pub validation_loss: f64,
    pub errors: VariableErrors,
}

/// Validation metrics of every member and of the uniformly averaged ensemble.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationMetrics {
    pub rows: u64,
    pub state_names: Vec<String>,
    pub members: Vec<MemberMetrics>,
    pub ensemble_loss: f64,
    pub ensemble: VariableErrors,
}

impl ValidationMetrics {
    /// Named scalar metrics (for `ModelUpdate::metrics`).
    pub fn summary(&self) -> Vec<(String, f64)> {
        let mut out = vec![("val_loss".to_string(), self.ensemble_loss)];
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        out.push(("val_mse_normalised".into(), mean(&self.ensemble.normalised_mse)));
        for (i, m) in self.members.iter().enumerate() {
            out.push((format!("member{i}/val_loss"), m.validation_loss));
        }
        for (name, mse) in self.state_names.iter().zip(&self.ensemble.mse) {
            out.push((format!("{name}/val_mse"), *mse));
        }
        out
    }
}
