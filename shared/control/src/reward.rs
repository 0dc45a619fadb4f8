//! The paper's reward: R = −Σ_zones (ρ · Norm(|PMV|) + Norm(E)), and the comfort-band variant.
//!
//! E is the zone's heating + cooling energy over the step (kWh), ρ weighs comfort against energy
//! (4 while the zone is occupied, 0.1 otherwise), and Norm is min-max normalisation with ranges from
//! training data, pooled over zones: Norm(x) = (x − min) / (max − min). Values outside the fitted
//! range are not clamped (a planner must still see that more energy costs more).
//!
//! The comfort-band objective (energy subject to comfort, what operators hold) replaces |PMV| by
//! s · max(0, |PMV| − b): nothing inside the band b, a slope s times the paper's beyond it. The
//! paper's reward is b = 0, s = 1. [`Reward::from_scenario`] reads all of it from `[reward]`.

use mb2c_msgs::layout::state_index;
use mb2c_msgs::{Observation, ZONE_STATE_VARIABLES, ZoneState};
use serde::{Deserialize, Serialize};

use crate::ControlError;
use mb2c_scenario::{NormaliserKind, RewardSection};

/// ρ while occupied and while not.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardWeights {
    pub occupied: f64,
    pub unoccupied: f64,
}

impl RewardWeights {
    /// The paper's weights: 4 occupied, 0.1 unoccupied.
    pub const PAPER: Self = Self { occupied: 4.0, unoccupied: 0.1 };

    pub fn rho(&self, occupied: bool) -> f64 {
        if occupied { self.occupied } else { self.unoccupied }
    }
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self::PAPER
    }
}

/// Min-max ranges of |PMV| and of a zone's step energy, pooled over zones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardNormaliser {
    pub pmv_abs: (f64, f64),
    pub energy_kwh: (f64, f64),
}

impl RewardNormaliser {
    /// See [`RewardNormaliser::default`].
    pub const DEFAULT: Self = Self { pmv_abs: (0.0, 3.0), energy_kwh: (0.0, 2.2) };
}

impl Default for RewardNormaliser {
    /// For when no training data is at hand yet:
    /// - |PMV| over [0, 3], the span of the 7-point thermal sensation scale;
    /// - E over [0, 2.2] kWh per zone per 15-minute step: the largest VAV terminal of the 5-zone
    ///   office (SPACE5-1, 0.650 m³/s) at full flow with about 11 K between supply and room air
    ///   moves 0.650 · 1.2 kg/m³ · 1005 J/(kg K) · 11 K ≈ 8.6 kW, i.e. 2.2 kWh in 15 minutes; the
    ///   largest reheat coil (SPACE1-1, 5.7 kW) stays below that.
    ///
    /// [`RewardNormaliser::fit`] on the run's own data is better; the default keeps rewards of
    /// different runs comparable before any data exists.
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl RewardNormaliser {
    /// Fits both ranges to observations (pooled over zones and steps; step 0, which has no
    /// energy, is skipped). Errors if there is no data or a range is empty (all values equal).
    pub fn fit<'a, I>(observations: I) -> Result<Self, ControlError>
    where
        I: IntoIterator<Item = &'a Observation>,
    {
        let mut pmv = (f64::INFINITY, f64::NEG_INFINITY);
        let mut energy = (f64::INFINITY, f64::NEG_INFINITY);
        let mut count = 0usize;
        for obs in observations {
            if obs.stamp.step == 0 {
                continue;
            }
            for (zone, z) in obs.zones.iter().enumerate() {
                let e = z.heating_kwh + z.cooling_kwh;
                if !(z.pmv.is_finite() && e.is_finite()) {
                    return Err(ControlError::NonFinite {
                        step: obs.stamp.step,
                        zone: Some(zone),
                        field: if z.pmv.is_finite() { "heating + cooling energy" } else { "pmv" },
                        value: if z.pmv.is_finite() { e } else { z.pmv },
                    });
                }
                pmv = (pmv.0.min(z.pmv.abs()), pmv.1.max(z.pmv.abs()));
                energy = (energy.0.min(e), energy.1.max(e));
                count += 1;
            }
        }
        if count == 0 {
            return Err(ControlError::Fit("no zone-steps after step 0".into()));
        }
        for (name, (lo, hi)) in [("|PMV|", pmv), ("zone energy", energy)] {
            if hi - lo <= 1e-12 {
                return Err(ControlError::Fit(format!("every {name} in the data is {lo}, so min-max is undefined")));
            }
        }
        Ok(Self { pmv_abs: pmv, energy_kwh: energy })
    }

    pub fn pmv(&self, pmv_abs: f64) -> f64 {
        (pmv_abs - self.pmv_abs.0) / (self.pmv_abs.1 - self.pmv_abs.0)
    }

    pub fn energy(&self, energy_kwh: f64) -> f64 {
        (energy_kwh - self.energy_kwh.0) / (self.energy_kwh.1 - self.energy_kwh.0)
    }

    /// Errors if a range is not finite or empty (so that rewards cannot silently be NaN or ∞).
    pub fn validate(&self) -> Result<(), ControlError> {
        for (name, (lo, hi)) in [("pmv_abs", self.pmv_abs), ("energy_kwh", self.energy_kwh)] {
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(ControlError::InvalidConfig {
                    what: "reward normaliser",
                    reason: format!("{name} range ({lo}, {hi}) must be finite with max > min"),
                });
            }
        }
        Ok(())
    }
}

