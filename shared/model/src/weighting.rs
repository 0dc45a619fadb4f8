//! Online ensemble weighting by recent accuracy (the paper's "Weighted Ensemble Learning").
//!
//! Each step the predictor compares every member's one-step prediction with the state that was
//! then observed. Member i's error for that step is e_i = Σ_j ((p_ij − y_j) / σ_j)², where σ_j is
//! the standard deviation of Δstate variable j in the training data: errors are measured in the
//! units the network was trained in, so that a 0.5 K temperature error and a 0.5 kWh energy error
//! weigh according to how much each variable normally moves, not by their raw magnitudes.
//!
//! Over the last C steps (default 4) the discounted error is MSE_i = Σ_{age=0}^{C−1} φ^age · e_i(age)
//! with φ = 0.9 and age 0 the most recent step. (The paper's equation writes the factor as φ^C, a
//! constant that would make the discount meaningless; its text says recent steps matter more, which
//! is φ^age.) The errors are min-max normalised across members and
//! W_i = (1 − Norm(MSE_i)) / Σ_j (1 − Norm(MSE_j)).
//!
//! Degenerate cases: one member → W = [1]; no history yet → uniform; fewer than C steps → the
//! steps there are; all errors equal (max − min within a relative 1e-12) → uniform; a member whose
//! error is not finite (a NaN prediction) gets weight 0 and the others are weighted among
//! themselves; all non-finite → uniform.

use serde::{Deserialize, Serialize};

/// A call's arguments do not fit the model's dimensions.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShapeError {
    #[error("{what} has {found} values, expected {expected}")]
    Length { what: &'static str, found: usize, expected: usize },
    #[error("ensemble weights: {0}")]
    Weights(String),
}

/// How the members' predictions are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum EnsembleMode {
    /// Weights from recent accuracy (the paper).
    #[default]
    Weighted,
    /// Plain average of the members.
    Uniform,
    /// One deterministic network (the "MB-DNN" baseline): M = 1, weight 1.
    SingleNetwork,
}

/// Weighting parameters: history length C and discount φ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WeightingConfig {
    pub history: usize,
    pub discount: f64,
}

impl Default for WeightingConfig {
    fn default() -> Self {
        Self { history: 4, discount: 0.9 }
    }
}

/// W_i from the members' discounted errors (see the module docs for the degenerate cases).
pub fn weights_from_errors(errors: &[f64], out: &mut [f64]) {
    assert_eq!(errors.len(), out.len(), "one weight per member error");
    let m = errors.len();
    if m == 0 {
        return;
    }
    let finite = errors.iter().filter(|e| e.is_finite()).count();
    if finite == 0 {
        out.fill(1.0 / m as f64);
        return;
    }
    let (lo, hi) = errors
        .iter()
        .filter(|e| e.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &e| (lo.min(e), hi.max(e)));
    let spread = hi - lo;
    if spread <= 1e-12 * hi.abs().max(f64::MIN_POSITIVE) {
        // All finite errors equal: uniform among the finite members.
        for (w, e) in out.iter_mut().zip(errors) {
            *w = if e.is_finite() { 1.0 / finite as f64 } else { 0.0 };
        }
        return;
    }
    let mut total = 0.0;
    for (w, &e) in out.iter_mut().zip(errors) {
        *w = if e.is_finite() { 1.0 - (e - lo) / spread } else { 0.0 };
        total += *w;
    }
    // total ≥ 1: the best member has 1 − Norm = 1.
    for w in out.iter_mut() {
        *w /= total;
    }
}

/// Tracks each member's recent one-step errors and turns them into ensemble weights.
#[derive(Debug, Clone)]
pub struct EnsembleWeighter {
    mode: EnsembleMode,
    config: WeightingConfig,
    members: usize,
    /// Ring of the last `history` steps' errors, `members` values per step.
    ring: Vec<f64>,
    /// Slot the next step's errors go to.
    next: usize,
    filled: usize,
    discounted: Vec<f64>,
    weights: Vec<f64>,
}

