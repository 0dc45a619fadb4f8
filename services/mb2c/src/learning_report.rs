//! The learning curve's table, parity and convergence points, data-efficiency ratios and plots.

use crate::learning::{CurveRequest, Point, Skipped};
use anyhow::Context;
use std::fmt::Write as _;
use std::path::Path;

/// A method's points on one site, by steps.
#[derive(Debug, Clone)]
pub struct Series<'a> {
    pub method: &'a str,
    pub data: &'a str,
    pub points: Vec<&'a Point>,
}

/// The series of `site`, rule-based excluded, in a fixed order (PPO, then the model-based ones).
pub fn series<'a>(points: &'a [Point], site: &str) -> Vec<Series<'a>> {
    let mut keys: Vec<(&str, &str)> = points
        .iter()
        .filter(|p| p.site == site && p.method != "rule-based")
        .map(|p| (p.method.as_str(), p.data.as_str()))
        .collect();
    keys.sort();
    keys.dedup();
    keys.sort_by_key(|(m, _)| *m != "PPO");
    keys.into_iter()
        .map(|(method, data)| {
            let mut pts: Vec<&Point> =
                points.iter().filter(|p| p.site == site && p.method == method && p.data == data).collect();
            pts.sort_by_key(|p| p.steps);
            Series { method, data, points: pts }
        })
        .collect()
}

/// The fewest steps after which every evaluation beats `baseline` (higher reward is better).
pub fn parity_point(points: &[&Point], baseline: f64) -> Option<u64> {
    let mut parity = None;
    for p in points.iter().rev() {
        if p.kpis.reward > baseline {
            parity = Some(p.steps);
        } else {
            break;
        }
    }
    parity
}

/// The fewest steps after which every evaluation stays within `tolerance` (relative) of the last.
pub fn convergence_point(points: &[&Point], tolerance: f64) -> Option<u64> {
    let last = points.last()?.kpis.reward;
    let mut converged = None;
    for p in points.iter().rev() {
        if (p.kpis.reward - last).abs() <= tolerance * last.abs() {
            converged = Some(p.steps);
        } else {
            break;
        }
    }
    converged
}

fn steps_text(s: Option<u64>) -> String {
    s.map_or_else(|| "never".to_string(), |s| format!("{s} ({:.1} d)", s as f64 / 96.0))
}

fn ratio(a: Option<u64>, b: Option<u64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0 => format!("{:.2}×", a as f64 / b as f64),
        _ => "–".into(),
    }
}

/// PPO against MB2C on `data`: parity with the rule-based reward, convergence, and the steps PPO
/// needs to hold MB2C's best reward (what parity cannot say when an untrained policy already
/// beats the rule-based reward).
fn comparison(ppo: &Series, mb2c: &Series, data: &str, baseline: f64) -> String {
    let (pp, mp) = (parity_point(&ppo.points, baseline), parity_point(&mb2c.points, baseline));
    let (pc, mc) = (convergence_point(&ppo.points, 0.01), convergence_point(&mb2c.points, 0.01));
    let mut out = format!(
        "\nPPO / MB2C ({data} data): parity {} / {} = {}, convergence {} / {} = {}.",
        steps_text(pp),
        steps_text(mp),
        ratio(pp, mp),
        steps_text(pc),
        steps_text(mc),
        ratio(pc, mc),
    );
    if pp == Some(0) {
        out.push_str(
            " PPO's untrained policy already beats the rule-based reward: parity with it says nothing about data here.",
        );
    }
    if let Some(best) = mb2c.points.iter().max_by(|a, b| a.kpis.reward.total_cmp(&b.kpis.reward)) {
        let reach = parity_point(&ppo.points, best.kpis.reward - 1e-9);
        out.push_str(&format!(
            " PPO holds MB2C's best reward ({:.1}, after {}) from {} on: {}.",
            best.kpis.reward,
            steps_text(Some(best.steps)),
            steps_text(reach),
            ratio(reach, Some(best.steps))
        ));
    }
    out.push('\n');
    out
}

