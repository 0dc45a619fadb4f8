//! Episode and per-day KPIs from a stream of observations, and the text table of a set of runs.
//!
//! Each observation (after step 0, which closes no step) describes the step just ended: its
//! energies, the zones' state at its end, its occupancy flags and the setpoints applied in it.
//! A zone-step counts for the comfort statistics when the zone was occupied in that step.
//! A step belongs to the day in which it started.

use std::fmt::Write as _;

use mb2c_msgs::{EpisodeKpis, Observation, ZoneKpis};

use crate::ControlError;
use crate::reward::Reward;

/// |PMV| above which an occupied zone-step counts as a comfort violation by default (ASHRAE 55 /
/// ISO 7730 class C); the scenario's `reward.pmv_limit`.
pub const PMV_LIMIT: f64 = 0.7;

/// Running sums of one zone (or of the whole building) over a period.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct ZoneSums {
    heating_kwh: f64,
    cooling_kwh: f64,
    occupied_steps: u64,
    /// Welford's running mean and sum of squared deviations of PMV (stable; fixed order).
    pmv_mean: f64,
    pmv_m2: f64,
    violations: u64,
    pmv_hours: f64,
    discomfort_degree_hours: f64,
    temperature_sum: f64,
}

impl ZoneSums {
    fn add_occupied(&mut self, pmv: f64, temperature_c: f64, band: (f64, f64), step_hours: f64, pmv_limit: f64) {
        self.occupied_steps += 1;
        let delta = pmv - self.pmv_mean;
        self.pmv_mean += delta / self.occupied_steps as f64;
        self.pmv_m2 += delta * (pmv - self.pmv_mean);
        if pmv.abs() > pmv_limit {
            self.violations += 1;
        }
        self.pmv_hours += (pmv.abs() - pmv_limit).max(0.0) * step_hours;
        let outside = (band.0 - temperature_c).max(0.0) + (temperature_c - band.1).max(0.0);
        self.discomfort_degree_hours += outside * step_hours;
        self.temperature_sum += temperature_c;
    }