impl EnsembleWeighter {
    pub fn new(mode: EnsembleMode, members: usize, config: WeightingConfig) -> Self {
        let history = config.history.max(1);
        let mut w = Self {
            mode,
            config: WeightingConfig { history, ..config },
            members,
            ring: vec![0.0; history * members],
            next: 0,
            filled: 0,
            discounted: vec![0.0; members],
            weights: vec![0.0; members],
        };
        w.recompute();
        w
    }

    /// Records one step: `member_predictions` (member-major, M × S) of the state that was then
    /// observed as `actual` (S), with `delta_std` (S) the model's Δstate standard deviations.
    pub fn record_prediction(
        &mut self,
        member_predictions: &[f32],
        actual: &[f32],
        delta_std: &[f32],
    ) -> Result<(), ShapeError> {
        let s = actual.len();
        if member_predictions.len() != self.members * s {
            return Err(ShapeError::Length {
                what: "member predictions (M × S)",
                found: member_predictions.len(),
                expected: self.members * s,
            });
        }
        if delta_std.len() != s {
            return Err(ShapeError::Length {
                what: "Δstate standard deviations", found: delta_std.len(), expected: s
            });
        }
        let slot = self.next;
        for (i, prediction) in member_predictions.chunks_exact(s).enumerate() {
            let mut e = 0.0f64;
            for ((&p, &y), &sd) in prediction.iter().zip(actual).zip(delta_std) {
                let d = (p as f64 - y as f64) / sd as f64;
                e += d * d;
            }
            self.ring[slot * self.members + i] = e;
        }
        self.advance();
        Ok(())
    }

    /// Records one step of already computed per-member errors.
    pub fn record_errors(&mut self, errors: &[f64]) -> Result<(), ShapeError> {
        if errors.len() != self.members {
            return Err(ShapeError::Length { what: "member errors", found: errors.len(), expected: self.members });
        }
        let slot = self.next;
        self.ring[slot * self.members..(slot + 1) * self.members].copy_from_slice(errors);
        self.advance();
        Ok(())
    }

    /// Forgets the history (e.g. when a new model replaces the members).
    pub fn reset(&mut self) {
        self.filled = 0;
        self.next = 0;
        self.recompute();
    }

    /// Current weights W (sum 1).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Each member's discounted squared error over the recorded history (all 0 before any).
    pub fn discounted_errors(&self) -> &[f64] {
        &self.discounted
    }

    /// Steps of history in use (≤ C).
    pub fn history_len(&self) -> usize {
        self.filled
    }

    fn advance(&mut self) {
        self.next = (self.next + 1) % self.config.history;
        self.filled = (self.filled + 1).min(self.config.history);
        self.recompute();
    }