/// The whole report as Markdown.
pub fn markdown(request: &CurveRequest, points: &[Point], throughput: &[(String, f64)], skipped: &Skipped) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Learning curves, month {:02}\n", request.month);
    let _ = writeln!(
        out,
        "Reward = Σ over the month of the paper's reward (higher is better); steps = environment steps of data used \
         (15-minute steps, 96 a day). Parity point: the fewest steps after which every evaluation beats the rule-based \
         reward. Convergence point: the fewest steps after which every evaluation stays within 1 % of the last one.\n"
    );
    let _ = writeln!(
        out,
        "PPO: {} steps, evaluated untrained and every {} steps, trained on the {} days before the month (episodes of {} days); \
         configuration `{}`.\n",
        request.ppo.steps,
        request.ppo.evaluate_every,
        request.ppo.train_days,
        request.ppo.episode_days,
        serde_json::to_string(&request.ppo.config).unwrap_or_default()
    );
    for site in &request.sites {
        let rule = points.iter().find(|p| &p.site == site && p.method == "rule-based");
        let _ = writeln!(out, "## {site}\n");
        let Some(rule) = rule else {
            let _ = writeln!(out, "(no rule-based run yet)\n");
            continue;
        };
        let baseline = rule.kpis.reward;
        let k = &rule.kpis;
        let _ = writeln!(
            out,
            "Rule-based: reward {:.1}, HVAC electricity {:.1} kWh, violations {:.2} %, {:.1} PMV·h.\n",
            k.reward,
            k.hvac_electricity_kwh,
            100.0 * k.building.violation_rate,
            k.building.pmv_hours
        );
        let all = series(points, site);
        let _ = writeln!(
            out,
            "| method | data | points | best reward (steps) | last reward | parity point | convergence point |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|---|");
        for s in &all {
            let best =
                s.points.iter().max_by(|a, b| a.kpis.reward.total_cmp(&b.kpis.reward)).expect("a series has points");
            let last = s.points.last().expect("a series has points");
            let _ = writeln!(
                out,
                "| {} | {} | {} | {:.1} ({}) | {:.1} | {} | {} |",
                s.method,
                if s.data.is_empty() { "–" } else { s.data },
                s.points.len(),
                best.kpis.reward,
                best.steps,
                last.kpis.reward,
                steps_text(parity_point(&s.points, baseline)),
                steps_text(convergence_point(&s.points, 0.01))
            );
        }
        let find = |m: &str, d: &str| all.iter().find(|s| s.method == m && s.data == d);
        if let Some(ppo) = find("PPO", "") {
            for data in ["exploration", "rule-based"] {
                if let Some(mb2c) = find("MB-ENN-MPPI", data) {
                    out.push_str(&comparison(ppo, mb2c, data, baseline));
                }
            }
        }
        let _ = writeln!(
            out,
            "\n| method | data | steps | days | reward | Δ reward vs rule-based | HVAC el. kWh | viol. % | PMV·h |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|");
        for s in &all {
            for p in &s.points {
                let k = &p.kpis;
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {:.1} | {:.1} | {:+.1} | {:.1} | {:.2} | {:.1} |",
                    s.method,
                    if s.data.is_empty() { "–" } else { s.data },
                    p.steps,
                    p.steps as f64 / 96.0,
                    k.reward,
                    k.reward - baseline,
                    k.hvac_electricity_kwh,
                    100.0 * k.building.violation_rate,
                    k.building.pmv_hours
                );
            }
        }
        let _ = writeln!(out);
    }
    for (site, sps) in throughput {
        let _ = writeln!(
            out,
            "PPO training throughput ({site}): {sps:.0} environment steps/s (training and evaluations included).\n"
        );
    }
    if !skipped.failed.is_empty() {
        let _ = writeln!(out, "## Failed cases (skipped)\n");
        for f in &skipped.failed {
            let _ = writeln!(out, "- {f}");
        }
    }
    if !skipped.not_run.is_empty() {
        let _ = writeln!(out, "## Not run (`--cached-only`: not in the cache)\n");
        for f in &skipped.not_run {
            let _ = writeln!(out, "- {f}");
        }
    }
    out
}

