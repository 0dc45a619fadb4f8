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
//! radiant temperature, which the state lacks). This map fits PMV ≈ a + b·T + c·RH + d_k per zone
//! by least squares over the zone's occupied observations, online, each observation counting half
//! after `half_life_days`, where d_k is an offset of the k-th occupied step after an arrival (k <
//! `steps`; the walls are colder at arrival than over the day the law is fitted on), and replaces
//! the PMV of a served rollout's first `steps` occupied steps after each arrival by the map at
//! that step's predicted T and RH: the response to a warmer zone is then the building's own
//! (about 0.22 per K there), not the network's, and its level at arrival the arrivals'. As an
//! output only, like [`crate::bias`]: the model's own chain of states is unchanged. A zone's map
//! is used once its observations' weight reaches [`MIN_WEIGHT`] and its normal equations are
//! well-conditioned; until then the ensemble's PMV stands. Deterministic (observations in step
//! order), and nothing is allocated after construction.

use mb2c_msgs::layout::state_index::{HUMIDITY, PMV, TEMPERATURE};
use mb2c_msgs::{Layout, Observation, ZONE_STATE_VARIABLES};
use mb2c_scenario::MAX_ARRIVAL_PMV_STEPS;

const SECONDS_PER_DAY: f64 = 86_400.0;

/// The weight of occupied observations a zone's map needs before it is used (about a day of
/// occupancy at 15-minute steps).
pub const MIN_WEIGHT: f64 = 40.0;

/// The least response to air temperature a usable map may have, PMV per K. At a fixed radiant
/// temperature Fanger's PMV rises 0.105–0.257 per K of air temperature over the office range
/// (19–27 °C, walls 4 K colder to 2 K warmer, 20–60 % RH, 0.46–1 clo, 1–1.2 met; tested below),
/// and more when the walls follow the air. A fitted slope under this is the confounding of a
/// cooled zone (air held at its setpoint while the sun moves the walls: Fresno July's zones 1
/// and 3 fit 0.004–0.06): such a map would tell the planner that cooling the first occupied hour
/// costs no comfort, and it over-cools. The ensemble's PMV stands there.
pub const MIN_SLOPE_PER_K: f64 = 0.1;

/// The prior on each arrival offset: 0, worth this many observations (one arrival moves an offset
/// half of the way to its residual, a fortnight of weekdays about nine tenths).
pub const OFFSET_PRIOR_WEIGHT: f64 = 1.0;

/// `model.arrival_pmv_steps` and `model.arrival_pmv_half_life_days`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrivalConfig {
    /// Occupied steps after each arrival whose PMV comes from the map (≥ 1).
    pub steps: usize,
    /// Days after which an observation counts half in the fit (> 0).
    pub half_life_days: f64,
}

/// Decayed normal equations of one zone's fit, Σ w·x xᵀ and Σ w·x·y, for x = (1, T, RH, A₀ … A_{n−1}):
/// A_k = 1 on the k-th occupied step after an arrival. The offsets d_k carry what T and RH do not
/// (the walls, cold in the morning): over Chicago January the all-day law is 0.29–0.53 too warm at
/// the first occupied step and 0.12–0.26 at the fourth, over Fresno July from 0.62 too warm to 0.29
/// too cool at the first, by zone (`scripts/arrival-offsets.py`).
#[derive(Debug, Clone)]
struct ZoneFit {
    /// 3 + the offsets; `xx` is n × n, row-major.
    n: usize,
    xx: Vec<f64>,
    xy: Vec<f64>,
    /// Cholesky factor scratch (n × n).
    factor: Vec<f64>,
    /// The solved (a, b, c, d₀ …), valid when `usable`.
    coefficients: Vec<f64>,
    usable: bool,
}

impl ZoneFit {
    fn new(offsets: usize) -> Self {
        let n = 3 + offsets;
        Self {
            n,
            xx: vec![0.0; n * n],
            xy: vec![0.0; n],
            factor: vec![0.0; n * n],
            coefficients: vec![0.0; n],
            usable: false,
        }
    }

    fn decay(&mut self, factor: f64) {
        self.xx.iter_mut().for_each(|v| *v *= factor);
        self.xy.iter_mut().for_each(|v| *v *= factor);
    }

    /// One observation; `since_arrival` is its occupied step's index after the arrival, if an offset has one.
    fn add(&mut self, temperature: f64, humidity: f64, pmv: f64, since_arrival: Option<usize>) {
        let n = self.n;
        let offset = since_arrival.filter(|&k| k + 3 < n).map(|k| k + 3);
        let base = [1.0, temperature, humidity];
        // x has at most four non-zeros: the three base terms and one offset.
        let terms = base.iter().copied().enumerate().chain(offset.map(|i| (i, 1.0)));
        for (i, xi) in terms.clone() {
            for (j, xj) in terms.clone() {
                self.xx[i * n + j] += xi * xj;
            }
            self.xy[i] += xi * pmv;
        }
    }

