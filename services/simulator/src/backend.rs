//! The interface every simulator backend implements (embedded RC model, EnergyPlus).
//!
//! A backend is a pure, deterministic core: no IPC, no wall clock. The simulator service's shell
//! drives it: publish `info()`, then each step publish `observation()` and `forecast()`, wait for
//! an action, `step()`.

use mb2c_building::EmbeddedSimulator;
use mb2c_msgs::{BuildingInfo, Forecast, Observation, Setpoints};

pub use mb2c_building::{Period, SimError};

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

/// The embedded model's own methods, behind the service's interface.
impl Backend for EmbeddedSimulator {
    fn info(&self) -> &BuildingInfo {
        EmbeddedSimulator::info(self)
    }
    fn observation(&self) -> &Observation {
        EmbeddedSimulator::observation(self)
    }
    fn forecast_into(&self, horizon: usize, out: &mut Forecast) {
        EmbeddedSimulator::forecast_into(self, horizon, out)
    }
    fn step(&mut self, setpoints: &Setpoints, fallback: bool) -> Result<&Observation, SimError> {
        EmbeddedSimulator::step(self, setpoints, fallback)
    }
    fn steps_taken(&self) -> u64 {
        EmbeddedSimulator::steps_taken(self)
    }
}
