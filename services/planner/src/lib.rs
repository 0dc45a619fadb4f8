//! The planners' pure core: MPPI, random shooting, the cross-entropy method and the rule-based
//! controller behind one [`Planner`] interface, over one [`RolloutModel`] interface.
//!
//! No IPC and no clock: the service's shell connects a [`RolloutModel`] (the predictor over shared
//! memory, an in-process ensemble, or cloned simulator states) and passes a clock if it wants the
//! time split. Every buffer the sampling planners use is allocated when they are built (for their
//! configured K × H) and reused; the noise comes from ChaCha streams keyed by (seed, step), one
//! stream per (iteration, sample), so results do not depend on the number of threads.

mod batch;
pub mod cem;
pub mod cost;
pub mod mppi;
pub mod noise;
pub mod plan;
pub mod policy;
pub mod rollout;
pub mod rule_based;
pub mod shooting;
pub mod warm;

pub use batch::noise_seed;
pub use cem::{Cem, CemConfig};
pub use cost::{Cost, QuadraticCost, RewardCost};
pub use mppi::{Mppi, MppiConfig};
pub use noise::NoiseStd;
pub use plan::{
    Clock, CostStats, PlanError, PlanInput, PlanInputBuffers, PlanOutput, Planner, Timing, check_bounds,
};
pub use policy::BasePolicy;
pub use rollout::{
    BatchDynamics, DynamicsRollout, NoModel, RolloutDims, RolloutError, RolloutIo, RolloutModel, RolloutRequest,
    RolloutStats, StepView,
};
pub use rule_based::RuleBased;
pub use shooting::{RandomShooting, RandomShootingConfig};
pub use warm::WarmStart;
