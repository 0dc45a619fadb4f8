//! The ensemble of environment-conditioned neural networks (ENN): layers, training, weighting,
//! model files.
//!
//! - [`mlp`]: dense ReLU networks on row-major f32 batches (forward, backward, Xavier, Adam), all
//!   buffers in a [`Workspace`] allocated once; [`PackedMlp`] ([`kernel`]) the rollouts' AVX-512 / AVX2 path.
//! - [`Dataset`]: transitions (s, a, e, s') with variable names and step indices; [`Normalisation`]
//!   from the training split.
//! - [`info`]: what a model records of its training (configuration, data, validation metrics).
//! - [`train()`]: the paper's training (Adam, batch 512, 40 epochs, ½‖Δs − f‖²), members in parallel,
//!   bit-identical for the same data and seed.
//! - [`Ensemble`]: per-member and combined one-step predictions, batched rollouts split across the
//!   cores; [`EnsembleWeighter`]: the paper's weights from recent accuracy.
//! - [`file`]: the versioned model file.
//!
//! Vector layouts follow `mb2c_msgs::layout`: input = [state, action, environment].

pub mod dataset;
pub mod ensemble;
pub mod file;
pub mod info;
pub mod kernel;
pub mod linalg;
pub mod mlp;
mod rollout_loss;
pub mod train;
pub mod weighting;

pub use dataset::{DataRange, Dataset, DatasetError, LayoutMismatch, Normalisation, VariableNames, split_rows};
pub use ensemble::{Ensemble, PARTS_PER_THREAD};
pub use file::{FORMAT_VERSION, FrameError, ModelFileError, ModelPayload, frame, unframe};
pub use info::{
    EarlyStopping, MAX_MIN_STEPS, MAX_ROLLOUT_STEPS, MemberMetrics, TrainConfig, TrainError, TrainingInfo,
    ValidationMetrics, VariableErrors,
};
pub use mlp::{Adam, AdamConfig, Mlp, MlpShape, PackedMlp, Workspace};
pub use train::{TrainProgress, train};
pub use weighting::{EnsembleMode, EnsembleWeighter, ShapeError, WeightingConfig, weights_from_errors};

// ChaCha8 streams of the training seed, one purpose each, so that no two draw the same numbers.
pub(crate) const SPLIT_STREAM: u64 = 1;
/// Member i's initialisation uses stream `INIT_STREAM + i`.
pub(crate) const INIT_STREAM: u64 = 1 << 32;
/// Member i's minibatch order uses stream `SHUFFLE_STREAM + i`.
pub(crate) const SHUFFLE_STREAM: u64 = 2 << 32;
/// Member i's bootstrap resample uses stream `BOOTSTRAP_STREAM + i`.
pub(crate) const BOOTSTRAP_STREAM: u64 = 3 << 32;
