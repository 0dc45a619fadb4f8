//! Seeded random exploration around the rule-based policy, for collecting training data.
//!
//! Each zone's time line is cut into windows of `max_hold_steps` steps. In each window, with
//! probability `probability`, one perturbation is active for a random `min_hold_steps ..=
//! max_hold_steps` steps at a random position inside the window; it adds offsets drawn uniformly
//! from ±`amplitude_k` to the heating and to the cooling setpoint of the rule-based decision, and
//! the pair is then projected into the bounds (with the deadband). Holding an offset for hours
//! puts step responses into the data, not white noise.
//!
//! Everything is a pure function of (seed, zone, step): a window's draws come from a ChaCha8
//! stream per zone, positioned at the window's index, so any step can be recomputed without
//! replaying the ones before it, and a run is reproducible from its seed.
//!
//! On average a fraction `probability · E[hold] / max_hold_steps` of the steps is perturbed.

use mb2c_msgs::{SetpointBounds, Setpoints};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{ControlError, RuleBased};

/// ChaCha words reserved per window (each f64 draw uses two; five draws are made).
const WORDS_PER_WINDOW: u128 = 16;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExplorationConfig {
    pub seed: u64,
    /// Chance that a window holds a perturbation (0–1).
    pub probability: f64,
    /// Largest offset added to a setpoint (K).
    pub amplitude_k: f64,
    /// Shortest and longest hold of a perturbation (steps); the longest is also the window length.
    pub min_hold_steps: u32,
    pub max_hold_steps: u32,
}

impl Default for ExplorationConfig {
    /// Holds of 1–4 h at 15-minute steps (a zone's air and furniture respond within an hour or two),
    /// offsets up to ±5 K (enough to reach the setpoint bounds from either of the rule's setpoints), a
    /// perturbation in every window (≈ 62 % of the steps perturbed). Chosen on the tuning fortnights
    /// over ±3 K in half the windows (`docs/perfect-model-gap.md`, "More exploration and the time of
    /// day").
    fn default() -> Self {
        Self { seed: 0, probability: 1.0, amplitude_k: 5.0, min_hold_steps: 4, max_hold_steps: 16 }
    }
}

impl ExplorationConfig {
    pub fn validate(&self) -> Result<(), ControlError> {
        let invalid = |reason: String| ControlError::InvalidConfig { what: "exploration", reason };
        if !(0.0..=1.0).contains(&self.probability) {
            return Err(invalid(format!("probability {} is not in [0, 1]", self.probability)));
        }
        if !(self.amplitude_k.is_finite() && self.amplitude_k >= 0.0) {
            return Err(invalid(format!("amplitude_k {} is not a finite number ≥ 0", self.amplitude_k)));
        }
        if self.min_hold_steps == 0 || self.min_hold_steps > self.max_hold_steps {
            return Err(invalid(format!(
                "hold steps {}..={} must satisfy 1 ≤ min ≤ max",
                self.min_hold_steps, self.max_hold_steps
            )));
        }
        Ok(())
    }
}

/// One active perturbation of one zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbation {
    pub heating_offset_k: f64,
    pub cooling_offset_k: f64,
    /// First step of the hold and the step after its last.
    pub start_step: u64,
    pub end_step: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Exploration {
    config: ExplorationConfig,
    policy: RuleBased,
    bounds: SetpointBounds,
}

impl Exploration {
    /// The `controller` name to put in `Action`s.
    pub const CONTROLLER_NAME: &'static str = "exploration";

    pub fn new(config: ExplorationConfig, policy: RuleBased, bounds: SetpointBounds) -> Result<Self, ControlError> {
        config.validate()?;
        policy.check(&bounds)?;
        Ok(Self { config, policy, bounds })
    }

    pub fn config(&self) -> &ExplorationConfig {
        &self.config
    }

    /// The perturbation active in `zone` at `step`, if any.
    pub fn perturbation(&self, zone: usize, step: u64) -> Option<Perturbation> {
        let window_len = u64::from(self.config.max_hold_steps);
        let window = step / window_len;
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        rng.set_stream(zone as u64);
        rng.set_word_pos(u128::from(window) * WORDS_PER_WINDOW);
        // Always make all five draws so that a window's stream use does not depend on the outcome.
        let active: f64 = rng.random();
        let length: f64 = rng.random();
        let position: f64 = rng.random();
        let heating: f64 = rng.random();
        let cooling: f64 = rng.random();
        if active >= self.config.probability {
            return None;
        }
        let (min, max) = (u64::from(self.config.min_hold_steps), window_len);
        let hold = (min + (length * (max - min + 1) as f64) as u64).min(max);
        let offset = ((position * (window_len - hold + 1) as f64) as u64).min(window_len - hold);
        let start_step = window * window_len + offset;
        let end_step = start_step + hold;
        if step < start_step || step >= end_step {
            return None;
        }
        let a = self.config.amplitude_k;
        Some(Perturbation {
            heating_offset_k: (2.0 * heating - 1.0) * a,
            cooling_offset_k: (2.0 * cooling - 1.0) * a,
            start_step,
            end_step,
        })
    }