    /// Solves the normal equations, the offsets shrunk towards 0 by a prior of [`OFFSET_PRIOR_WEIGHT`]
    /// observations (so a few arrivals move them only part of the way). Unusable below
    /// [`MIN_WEIGHT`], when temperature and humidity have not varied enough to tell their effects
    /// apart, or when the slope is below [`MIN_SLOPE_PER_K`].
    fn solve(&mut self) {
        self.usable = self.base_well_conditioned() && self.cholesky_solve() && self.coefficients[1] >= MIN_SLOPE_PER_K;
    }

    /// The (1, T, RH) block's determinant scales with weight³ · var(T) · var(RH) (less their
    /// covariance): demand at least 0.01 K² and 0.01 %² of independent spread per unit weight.
    fn base_well_conditioned(&self) -> bool {
        let weight = self.xx[0];
        if weight < MIN_WEIGHT {
            return false;
        }
        let m = |i: usize, j: usize| self.xx[i * self.n + j];
        let det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
            + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
        det.is_finite() && det > weight.powi(3) * 1e-4
    }

    /// Cholesky (L Lᵀ) of the normal matrix with the offsets' prior, then two triangular solves.
    fn cholesky_solve(&mut self) -> bool {
        let n = self.n;
        let (l, c) = (&mut self.factor, &mut self.coefficients);
        for i in 0..n {
            for j in 0..=i {
                let prior = if i == j && i >= 3 { OFFSET_PRIOR_WEIGHT } else { 0.0 };
                let sum = self.xx[i * n + j] + prior - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
                if i == j {
                    if !(sum > 0.0 && sum.is_finite()) {
                        return false;
                    }
                    l[i * n + i] = sum.sqrt();
                } else {
                    l[i * n + j] = sum / l[j * n + j];
                }
            }
        }
        for i in 0..n {
            c[i] = (self.xy[i] - (0..i).map(|k| l[i * n + k] * c[k]).sum::<f64>()) / l[i * n + i];
        }
        for i in (0..n).rev() {
            c[i] = (c[i] - (i + 1..n).map(|k| l[k * n + i] * c[k]).sum::<f64>()) / l[i * n + i];
        }
        c.iter().all(|v| v.is_finite())
    }

    /// The map's PMV at `k` occupied steps after an arrival.
    fn pmv(&self, temperature: f64, humidity: f64, k: usize) -> f64 {
        let c = &self.coefficients;
        c[0] + c[1] * temperature + c[2] * humidity + c.get(3 + k).copied().unwrap_or(0.0)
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
    /// That step's index among the occupied steps since the zone's arrival (0: the arrival).
    since_arrival: Vec<Option<usize>>,
}

impl ArrivalPmv {
    /// Errors (naming the key) unless `steps` ≥ 1 and the half-life is a positive number.
    pub fn new(config: ArrivalConfig, zones: usize, step_seconds: u32) -> Result<Self, String> {
        if !(1..=MAX_ARRIVAL_PMV_STEPS).contains(&config.steps) {
            return Err(format!(
                "model.arrival_pmv_steps: {} must be within 1..={MAX_ARRIVAL_PMV_STEPS} (0 turns the map off)",
                config.steps
            ));
        }
        if !(config.half_life_days.is_finite() && config.half_life_days > 0.0) {
            return Err(format!("model.arrival_pmv_half_life_days: {} must be a number > 0", config.half_life_days));
        }
        let steps_per_half_life = config.half_life_days * SECONDS_PER_DAY / f64::from(step_seconds.max(1));
        Ok(Self {
            config,
            layout: Layout::new(zones),
            decay: 0.5f64.powf(1.0 / steps_per_half_life),
            fits: vec![ZoneFit::new(config.steps); zones],
            occupied: vec![false; zones],
            since_arrival: vec![None; zones],
        })
    }

    /// Takes in an observation (in step order): decays the fits, adds each occupied zone's
    /// (T, RH, PMV) with its place after the arrival, and re-solves them. Zones with a non-finite
    /// value are left out of this step.
    pub fn observe(&mut self, obs: &Observation) {
        for (z, fit) in self.fits.iter_mut().enumerate() {
            fit.decay(self.decay);
            let occupied = obs.environment.occupied.get(z).copied().unwrap_or(false);
            self.since_arrival[z] = match (self.occupied[z], occupied) {
                (false, true) => Some(0),
                (true, true) => self.since_arrival[z].map(|k| k.saturating_add(1)),
                _ => None,
            };
            self.occupied[z] = occupied;
            let Some(zone) = obs.zones.get(z) else { continue };
            let (t, rh, pmv) = (zone.air_temperature_c, zone.relative_humidity_pct, zone.pmv);
            if occupied && pmv != 0.0 && t.is_finite() && rh.is_finite() && pmv.is_finite() {
                fit.add(t, rh, pmv, self.since_arrival[z]);
            }
            fit.solve();
        }
    }

