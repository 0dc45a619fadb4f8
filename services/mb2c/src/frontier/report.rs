//! The frontier's tables: per site-month every run and MB2C's standing against the rule-based
//! frontier, and a summary over all site-months.

use super::pareto::{self, Point, Reading};
use super::{Knob, Outcome, SweepResult};
use std::fmt::Write as _;

/// The label of the paper's rule-based policy in a rule-based sweep.
pub fn paper_rule_label() -> String {
    format!("{:.1} / {:.1} °C, lead 0 min", 21.1, 23.3)
}

fn point(o: &Outcome) -> Point {
    Point { violation: o.kpis.building.violation_rate, energy: o.kpis.hvac_electricity_kwh }
}

/// The rule-based frontier of one site-month's runs.
pub fn rule_frontier(outcomes: &[&Outcome]) -> Vec<Point> {
    let rule: Vec<Point> = outcomes.iter().filter(|o| o.family == "rule-based").map(|o| point(o)).collect();
    pareto::efficient(&rule)
}

fn describe(reading: &Option<Reading>, unit: &str, scale: f64) -> String {
    let at = |p: &Point| format!("{:.2} % / {:.1} kWh", 100.0 * p.violation, p.energy);
    match reading {
        None => "no rule-based runs".into(),
        Some(Reading::On { value, between }) if between.0 == between.1 => {
            format!("{:.2}{unit} (at the run {})", value * scale, at(&between.0))
        }
        Some(Reading::On { value, between }) => {
            format!("{:.2}{unit} (between {} and {})", value * scale, at(&between.0), at(&between.1))
        }
        Some(Reading::Beyond { nearest }) => format!("beyond the frontier (its end: {})", at(nearest)),
        Some(Reading::Short { nearest }) => format!("short of the frontier (its end: {})", at(nearest)),
    }
}

fn same_knob<'a>(outcomes: &[&'a Outcome], family: &str, knob: Option<Knob>) -> Option<&'a Outcome> {
    outcomes.iter().copied().find(|o| o.family == family && o.knob == knob)
}

/// The markdown of one site-month: every run, then each model-based run against the frontier.
pub fn site_month(title: &str, outcomes: &[&Outcome]) -> String {
    let mut out = String::new();
    let paper = outcomes.iter().find(|o| o.family == "rule-based" && o.label == paper_rule_label());
    let frontier = rule_frontier(outcomes);
    let _ = writeln!(out, "## {title}\n");
    let _ = writeln!(
        out,
        "| family | setting | HVAC el. kWh | vs paper's rule-based | violation % | PMV·h beyond limit | PMV mean | reward | efficient | wall s |"
    );
    let _ = writeln!(out, "|---|---|---:|---:|---:|---:|---:|---:|---|---:|");
    let mut sorted: Vec<&Outcome> = outcomes.to_vec();
    // Families apart, each by its knob, the rule-based runs by energy (the frontier reads top to bottom).
    let energy = |o: &Outcome| o.kpis.hvac_electricity_kwh;
    sorted.sort_by(|a, b| {
        a.family.cmp(&b.family).then(a.knob_value().total_cmp(&b.knob_value())).then(energy(a).total_cmp(&energy(b)))
    });
    for o in &sorted {
        let k = &o.kpis;
        let delta = paper.map_or("–".into(), |p| {
            format!(
                "{:+.2} %",
                100.0 * (k.hvac_electricity_kwh - p.kpis.hvac_electricity_kwh) / p.kpis.hvac_electricity_kwh
            )
        });
        let efficient = if o.family == "rule-based" && frontier.contains(&point(o)) { "yes" } else { "" };
        let _ = writeln!(
            out,
            "| {} | {} | {:.1} | {delta} | {:.2} | {:.2} | {:.3} | {:.1} | {efficient} | {:.0} |",
            o.family,
            o.label,
            k.hvac_electricity_kwh,
            100.0 * k.building.violation_rate,
            k.building.pmv_hours,
            k.building.pmv_mean,
            k.reward,
            o.wall_s
        );
    }
    let models: Vec<&Outcome> = sorted.iter().copied().filter(|o| o.family != "rule-based").collect();
    if !models.is_empty() {
        let _ = writeln!(
            out,
            "\nAgainst the rule-based frontier ({} efficient of {} rule-based runs; linear interpolation between neighbouring efficient runs, no extrapolation):\n",
            frontier.len(),
            outcomes.iter().filter(|o| o.family == "rule-based").count()
        );
        let _ = writeln!(
            out,
            "| family | setting | frontier kWh at its violation rate | saving | frontier violation % at its energy | violation reduction (points) | vs MB-DNN-RS, same setting |"
        );
        let _ = writeln!(out, "|---|---|---|---:|---|---:|---:|");
        for o in &models {
            let s = pareto::standing(&frontier, point(o));
            let dnn = same_knob(outcomes, "MB-DNN-RS", o.knob).filter(|_| o.family != "MB-DNN-RS").map_or(
                "–".into(),
                |d| {
                    format!(
                        "{:+.2} %",
                        100.0 * (o.kpis.hvac_electricity_kwh - d.kpis.hvac_electricity_kwh)
                            / d.kpis.hvac_electricity_kwh
                    )
                },
            );
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {dnn} |",
                o.family,
                o.label,
                describe(&s.at_equal_violation, " kWh", 1.0),
                s.saving.map_or("–".into(), |v| format!("{:+.2} %", 100.0 * v)),
                describe(&s.at_equal_energy, " %", 100.0),
                s.violation_reduction_pp.map_or("–".into(), |v| format!("{v:+.2}")),
            );
        }
    }
    out
}

