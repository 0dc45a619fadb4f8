//! The runs and their KPIs, each beside the baseline.

use super::Section;
use crate::{Context, ReportError, Run, html};
use mb2c_msgs::{EpisodeEventKind, EpisodeKpis};

pub struct Kpis;

/// Which way a KPI improves.
#[derive(Clone, Copy, PartialEq)]
enum Better {
    Lower,
    Higher,
    Neither,
}

type Kpi = (&'static str, fn(&EpisodeKpis) -> f64, usize, Better);

const KPIS: [Kpi; 11] = [
    ("HVAC electricity (kWh)", |k| k.hvac_electricity_kwh, 1, Better::Lower),
    ("heating delivered (kWh)", |k| k.building.heating_kwh, 1, Better::Lower),
    ("cooling delivered (kWh)", |k| k.building.cooling_kwh, 1, Better::Lower),
    ("violation rate, occupied zone-steps (%)", |k| 100.0 * k.building.violation_rate, 2, Better::Lower),
    ("PMV·h beyond the limit", |k| k.building.pmv_hours, 2, Better::Lower),
    ("K·h outside the setpoint band, occupied", |k| k.building.discomfort_degree_hours, 1, Better::Lower),
    ("PMV mean, occupied", |k| k.building.pmv_mean, 3, Better::Neither),
    ("PMV std, occupied", |k| k.building.pmv_std, 3, Better::Neither),
    ("reward (cumulative)", |k| k.reward, 2, Better::Higher),
    ("fallback steps", |k| k.fallback_steps as f64, 0, Better::Lower),
    ("steps", |k| k.steps as f64, 0, Better::Neither),
];

impl Section for Kpis {
    fn id(&self) -> &'static str {
        "kpis"
    }
    fn title(&self) -> &'static str {
        "Runs and KPIs"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let mut out = runs_table(ctx);
        out.push_str(&kpi_table(ctx));
        out.push_str(&zone_table(ctx));
        Ok(Some(out))
    }
}

fn end_text(run: &Run) -> &'static str {
    match run.end {
        Some(EpisodeEventKind::End) => "complete",
        Some(EpisodeEventKind::Aborted) => "aborted",
        _ => "no end marker (KPIs from the recorded steps)",
    }
}

fn runs_table(ctx: &Context) -> String {
    let header =
        ["run", "run id", "controller", "episode", "seed", "|PMV| limit", "revision", "recording"].map(String::from);
    let rows: Vec<Vec<(String, &'static str)>> = ctx
        .runs
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let role = if Some(i) == ctx.baseline { " (baseline)" } else { "" };
            let controller = r.scenario_value("controller.kind").and_then(|v| v.as_str()).unwrap_or("?");
            let file = r.path().file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
            vec![
                (format!("{}{role}", r.label), ""),
                (r.run_id().to_string(), ""),
                (controller.to_string(), ""),
                (end_text(r).to_string(), ""),
                (r.metadata.as_ref().map_or("?".into(), |m| m.seed.to_string()), ""),
                (format!("{}", r.pmv_limit()), ""),
                (r.metadata.as_ref().map_or(String::new(), |m| m.git_revision.clone()), ""),
                (file, ""),
            ]
        })
        .collect();
    html::table(&header, &rows)
}

/// One row per KPI, one column per run; each non-baseline cell with its change from the baseline.
fn kpi_table(ctx: &Context) -> String {
    let mut header = vec!["KPI".to_string()];
    header.extend(ctx.runs.iter().map(|r| r.label.clone()));
    let baseline = ctx.baseline.map(|b| &ctx.runs[b].kpis);
    let rows: Vec<Vec<(String, &'static str)>> = KPIS
        .iter()
        .map(|&(name, value, decimals, better)| {
            let mut row = vec![(name.to_string(), "")];
            for (i, run) in ctx.runs.iter().enumerate() {
                let v = value(&run.kpis);
                let mut cell = format!("{v:.decimals$}");
                let mut class = "";
                if let Some(b) = baseline.filter(|_| Some(i) != ctx.baseline).map(value) {
                    let delta = v - b;
                    if b.abs() > 1e-12 && name != "steps" {
                        cell.push_str(&format!(" ({:+.1} %)", 100.0 * delta / b.abs()));
                    } else if delta != 0.0 {
                        cell.push_str(&format!(" ({delta:+.decimals$})"));
                    }
                    class = match better {
                        Better::Lower if delta < 0.0 => "better",
                        Better::Lower if delta > 0.0 => "worse",
                        Better::Higher if delta > 0.0 => "better",
                        Better::Higher if delta < 0.0 => "worse",
                        _ => "",
                    };
                }
                row.push((cell, class));
            }
            row
        })
        .collect();
    let mut out = String::from("<h3>KPIs</h3>\n");
    if let Some(b) = ctx.baseline() {
        out.push_str(&format!(
            "<p>In brackets: the change from {} (green: better, red: worse).</p>\n",
            html::escape(&b.label)
        ));
    }
    out.push_str(&html::table(&header, &rows));
    out
}

/// Per zone: energy and violations of each run.
fn zone_table(ctx: &Context) -> String {
    let mut header = vec!["zone".to_string()];
    for r in ctx.runs {
        header.push(format!("{}: heat + cool kWh", r.label));
        header.push(format!("{}: violation %", r.label));
    }
    let names = &ctx.primary().building.zones;
    let rows: Vec<Vec<(String, &'static str)>> = names
        .iter()
        .enumerate()
        .map(|(z, info)| {
            let mut row = vec![(info.name.clone(), "")];
            for r in ctx.runs {
                match r.kpis.zones.get(z) {
                    Some(k) => {
                        row.push((format!("{:.1}", k.heating_kwh + k.cooling_kwh), ""));
                        row.push((format!("{:.2}", 100.0 * k.violation_rate), ""));
                    }
                    None => row.extend([("–".to_string(), ""), ("–".to_string(), "")]),
                }
            }
            row
        })
        .collect();
    format!("<h3>Per zone</h3>\n{}", html::table(&header, &rows))
}
