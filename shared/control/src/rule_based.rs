//! The paper's rule-based campus policy.

use mb2c_msgs::{Forecast, SetpointBounds, SetpointError, Setpoints};
use serde::{Deserialize, Serialize};

use crate::ControlError;

/// Each zone, each step: occupied → `occupied` (heating, cooling) setpoints, else `unoccupied`.
///
/// Decisions use the occupancy of the step ABOUT to start (`forecast.steps[0]`), as the EnergyPlus
/// reference does (it reads the current step's occupant count; deciding on the previous step's
/// count raised discomfort by 37 % in Chicago January).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RuleBased {
    /// (heating, cooling) °C while occupied: 21.1 / 23.3 (70 / 74 °F).
    pub occupied: (f64, f64),
    /// (heating, cooling) °C otherwise: 18.3 / 26.7 (65 / 80 °F).
    pub unoccupied: (f64, f64),
}

impl Default for RuleBased {
    fn default() -> Self {
        Self { occupied: (21.1, 23.3), unoccupied: (18.3, 26.7) }
    }
}

impl RuleBased {
    /// The `controller` name to put in `Action`s.
    pub const CONTROLLER_NAME: &'static str = "rule-based";

    /// (heating, cooling) for one zone.
    pub fn setpoints(&self, occupied: bool) -> (f64, f64) {
        if occupied { self.occupied } else { self.unoccupied }
    }

    /// Writes one pair of setpoints per zone into `out` (resized to `occupied.len()`; no
    /// allocation once it has that size).
    pub fn decide(&self, occupied: &[bool], out: &mut Setpoints) {
        out.heating_c.resize(occupied.len(), 0.0);
        out.cooling_c.resize(occupied.len(), 0.0);
        for ((&occ, h), c) in occupied.iter().zip(&mut out.heating_c).zip(&mut out.cooling_c) {
            (*h, *c) = self.setpoints(occ);
        }
    }

    /// [`RuleBased::decide`] on the occupancy of the step about to start (`forecast.steps[0]`).
    pub fn decide_from_forecast(&self, forecast: &Forecast, out: &mut Setpoints) -> Result<(), ControlError> {
        let next = forecast.steps.first().ok_or(ControlError::EmptyForecast)?;
        self.decide(&next.occupied, out);
        Ok(())
    }

    /// Checks that both pairs of setpoints satisfy `bounds` (limits and deadband).
    pub fn check(&self, bounds: &SetpointBounds) -> Result<(), SetpointError> {
        for (h, c) in [self.occupied, self.unoccupied] {
            bounds.validate(&Setpoints { heating_c: vec![h], cooling_c: vec![c] }, 1)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use mb2c_msgs::{EnvironmentStep, Stamp};

    use super::*;

    #[test]
    fn occupied_zones_get_comfort_setpoints_and_the_others_setback() {
        let policy = RuleBased::default();
        let mut out = Setpoints::default();
        policy.decide(&[true, false, true, false, false], &mut out);
        assert_eq!(out.heating_c, vec![21.1, 18.3, 21.1, 18.3, 18.3]);
        assert_eq!(out.cooling_c, vec![23.3, 26.7, 23.3, 26.7, 26.7]);
        assert!(SetpointBounds::default().validate(&out, 5).is_ok());
        assert!(policy.check(&SetpointBounds::default()).is_ok());
    }

    #[test]
    fn decide_reuses_the_buffers() {
        let policy = RuleBased::default();
        let mut out = Setpoints::uniform(3, 0.0, 0.0);
        let (h, c) = (out.heating_c.as_ptr(), out.cooling_c.as_ptr());
        policy.decide(&[false, true, false], &mut out);
        assert_eq!((out.heating_c.as_ptr(), out.cooling_c.as_ptr()), (h, c));
        assert_eq!(out.heating_c, vec![18.3, 21.1, 18.3]);
        // A different zone count resizes.
        policy.decide(&[true], &mut out);
        assert_eq!(out, Setpoints { heating_c: vec![21.1], cooling_c: vec![23.3] });
    }

    #[test]
    fn decides_on_the_step_about_to_start() {
        let policy = RuleBased::default();
        let step = |occupied: Vec<bool>| EnvironmentStep { occupied, ..Default::default() };
        let forecast =
            Forecast { stamp: Stamp::default(), steps: vec![step(vec![true, false]), step(vec![false, true])] };
        let mut out = Setpoints::default();
        policy.decide_from_forecast(&forecast, &mut out).unwrap();
        assert_eq!(out.heating_c, vec![21.1, 18.3]);
        let empty = Forecast { stamp: Stamp::default(), steps: vec![] };
        assert_eq!(policy.decide_from_forecast(&empty, &mut out), Err(ControlError::EmptyForecast));
    }

    #[test]
    fn check_rejects_setpoints_outside_the_bounds() {
        let policy = RuleBased { occupied: (23.0, 24.0), ..Default::default() };
        assert!(matches!(policy.check(&SetpointBounds::default()), Err(SetpointError::HeatingOutOfBounds { .. })));
    }
}