/// One summary row per MB-ENN-MPPI run of every site-month.
pub fn summary(groups: &[(String, Vec<&Outcome>)], result: &SweepResult) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| site-month | MB-ENN-MPPI setting | kWh | violation % | saving vs rule-based frontier at equal violation | violation reduction at equal energy (points) | vs MB-DNN-RS, same setting | GT-MPPI, same setting |"
    );
    let _ = writeln!(out, "|---|---|---:|---:|---:|---:|---:|---|");
    for (title, outcomes) in groups {
        let frontier = rule_frontier(outcomes);
        let mut mb2c: Vec<&Outcome> = outcomes.iter().copied().filter(|o| o.family == "MB-ENN-MPPI").collect();
        mb2c.sort_by(|a, b| a.knob_value().total_cmp(&b.knob_value()));
        for o in mb2c {
            let s = pareto::standing(&frontier, point(o));
            let saving = match (&s.saving, &s.at_equal_violation) {
                (Some(v), _) => format!("{:+.2} %", 100.0 * v),
                (None, Some(Reading::Beyond { .. })) => "beyond (fewer violations than any rule-based run)".into(),
                (None, Some(Reading::Short { .. })) => {
                    "short (more violations than the cheapest rule-based run)".into()
                }
                _ => "–".into(),
            };
            let reduction = s.violation_reduction_pp.map_or_else(
                || match s.at_equal_energy {
                    Some(Reading::Beyond { .. }) => "beyond (less energy than any rule-based run)".into(),
                    Some(Reading::Short { .. }) => {
                        "short (more energy than the most comfortable rule-based run)".into()
                    }
                    _ => "–".into(),
                },
                |v| format!("{v:+.2}"),
            );
            let dnn = same_knob(outcomes, "MB-DNN-RS", o.knob).map_or("–".into(), |d| {
                format!(
                    "{:+.2} %",
                    100.0 * (o.kpis.hvac_electricity_kwh - d.kpis.hvac_electricity_kwh) / d.kpis.hvac_electricity_kwh
                )
            });
            let gt = same_knob(outcomes, "GT-MPPI", o.knob).map_or("–".into(), |g| {
                format!("{:.1} kWh, {:.2} %", g.kpis.hvac_electricity_kwh, 100.0 * g.kpis.building.violation_rate)
            });
            let _ = writeln!(
                out,
                "| {title} | {} | {:.1} | {:.2} | {saving} | {reduction} | {dnn} | {gt} |",
                o.label,
                o.kpis.hvac_electricity_kwh,
                100.0 * o.kpis.building.violation_rate
            );
        }
    }
    let _ = writeln!(
        out,
        "\n{} runs: {} run now, {} from the cache; {} failed; {} not run yet; {} settings outside the setpoint bounds skipped. Sweep wall time {:.0} s.",
        result.outcomes.len() + result.failures.len() + result.pending,
        result.ran,
        result.cached,
        result.failures.len(),
        result.pending,
        result.skipped.len(),
        result.wall_s
    );
    for (site, month, family, label, error) in &result.failures {
        let _ = writeln!(out, "- FAILED {site} {month:02} {family} {label}: {error}");
    }
    out
}
