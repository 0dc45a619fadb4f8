//! The zones' PMV at the start of occupancy, from the rollout's air temperature and humidity.
//!
//! The building reports PMV only while a zone is occupied (0 otherwise, as EnergyPlus does), so
//! the state a rollout steps from carries no PMV before people arrive, and the ensemble must
//! predict the first occupied PMV from the other variables — from a few dozen arrivals in 60
//! days of data (one a weekday per zone). It does so poorly where the planner needs it most: over
//! Chicago January, one step ahead, the first occupied PMV rises 0.223 per K of the zone's air
//! temperature in the recordings and 0.025 per K in the ensemble's predictions
//! (`docs/perfect-model-gap.md`, "The first occupied quarter-hour"), so pre-heating earns nothing
//! in the planner's eyes and the warm-up comes late.
//!
//! PMV itself is a smooth function of the air temperature, the humidity and the walls (mean
//! radiant temperature, which the state lacks). This map fits PMV ≈ a + b·T + c·RH per zone by
//! least squares over the zone's occupied observations, online, each observation counting half
//! after `half_life_days`, and replaces the PMV of a served rollout's first `steps` occupied
//! steps after each arrival by the map at that step's predicted T and RH: the response to a
//! warmer zone is then the building's own (about 0.22 per K there), not the network's. As an
//! output only, like [`crate::bias`]: the model's own chain of states is unchanged. A zone's map
//! is used once its observations' weight reaches [`MIN_WEIGHT`] and its normal equations are
//! well-conditioned; until then the ensemble's PMV stands. Deterministic (observations in step
//! order), and nothing is allocated after construction.

use mb2c_msgs::layout::state_index::{HUMIDITY, PMV, TEMPERATURE};
use mb2c_msgs::{Layout, Observation, ZONE_STATE_VARIABLES};

const SECONDS_PER_DAY: f64 = 86_400.0;

/// The weight of occupied observations a zone's map needs before it is used (about a day of
/// occupancy at 15-minute steps).
pub const MIN_WEIGHT: f64 = 40.0;

/// `model.arrival_pmv_steps` and `model.arrival_pmv_half_life_days`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrivalConfig {
    /// Occupied steps after each arrival whose PMV comes from the map (≥ 1).
    pub steps: usize,
    /// Days after which an observation counts half in the fit (> 0).
    pub half_life_days: f64,
}

/// Decayed normal equations of one zone's fit: Σ w·x xᵀ and Σ w·x·y for x = (1, T, RH).
#[derive(Debug, Clone, Copy, Default)]
struct ZoneFit {
    xx: [[f64; 3]; 3],
    xy: [f64; 3],
    /// The solved coefficients, when the fit is usable.
    coefficients: Option<[f64; 3]>,
}

impl ZoneFit {
    fn decay(&mut self, factor: f64) {
        self.xx.iter_mut().flatten().for_each(|v| *v *= factor);
        self.xy.iter_mut().for_each(|v| *v *= factor);
    }

    fn add(&mut self, temperature: f64, humidity: f64, pmv: f64) {
        let x = [1.0, temperature, humidity];
        for (i, &xi) in x.iter().enumerate() {
            for (j, &xj) in x.iter().enumerate() {
                self.xx[i][j] += xi * xj;
            }
            self.xy[i] += xi * pmv;
        }
    }

