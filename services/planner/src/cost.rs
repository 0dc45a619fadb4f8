//! The cost a planner minimises over a sampled trajectory: a sum of per-step costs.
//!
//! For the building this is the paper's reward with the sign flipped ([`RewardCost`]); any other
//! per-step cost (e.g. the quadratic cost of the tests and benchmarks) plugs in the same way.
//!
//! # The disagreement penalty
//! A cost may also charge the ensemble members' disagreement ([`Cost::disagreement_penalty`],
//! `controller.disagreement_penalty`): a trajectory then costs Σ_t c_t + p · Σ_t √v_t, v_t the
//! mean over the state variables of the members' weighted variance of their normalised Δstate
//! predictions at step t. The root, not the variance: √v is the members' spread in units of the
//! variables' Δ standard deviations, so the penalty grows linearly with it, like the lower
//! confidence bound mean + β·σ of uncertainty-aware planning, and p reads as "cost units per
//! step per Δ-std of spread". For scale: with the paper's reward an occupied zone at |PMV| 0.75
//! costs ρ · 0.75/3 = 1 per step, and a step of 1.1 kWh of one zone's heating 0.5.

use mb2c_control::{Reward, RewardF32};
use mb2c_msgs::ZONE_STATE_VARIABLES;

use crate::plan::PlanError;
use crate::rollout::RolloutDims;

/// A per-step cost. The planners sum it over the horizon, one sample per task in parallel, in
/// step order within a sample, so the totals are deterministic.
pub trait Cost: Sync {
    /// Cost of step `step` of a trajectory: `next_state` is the predicted state after the step
    /// (ŝ_{t+1}), `action` the action applied during it, `occupied` the zones' occupancy during it.
    fn step_cost(&self, step: usize, next_state: &[f32], action: &[f32], occupied: &[bool]) -> f64;

    /// Checks that the cost can read vectors of these sizes (called before every plan; cheap).
    fn check(&self, dims: RolloutDims, zones: usize) -> Result<(), String>;

    /// Cost units per step per unit of the members' spread √v (see the module docs); 0, the
    /// default, asks the model for no disagreement at all.
    fn disagreement_penalty(&self) -> f64 {
        0.0
    }
}

/// The reward's cost: −R(ŝ_{t+1}, occupancy_t) = Σ_zones ρ·Norm(|PMV|) + Norm(E) per step for the
/// paper's objective, the comfort band's otherwise (`mb2c_control`'s allocation-free f32 reward),
/// so a trajectory costs Σ_t −R.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardCost {
    reward: RewardF32,
    disagreement_penalty: f64,
}

impl RewardCost {
    /// Errors if the normaliser's ranges are empty or not finite, or a weight, the band or the
    /// steepness is not finite.
    pub fn new(reward: &Reward) -> Result<Self, PlanError> {
        reward.normaliser.validate().map_err(|e| PlanError::config("reward.normaliser", e.to_string()))?;
        let (w, c) = (&reward.weights, &reward.comfort);
        if !(w.occupied.is_finite() && w.unoccupied.is_finite()) {
            return Err(PlanError::config("reward.rho_occupied", format!("{w:?} must be finite")));
        }
        if !(c.band.is_finite() && c.band >= 0.0 && c.steepness.is_finite() && c.steepness > 0.0) {
            return Err(PlanError::config("reward.band", format!("{c:?}: the band must be ≥ 0 and the steepness > 0")));
        }
        Ok(Self { reward: RewardF32::new(reward), disagreement_penalty: 0.0 })
    }

    /// The same cost charging `penalty` per step per unit of the members' spread (see the module
    /// docs); errors unless it is a finite number ≥ 0.
    pub fn with_disagreement_penalty(self, penalty: f64) -> Result<Self, PlanError> {
        if !(penalty.is_finite() && penalty >= 0.0) {
            return Err(PlanError::config(
                "controller.disagreement_penalty",
                format!("{penalty} is not a finite number ≥ 0"),
            ));
        }
        Ok(Self { disagreement_penalty: penalty, ..self })
    }
}

impl Cost for RewardCost {
    fn step_cost(&self, _step: usize, next_state: &[f32], _action: &[f32], occupied: &[bool]) -> f64 {
        -f64::from(self.reward.step(next_state, occupied))
    }

    fn disagreement_penalty(&self) -> f64 {
        self.disagreement_penalty
    }

    fn check(&self, dims: RolloutDims, zones: usize) -> Result<(), String> {
        let expected = zones * ZONE_STATE_VARIABLES.len();
        if dims.state != expected {
            return Err(format!(
                "the reward reads {} values per zone ({expected} for {zones} zones) but the model's state has {}",
                ZONE_STATE_VARIABLES.len(),
                dims.state
            ));
        }
        Ok(())
    }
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

#[cfg(test)]
mod tests {
    use mb2c_control::RewardNormaliser;
    use mb2c_msgs::Layout;

    use super::*;

    #[test]
    fn reward_cost_is_the_negated_reward_and_checks_the_state_size() {
        let normaliser = RewardNormaliser { pmv_abs: (0.0, 2.0), energy_kwh: (0.0, 4.0) };
        let reward = Reward { normaliser, ..Reward::PAPER };
        let cost = RewardCost::new(&reward).unwrap();
        // Zone 0 occupied: |PMV| 1 → 4 · 0.5, energy 1 + 1 → 0.5; zone 1 empty: 0.1 · 0.25 + 0.
        let state = [22.0, 40.0, -1.0, 1.0, 1.0, 18.0, 40.0, 0.5, 0.0, 0.0];
        let c = cost.step_cost(0, &state, &[0.0; 4], &[true, false]);
        assert!((c - (2.0 + 0.5 + 0.025)).abs() < 1e-6, "{c}");
        let dims = RolloutDims::for_layout(Layout::new(2));
        assert!(cost.check(dims, 2).is_ok());
        assert!(cost.check(RolloutDims { state: 9, ..dims }, 2).unwrap_err().contains("9"));
        let empty = Reward { normaliser: RewardNormaliser { pmv_abs: (1.0, 1.0), ..normaliser }, ..reward };
        assert!(matches!(RewardCost::new(&empty), Err(PlanError::Config { .. })));
        assert_eq!(cost.disagreement_penalty(), 0.0);
        let penalised = cost.with_disagreement_penalty(2.5).unwrap();
        assert_eq!(
            (penalised.disagreement_penalty(), penalised.step_cost(0, &state, &[0.0; 4], &[true, false])),
            (2.5, c)
        );
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                cost.with_disagreement_penalty(bad),
                Err(PlanError::Config { field: "controller.disagreement_penalty", .. })
            ));
        }
    }
}