/// The comfort term's shape: |PMV| up to `band` costs nothing, the excess costs `steepness` times
/// what the paper's term would charge for it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ComfortBand {
    pub band: f64,
    pub steepness: f64,
}

impl ComfortBand {
    /// The paper's linear term: every bit of |PMV| costs.
    pub const LINEAR: Self = Self { band: 0.0, steepness: 1.0 };

    /// The |PMV| the term charges: s · max(0, |PMV| − b) (exactly |PMV| for [`ComfortBand::LINEAR`]).
    fn charged(&self, pmv_abs: f64) -> f64 {
        (pmv_abs - self.band).max(0.0)
    }
}

/// The whole objective: weights, normaliser and comfort term.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reward {
    pub weights: RewardWeights,
    pub normaliser: RewardNormaliser,
    pub comfort: ComfortBand,
}

impl Reward {
    /// The paper's reward with the default normaliser.
    pub const PAPER: Self =
        Self { weights: RewardWeights::PAPER, normaliser: RewardNormaliser::DEFAULT, comfort: ComfortBand::LINEAR };

    /// The scenario's `[reward]`. Errors for `normaliser = "fitted"` without its ranges (the
    /// launcher fits them from the training data and writes them into the scenario).
    pub fn from_scenario(section: &RewardSection) -> Result<Self, ControlError> {
        let normaliser = match (section.normaliser, section.pmv_range, section.energy_range_kwh) {
            (NormaliserKind::Default, ..) => RewardNormaliser::DEFAULT,
            (NormaliserKind::Fitted, Some(pmv), Some(energy)) => {
                RewardNormaliser { pmv_abs: (pmv[0], pmv[1]), energy_kwh: (energy[0], energy[1]) }
            }
            (NormaliserKind::Fitted, ..) => {
                return Err(ControlError::InvalidConfig {
                    what: "reward.normaliser",
                    reason:
                        "\"fitted\" without reward.pmv_range and reward.energy_range_kwh: run it through mb2c run, \
                             compare or frontier (which fit them on the training data) or give both"
                            .into(),
                });
            }
        };
        normaliser.validate()?;
        let (band, steepness) = section.comfort_band();
        Ok(Self {
            weights: RewardWeights { occupied: section.rho_occupied, unoccupied: section.rho_unoccupied },
            normaliser,
            comfort: ComfortBand { band, steepness },
        })
    }

    /// One zone's term: −(ρ · s · Norm(max(0, |PMV| − b)) + Norm(heating + cooling)).
    pub fn zone(&self, zone: &ZoneState, occupied: bool) -> f64 {
        let (comfort, energy) = self.zone_costs(zone, occupied);
        -(comfort + energy)
    }

