//! The interface every simulator backend implements (embedded RC model, EnergyPlus).
//!
//! A backend is a pure, deterministic core: no IPC, no wall clock. The simulator service's shell
//! drives it: publish `info()`, then each step publish `observation()` and `forecast()`, wait for
//! an action, `step()`.

use mb2c_msgs::{BuildingInfo, Forecast, Observation, SetpointError, Setpoints};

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

/// One simulated building for one episode.
pub trait Backend: Send {
    /// Static description of the building, zones, bounds and episode length.
    fn info(&self) -> &BuildingInfo;
    /// The observation of the current step (step 0 before any `step`).
    fn observation(&self) -> &Observation;
    /// Ground-truth environment for the next `horizon` steps, written into `out` (reused, so that
    /// the per-step path allocates nothing once warmed up). Shorter near the episode end.
    fn forecast_into(&self, horizon: usize, out: &mut Forecast);
    /// Applies `setpoints` for one control step and advances. Rejects invalid setpoints (bounds,
    /// deadband, zone count) with an error and leaves the state unchanged. `fallback` marks the
    /// step as driven by the rule-based fallback in the next observation.
    fn step(&mut self, setpoints: &Setpoints, fallback: bool) -> Result<&Observation, SimError>;
    /// Steps taken so far.
    fn steps_taken(&self) -> u64;
    fn is_done(&self) -> bool {
        self.steps_taken() >= self.info().episode_steps
    }
    /// Convenience: an owned forecast.
    fn forecast(&self, horizon: usize) -> Forecast {
        let mut f = Forecast { stamp: self.observation().stamp.clone(), steps: Vec::new() };
        self.forecast_into(horizon, &mut f);
        f
    }
}
