//! Where each run's reward goes over the day: the paper's comfort and energy costs and the
//! comfort violations per hour of the day, every run side by side. Two controllers with the same
//! monthly totals can differ entirely here (a late morning warm-up, an evening let go cold).

use super::Section;
use crate::{Context, Mark, Plot, ReportError};
use mb2c_control::reward::Reward;
use mb2c_msgs::Observation;

const HOURS: usize = 24;
const SECONDS_PER_DAY: u64 = 86_400;

pub struct Hours;

/// One run's day, hour by hour (the hour the step starts in).
#[derive(Debug, Clone, PartialEq)]
pub struct HourlyProfile {
    /// The paper's comfort cost, ρ · Norm(|PMV|) summed over zones, per day.
    pub comfort: [f64; HOURS],
    /// The paper's energy cost, Norm(heating + cooling) summed over zones, per day.
    pub energy: [f64; HOURS],
    /// Share of occupied zone-steps with |PMV| beyond the limit (NaN: none occupied).
    pub violations: [f64; HOURS],
}

impl HourlyProfile {
    /// Over `observations` in step order, each carrying the step that led to it (the first one,
    /// which has none, is skipped), with `reward`'s weights and normaliser.
    pub fn of(observations: &[Observation], step_s: u64, reward: &Reward, pmv_limit: f64) -> Self {
        let (mut comfort, mut energy) = ([0.0; HOURS], [0.0; HOURS]);
        let (mut occupied, mut beyond) = ([0u64; HOURS], [0u64; HOURS]);
        let mut steps = 0u64;
        for obs in observations.iter().filter(|o| o.stamp.step > 0) {
            let start = obs.stamp.sim_time_s.saturating_sub(step_s);
            let hour = (start % SECONDS_PER_DAY / 3600) as usize % HOURS;
            steps += 1;
            for (zone, &occ) in obs.zones.iter().zip(&obs.environment.occupied) {
                let (c, e) = reward.zone_costs(zone, occ);
                comfort[hour] += c;
                energy[hour] += e;
                if occ {
                    occupied[hour] += 1;
                    beyond[hour] += u64::from(zone.pmv.abs() > pmv_limit);
                }
            }
        }
        let days = (steps * step_s) as f64 / SECONDS_PER_DAY as f64;
        let per_day = |v: [f64; HOURS]| if days > 0.0 { v.map(|x| x / days) } else { v };
        let violations =
            std::array::from_fn(|h| if occupied[h] > 0 { beyond[h] as f64 / occupied[h] as f64 } else { f64::NAN });
        Self { comfort: per_day(comfort), energy: per_day(energy), violations }
    }
}

impl Section for Hours {
    fn id(&self) -> &'static str {
        "hours"
    }
    fn title(&self) -> &'static str {
        "Over the day"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let profiles: Vec<HourlyProfile> = ctx
            .runs
            .iter()
            .map(|r| HourlyProfile::of(&r.observations, r.step_s(), &Reward::PAPER, r.pmv_limit()))
            .collect();
        let limit = ctx.primary().pmv_limit();
        let plots = [
            ("hours-comfort", "Comfort cost of the paper's reward (ρ = 4), per day".to_string(), "cost / day"),
            ("hours-energy", "Energy cost of the paper's reward, per day".to_string(), "cost / day"),
            ("hours-violations", format!("Occupied zone-steps beyond |PMV| {limit}"), "%"),
        ];
        let mut out = String::new();
        for (id, title, unit) in plots {
            let value = |p: &HourlyProfile, h: usize| match id {
                "hours-comfort" => p.comfort[h],
                "hours-energy" => p.energy[h],
                _ => 100.0 * p.violations[h],
            };
            let mut plot = Plot::over_the_day(id, title, unit);
            let mut totals = Vec::new();
            for (i, (run, profile)) in ctx.runs.iter().zip(&profiles).enumerate() {
                let points: Vec<(f64, f64)> = (0..HOURS)
                    .map(|h| ((h as f64 + 0.5) / HOURS as f64, value(profile, h)))
                    .filter(|p| p.1.is_finite())
                    .collect();
                plot = plot.mark(Mark::line(run.label.clone(), ctx.color(i), 2, points));
                if id != "hours-violations" {
                    totals.push(format!("{} {:.1}", run.label, (0..HOURS).map(|h| value(profile, h)).sum::<f64>()));
                }
            }
            plot.height = 200;
            plot.note = Some(if totals.is_empty() {
                "Each hour's share of its occupied zone-steps, over the whole run.".to_string()
            } else {
                format!("Per day over the whole run (the hours' sum): {}", totals.join(", "))
            });
            out.push_str(&plot.to_html()?);
        }
        Ok(Some(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mb2c_msgs::{EnvironmentStep, Setpoints, Stamp, ZoneState};

    fn observation(step: u64, pmv: f64, heating_kwh: f64, occupied: bool) -> Observation {
        Observation {
            stamp: Stamp { run_id: "hours".into(), step, sim_time_s: step * 900 },
            zones: vec![ZoneState {
                air_temperature_c: 21.0,
                relative_humidity_pct: 40.0,
                pmv,
                heating_kwh,
                cooling_kwh: 0.0,
            }],
            environment: EnvironmentStep { environment: Default::default(), occupied: vec![occupied] },
            occupants: vec![0.0],
            hvac_electricity_kwh: heating_kwh,
            applied: Setpoints::uniform(1, 21.0, 24.0),
            fallback: false,
        }
    }

    #[test]
    fn each_step_counts_in_the_hour_it_started_and_the_hours_sum_to_the_reward() {
        // Two days; every step of 08:00–08:59 occupied at PMV −0.9, the rest unoccupied at 0 with
        // 0.22 kWh of heating; step 0 has no step before it and is skipped.
        let observations: Vec<Observation> = (0..=192)
            .map(|t| {
                let hour = ((t.max(1) - 1) % 96) / 4;
                if t > 0 && hour == 8 { observation(t, -0.9, 0.0, true) } else { observation(t, 0.0, 0.22, false) }
            })
            .collect();
        let reward = Reward::PAPER;
        let profile = HourlyProfile::of(&observations, 900, &reward, 0.7);
        // Four occupied steps a day at ρ · 0.9 / 3 each.
        assert!((profile.comfort[8] - 4.0 * 4.0 * 0.9 / 3.0).abs() < 1e-9, "{:?}", profile.comfort);
        assert!(profile.comfort.iter().enumerate().all(|(h, &c)| h == 8 || c == 0.0));
        assert!((profile.energy[7] - 4.0 * 0.22 / 2.2).abs() < 1e-9 && profile.energy[8] == 0.0);
        assert_eq!(profile.violations[8], 1.0);
        assert!(profile.violations[7].is_nan(), "no occupied step at 07:00");
        // The hours add up to the run's reward per day.
        let total: f64 = observations[1..].iter().map(|o| reward.step(&o.zones, &o.environment.occupied)).sum();
        let hours: f64 = profile.comfort.iter().chain(&profile.energy).sum();
        assert!((hours * 2.0 + total).abs() < 1e-9, "{hours} per day against {total} in two days");
    }
}