    fn kpis(&self) -> ZoneKpis {
        let n = self.occupied_steps;
        let per_step = |x: f64| if n == 0 { 0.0 } else { x / n as f64 };
        ZoneKpis {
            heating_kwh: self.heating_kwh,
            cooling_kwh: self.cooling_kwh,
            occupied_steps: n,
            pmv_mean: if n == 0 { 0.0 } else { self.pmv_mean },
            pmv_std: per_step(self.pmv_m2).max(0.0).sqrt(),
            violation_rate: per_step(self.violations as f64),
            pmv_hours: self.pmv_hours,
            discomfort_degree_hours: self.discomfort_degree_hours,
            mean_occupied_temperature_c: per_step(self.temperature_sum),
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
struct PeriodSums {
    steps: u64,
    zones: Vec<ZoneSums>,
    building: ZoneSums,
    hvac_electricity_kwh: f64,
    reward: f64,
    fallback_steps: u64,
}

impl PeriodSums {
    fn new(zones: usize) -> Self {
        Self { zones: vec![ZoneSums::default(); zones], ..Default::default() }
    }

    fn reset(&mut self) {
        let zones = self.zones.len();
        self.steps = 0;
        self.zones.clear();
        self.zones.resize(zones, ZoneSums::default());
        self.building = ZoneSums::default();
        self.hvac_electricity_kwh = 0.0;
        self.reward = 0.0;
        self.fallback_steps = 0;
    }

    fn add(&mut self, obs: &Observation, reward: f64, step_hours: f64, pmv_limit: f64) {
        self.steps += 1;
        self.hvac_electricity_kwh += obs.hvac_electricity_kwh;
        self.reward += reward;
        self.fallback_steps += u64::from(obs.fallback);
        for (zone, sums) in self.zones.iter_mut().enumerate() {
            let z = &obs.zones[zone];
            sums.heating_kwh += z.heating_kwh;
            sums.cooling_kwh += z.cooling_kwh;
            self.building.heating_kwh += z.heating_kwh;
            self.building.cooling_kwh += z.cooling_kwh;
            if obs.environment.occupied[zone] {
                let band = (obs.applied.heating_c[zone], obs.applied.cooling_c[zone]);
                sums.add_occupied(z.pmv, z.air_temperature_c, band, step_hours, pmv_limit);
                self.building.add_occupied(z.pmv, z.air_temperature_c, band, step_hours, pmv_limit);
            }
        }
    }

    fn kpis(&self) -> EpisodeKpis {
        EpisodeKpis {
            steps: self.steps,
            zones: self.zones.iter().map(ZoneSums::kpis).collect(),
            building: self.building.kpis(),
            hvac_electricity_kwh: self.hvac_electricity_kwh,
            reward: self.reward,
            fallback_steps: self.fallback_steps,
        }
    }
}

/// KPIs of one simulated day.
#[derive(Debug, Clone, PartialEq)]
pub struct DayKpis {
    /// Days since 1 January 00:00 of the episode's first year (`sim_time_s / 86400` of the day's steps' starts).
    pub day_index: u64,
    pub kpis: EpisodeKpis,
}

/// Accumulates [`EpisodeKpis`] for the whole episode and for each day, one observation at a time.
/// Statistics use fixed-order sums, so the same observations always give the same bits.
#[derive(Debug, Clone, PartialEq)]
pub struct KpiAccumulator {
    zones: usize,
    step_seconds: u32,
    reward: Reward,
    pmv_limit: f64,
    last_step: Option<u64>,
    episode: PeriodSums,
    day: PeriodSums,
    current_day: Option<u64>,
    finished_days: Vec<DayKpis>,
}

impl KpiAccumulator {
    /// `zones` zones, control steps of `step_seconds`; `reward` scores each step and violations
    /// count against |PMV| > `pmv_limit` (the scenario's `[reward]`; the paper's: [`Reward::PAPER`], [`PMV_LIMIT`]).
    pub fn new(zones: usize, step_seconds: u32, reward: Reward, pmv_limit: f64) -> Result<Self, ControlError> {
        let invalid = |reason: String| ControlError::InvalidConfig { what: "KPI accumulator", reason };
        if zones == 0 {
            return Err(invalid("a building needs at least one zone".into()));
        }
        if step_seconds == 0 {
            return Err(invalid("the control step must be longer than 0 s".into()));
        }
        reward.normaliser.validate()?;
        if !(pmv_limit.is_finite() && pmv_limit > 0.0) {
            return Err(invalid(format!("the |PMV| limit {pmv_limit} must be a finite number > 0")));
        }
        Ok(Self {
            zones,
            step_seconds,
            reward,
            pmv_limit,
            last_step: None,
            episode: PeriodSums::new(zones),
            day: PeriodSums::new(zones),
            current_day: None,
            finished_days: Vec::new(),
        })
    }

    /// Adds one observation. Step 0 is checked but not counted (it closes no step). Errors (and
    /// changes nothing) if the zone counts disagree, a value is not finite, or steps do not increase.
    pub fn push(&mut self, obs: &Observation) -> Result<(), ControlError> {
        let step = obs.stamp.step;
        let count = |what: &'static str, found: usize| {
            if found == self.zones {
                Ok(())
            } else {
                Err(ControlError::ZoneCount { step, what, expected: self.zones, found })
            }
        };
        count("zones", obs.zones.len())?;
        count("environment.occupied", obs.environment.occupied.len())?;
        count("applied.heating_c", obs.applied.heating_c.len())?;
        count("applied.cooling_c", obs.applied.cooling_c.len())?;
        for (zone, z) in obs.zones.iter().enumerate() {
            let values = [
                ("air_temperature_c", z.air_temperature_c),
                ("pmv", z.pmv),
                ("heating_kwh", z.heating_kwh),
                ("cooling_kwh", z.cooling_kwh),
                ("applied heating setpoint", obs.applied.heating_c[zone]),
                ("applied cooling setpoint", obs.applied.cooling_c[zone]),
            ];
            if let Some(&(field, value)) = values.iter().find(|(_, v)| !v.is_finite()) {
                return Err(ControlError::NonFinite { step, zone: Some(zone), field, value });
            }
        }
        if !obs.hvac_electricity_kwh.is_finite() {
            return Err(ControlError::NonFinite {
                step,
                zone: None,
                field: "hvac_electricity_kwh",
                value: obs.hvac_electricity_kwh,
            });
        }
        if let Some(previous) = self.last_step
            && step <= previous
        {
            return Err(ControlError::OutOfOrder { previous, step });
        }
        self.last_step = Some(step);
        if step == 0 {
            return Ok(());
        }
        let step_start_s = obs.stamp.sim_time_s.saturating_sub(u64::from(self.step_seconds));
        let day = step_start_s / 86_400;
        if let Some(current) = self.current_day
            && current != day
        {
            self.finished_days.push(DayKpis { day_index: current, kpis: self.day.kpis() });
            self.day.reset();
        }
        self.current_day = Some(day);
        let reward = self.reward.observation(obs);
        let step_hours = f64::from(self.step_seconds) / 3600.0;
        self.episode.add(obs, reward, step_hours, self.pmv_limit);
        self.day.add(obs, reward, step_hours, self.pmv_limit);
        Ok(())
    }

    /// KPIs of everything pushed so far (the episode's, once its last observation is in).
    pub fn finish(&self) -> EpisodeKpis {
        self.episode.kpis()
    }

    /// Days that are complete (a later step started on a later day).
    pub fn completed_days(&self) -> &[DayKpis] {
        &self.finished_days
    }

    /// Every day so far, including the one in progress.
    pub fn days(&self) -> Vec<DayKpis> {
        let mut days = self.finished_days.clone();
        if let Some(day_index) = self.current_day {
            days.push(DayKpis { day_index, kpis: self.day.kpis() });
        }
        days
    }
}

/// [`format_table_named`] with the zones labelled `zone 0`, `zone 1`, ….
pub fn format_table(runs: &[(&str, &EpisodeKpis)]) -> String {
    format_table_named(runs, &[])
}

/// A plain-text table of labelled runs: per zone and in total, heating, cooling and total energy
/// (kWh), PMV mean and population std over occupied zone-steps, violation rate (|PMV| > 0.7, %),
/// PMV-hours, and (total rows) HVAC electricity and the cumulative reward. `zone_names` labels the
/// zones (missing names become `zone <i>`).
pub fn format_table_named(runs: &[(&str, &EpisodeKpis)], zone_names: &[String]) -> String {
    const HEADER: [&str; 11] = [
        "run",
        "zone",
        "heating kWh",
        "cooling kWh",
        "total kWh",
        "PMV mean",
        "PMV std",
        "viol. %",
        "PMV·h",
        "HVAC el. kWh",
        "reward",
    ];
    let mut rows: Vec<[String; 11]> = Vec::new();
    for &(label, kpis) in runs {
        let row = |zone: String, k: &ZoneKpis, totals: Option<(f64, f64)>| {
            [
                label.to_string(),
                zone,
                format!("{:.1}", k.heating_kwh),
                format!("{:.1}", k.cooling_kwh),
                format!("{:.1}", k.heating_kwh + k.cooling_kwh),
                format!("{:.3}", k.pmv_mean),
                format!("{:.3}", k.pmv_std),
                format!("{:.2}", 100.0 * k.violation_rate),
                format!("{:.2}", k.pmv_hours),
                totals.map_or_else(String::new, |(e, _)| format!("{e:.1}")),
                totals.map_or_else(String::new, |(_, r)| format!("{r:.2}")),
            ]
        };
        for (i, zone) in kpis.zones.iter().enumerate() {
            let name = zone_names.get(i).cloned().unwrap_or_else(|| format!("zone {i}"));
            rows.push(row(name, zone, None));
        }
        rows.push(row("total".into(), &kpis.building, Some((kpis.hvac_electricity_kwh, kpis.reward))));
    }
    let mut widths = HEADER.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let line = |cells: &[String; 11], out: &mut String| {
        for (i, (cell, &w)) in cells.iter().zip(&widths).enumerate() {
            let sep = if i == 0 { "" } else { "  " };
            // Text columns left-aligned, numbers right-aligned.
            if i < 2 {
                let _ = write!(out, "{sep}{cell:<w$}");
            } else {
                let _ = write!(out, "{sep}{cell:>w$}");
            }
        }
        let trimmed = out.trim_end().len();
        out.truncate(trimmed);
        out.push('\n');
    };
    line(&HEADER.map(str::to_string), &mut out);
    let rule: [String; 11] = widths.map(|w| "-".repeat(w));
    line(&rule, &mut out);
    for row in &rows {
        line(row, &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use mb2c_msgs::{EnvironmentStep, Setpoints, Stamp, ZoneState};

    use super::*;
    use crate::reward::{ComfortBand, RewardNormaliser, RewardWeights};

    const STEP_S: u32 = 900;

    fn obs(step: u64, zones: Vec<(f64, f64, f64, f64)>, occupied: Vec<bool>, applied: (f64, f64)) -> Observation {
        let n = zones.len();
        Observation {
            stamp: Stamp { run_id: "kpi".into(), step, sim_time_s: step * u64::from(STEP_S) },
            zones: zones
                .into_iter()
                .map(|(t, pmv, heating_kwh, cooling_kwh)| ZoneState {
                    air_temperature_c: t,
                    relative_humidity_pct: 40.0,
                    pmv,
                    heating_kwh,
                    cooling_kwh,
                })
                .collect(),
            environment: EnvironmentStep { occupied, ..Default::default() },
            occupants: vec![0.0; n],
            hvac_electricity_kwh: 0.5,
            applied: Setpoints::uniform(n, applied.0, applied.1),
            fallback: step == 2,
        }
    }

    fn accumulator(zones: usize) -> KpiAccumulator {
        accumulator_with(zones, ComfortBand::LINEAR, PMV_LIMIT)
    }

    fn accumulator_with(zones: usize, comfort: ComfortBand, pmv_limit: f64) -> KpiAccumulator {
        let normaliser = RewardNormaliser { pmv_abs: (0.0, 2.0), energy_kwh: (0.0, 2.0) };
        let reward = Reward { weights: RewardWeights::PAPER, normaliser, comfort };
        KpiAccumulator::new(zones, STEP_S, reward, pmv_limit).unwrap()
    }

    #[test]
    fn the_limit_and_the_band_come_from_the_reward() {
        // (T, PMV, heating, cooling): occupied |PMV| 0.6 and 1.0.
        let steps = [vec![(22.0, -0.6, 0.2, 0.0)], vec![(22.0, 1.0, 0.0, 0.0)]];
        let run = |mut acc: KpiAccumulator| {
            for (i, zones) in steps.iter().enumerate() {
                acc.push(&obs(i as u64 + 1, zones.clone(), vec![true], (21.0, 24.0))).unwrap();
            }
            acc.finish()
        };
        let strict = run(accumulator_with(1, ComfortBand::LINEAR, 0.5));
        assert!((strict.building.violation_rate - 1.0).abs() < 1e-12);
        assert!((strict.building.pmv_hours - (0.1 + 0.5) * 0.25).abs() < 1e-12);
        // Band 0.5, steepness 10: −(4 · 10 · 0.1/2 + 0.1) − (4 · 10 · 0.5/2) = −2.1 − 10.
        let band = run(accumulator_with(1, ComfortBand { band: 0.5, steepness: 10.0 }, PMV_LIMIT));
        assert!((band.building.violation_rate - 0.5).abs() < 1e-12);
        assert!((band.reward - -12.1).abs() < 1e-12, "{}", band.reward);
    }

    #[test]
    fn synthetic_episode_by_hand() {
        let mut acc = accumulator(2);
        let band = (21.0, 24.0);
        // Step 0: skipped even though it carries numbers.
        acc.push(&obs(0, vec![(30.0, 3.0, 9.0, 9.0), (30.0, 3.0, 9.0, 9.0)], vec![true, true], band)).unwrap();
        // (T, PMV, heating, cooling) per zone.
        acc.push(&obs(1, vec![(20.0, -1.0, 1.0, 0.0), (22.0, 0.2, 0.0, 0.0)], vec![true, false], band)).unwrap();
        acc.push(&obs(2, vec![(22.0, 0.0, 0.5, 0.0), (25.0, 0.9, 0.0, 1.0)], vec![true, true], band)).unwrap();
        acc.push(&obs(3, vec![(23.0, 0.4, 0.0, 0.2), (23.0, 0.5, 0.0, 0.5)], vec![true, true], band)).unwrap();
        let k = acc.finish();
        assert_eq!((k.steps, k.fallback_steps), (3, 1));
        assert!((k.hvac_electricity_kwh - 1.5).abs() < 1e-12);

        // Zone 0: occupied in all 3 steps, PMV −1, 0, 0.4.
        let z0 = &k.zones[0];
        assert_eq!(z0.occupied_steps, 3);
        assert!((z0.heating_kwh - 1.5).abs() < 1e-12 && (z0.cooling_kwh - 0.2).abs() < 1e-12);
        let mean0 = (-1.0 + 0.0 + 0.4) / 3.0; // −0.2
        let var0 = ((-1.0f64 - mean0).powi(2) + (0.0 - mean0).powi(2) + (0.4 - mean0).powi(2)) / 3.0; // population: 0.56/3
        assert!((z0.pmv_mean - mean0).abs() < 1e-12);
        assert!((z0.pmv_std - var0.sqrt()).abs() < 1e-12, "{} vs {}", z0.pmv_std, var0.sqrt());
        assert!((z0.violation_rate - 1.0 / 3.0).abs() < 1e-12); // only |−1| > 0.7
        assert!((z0.pmv_hours - 0.3 * 0.25).abs() < 1e-12); // (1 − 0.7) · 0.25 h
        assert!((z0.discomfort_degree_hours - 1.0 * 0.25).abs() < 1e-12); // 20 °C is 1 K below 21 °C
        assert!((z0.mean_occupied_temperature_c - 65.0 / 3.0).abs() < 1e-12);

        // Zone 1: occupied in steps 2 and 3 only, PMV 0.9, 0.5.
        let z1 = &k.zones[1];
        assert_eq!(z1.occupied_steps, 2);
        assert!((z1.pmv_mean - 0.7).abs() < 1e-12);
        assert!((z1.pmv_std - 0.2).abs() < 1e-12);
        assert!((z1.violation_rate - 0.5).abs() < 1e-12);
        assert!((z1.pmv_hours - 0.2 * 0.25).abs() < 1e-12);
        assert!((z1.discomfort_degree_hours - 1.0 * 0.25).abs() < 1e-12); // 25 °C is 1 K above 24 °C
        assert!((z1.mean_occupied_temperature_c - 24.0).abs() < 1e-12);

        // Building: pooled over the 5 occupied zone-steps −1, 0, 0.4, 0.9, 0.5.
        let b = &k.building;
        let values = [-1.0f64, 0.0, 0.4, 0.9, 0.5];
        let mean = values.iter().sum::<f64>() / 5.0;
        let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 5.0).sqrt();
        assert_eq!(b.occupied_steps, 5);
        assert!((b.pmv_mean - mean).abs() < 1e-12 && (b.pmv_std - std).abs() < 1e-12);
        assert!((b.violation_rate - 2.0 / 5.0).abs() < 1e-12);
        assert!((b.heating_kwh - 1.5).abs() < 1e-12 && (b.cooling_kwh - 1.7).abs() < 1e-12);
        assert!((b.pmv_hours - (z0.pmv_hours + z1.pmv_hours)).abs() < 1e-12);
        assert!((b.discomfort_degree_hours - 0.5).abs() < 1e-12);
        assert!((b.mean_occupied_temperature_c - (20.0 + 22.0 + 23.0 + 25.0 + 23.0) / 5.0).abs() < 1e-12);

        // Reward by hand with Norm over [0, 2] for both: −Σ (ρ |PMV|/2 + E/2).
        let r1 = -(4.0 * 0.5 + 0.5) - (0.1 * 0.1 + 0.0);
        let r2 = -(4.0 * 0.0 + 0.25) - (4.0 * 0.45 + 0.5);
        let r3 = -(4.0 * 0.2 + 0.1) - (4.0 * 0.25 + 0.25);
        assert!((k.reward - (r1 + r2 + r3)).abs() < 1e-12, "{} vs {}", k.reward, r1 + r2 + r3);
    }

    #[test]
    fn unoccupied_zones_report_zero_statistics() {
        let mut acc = accumulator(1);
        acc.push(&obs(1, vec![(18.0, -2.0, 1.0, 0.0)], vec![false], (18.3, 26.7))).unwrap();
        let z = &acc.finish().zones[0];
        assert_eq!((z.occupied_steps, z.pmv_mean, z.pmv_std, z.violation_rate, z.pmv_hours), (0, 0.0, 0.0, 0.0, 0.0));
        assert_eq!(z.heating_kwh, 1.0);
    }

    #[test]
    fn days_split_where_steps_start() {
        let mut acc = accumulator(1);
        // 96 steps a day: step 96 covers 23:45–24:00 of day 0, step 97 starts day 1.
        for step in 1..=200u64 {
            acc.push(&obs(step, vec![(22.0, 0.1, 0.01, 0.0)], vec![true], (21.0, 24.0))).unwrap();
        }
        let days = acc.days();
        assert_eq!(days.len(), 3);
        assert_eq!(acc.completed_days().len(), 2);
        assert_eq!(
            days.iter().map(|d| (d.day_index, d.kpis.steps)).collect::<Vec<_>>(),
            vec![(0, 96), (1, 96), (2, 8)]
        );
        let total: f64 = days.iter().map(|d| d.kpis.building.heating_kwh).sum();
        assert!((total - acc.finish().building.heating_kwh).abs() < 1e-9);
        assert!((days.iter().map(|d| d.kpis.reward).sum::<f64>() - acc.finish().reward).abs() < 1e-9);
    }

    #[test]
    fn bad_observations_are_rejected_without_changes() {
        let mut acc = accumulator(2);
        let good = obs(1, vec![(22.0, 0.0, 0.0, 0.0), (22.0, 0.0, 0.0, 0.0)], vec![true, true], (21.0, 24.0));
        let mut wrong_count = good.clone();
        wrong_count.environment.occupied.pop();
        let err = acc.push(&wrong_count).unwrap_err();
        assert_eq!(err, ControlError::ZoneCount { step: 1, what: "environment.occupied", expected: 2, found: 1 });
        let mut nan = good.clone();
        nan.zones[1].pmv = f64::NAN;
        assert_eq!(
            acc.push(&nan).unwrap_err().to_string(),
            "observation of step 1: zone 1 pmv is NaN, not a finite number"
        );
        assert_eq!(acc.finish().steps, 0);
        acc.push(&good).unwrap();
        assert!(matches!(acc.push(&good), Err(ControlError::OutOfOrder { previous: 1, step: 1 })));
        assert_eq!(acc.finish().steps, 1);
        assert!(KpiAccumulator::new(0, 900, Reward::PAPER, PMV_LIMIT).is_err());
        assert!(KpiAccumulator::new(2, 0, Reward::PAPER, PMV_LIMIT).is_err());
        assert!(KpiAccumulator::new(2, 900, Reward::PAPER, f64::NAN).is_err());
    }

    #[test]
    fn table_lists_every_zone_and_the_total() {
        let mut acc = accumulator(2);
        acc.push(&obs(1, vec![(20.0, -1.1, 1.0, 0.0), (22.0, 0.2, 0.0, 0.3)], vec![true, true], (21.0, 24.0))).unwrap();
        let k = acc.finish();
        let names = vec!["SPACE1-1".to_string()];
        let table = format_table_named(&[("rule-based", &k), ("mppi", &k)], &names);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 2 + 2 * 3, "{table}");
        assert!(lines[0].starts_with("run") && lines[0].contains("PMV std") && lines[0].ends_with("reward"));
        assert!(lines[2].starts_with("rule-based  SPACE1-1"), "{table}");
        assert!(lines[3].contains("zone 1"));
        let total: Vec<&str> = lines[4].split_whitespace().collect();
        // run, zone, heating, cooling, total, PMV mean, PMV std, viol %, PMV·h, HVAC el., reward
        assert_eq!(&total[..9], &["rule-based", "total", "1.0", "0.3", "1.3", "-0.450", "0.650", "50.00", "0.10"]);
        assert_eq!(total[9], "0.5");
        assert_eq!(total[10], format!("{:.2}", k.reward));
        assert!(lines.iter().all(|l| l.len() == l.trim_end().len()));
        let unnamed = format_table(&[("rule-based", &k)]);
        assert!(unnamed.lines().nth(2).unwrap().starts_with("rule-based  zone 0"), "{unnamed}");
    }
}
