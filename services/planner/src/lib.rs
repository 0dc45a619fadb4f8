//! The planners' pure core: MPPI, random shooting, the cross-entropy method and the rule-based
//! controller behind one [`Planner`] interface, over one [`RolloutModel`] interface.
//!
//! - [`RolloutModel`]: rolls K action sequences of H steps out from one state under one forecast.
//!   One call lends the planner the request buffer to write the actions into and the response
//!   buffer to read the predictions from, so a shared-memory client can hand out its loaned
//!   request and received response with no copy (see [`rollout`]). In-process implementations:
//!   [`DynamicsRollout`] over any batched [`BatchDynamics`] (e.g. cloned simulator states),
//!   [`EnsembleRollout`] over the learned ensemble, [`GroundTruthRollouts`] over cloned states of
//!   the embedded simulator, kept in lockstep with the observations.
//! - [`Cost`]: a per-step cost summed over the horizon; [`RewardCost`] is the paper's reward
//!   negated (C_k = Σ_t −R(ŝ_{t+1}, occupancy_t)).
//! - [`Mppi`] (Algorithm 1 of the paper, with the weights' −1/λ restored and projected noise),
//!   [`RandomShooting`], [`Cem`], [`RuleBased`] (`mb2c_control`'s campus policy) and
//!   [`Exploration`] (seeded perturbations of it, for collecting training data), all
//!   [`Planner`]s: [`PlanInput`] in, [`PlanOutput`] out (convertible to the `plan` message).
//!
//! No IPC and no clock: the service's shell connects a model and passes a monotonic clock if it
//! wants the model/selection time split. Every buffer the sampling planners use is allocated when
//! they are built (for their configured K × H) and reused, so steady-state plans allocate nothing.
//! The noise comes from ChaCha streams keyed by (seed, step), one stream per (iteration, sample),
//! and every reduction runs in a fixed order, so results do not depend on the number of threads.
//! Every sample and every planned action satisfies the bounds and the deadband.

mod batch;
pub mod cem;
/// The scenario's controller and the decision core shared by the service and in-process runs.
pub mod controllers;
pub mod cost;
pub mod ensemble;
pub mod exploration;
/// Rollouts through cloned embedded-simulator states (the ground-truth model).
pub mod ground_truth;
pub mod mppi;
pub mod noise;
pub mod plan;
pub mod policy;
/// A PPO policy as a controller.
pub mod ppo;
/// Rollouts served by the predictor process over the bus.
pub mod remote;
pub mod rollout;
pub mod rule_based;
/// The planner service (bus shell).
pub mod shell;
pub mod shooting;
pub mod warm;

pub use batch::noise_seed;
pub use cem::{Cem, CemConfig};
pub use cost::{Cost, QuadraticCost, RewardCost};
pub use ensemble::EnsembleRollout;
pub use exploration::Exploration;
pub use ground_truth::GroundTruthRollouts;
pub use mppi::{Mppi, MppiConfig};
pub use noise::NoiseStd;
pub use plan::{Clock, CostStats, PlanError, PlanInput, PlanInputBuffers, PlanOutput, Planner, Timing, check_bounds};
pub use policy::BasePolicy;
pub use ppo::PpoPlanner;
pub use rollout::{
    BatchDynamics, DynamicsRollout, NoModel, RolloutDims, RolloutError, RolloutIo, RolloutModel, RolloutRequest,
    RolloutStats, StepView,
};
pub use rule_based::RuleBased;
pub use shooting::{RandomShooting, RandomShootingConfig};
pub use warm::WarmStart;