    /// Solves the 3 × 3 normal equations (Cramer's rule); `None` below [`MIN_WEIGHT`] or when
    /// temperature and humidity have not varied enough to tell their effects apart.
    fn solve(&self) -> Option<[f64; 3]> {
        let weight = self.xx[0][0];
        if weight < MIN_WEIGHT {
            return None;
        }
        let det = |m: &[[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let d = det(&self.xx);
        // The determinant scales with weight³ · var(T) · var(RH) (less their covariance): demand
        // at least 0.01 K² and 0.01 %² of independent spread per unit weight.
        if !(d.is_finite() && d > weight.powi(3) * 1e-4) {
            return None;
        }
        let mut out = [0.0; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let mut m = self.xx;
            for (row, &y) in m.iter_mut().zip(&self.xy) {
                row[k] = y;
            }
            *o = det(&m) / d;
        }
        out.iter().all(|c| c.is_finite()).then_some(out)
    }
}

/// The online map and the occupancy of the last observation (see the module docs).
#[derive(Debug, Clone)]
pub struct ArrivalPmv {
    config: ArrivalConfig,
    layout: Layout,
    /// Per-step decay of the fits.
    decay: f64,
    fits: Vec<ZoneFit>,
    /// Whether each zone was occupied during the step the last observation closed.
    occupied: Vec<bool>,
}

impl ArrivalPmv {
    /// Errors (naming the key) unless `steps` ≥ 1 and the half-life is a positive number.
    pub fn new(config: ArrivalConfig, zones: usize, step_seconds: u32) -> Result<Self, String> {
        if config.steps == 0 {
            return Err("model.arrival_pmv_steps: must be at least 1 (0 turns the map off)".into());
        }
        if !(config.half_life_days.is_finite() && config.half_life_days > 0.0) {
            return Err(format!("model.arrival_pmv_half_life_days: {} must be a number > 0", config.half_life_days));
        }
        let steps_per_half_life = config.half_life_days * SECONDS_PER_DAY / f64::from(step_seconds.max(1));
        Ok(Self {
            config,
            layout: Layout::new(zones),
            decay: 0.5f64.powf(1.0 / steps_per_half_life),
            fits: vec![ZoneFit::default(); zones],
            occupied: vec![false; zones],
        })
    }

    /// Takes in an observation (in step order): decays the fits, adds each occupied zone's
    /// (T, RH, PMV) and re-solves them. Zones with a non-finite value are left out of this step.
    pub fn observe(&mut self, obs: &Observation) {
        for (z, fit) in self.fits.iter_mut().enumerate() {
            fit.decay(self.decay);
            let occupied = obs.environment.occupied.get(z).copied().unwrap_or(false);
            self.occupied[z] = occupied;
            let Some(zone) = obs.zones.get(z) else { continue };
            let (t, rh, pmv) = (zone.air_temperature_c, zone.relative_humidity_pct, zone.pmv);
            if occupied && pmv != 0.0 && t.is_finite() && rh.is_finite() && pmv.is_finite() {
                fit.add(t, rh, pmv);
            }
            fit.coefficients = fit.solve();
        }
    }

    /// The coefficients (a, b, c) of zone `zone`'s map, if it is in use.
    pub fn coefficients(&self, zone: usize) -> Option<[f64; 3]> {
        self.fits.get(zone)?.coefficients
    }

    /// Replaces the PMV of each sample's first `steps` occupied steps after an arrival in `out`
    /// (`samples × horizon × S`, the served rollout) by the map at that step's predicted T and
    /// RH; `env` holds the request's `horizon` environment rows (their occupancy flags say which
    /// steps are occupied). The step before the first is the last observation's.
    pub fn correct(&self, env: &[f32], horizon: usize, out: &mut [f32]) {
        let (s, e, per) = (self.layout.state_dim(), self.layout.environment_dim(), ZONE_STATE_VARIABLES.len());
        if horizon == 0 || env.len() < horizon * e {
            return;
        }
        let occupied_at = |h: usize, z: usize| env[h * e + Layout::OCCUPANCY_OFFSET + z] > 0.5;
        for (z, fit) in self.fits.iter().enumerate() {
            let Some([a, b, c]) = fit.coefficients else { continue };
            // Which steps of the horizon get the map: the same for every sample.
            let mut since_arrival: Option<usize> = None;
            let mut before = self.occupied[z];
            for h in 0..horizon {
                let now = occupied_at(h, z);
                since_arrival = match (before, now) {
                    (false, true) => Some(0),
                    (true, true) => since_arrival.map(|k| k + 1),
                    _ => None,
                };
                before = now;
                if since_arrival.is_none_or(|k| k >= self.config.steps) {
                    continue;
                }
                for sample in out.chunks_exact_mut(horizon * s) {
                    let zone = &mut sample[h * s + z * per..h * s + (z + 1) * per];
                    let (t, rh) = (f64::from(zone[TEMPERATURE]), f64::from(zone[HUMIDITY]));
                    zone[PMV] = (a + b * t + c * rh) as f32;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use mb2c_msgs::{EnvironmentStep, Setpoints, Stamp, ZoneState};

    use super::*;

    const CONFIG: ArrivalConfig = ArrivalConfig { steps: 2, half_life_days: 1e6 };

    fn observation(step: u64, t: f64, rh: f64, pmv: f64, occupied: bool) -> Observation {
        Observation {
            stamp: Stamp { run_id: "t".into(), step, sim_time_s: step * 900 },
            zones: vec![ZoneState {
                air_temperature_c: t,
                relative_humidity_pct: rh,
                pmv,
                heating_kwh: 0.0,
                cooling_kwh: 0.0,
            }],
            environment: EnvironmentStep { environment: Default::default(), occupied: vec![occupied] },
            occupants: vec![0.0],
            hvac_electricity_kwh: 0.0,
            applied: Setpoints::uniform(1, 21.1, 23.3),
            fallback: false,
        }
    }

    /// A map fitted on PMV = −5 + 0.2·T + 0.01·RH exactly (T and RH varied independently).
    fn fitted() -> ArrivalPmv {
        let mut map = ArrivalPmv::new(CONFIG, 1, 900).unwrap();
        for k in 0..60u64 {
            let (t, rh) = (19.0 + (k % 7) as f64 * 0.5, 30.0 + (k % 5) as f64 * 4.0);
            map.observe(&observation(k, t, rh, -5.0 + 0.2 * t + 0.01 * rh, true));
        }
        map
    }

    #[test]
    fn the_map_recovers_a_linear_comfort_law_and_waits_for_enough_observations() {
        let mut map = ArrivalPmv::new(CONFIG, 1, 900).unwrap();
        for k in 0..39u64 {
            let (t, rh) = (19.0 + (k % 7) as f64 * 0.5, 30.0 + (k % 5) as f64 * 4.0);
            map.observe(&observation(k, t, rh, -5.0 + 0.2 * t + 0.01 * rh, true));
        }
        assert_eq!(map.coefficients(0), None, "39 observations are below MIN_WEIGHT");
        let [a, b, c] = fitted().coefficients(0).unwrap();
        assert!((a + 5.0).abs() < 1e-6 && (b - 0.2).abs() < 1e-8 && (c - 0.01).abs() < 1e-9, "{a} {b} {c}");
        // Unoccupied observations (PMV masked to 0) and a constant temperature teach it nothing.
        let mut flat = ArrivalPmv::new(CONFIG, 1, 900).unwrap();
        for k in 0..100u64 {
            flat.observe(&observation(k, 20.0, 30.0 + (k % 5) as f64, -0.5, true));
            flat.observe(&observation(k, 18.0 + (k % 3) as f64, 40.0, 0.0, false));
        }
        assert_eq!(flat.coefficients(0), None);
    }

    #[test]
    fn only_the_first_occupied_steps_after_an_arrival_are_replaced() {
        let mut map = fitted();
        map.observe(&observation(60, 18.0, 40.0, 0.0, false)); // the last observation: empty
        let (s, e) = (5, Layout::new(1).environment_dim());
        let occupancy = [false, true, true, true, false, true];
        let horizon = occupancy.len();
        let mut env = vec![0.0f32; horizon * e];
        for (h, &o) in occupancy.iter().enumerate() {
            env[h * e + Layout::OCCUPANCY_OFFSET] = if o { 1.0 } else { 0.0 };
        }
        // Two samples; each step's state T = 20 + h, RH 40, PMV 9 (a marker).
        let mut out = vec![0.0f32; 2 * horizon * s];
        for (i, v) in out.chunks_exact_mut(s).enumerate() {
            v.copy_from_slice(&[20.0 + (i % horizon) as f32, 40.0, 9.0, 0.0, 0.0]);
        }
        map.correct(&env, horizon, &mut out);
        let law = |t: f32| -5.0 + 0.2 * t + 0.4;
        for sample in out.chunks_exact(horizon * s) {
            let pmv: Vec<f32> = sample.chunks_exact(s).map(|v| v[2]).collect();
            // Arrivals at steps 1 and 5; steps = 2 replaces 1, 2 and 5, not 3 (third occupied) or 0, 4 (empty).
            let want = [9.0, law(21.0), law(22.0), 9.0, 9.0, law(25.0)];
            for (got, want) in pmv.iter().zip(want) {
                assert!((got - want).abs() < 1e-4, "{pmv:?}");
            }
        }
        // A zone occupied at the last observation has no arrival at step 0.
        map.observe(&observation(61, 21.0, 40.0, -5.0 + 0.2 * 21.0 + 0.4, true));
        let mut env = vec![0.0f32; 2 * e];
        env[Layout::OCCUPANCY_OFFSET] = 1.0;
        env[e + Layout::OCCUPANCY_OFFSET] = 1.0;
        let mut out = vec![9.0f32; 2 * s];
        map.correct(&env, 2, &mut out);
        assert!(out.chunks_exact(s).all(|v| v[2] == 9.0), "{out:?}");
    }

    #[test]
    fn bad_settings_are_named() {
        let e = ArrivalPmv::new(ArrivalConfig { steps: 0, half_life_days: 1.0 }, 1, 900).unwrap_err();
        assert!(e.contains("model.arrival_pmv_steps"), "{e}");
        let e = ArrivalPmv::new(ArrivalConfig { steps: 1, half_life_days: 0.0 }, 1, 900).unwrap_err();
        assert!(e.contains("model.arrival_pmv_half_life_days"), "{e}");
    }
}
