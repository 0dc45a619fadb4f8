//! What the policy sees of the building and how its sample becomes setpoints.
//!
//! Observation: the state vector (`mb2c_msgs::layout`, per zone T, RH, PMV, heating and cooling
//! kWh of the step just ended) followed by the forecast rows at a few offsets ahead (weather and
//! occupancy: the occupancy ahead tells the policy when people arrive, which pre-heating needs).
//! The same flat vectors the planners get ([`crate`] users fill them with the planner's input
//! buffers), so training and control see identical numbers.
//!
//! Action: the Gaussian's sample u ∈ ℝ^{2Z}, zone-major (heating, cooling). Each component is
//! clipped to [−1, 1] and mapped affinely onto its bound ([−1, 1] → [min, max]); then the zone's
//! pair is projected onto the deadband (`SetpointBounds::project`). The log-probability is that of
//! the unclipped sample u under the Gaussian (Stable-Baselines3's choice for a clipped Box action
//! space): the clipping belongs to the environment, so the ratio of new and old probabilities
//! stays exact.

use mb2c_msgs::{Layout, SetpointBounds};
use serde::{Deserialize, Serialize};

/// Which forecast rows (offsets in steps from the current one) the observation holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeatureLayout {
    pub zones: usize,
    pub forecast_offsets: Vec<usize>,
}

impl FeatureLayout {
    /// Now, the next 30 min, 1 h, 2 h and 4 h ahead.
    pub const DEFAULT_OFFSETS: [usize; 6] = [0, 1, 2, 4, 8, 16];

    pub fn new(zones: usize) -> Self {
        Self { zones, forecast_offsets: Self::DEFAULT_OFFSETS.to_vec() }
    }

    /// Values per forecast row: the weather, the time of day and one occupancy flag per zone.
    pub fn environment_dim(&self) -> usize {
        Layout::new(self.zones).environment_dim()
    }

    pub fn observation_dim(&self) -> usize {
        Layout::new(self.zones).state_dim() + self.forecast_offsets.len() * self.environment_dim()
    }

    pub fn action_dim(&self) -> usize {
        2 * self.zones
    }

    /// Forecast steps the observation needs (the largest offset + 1).
    pub fn forecast_steps(&self) -> usize {
        self.forecast_offsets.iter().max().map_or(1, |m| m + 1)
    }

    /// Writes the observation from the flat state and forecast environment (`h` rows of
    /// [`FeatureLayout::environment_dim`]; a row beyond the forecast's end repeats its last row).
    pub fn write_observation(&self, state: &[f32], forecast_env: &[f32], out: &mut [f32]) -> Result<(), String> {
        let sd = Layout::new(self.zones).state_dim();
        let ed = self.environment_dim();
        if state.len() != sd {
            return Err(format!("the state has {} values, the policy's layout {sd}", state.len()));
        }
        let rows = forecast_env.len() / ed;
        if rows == 0 || !forecast_env.len().is_multiple_of(ed) {
            return Err(format!("the forecast has {} values, not a positive multiple of {ed}", forecast_env.len()));
        }
        if out.len() != self.observation_dim() {
            return Err(format!("observation buffer of {} values, needs {}", out.len(), self.observation_dim()));
        }
        out[..sd].copy_from_slice(state);
        for (k, &offset) in self.forecast_offsets.iter().enumerate() {
            let r = offset.min(rows - 1);
            out[sd + k * ed..sd + (k + 1) * ed].copy_from_slice(&forecast_env[r * ed..(r + 1) * ed]);
        }
        Ok(())
    }
}

/// Maps the policy's sample to setpoints, zone-major (heating, cooling) into `out` (2Z values);
/// the result always passes `bounds.validate`.
pub fn setpoints_from_action(action: &[f32], bounds: &SetpointBounds, out: &mut [f64]) {
    let map = |u: f32, lo: f64, hi: f64| lo + (u.clamp(-1.0, 1.0) as f64 + 1.0) * 0.5 * (hi - lo);
    for (pair, sp) in action.chunks_exact(2).zip(out.chunks_exact_mut(2)) {
        let h = map(pair[0], bounds.heating_min_c, bounds.heating_max_c);
        let c = map(pair[1], bounds.cooling_min_c, bounds.cooling_max_c);
        let (h, c) = bounds.project(h, c);
        sp[0] = h;
        sp[1] = c;
    }
}

/// What a policy file was trained for: zone names, bounds (the action map depends on them) and the
/// observation's layout. A controller refuses a policy whose layout differs from its building's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyLayout {
    pub zone_names: Vec<String>,
    pub bounds: SetpointBounds,
    pub features: FeatureLayout,
}

impl PolicyLayout {
    pub fn new(zone_names: Vec<String>, bounds: SetpointBounds) -> Self {
        let features = FeatureLayout::new(zone_names.len());
        Self { zone_names, bounds, features }
    }

    /// Why this policy cannot control a building of `expected`'s layout, if it cannot.
    pub fn check_matches(&self, expected: &PolicyLayout) -> Result<(), String> {
        if self.zone_names != expected.zone_names {
            return Err(format!(
                "the policy was trained for zones {:?}, the building has {:?}",
                self.zone_names, expected.zone_names
            ));
        }
        if self.bounds != expected.bounds {
            return Err(format!(
                "the policy was trained for setpoint bounds {:?}, the building's are {:?}",
                self.bounds, expected.bounds
            ));
        }
        if self.features.forecast_offsets != expected.features.forecast_offsets {
            return Err(format!(
                "the policy reads forecast offsets {:?}, this build {:?}",
                self.features.forecast_offsets, expected.features.forecast_offsets
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_action_maps_to_valid_setpoints() {
        let bounds = SetpointBounds::default();
        let mut out = [0.0f64; 4];
        for &(a, b) in &[(-5.0f32, -5.0f32), (5.0, 5.0), (1.0, -1.0), (0.0, 0.0), (f32::MAX, f32::MIN), (0.3, -0.7)] {
            setpoints_from_action(&[a, b, b, a], &bounds, &mut out);
            let sp = mb2c_msgs::Setpoints { heating_c: vec![out[0], out[2]], cooling_c: vec![out[1], out[3]] };
            bounds.validate(&sp, 2).unwrap_or_else(|e| panic!("{a}, {b}: {e}"));
        }
        // The ends of the range are the bounds.
        setpoints_from_action(&[-1.0, 1.0], &bounds, &mut out[..2]);
        assert_eq!(&out[..2], &[bounds.heating_min_c, bounds.cooling_max_c]);
    }

    #[test]
    fn the_observation_is_the_state_then_the_forecast_rows() {
        let layout = FeatureLayout { zones: 1, forecast_offsets: vec![0, 2, 5] };
        let state = [1.0, 2.0, 3.0, 4.0, 5.0];
        let ed = layout.environment_dim();
        let forecast: Vec<f32> = (0..3 * ed).map(|i| 100.0 + i as f32).collect();
        let mut out = vec![0.0; layout.observation_dim()];
        layout.write_observation(&state, &forecast, &mut out).unwrap();
        assert_eq!(&out[..5], &state);
        assert_eq!(out[5], 100.0);
        assert_eq!(out[5 + ed], 100.0 + 2.0 * ed as f32);
        // Offset 5 is beyond the 3 rows: the last one.
        assert_eq!(out[5 + 2 * ed], 100.0 + 2.0 * ed as f32);
        assert!(layout.write_observation(&state[..4], &forecast, &mut out).is_err());
    }
}