/// Reward against steps (log scale) for `site`: one line per series, the rule-based reward as a
/// horizontal line.
pub fn plot(points: &[Point], site: &str, month: u32, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let all = series(points, site);
    let rule = points.iter().find(|p| p.site == site && p.method == "rule-based").map(|p| p.kpis.reward);
    let rewards: Vec<f64> = all.iter().flat_map(|s| s.points.iter().map(|p| p.kpis.reward)).chain(rule).collect();
    if rewards.is_empty() {
        return Ok(());
    }
    let (lo, hi) = rewards.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &r| (l.min(r), h.max(r)));
    let margin = ((hi - lo) * 0.08).max(1.0);
    let max_steps =
        all.iter().flat_map(|s| s.points.iter().map(|p| p.steps)).max().unwrap_or(1_000_000).max(10_000) as f64;
    let root = SVGBackend::new(path, (960, 560)).into_drawing_area();
    let draw = |e: &dyn std::fmt::Display| anyhow::anyhow!("plotting {}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| draw(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{site}, month {month:02}: evaluation reward against environment steps of data"),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d((300.0f64..max_steps * 1.5).log_scale(), (lo - margin)..(hi + margin))
        .map_err(|e| draw(&e))?;
    chart
        .configure_mesh()
        .x_desc("environment steps (15 min each; 96 = one day; PPO's untrained policy at the left edge)")
        .y_desc("month reward")
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .draw()
        .map_err(|e| draw(&e))?;
    let colours = [BLUE, RED, MAGENTA, GREEN, CYAN, BLACK];
    for (i, s) in all.iter().enumerate() {
        let colour = colours[i % colours.len()];
        let xy: Vec<(f64, f64)> = s.points.iter().map(|p| ((p.steps as f64).max(300.0), p.kpis.reward)).collect();
        let label = if s.data.is_empty() { s.method.to_string() } else { format!("{} ({} data)", s.method, s.data) };
        chart
            .draw_series(LineSeries::new(xy.clone(), colour.stroke_width(2)))
            .map_err(|e| draw(&e))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart.draw_series(xy.into_iter().map(|p| Circle::new(p, 3, colour.filled()))).map_err(|e| draw(&e))?;
    }
    if let Some(r) = rule {
        let grey = RGBColor(90, 90, 90);
        chart
            .draw_series(LineSeries::new(vec![(300.0, r), (max_steps * 1.5, r)], grey.stroke_width(1)))
            .map_err(|e| draw(&e))?
            .label("rule-based")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| draw(&e))?;
    root.present().map_err(|e| draw(&e)).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mb2c_msgs::EpisodeKpis;

    fn p(steps: u64, reward: f64) -> Point {
        Point {
            site: "s".into(),
            method: "m".into(),
            data: String::new(),
            steps,
            kpis: EpisodeKpis { reward, ..EpisodeKpis::default() },
            wall_s: 0.0,
        }
    }

    #[test]
    fn parity_and_convergence_points_follow_their_definitions() {
        let pts = [p(10, -120.0), p(20, -90.0), p(30, -105.0), p(40, -95.0), p(50, -99.5), p(60, -100.0)];
        let refs: Vec<&Point> = pts.iter().collect();
        // Beats −110 from step 20 on (30 is −105 > −110).
        assert_eq!(parity_point(&refs, -110.0), Some(20));
        // Beats −100 only at 20, 40 and 50, not for good: the last point (−100) does not beat it.
        assert_eq!(parity_point(&refs, -100.0), None);
        // Within 1 % of −100 from step 50 on (−95 is 5 % away).
        assert_eq!(convergence_point(&refs, 0.01), Some(50));
        assert_eq!(convergence_point(&refs, 0.10), Some(20));
        assert_eq!(ratio(Some(40), Some(10)), "4.00×");
        assert_eq!(ratio(None, Some(10)), "–");
    }

    #[test]
    fn ppo_is_compared_with_mb2c_by_parity_and_by_mb2cs_best_reward() {
        let ppo = [p(0, -95.0), p(16, -97.0), p(32, -80.0), p(48, -70.0)];
        let mb2c = [p(7, -99.0), p(14, -75.0), p(30, -78.0)];
        fn series<'a>(method: &'a str, pts: &'a [Point]) -> Series<'a> {
            Series { method, data: "", points: pts.iter().collect() }
        }
        let text = comparison(&series("PPO", &ppo), &series("MB-ENN-MPPI", &mb2c), "exploration", -100.0);
        // Both beat −100 from their first point: PPO's untrained policy does, so parity is void.
        assert!(text.contains("parity 0 (0.0 d) / 7 (0.1 d) = 0.00×"), "{text}");
        assert!(text.contains("untrained policy already beats"), "{text}");
        // MB2C's best is −75 at 14 steps; PPO holds it from 48 on: 48 / 14.
        assert!(text.contains("best reward (-75.0, after 14 (0.1 d)) from 48 (0.5 d) on: 3.43×"), "{text}");
        let text = comparison(&series("PPO", &ppo[1..]), &series("MB-ENN-MPPI", &mb2c), "exploration", -96.0);
        assert!(!text.contains("untrained"), "{text}");
    }
}
