//! The paper's rule-based campus policy, and the scenario's `[baseline]` variants of it.

use mb2c_msgs::{Forecast, SetpointBounds, SetpointError, Setpoints};
use serde::{Deserialize, Serialize};

use crate::ControlError;
use mb2c_scenario::BaselineSection;

/// Each zone, each step: occupied → `occupied` (heating, cooling) setpoints, else `unoccupied`.
///
/// Decisions use the occupancy of the step ABOUT to start (`forecast.steps[0]`), as the EnergyPlus
/// reference does (it reads the current step's occupant count; deciding on the previous step's
/// count raised discomfort by 37 % in Chicago January). With optimal start, a zone that will be
/// occupied within the next `optimal_start_steps` steps already gets the occupied setpoints (the
/// classic fix for the cold starts after the night setback).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RuleBased {
    /// (heating, cooling) °C while occupied: 21.1 / 23.3 (70 / 74 °F).
    pub occupied: (f64, f64),
    /// (heating, cooling) °C otherwise: 18.3 / 26.7 (65 / 80 °F).
    pub unoccupied: (f64, f64),
    /// Steps of lead before occupancy begins (0 = the paper's policy).
    #[serde(default)]
    pub optimal_start_steps: usize,
}

impl Default for RuleBased {
    fn default() -> Self {
        Self { occupied: (21.1, 23.3), unoccupied: (18.3, 26.7), optimal_start_steps: 0 }
    }
}

impl RuleBased {
    /// The `controller` name to put in `Action`s.
    pub const CONTROLLER_NAME: &'static str = "rule-based";

    /// The scenario's `[baseline]`.
    pub fn from_scenario(baseline: &BaselineSection) -> Self {
        Self {
            occupied: (baseline.occupied_heating_c, baseline.occupied_cooling_c),
            unoccupied: (baseline.unoccupied_heating_c, baseline.unoccupied_cooling_c),
            optimal_start_steps: baseline.optimal_start_steps(),
        }
    }

    /// (heating, cooling) for one zone.
    pub fn setpoints(&self, occupied: bool) -> (f64, f64) {
        if occupied { self.occupied } else { self.unoccupied }
    }

    /// (heating, cooling) for one zone with optimal start: `occupied_at(k)` is the zone's
    /// occupancy `k` steps ahead (0 = the step about to start), `None` past what is known.
    pub fn setpoints_ahead(&self, occupied_at: impl Fn(usize) -> Option<bool>) -> (f64, f64) {
        let soon = (0..=self.optimal_start_steps).map_while(&occupied_at).any(|occupied| occupied);
        self.setpoints(soon)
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

    /// The decision for the step about to start (`forecast.steps[0]`), looking as far ahead in the
    /// forecast as optimal start asks.
    pub fn decide_from_forecast(&self, forecast: &Forecast, out: &mut Setpoints) -> Result<(), ControlError> {
        let zones = forecast.steps.first().ok_or(ControlError::EmptyForecast)?.occupied.len();
        out.heating_c.resize(zones, 0.0);
        out.cooling_c.resize(zones, 0.0);
        for zone in 0..zones {
            (out.heating_c[zone], out.cooling_c[zone]) =
                self.setpoints_ahead(|k| forecast.steps.get(k).and_then(|s| s.occupied.get(zone).copied()));
        }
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
    fn optimal_start_applies_the_occupied_setpoints_ahead_of_occupancy() {
        let policy = RuleBased { optimal_start_steps: 2, ..Default::default() };
        let step = |occupied: Vec<bool>| EnvironmentStep { occupied, ..Default::default() };
        // Zone 0 is occupied two steps ahead, zone 1 three steps ahead (beyond the lead).
        let forecast = Forecast {
            stamp: Stamp::default(),
            steps: vec![
                step(vec![false, false]),
                step(vec![false, false]),
                step(vec![true, false]),
                step(vec![true, true]),
            ],
        };
        let mut out = Setpoints::default();
        policy.decide_from_forecast(&forecast, &mut out).unwrap();
        assert_eq!((out.heating_c, out.cooling_c), (vec![21.1, 18.3], vec![23.3, 26.7]));
        // Without a lead it is the paper's decision on the step about to start.
        let mut paper = Setpoints::default();
        RuleBased::default().decide_from_forecast(&forecast, &mut paper).unwrap();
        assert_eq!(paper.heating_c, vec![18.3, 18.3]);
        // A lead longer than the forecast looks as far as it goes.
        let far = RuleBased { optimal_start_steps: 10, ..Default::default() };
        assert_eq!(far.setpoints_ahead(|k| (k < 2).then_some(false)), (18.3, 26.7));
    }

    #[test]
    fn the_scenario_defaults_are_the_papers_policy() {
        assert_eq!(RuleBased::from_scenario(&BaselineSection::default()), RuleBased::default());
        let tuned = BaselineSection { occupied_heating_c: 21.6, optimal_start_min: 30, ..Default::default() };
        let policy = RuleBased::from_scenario(&tuned);
        assert_eq!((policy.occupied, policy.optimal_start_steps), ((21.6, 23.3), 2));
    }

    #[test]
    fn check_rejects_setpoints_outside_the_bounds() {
        let policy = RuleBased { occupied: (23.0, 24.0), ..Default::default() };
        assert!(matches!(policy.check(&SetpointBounds::default()), Err(SetpointError::HeatingOutOfBounds { .. })));
    }
}