    /// Setpoints for `step`: the rule-based decision on `occupied` (the step about to start),
    /// perturbed where a perturbation is active, always within the bounds. No allocation once
    /// `out` has one entry per zone.
    pub fn decide(&self, step: u64, occupied: &[bool], out: &mut Setpoints) {
        self.policy.decide(occupied, out);
        for zone in 0..occupied.len() {
            if let Some(p) = self.perturbation(zone, step) {
                let (h, c) = self
                    .bounds
                    .project(out.heating_c[zone] + p.heating_offset_k, out.cooling_c[zone] + p.cooling_offset_k);
                out.heating_c[zone] = h;
                out.cooling_c[zone] = c;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn explorer(seed: u64) -> Exploration {
        let config = ExplorationConfig { seed, ..Default::default() };
        Exploration::new(config, RuleBased::default(), SetpointBounds::default()).unwrap()
    }

    fn occupancy(step: u64, zones: usize) -> Vec<bool> {
        // Weekday office hours 08:00–21:00 at 15-minute steps, shifted a little per zone.
        (0..zones).map(|z| ((step + z as u64) % 96) >= 32 && ((step + z as u64) % 96) < 84).collect()
    }

    #[test]
    fn output_always_passes_the_bounds() {
        let bounds = SetpointBounds::default();
        for amplitude_k in [0.5, 3.0, 10.0] {
            let config = ExplorationConfig { seed: 7, amplitude_k, probability: 0.9, ..Default::default() };
            let e = Exploration::new(config, RuleBased::default(), bounds).unwrap();
            let mut out = Setpoints::default();
            for step in 0..3000 {
                e.decide(step, &occupancy(step, 5), &mut out);
                assert!(bounds.validate(&out, 5).is_ok(), "step {step}: {out:?}");
            }
        }
    }

    #[test]
    fn reproducible_from_the_seed_and_random_access() {
        let (a, b, other) = (explorer(42), explorer(42), explorer(43));
        let mut x = Setpoints::default();
        let mut y = Setpoints::default();
        let mut differs = false;
        for step in 0..2000 {
            a.decide(step, &occupancy(step, 5), &mut x);
            b.decide(step, &occupancy(step, 5), &mut y);
            assert_eq!(x, y);
            other.decide(step, &occupancy(step, 5), &mut y);
            differs |= x != y;
        }
        assert!(differs, "a different seed must explore differently");
        // Any step can be recomputed alone, in any order.
        let forward: Vec<_> = (0..200).map(|s| a.perturbation(3, s)).collect();
        let backward: Vec<_> = (0..200).rev().map(|s| a.perturbation(3, s)).collect();
        assert!(forward.iter().eq(backward.iter().rev()));
    }

    #[test]
    fn perturbations_are_held_for_the_configured_steps() {
        let e = explorer(1);
        let config = *e.config();
        let mut holds = Vec::new();
        let mut perturbed = 0;
        let steps = 20_000u64;
        for zone in 0..5 {
            let mut step = 0;
            while step < steps {
                match e.perturbation(zone, step) {
                    Some(p) => {
                        // The same offsets for every step of the hold.
                        for s in p.start_step..p.end_step {
                            assert_eq!(e.perturbation(zone, s), Some(p));
                        }
                        let hold = p.end_step - p.start_step;
                        assert!((u64::from(config.min_hold_steps)..=u64::from(config.max_hold_steps)).contains(&hold));
                        assert!(p.heating_offset_k.abs() <= config.amplitude_k);
                        assert!(p.cooling_offset_k.abs() <= config.amplitude_k);
                        holds.push(hold);
                        perturbed += hold;
                        step = p.end_step;
                    }
                    None => step += 1,
                }
            }
        }
        // Expected perturbed share: probability · E[hold] / 16 with hold uniform on 4..=16 (mean 10).
        let expected = config.probability * 10.0 / 16.0;
        let share = perturbed as f64 / (5 * steps) as f64;
        assert!((share - expected).abs() < 0.03, "{share} against {expected}");
        assert!(holds.contains(&4) && holds.contains(&16));
    }

    #[test]
    fn zero_probability_is_the_rule_based_policy() {
        let config = ExplorationConfig { probability: 0.0, ..Default::default() };
        let e = Exploration::new(config, RuleBased::default(), SetpointBounds::default()).unwrap();
        let (mut x, mut y) = (Setpoints::default(), Setpoints::default());
        for step in 0..500 {
            e.decide(step, &occupancy(step, 3), &mut x);
            RuleBased::default().decide(&occupancy(step, 3), &mut y);
            assert_eq!(x, y);
        }
    }

    #[test]
    fn invalid_configs_are_rejected() {
        let bad = [
            ExplorationConfig { probability: 1.5, ..Default::default() },
            ExplorationConfig { amplitude_k: f64::NAN, ..Default::default() },
            ExplorationConfig { min_hold_steps: 0, ..Default::default() },
            ExplorationConfig { min_hold_steps: 20, max_hold_steps: 10, ..Default::default() },
        ];
        for config in bad {
            let err = Exploration::new(config, RuleBased::default(), SetpointBounds::default()).unwrap_err();
            assert!(matches!(err, ControlError::InvalidConfig { what: "exploration", .. }), "{err}");
        }
    }
}
