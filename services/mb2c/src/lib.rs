//! The `mb2c` launcher and command line.
//!
//! - [`compare`]: `mb2c compare`, the paper's six configurations side by side.
//! - [`job`]: `mb2c run`'s main job: collect data and train if there is no model, control, compare with the rule-based baseline.
//! - [`launch`]: one run, the services of a scenario as processes in a fresh domain.
//! - [`inprocess`]: the same cores in one thread, for tests and quick experiments.
//! - [`names`]: run ids and file names from short readable parts.
//! - [`replay`]: a recording back onto the bus.
//! - [`shadow`]: `mb2c shadow`, a recorded run replayed into a candidate model and planner.
//! - [`supervisor`]: child processes, their logs and their exits.
//! - [`train`]: `mb2c train`, the ensemble from recordings.
pub mod cli;
pub mod compare;
pub mod inprocess;
pub mod job;
pub mod launch;
pub mod names;
pub mod replay;
pub mod shadow;
pub mod supervisor;
pub mod train;