    /// The two costs of one zone's term, (ρ · s · Norm(max(0, |PMV| − b)), Norm(heating + cooling)):
    /// what [`Reward::zone`] charges for comfort and for energy.
    pub fn zone_costs(&self, zone: &ZoneState, occupied: bool) -> (f64, f64) {
        let rho = self.weights.rho(occupied) * self.comfort.steepness;
        (
            rho * self.normaliser.pmv(self.comfort.charged(zone.pmv.abs())),
            self.normaliser.energy(zone.heating_kwh + zone.cooling_kwh),
        )
    }

    /// The reward of one step over all zones (zones and occupancy paired in order; summed in zone order).
    pub fn step(&self, zones: &[ZoneState], occupied: &[bool]) -> f64 {
        zones.iter().zip(occupied).map(|(z, &occ)| self.zone(z, occ)).sum()
    }

    /// The reward of the step an observation closes: its zone states and the occupancy of that step.
    pub fn observation(&self, obs: &Observation) -> f64 {
        self.step(&obs.zones, &obs.environment.occupied)
    }
}

impl Default for Reward {
    fn default() -> Self {
        Self::PAPER
    }
}

/// The reward in f32 with the normaliser and weights folded into constants, for the planners'
/// inner loop: no allocation, no division.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardF32 {
    pmv_min: f32,
    pmv_scale: f32,
    energy_min: f32,
    energy_scale: f32,
    /// ρ · steepness.
    rho_occupied: f32,
    rho_unoccupied: f32,
    /// |PMV| up to this costs nothing (0 = the paper's reward).
    band: f32,
}

impl RewardF32 {
    pub fn new(reward: &Reward) -> Self {
        let (norm, weights, comfort) = (&reward.normaliser, &reward.weights, &reward.comfort);
        Self {
            pmv_min: norm.pmv_abs.0 as f32,
            pmv_scale: (1.0 / (norm.pmv_abs.1 - norm.pmv_abs.0)) as f32,
            energy_min: norm.energy_kwh.0 as f32,
            energy_scale: (1.0 / (norm.energy_kwh.1 - norm.energy_kwh.0)) as f32,
            rho_occupied: (weights.occupied * comfort.steepness) as f32,
            rho_unoccupied: (weights.unoccupied * comfort.steepness) as f32,
            band: comfort.band as f32,
        }
    }

