//! The simulated period of an episode and the errors of a simulator step: shared by the embedded
//! model and every backend the simulator service drives.

use mb2c_msgs::SetpointError;

/// The simulated period of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Period {
    /// Calendar year of the first day (sets weekdays; TMY weather is reused every year).
    pub start_year: i32,
    pub start_month: u32,
    pub start_day: u32,
    /// Length in days (may span several years; 29 February is skipped, as EnergyPlus does with TMY files).
    pub days: u32,
}

impl Period {
    /// A whole calendar month of `year`.
    pub fn month(year: i32, month: u32) -> Self {
        const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
        Self { start_year: year, start_month: month, start_day: 1, days: DAYS[(month - 1) as usize] }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("invalid setpoints at step {step}: {source}")]
    Setpoints { step: u64, source: SetpointError },
    #[error("the episode ended after {steps} steps; no further step can be taken")]
    EpisodeOver { steps: u64 },
    /// An occupied zone's conditions lie outside what the comfort model accepts (non-finite or
    /// physically impossible inputs): its PMV is undefined. The observation says NaN, never 0
    /// (which would read as perfect comfort), and the episode cannot go on: every consumer (KPIs,
    /// reward, planner, training data) treats a non-finite value as an error.
    #[error(
        "step {step}: zone {zone} is occupied in conditions the comfort model rejects ({reason}); its PMV is undefined"
    )]
    Comfort { step: u64, zone: String, reason: String },
    #[error("{0}")]
    Backend(String),
}
