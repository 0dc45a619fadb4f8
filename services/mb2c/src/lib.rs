//! The `mb2c` launcher and command line.
//!
//! - [`launch`]: `mb2c run`, the services of a scenario as processes in a fresh domain.
//! - [`inprocess`]: the same cores in one thread, for tests and quick experiments.
//! - [`replay`]: a recording back onto the bus.
//! - [`supervisor`]: child processes, their logs and their exits.
//! - [`train`]: `mb2c train`, the ensemble from recordings.
pub mod cli;
pub mod inprocess;
pub mod launch;
pub mod replay;
pub mod supervisor;
pub mod train;
