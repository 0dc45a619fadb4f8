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
    #[error("{0}")]
    Backend(String),
}
