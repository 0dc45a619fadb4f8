//! The trainer: datasets from recordings, offline training and evaluation of the ensemble
//! dynamics model (ENN), and the in-situ trainer service.
//!
//! - [`dataset`]: (s_t, a_t, e_t, s_{t+1}) from one or more MCAP recordings, aligned by step
//!   across file boundaries, gaps skipped and counted.
//! - [`evaluate`]: one-step and open-loop H-step errors (zone temperature, PMV, energy) with the
//!   paper's online weighting or uniform averaging.
//! - [`offline`]: `mb2c train`'s core: the newest days held out, the rest trained on.
//! - [`insitu`]: the in-situ trainer's pure core (window, schedule, retraining, acceptance).
//! - [`shell`]: the `trainer` service on the bus.

pub mod dataset;
pub mod evaluate;
pub mod insitu;
pub mod offline;
pub mod priority;
pub mod shell;

pub use dataset::{DataError, RecordedData, SkipReport, Transitions, assemble, from_recordings};
pub use evaluate::{Combination, Evaluation, GroupErrors, evaluate};
pub use insitu::{InSituConfig, InSituTrainer, RetrainJob, RetrainOutcome, accepts, run_job};
pub use offline::{OfflineConfig, OfflineError, OfflineOutcome, format_report, train_offline};

#[cfg(test)]
pub(crate) mod testdata;
