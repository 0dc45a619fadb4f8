//! The cost a planner minimises over a sampled trajectory: a sum of per-step costs.
//!
//! For the building this is the paper's reward with the sign flipped (`RewardCost`); any other
//! per-step cost (e.g. the quadratic cost of the tests and benchmarks) plugs in the same way.

use crate::rollout::RolloutDims;

/// A per-step cost. The planners sum it over the horizon, one sample per task in parallel, in
/// step order within a sample, so the totals are deterministic.
pub trait Cost: Sync {
    /// Cost of step `step` of a trajectory: `next_state` is the predicted state after the step
    /// (ŝ_{t+1}), `action` the action applied during it, `occupied` the zones' occupancy during it.
    fn step_cost(&self, step: usize, next_state: &[f32], action: &[f32], occupied: &[bool]) -> f64;

    /// Checks that the cost can read vectors of these sizes (called before every plan; cheap).
    fn check(&self, dims: RolloutDims, zones: usize) -> Result<(), String>;
}

/// Σ_i w_i (x_i − x*_i)² over the state plus Σ_j r_j (a_j − a*_j)² over the action: a cost with a
/// known optimum under linear dynamics (tests), and a cheap stand-in for overhead benchmarks.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticCost {
    pub state_weights: Vec<f64>,
    pub state_target: Vec<f64>,
    pub action_weights: Vec<f64>,
    pub action_target: Vec<f64>,
}

impl Cost for QuadraticCost {
    fn step_cost(&self, _step: usize, next_state: &[f32], action: &[f32], _occupied: &[bool]) -> f64 {
        let state: f64 = next_state
            .iter()
            .zip(&self.state_weights)
            .zip(&self.state_target)
            .map(|((&x, &w), &target)| w * (f64::from(x) - target).powi(2))
            .sum();
        let action: f64 = action
            .iter()
            .zip(&self.action_weights)
            .zip(&self.action_target)
            .map(|((&u, &r), &target)| r * (f64::from(u) - target).powi(2))
            .sum();
        state + action
    }

    fn check(&self, dims: RolloutDims, _zones: usize) -> Result<(), String> {
        if self.state_weights.len() != dims.state || self.state_target.len() != dims.state {
            return Err(format!(
                "quadratic cost: {} state weights and {} state targets for a state of {} values",
                self.state_weights.len(),
                self.state_target.len(),
                dims.state
            ));
        }
        if self.action_weights.len() != dims.action || self.action_target.len() != dims.action {
            return Err(format!(
                "quadratic cost: {} action weights and {} action targets for an action of {} values",
                self.action_weights.len(),
                self.action_target.len(),
                dims.action
            ));
        }
        Ok(())
    }
}
