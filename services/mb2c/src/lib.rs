//! The `mb2c` launcher and command line.
//!
//! - [`compare`]: `mb2c compare`, the paper's six configurations side by side.
//! - [`frontier`]: `mb2c frontier`, energy against comfort for rule-based and model-based families.
//! - [`job`]: `mb2c run`'s main job: collect data and train if there is no model, control, compare with the rule-based baseline.
//! - [`learning`]: `mb2c learning-curve`, reward against the data used, PPO and the model-based controllers
//!   ([`learning_report`]: table, parity and convergence points, plots; [`ppo_env`], [`ppo_train`]: PPO on the
//!   embedded building).
//! - [`launch`]: one run, the services of a scenario as processes in a fresh domain.
//! - [`lifecycle`]: services that follow their launcher, logs that survive a closed pipe, leftovers removed.
//! - [`inprocess`]: the same cores in one thread, for tests and quick experiments.
//! - [`names`]: run ids and file names from short readable parts.
//! - [`replay`]: a recording back onto the bus.
//! - [`report`]: `mb2c report`, the HTML report of runs (also written by `run` and `compare`).
//! - [`shadow`]: `mb2c shadow`, a recorded run replayed into a candidate model and planner.
//! - [`supervisor`]: child processes, their logs and their exits.
//! - [`train`]: `mb2c train`, the ensemble from recordings.
pub mod cli;
pub mod compare;
pub mod frontier;
pub mod inprocess;
pub mod job;
pub mod launch;
pub mod learning;
pub mod learning_report;
pub mod lifecycle;
pub mod names;
pub mod ppo_env;
pub mod ppo_train;
pub mod replay;
pub mod report;
pub mod shadow;
pub mod shadow_report;
pub mod supervisor;
pub mod train;