    fn recompute(&mut self) {
        let h = self.config.history;
        self.discounted.fill(0.0);
        // Newest first, so that the fixed summation order is age 0, 1, …
        let mut factor = 1.0;
        for age in 0..self.filled {
            let slot = (self.next + h - 1 - age) % h;
            for (d, &e) in self.discounted.iter_mut().zip(&self.ring[slot * self.members..(slot + 1) * self.members]) {
                *d += factor * e;
            }
            factor *= self.config.discount;
        }
        let m = self.members;
        if m == 0 {
            return;
        }
        match self.mode {
            EnsembleMode::Weighted if self.filled > 0 => weights_from_errors(&self.discounted, &mut self.weights),
            _ => self.weights.fill(1.0 / m as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(errors: &[f64]) -> Vec<f64> {
        let mut w = vec![0.0; errors.len()];
        weights_from_errors(errors, &mut w);
        w
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn weights_follow_the_papers_formula_by_hand() {
        // Errors 1, 2, 3, 5: Norm = 0, 0.25, 0.5, 1 → 1 − Norm = 1, 0.75, 0.5, 0; sum 2.25.
        let w = weights(&[1.0, 2.0, 3.0, 5.0]);
        assert!(close(&w, &[1.0 / 2.25, 0.75 / 2.25, 0.5 / 2.25, 0.0]), "{w:?}");
        // Two members: the better one takes everything.
        assert!(close(&weights(&[0.3, 0.7]), &[1.0, 0.0]));
    }

    #[test]
    fn degenerate_cases() {
        assert!(close(&weights(&[4.0]), &[1.0]));
        assert!(close(&weights(&[2.0, 2.0, 2.0]), &[1.0 / 3.0; 3]));
        assert!(close(&weights(&[0.0, 0.0]), &[0.5, 0.5]));
        assert!(close(&weights(&[1.0, f64::NAN, 1.0]), &[0.5, 0.0, 0.5]));
        assert!(close(&weights(&[1.0, f64::INFINITY, 3.0]), &[1.0, 0.0, 0.0]));
        assert!(close(&weights(&[f64::NAN, f64::NAN]), &[0.5, 0.5]));
        let mut empty: [f64; 0] = [];
        weights_from_errors(&[], &mut empty);
    }

    #[test]
    fn discount_weights_the_most_recent_step_most() {
        let mut w = EnsembleWeighter::new(EnsembleMode::Weighted, 2, WeightingConfig::default());
        assert!(close(w.weights(), &[0.5, 0.5]), "no history: uniform");
        w.record_errors(&[1.0, 0.0]).unwrap();
        assert!(close(w.discounted_errors(), &[1.0, 0.0]));
        assert!(close(w.weights(), &[0.0, 1.0]), "one step of history is used");
        w.record_errors(&[0.0, 2.0]).unwrap();
        // Newest (age 0) [0, 2], then 0.9 × [1, 0].
        assert!(close(w.discounted_errors(), &[0.9, 2.0]));
        for _ in 0..2 {
            w.record_errors(&[0.0, 0.0]).unwrap();
        }
        // Ages 0..3: [0,0], [0,0], 0.81·[0,2], 0.729·[1,0].
        assert!(close(w.discounted_errors(), &[0.729, 1.62]), "{:?}", w.discounted_errors());
        w.record_errors(&[0.0, 0.0]).unwrap();
        // The oldest step ([1, 0]) has left the C = 4 window.
        assert!(close(w.discounted_errors(), &[0.0, 0.729 * 2.0]), "{:?}", w.discounted_errors());
        assert_eq!(w.history_len(), 4);
        w.reset();
        assert!(close(w.weights(), &[0.5, 0.5]) && w.history_len() == 0);
    }

    #[test]
    fn errors_are_in_normalised_state_units() {
        let mut w = EnsembleWeighter::new(EnsembleMode::Weighted, 2, WeightingConfig::default());
        // State (temperature, energy) with Δ std (0.5 K, 2 kWh). Member 0 is off by 0.5 K
        // (1 σ); member 1 by 1 kWh (0.5 σ): member 1 is the better one despite the larger number.
        w.record_prediction(&[21.5, 4.0, 21.0, 5.0], &[21.0, 4.0], &[0.5, 2.0]).unwrap();
        assert!(w.record_prediction(&[21.5, 4.0], &[21.0, 4.0], &[0.5, 2.0]).is_err());
        assert!(close(w.discounted_errors(), &[1.0, 0.25]));
        assert!(close(w.weights(), &[0.0, 1.0]));
    }

    #[test]
    fn uniform_and_single_modes_ignore_errors() {
        let mut u = EnsembleWeighter::new(EnsembleMode::Uniform, 4, WeightingConfig::default());
        u.record_errors(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!(u.record_errors(&[1.0]).is_err());
        assert!(close(u.weights(), &[0.25; 4]));
        assert!(close(u.discounted_errors(), &[1.0, 2.0, 3.0, 4.0]), "errors are still reported");
        let mut s = EnsembleWeighter::new(EnsembleMode::SingleNetwork, 1, WeightingConfig::default());
        s.record_errors(&[7.0]).unwrap();
        assert!(close(s.weights(), &[1.0]));
    }
}
