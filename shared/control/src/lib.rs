//! Rule-based policy, exploration, the paper's reward and the KPIs.
//!
//! - [`rule_based::RuleBased`]: the paper's campus policy (occupied 21.1/23.3 °C, else 18.3/26.7 °C),
//!   or the scenario's `[baseline]` (other setpoints, optimal start).
//! - [`exploration::Exploration`]: seeded, held perturbations of that policy for collecting
//!   training data.
//! - [`reward`]: R = −Σ_zones (ρ·Norm(|PMV|) + Norm(E)) and its comfort-band variant, from the
//!   scenario's `[reward]`, in f64 on zone states and allocation-free f32 on the flat state vector
//!   the planners use.
//! - [`kpi`]: episode and per-day KPIs from a stream of observations, and the table the CLI prints.

pub mod exploration;
pub mod kpi;
pub mod reward;
pub mod rule_based;

pub use exploration::{Exploration, ExplorationConfig, Perturbation};
pub use kpi::{DayKpis, KpiAccumulator, format_table, format_table_named};
pub use reward::{ComfortBand, Reward, RewardF32, RewardNormaliser, RewardWeights};
pub use rule_based::RuleBased;

use mb2c_msgs::SetpointError;

/// What was wrong with a controller's inputs or configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error("observation of step {step}: {what} has {found} entries, expected {expected} (one per zone)")]
    ZoneCount { step: u64, what: &'static str, expected: usize, found: usize },
    #[error("observation of step {step}: {}{field} is {value}, not a finite number", zone_label(.zone))]
    NonFinite { step: u64, zone: Option<usize>, field: &'static str, value: f64 },
    #[error("observation of step {step} arrived after step {previous}; steps must increase")]
    OutOfOrder { previous: u64, step: u64 },
    #[error("invalid {what}: {reason}")]
    InvalidConfig { what: &'static str, reason: String },
    #[error("cannot fit the reward normaliser: {0}")]
    Fit(String),
    #[error("the forecast has no steps, so there is no occupancy to decide on")]
    EmptyForecast,
    #[error("setpoints out of bounds: {0}")]
    Setpoints(#[from] SetpointError),
}

fn zone_label(zone: &Option<usize>) -> String {
    zone.map(|z| format!("zone {z} ")).unwrap_or_default()
}