    /// The reward of a flat state vector (`mb2c_msgs::layout`: per zone T, RH, PMV, heating kWh,
    /// cooling kWh). Zones pair with `occupied` in order; extra entries of either are ignored.
    #[inline]
    pub fn step(&self, state: &[f32], occupied: &[bool]) -> f32 {
        let mut total = 0.0f32;
        for (zone, &occ) in state.chunks_exact(ZONE_STATE_VARIABLES.len()).zip(occupied) {
            let rho = if occ { self.rho_occupied } else { self.rho_unoccupied };
            let pmv = ((zone[state_index::PMV].abs() - self.band).max(0.0) - self.pmv_min) * self.pmv_scale;
            let energy =
                (zone[state_index::HEATING] + zone[state_index::COOLING] - self.energy_min) * self.energy_scale;
            total -= rho * pmv + energy;
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use mb2c_msgs::{EnvironmentStep, Layout, Setpoints, Stamp};

    use super::*;

    fn zone(pmv: f64, heating_kwh: f64, cooling_kwh: f64) -> ZoneState {
        ZoneState { air_temperature_c: 22.0, relative_humidity_pct: 40.0, pmv, heating_kwh, cooling_kwh }
    }

    fn observation(step: u64, zones: Vec<ZoneState>, occupied: Vec<bool>) -> Observation {
        let n = zones.len();
        Observation {
            stamp: Stamp { run_id: "t".into(), step, sim_time_s: step * 900 },
            zones,
            environment: EnvironmentStep { occupied, ..Default::default() },
            occupants: vec![0.0; n],
            hvac_electricity_kwh: 0.0,
            applied: Setpoints::uniform(n, 21.1, 23.3),
            fallback: false,
        }
    }

    fn linear(normaliser: RewardNormaliser, weights: RewardWeights) -> Reward {
        Reward { weights, normaliser, comfort: ComfortBand::LINEAR }
    }

    #[test]
    fn reward_by_hand() {
        // Norm: |PMV| over [0, 2], energy over [0, 4] kWh.
        let norm = RewardNormaliser { pmv_abs: (0.0, 2.0), energy_kwh: (0.0, 4.0) };
        let w = RewardWeights::PAPER;
        let paper = linear(norm, w);
        // Zone 1 occupied: |PMV| 0.5 → 0.25, E = 1 + 0 → 0.25: −(4·0.25 + 0.25) = −1.25.
        // Zone 2 unoccupied: |PMV| 1.0 → 0.5, E = 0.5 + 1.5 = 2 → 0.5: −(0.1·0.5 + 0.5) = −0.55.
        let zones = [zone(-0.5, 1.0, 0.0), zone(1.0, 0.5, 1.5)];
        assert!((paper.zone(&zones[0], true) - -1.25).abs() < 1e-12);
        assert!((paper.zone(&zones[1], false) - -0.55).abs() < 1e-12);
        assert!((paper.step(&zones, &[true, false]) - -1.8).abs() < 1e-12);
        // The flat f32 form agrees.
        let layout = Layout::new(2);
        let mut state = vec![0.0f64; layout.state_dim()];
        layout.write_state(&zones, &mut state);
        let state32: Vec<f32> = state.iter().map(|&x| x as f32).collect();
        assert!((RewardF32::new(&paper).step(&state32, &[true, false]) - -1.8).abs() < 1e-6);
        // Other weights: ρ = 1 / 1 → −(0.25 + 0.25) − (0.5 + 0.5) = −1.5.
        let equal = linear(norm, RewardWeights { occupied: 1.0, unoccupied: 1.0 });
        assert!((equal.step(&zones, &[true, false]) - -1.5).abs() < 1e-12);
        assert!((RewardF32::new(&equal).step(&state32, &[true, false]) - -1.5).abs() < 1e-6);
        // The band: b = 0.4, s = 10. Zone 1: |PMV| 0.5 → 10 · 0.1 / 2 = 0.5, so −(4 · 0.5 + 0.25) = −2.25;
        // zone 2: |PMV| 1.0 → 10 · 0.6 / 2 = 3, so −(0.1 · 3 + 0.5) = −0.8.
        let band = Reward { comfort: ComfortBand { band: 0.4, steepness: 10.0 }, ..paper };
        assert!((band.zone(&zones[0], true) - -2.25).abs() < 1e-12);
        assert!((band.zone(&zones[1], false) - -0.8).abs() < 1e-12);
        assert!((RewardF32::new(&band).step(&state32, &[true, false]) - -3.05).abs() < 1e-5);
    }

    #[test]
    fn fit_pools_zones_and_skips_step_zero() {
        let observations = vec![
            // Step 0 would widen both ranges if it counted.
            observation(0, vec![zone(2.9, 9.0, 0.0), zone(0.0, 0.0, 0.0)], vec![true, true]),
            observation(1, vec![zone(-0.4, 0.2, 0.0), zone(0.1, 0.0, 0.6)], vec![true, false]),
            observation(2, vec![zone(0.0, 0.0, 0.1), zone(-1.2, 1.0, 0.5)], vec![false, true]),
        ];
        let norm = RewardNormaliser::fit(&observations).unwrap();
        assert_eq!(norm.pmv_abs, (0.0, 1.2));
        assert_eq!(norm.energy_kwh, (0.1, 1.5));
        assert!(norm.validate().is_ok());
        assert!((norm.energy(1.5) - 1.0).abs() < 1e-12 && norm.energy(0.1).abs() < 1e-12);
        // Outside the fitted range the normalisation extrapolates.
        assert!((norm.energy(2.9) - 2.0).abs() < 1e-12);
        let r = linear(norm, RewardWeights::PAPER).observation(&observations[2]);
        let expected = -(0.1 * 0.0 + 0.0) - (4.0 * 1.0 + 1.0);
        assert!((r - expected).abs() < 1e-12, "{r}");
    }

    #[test]
    fn fit_rejects_empty_or_constant_data() {
        assert!(matches!(RewardNormaliser::fit(&[]), Err(ControlError::Fit(_))));
        let constant = vec![
            observation(1, vec![zone(0.3, 0.0, 0.0)], vec![true]),
            observation(2, vec![zone(0.3, 0.5, 0.0)], vec![true]),
        ];
        let err = RewardNormaliser::fit(&constant).unwrap_err();
        assert!(err.to_string().contains("every |PMV| in the data is 0.3"), "{err}");
        let nan = vec![observation(1, vec![zone(f64::NAN, 0.0, 0.0)], vec![true])];
        assert!(matches!(
            RewardNormaliser::fit(&nan),
            Err(ControlError::NonFinite { step: 1, zone: Some(0), field: "pmv", .. })
        ));
    }

    #[test]
    fn default_normaliser_is_documented_and_valid() {
        let norm = RewardNormaliser::default();
        assert_eq!((norm.pmv_abs, norm.energy_kwh), ((0.0, 3.0), (0.0, 2.2)));
        assert!(norm.validate().is_ok());
        assert!(RewardNormaliser { pmv_abs: (1.0, 1.0), ..norm }.validate().is_err());
        assert_eq!(RewardWeights::default(), RewardWeights { occupied: 4.0, unoccupied: 0.1 });
    }

    #[test]
    fn more_energy_or_discomfort_lowers_the_reward() {
        let norm = RewardNormaliser::default();
        let r = RewardF32::new(&linear(norm, RewardWeights::PAPER));
        let base = [22.0f32, 40.0, 0.2, 0.3, 0.0];
        let warmer = [22.0f32, 40.0, 0.9, 0.3, 0.0];
        let costlier = [22.0f32, 40.0, 0.2, 0.6, 0.1];
        assert!(r.step(&warmer, &[true]) < r.step(&base, &[true]));
        assert!(r.step(&costlier, &[true]) < r.step(&base, &[true]));
        // Discomfort counts 40 times less when nobody is there.
        let d_occ = r.step(&base, &[true]) - r.step(&warmer, &[true]);
        let d_unocc = r.step(&base, &[false]) - r.step(&warmer, &[false]);
        assert!((d_occ / d_unocc - 40.0).abs() < 1e-3);
    }

    #[test]
    fn a_band_charges_only_the_excess() {
        let paper = Reward::PAPER;
        let band = Reward { comfort: ComfortBand { band: 0.5, steepness: 1.0 }, ..paper };
        let (paper32, band32) = (RewardF32::new(&paper), RewardF32::new(&band));
        let at = |pmv: f32| [22.0f32, 40.0, pmv, 0.3, 0.0];
        // Inside the band only energy counts: PMV 0 and −0.4 cost the same.
        assert_eq!(band32.step(&at(0.0), &[true]), band32.step(&at(-0.4), &[true]));
        assert!(paper32.step(&at(-0.4), &[true]) < paper32.step(&at(0.0), &[true]));
        // Beyond it the excess costs what the paper's |PMV| would: 0.9 → 0.4.
        let excess = band32.step(&at(0.0), &[true]) - band32.step(&at(0.9), &[true]);
        let paper_04 = paper32.step(&at(0.0), &[true]) - paper32.step(&at(0.4), &[true]);
        assert!((excess - paper_04).abs() < 1e-6, "{excess} vs {paper_04}");
        // A steepness multiplies that excess.
        let steep = RewardF32::new(&Reward { comfort: ComfortBand { band: 0.5, steepness: 10.0 }, ..paper });
        let steep_excess = steep.step(&at(0.0), &[true]) - steep.step(&at(0.9), &[true]);
        assert!((steep_excess - 10.0 * excess).abs() < 1e-5, "{steep_excess} vs {excess}");
        assert_eq!(RewardF32::new(&Reward { comfort: ComfortBand::LINEAR, ..band }), paper32);
    }

    #[test]
    fn the_scenario_defaults_are_the_papers_reward() {
        let section = RewardSection::default();
        assert_eq!(Reward::from_scenario(&section).unwrap(), Reward::PAPER);
        let mut fitted = RewardSection { normaliser: NormaliserKind::Fitted, ..section };
        assert!(Reward::from_scenario(&fitted).unwrap_err().to_string().contains("reward.pmv_range"));
        fitted.pmv_range = Some([0.0, 2.5]);
        fitted.energy_range_kwh = Some([0.0, 1.5]);
        let r = Reward::from_scenario(&fitted).unwrap();
        assert_eq!((r.normaliser.pmv_abs, r.normaliser.energy_kwh), ((0.0, 2.5), (0.0, 1.5)));
    }
}