    /// Zone `zone`'s map, (a, b, c, d₀ … d_{steps−1}), if it is in use.
    pub fn coefficients(&self, zone: usize) -> Option<&[f64]> {
        let fit = self.fits.get(zone)?;
        fit.usable.then_some(fit.coefficients.as_slice())
    }

    /// Replaces the PMV of each sample's first `steps` occupied steps after an arrival in `out`
    /// (`samples × horizon × S`, the served rollout) by the map at that step's predicted T and
    /// RH; `env` holds the request's `horizon` environment rows (their occupancy flags say which
    /// steps are occupied). The step before the first is the last observation's, so an arrival
    /// just observed goes on counting into the horizon.
    pub fn correct(&self, env: &[f32], horizon: usize, out: &mut [f32]) {
        let (s, e, per) = (self.layout.state_dim(), self.layout.environment_dim(), ZONE_STATE_VARIABLES.len());
        if horizon == 0 || env.len() < horizon * e {
            return;
        }
        let occupied_at = |h: usize, z: usize| env[h * e + Layout::OCCUPANCY_OFFSET + z] > 0.5;
        for (z, fit) in self.fits.iter().enumerate() {
            if !fit.usable {
                continue;
            }
            // Which steps of the horizon get the map: the same for every sample.
            let mut since_arrival = self.since_arrival[z];
            let mut before = self.occupied[z];
            for h in 0..horizon {
                let now = occupied_at(h, z);
                since_arrival = match (before, now) {
                    (false, true) => Some(0),
                    (true, true) => since_arrival.map(|k| k.saturating_add(1)),
                    _ => None,
                };
                before = now;
                let Some(k) = since_arrival.filter(|&k| k < self.config.steps) else { continue };
                for sample in out.chunks_exact_mut(horizon * s) {
                    let zone = &mut sample[h * s + z * per..h * s + (z + 1) * per];
                    zone[PMV] = fit.pmv(f64::from(zone[TEMPERATURE]), f64::from(zone[HUMIDITY]), k) as f32;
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
        let map = fitted();
        let [a, b, c, d0, d1] = map.coefficients(0).unwrap().try_into().unwrap();
        assert!((a + 5.0).abs() < 1e-6 && (b - 0.2).abs() < 1e-8 && (c - 0.01).abs() < 1e-9, "{a} {b} {c}");
        assert!(d0.abs() < 1e-8 && d1.abs() < 1e-8, "no offset in the law, none fitted: {d0} {d1}");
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
        // An arrival at the last observation goes on counting: step 0 is its second occupied
        // step (replaced), step 1 its third (left).
        map.observe(&observation(61, 21.0, 40.0, -5.0 + 0.2 * 21.0 + 0.4, true));
        let mut env = vec![0.0f32; 2 * e];
        env[Layout::OCCUPANCY_OFFSET] = 1.0;
        env[e + Layout::OCCUPANCY_OFFSET] = 1.0;
        let mut out = vec![9.0f32; 2 * s];
        out[0] = 21.0;
        out[1] = 40.0;
        map.correct(&env, 2, &mut out);
        assert!((out[2] - law(21.0)).abs() < 1e-4 && out[s + 2] == 9.0, "{out:?}");
        // A zone occupied for `steps` observations already gets nothing.
        map.observe(&observation(62, 21.0, 40.0, -5.0 + 0.2 * 21.0 + 0.4, true));
        let mut out = vec![9.0f32; 2 * s];
        map.correct(&env, 2, &mut out);
        assert!(out.chunks_exact(s).all(|v| v[2] == 9.0), "{out:?}");
    }

    /// The building's first occupied steps are cooler than the all-day law says (cold walls):
    /// the offsets learn by how much, step by step, and the served PMV carries them.
    #[test]
    fn the_offsets_learn_the_first_occupied_steps_departure_from_the_all_day_law() {
        let (offsets, days) = ([-0.5, -0.3], 30u64);
        let mut map = ArrivalPmv::new(CONFIG, 1, 900).unwrap();
        let law = |t: f64, rh: f64| -5.0 + 0.2 * t + 0.01 * rh;
        let mut step = 0;
        for day in 0..days {
            for k in 0..20u64 {
                let occupied = k >= 8;
                let (t, rh) = (19.0 + ((k + day) % 7) as f64 * 0.5, 30.0 + ((k * 3 + day) % 5) as f64 * 4.0);
                let pmv = match (occupied, k.checked_sub(8)) {
                    (false, _) => 0.0,
                    (true, Some(i)) if i < 2 => law(t, rh) + offsets[i as usize],
                    _ => law(t, rh),
                };
                map.observe(&observation(step, t, rh, pmv, occupied));
                step += 1;
            }
        }
        let c = map.coefficients(0).unwrap();
        // The prior (one observation's worth) holds each offset back by about 1 / (days + 1).
        let shrunk = |d: f64| d * days as f64 / (days as f64 + OFFSET_PRIOR_WEIGHT);
        assert!((c[1] - 0.2).abs() < 2e-3 && (c[2] - 0.01).abs() < 2e-4, "{c:?}");
        for (got, want) in c[3..].iter().zip(offsets) {
            assert!((got - shrunk(want)).abs() < 0.01, "{c:?}");
        }
        // Served: an arrival at horizon step 1 takes d₀ there and d₁ at step 2.
        let (s, e) = (5, Layout::new(1).environment_dim());
        let mut env = vec![0.0f32; 4 * e];
        for h in 1..4 {
            env[h * e + Layout::OCCUPANCY_OFFSET] = 1.0;
        }
        let mut out: Vec<f32> = (0..4).flat_map(|_| [21.0, 40.0, 9.0, 0.0, 0.0]).collect();
        map.correct(&env, 4, &mut out);
        let served: Vec<f64> = out.chunks_exact(s).map(|v| f64::from(v[2])).collect();
        let base = c[0] + c[1] * 21.0 + c[2] * 40.0;
        assert_eq!(served[0], 9.0);
        assert!((served[1] - (base + c[3])).abs() < 1e-5 && (served[2] - (base + c[4])).abs() < 1e-5, "{served:?}");
        assert_eq!(served[3], 9.0);
    }

    /// [`MIN_SLOPE_PER_K`] is below Fanger's response to air temperature everywhere in the
    /// office range, so a physical comfort law always passes it; a flat fitted law does not.
    #[test]
    fn a_map_flatter_than_the_physics_of_pmv_is_not_used() {
        use mb2c_comfort::{PmvInputs, pmv_ppd};
        let mut least = f64::MAX;
        for ta in [19.0, 21.0, 23.0, 25.0, 27.0] {
            for walls in [-4.0, -2.0, 0.0, 2.0] {
                for (rh, clo) in [20.0, 40.0, 60.0].into_iter().flat_map(|rh| [0.46, 0.6, 0.8, 1.0].map(|c| (rh, c))) {
                    for (met, v) in [(1.0, 0.1), (1.0, 0.2), (1.2, 0.1), (1.2, 0.2)] {
                        let pmv = |t: f64| {
                            let inputs = PmvInputs {
                                air_temperature_c: t,
                                mean_radiant_temperature_c: ta + walls,
                                air_speed_m_s: v,
                                relative_humidity_pct: rh,
                                metabolic_rate_met: met,
                                clothing_clo: clo,
                                external_work_met: 0.0,
                            };
                            pmv_ppd(&inputs).unwrap().pmv
                        };
                        least = least.min(pmv(ta + 0.5) - pmv(ta - 0.5));
                    }
                }
            }
        }
        assert!(least > MIN_SLOPE_PER_K && least < 0.11, "Fanger's least slope {least} per K");
        let mut flat = ArrivalPmv::new(CONFIG, 1, 900).unwrap();
        for k in 0..60u64 {
            let (t, rh) = (19.0 + (k % 7) as f64 * 0.5, 30.0 + (k % 5) as f64 * 4.0);
            flat.observe(&observation(k, t, rh, -5.0 + 0.05 * t + 0.01 * rh + 4.0, true));
        }
        assert_eq!(flat.coefficients(0), None, "0.05 per K is not PMV's response");
    }

    #[test]
    fn bad_settings_are_named() {
        let e = ArrivalPmv::new(ArrivalConfig { steps: 0, half_life_days: 1.0 }, 1, 900).unwrap_err();
        assert!(e.contains("model.arrival_pmv_steps"), "{e}");
        let e = ArrivalPmv::new(ArrivalConfig { steps: 97, half_life_days: 1.0 }, 1, 900).unwrap_err();
        assert!(e.contains("model.arrival_pmv_steps") && e.contains("1..=96"), "{e}");
        let e = ArrivalPmv::new(ArrivalConfig { steps: 1, half_life_days: 0.0 }, 1, 900).unwrap_err();
        assert!(e.contains("model.arrival_pmv_half_life_days"), "{e}");
    }
}
