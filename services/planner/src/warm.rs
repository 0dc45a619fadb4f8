//! The mean action sequence MPPI and CEM refine, warm-started from the previous step's solution.

use mb2c_msgs::SetpointBounds;

use crate::plan::project_sequence;
use crate::policy::BasePolicy;

/// What fills the step that enters the horizon when the previous solution is shifted left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WarmStart {
    /// Repeat the last action of the previous solution.
    #[default]
    AppendLast,
    /// The base (rule-based) policy's action for that step's forecast occupancy.
    AppendRuleBased,
}

/// A `horizon × action` sequence that remembers which step it was planned for.
#[derive(Debug, Clone)]
pub(crate) struct MeanSequence {
    values: Vec<f64>,
    action: usize,
    horizon: usize,
    planned_for: Option<u64>,
}

impl MeanSequence {
    pub fn new(horizon: usize, action: usize) -> Self {
        Self { values: vec![0.0; horizon * action], action, horizon, planned_for: None }
    }

    pub fn values(&self) -> &[f64] {
        &self.values
    }
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }
    pub fn reset(&mut self) {
        self.planned_for = None;
    }

    /// Makes the sequence the starting point for `step`: the previous solution shifted by the
    /// steps elapsed (if it is recent enough), else the base policy over the whole horizon. Rows
    /// past the forecast (`occupied` has `available` rows) repeat the last known occupancy.
    pub fn prepare(
        &mut self,
        step: u64,
        occupied: &[bool],
        zones: usize,
        bounds: &SetpointBounds,
        warm_start: WarmStart,
        policy: &dyn BasePolicy,
    ) {
        let (a, h) = (self.action, self.horizon);
        let available = occupied.len() / zones;
        let occupancy = |t: usize| {
            let t = t.min(available - 1);
            &occupied[t * zones..(t + 1) * zones]
        };
        let shift = match self.planned_for {
            Some(previous) if step > previous && step - previous < h as u64 => Some((step - previous) as usize),
            Some(previous) if step == previous => Some(0),
            _ => None,
        };
        match shift {
            Some(shift) => {
                self.values.copy_within(shift * a.., 0);
                for t in h - shift..h {
                    let (done, row) = self.values.split_at_mut(t * a);
                    let row = &mut row[..a];
                    match warm_start {
                        AppendLast => row.copy_from_slice(&done[(t - 1) * a..]),
                        AppendRuleBased => policy.write_action(occupancy(t), bounds, row),
                    }
                }
            }
            None => {
                for (t, row) in self.values.chunks_exact_mut(a).enumerate() {
                    policy.write_action(occupancy(t), bounds, row);
                }
            }
        }
        // The bounds may have changed since the previous step; keep every row feasible.
        project_sequence(&mut self.values, bounds);
        self.planned_for = Some(step);
    }
}

use WarmStart::{AppendLast, AppendRuleBased};

#[cfg(test)]
mod tests {
    use super::*;
    use mb2c_control::RuleBased as CampusRule;

    #[test]
    fn shifts_and_appends_or_restarts() {
        let bounds = SetpointBounds::default();
        let policy = CampusRule::default();
        let mut seq = MeanSequence::new(3, 2);
        let occupied = [true, false, false];
        seq.prepare(10, &occupied, 1, &bounds, WarmStart::AppendLast, &policy);
        assert_eq!(seq.values(), &[21.1, 23.3, 18.3, 26.7, 18.3, 26.7]);
        seq.values_mut().copy_from_slice(&[20.0, 24.0, 20.5, 24.5, 21.0, 25.0]);
        seq.prepare(11, &occupied, 1, &bounds, WarmStart::AppendLast, &policy);
        assert_eq!(seq.values(), &[20.5, 24.5, 21.0, 25.0, 21.0, 25.0]);
        seq.prepare(13, &[false, true, true], 1, &bounds, WarmStart::AppendRuleBased, &policy);
        assert_eq!(seq.values(), &[21.0, 25.0, 21.1, 23.3, 21.1, 23.3]);
        // Too far ahead (or backwards): start again from the policy.
        seq.prepare(20, &[false], 1, &bounds, WarmStart::AppendLast, &policy);
        assert_eq!(seq.values(), &[18.3, 26.7, 18.3, 26.7, 18.3, 26.7]);
        seq.prepare(5, &[true], 1, &bounds, WarmStart::AppendLast, &policy);
        assert_eq!(seq.values(), &[21.1, 23.3, 21.1, 23.3, 21.1, 23.3]);
    }

    #[test]
    fn previous_solution_is_projected_into_new_bounds() {
        let policy = CampusRule::default();
        let mut seq = MeanSequence::new(2, 2);
        seq.prepare(0, &[true, true], 1, &SetpointBounds::default(), WarmStart::AppendLast, &policy);
        let tight = SetpointBounds { heating_max_c: 20.0, cooling_min_c: 24.0, ..SetpointBounds::default() };
        seq.prepare(1, &[true, true], 1, &tight, WarmStart::AppendLast, &policy);
        assert_eq!(seq.values(), &[20.0, 24.0, 20.0, 24.0]);
    }
}
