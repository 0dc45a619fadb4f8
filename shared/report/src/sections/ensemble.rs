//! The ensemble: each member's weight and the model version in use over time, and the in-situ
//! trainer's verdicts, for every run that served a learned model.

use super::Section;
use crate::{Color, Context, Mark, ReportError, Run, html, step_line};

pub struct Ensemble;

impl Section for Ensemble {
    fn id(&self) -> &'static str {
        "ensemble"
    }
    fn title(&self) -> &'static str {
        "Ensemble: weights and model versions"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let mut out = String::new();
        for (i, run) in ctx.runs.iter().enumerate().filter(|(_, r)| !r.weights.is_empty()) {
            out.push_str(&format!("<h3>{}</h3>\n", html::escape(&run.label)));
            out.push_str(&weights_plot(ctx, i, run)?);
            out.push_str(&version_plot(ctx, i, run)?);
            out.push_str(&verdicts_table(ctx, run));
        }
        Ok((!out.is_empty()).then_some(out))
    }
}

/// Each member's weight averaged over each simulated day: the weights move every step (they
/// follow the last few steps' errors), so the step-by-step lines would be a blur over a month.
fn weights_plot(ctx: &Context, i: usize, run: &Run) -> Result<String, ReportError> {
    let members = run.weights.iter().map(|w| w.weights.len()).max().unwrap_or(0);
    let mut days: Vec<(u64, Vec<f64>, usize)> = Vec::new();
    for w in &run.weights {
        let day = w.stamp.sim_time_s / 86_400;
        if days.last().is_none_or(|d| d.0 != day) {
            days.push((day, vec![0.0; members], 0));
        }
        let current = days.last_mut().expect("pushed above");
        for (sum, &v) in current.1.iter_mut().zip(&w.weights) {
            *sum += v;
        }
        current.2 += 1;
    }
    let mut plot =
        ctx.plot(format!("ensemble-weights-{i}"), format!("{}: ensemble weights, daily mean", run.label), "weight");
    for m in 0..members {
        let line = step_line(days.iter().map(|(day, sums, n)| (*day as f64, *day as f64 + 1.0, sums[m] / *n as f64)));
        plot = plot.mark(Mark::line(format!("member {m}"), Color::series(m), 2, line));
    }
    let top = plot.y_range().1;
    plot.y = Some((0.0, top.clamp(0.05, 1.0)));
    plot.height = 190;
    plot.note = Some(format!("{} weight updates of {members} members, averaged per day", run.weights.len()));
    plot.to_html()
}

fn version_plot(ctx: &Context, i: usize, run: &Run) -> Result<String, ReportError> {
    let step = run.step_s();
    let versions = step_line(run.weights.iter().map(|w| {
        let t = w.stamp.sim_time_s;
        (ctx.x(t), ctx.x(t + step), w.model_version as f64)
    }));
    let rejected: Vec<(f64, f64)> = run
        .verdicts
        .iter()
        .filter(|v| v.rejected.is_some())
        .map(|v| (ctx.x(v.sim_time_s), ctx.x(v.sim_time_s) + 0.02))
        .collect();
    let newest = run.weights.iter().map(|w| w.model_version).max().unwrap_or(0) as f64;
    let mut plot = ctx
        .plot(format!("ensemble-version-{i}"), format!("{}: model version in use", run.label), "version")
        .mark(Mark::line("model version", Color::TEMPERATURE, 2, versions));
    if !rejected.is_empty() {
        plot = plot.mark(Mark::Spans {
            label: Some("retraining rejected".into()),
            color: Color::ALERT,
            opacity: 0.7,
            spans: rejected,
        });
    }
    plot.y = Some((0.0, newest + 1.0));
    plot.height = 130;
    plot.to_html()
}

fn verdicts_table(ctx: &Context, run: &Run) -> String {
    if run.verdicts.is_empty() {
        return "<p class=\"note\">No retraining during this run.</p>\n".into();
    }
    let header = ["retraining", "data up to", "applied from step", "version", "verdict", "metrics"].map(String::from);
    let rows: Vec<Vec<(String, &'static str)>> = run
        .verdicts
        .iter()
        .map(|v| {
            let (y, m, d) = crate::civil_date(ctx.year(), (v.sim_time_s / 86_400) as i64);
            let minute = v.sim_time_s % 86_400 / 60;
            // The headline metrics only: per-member and per-variable ones would fill the page.
            let headline = |k: &str| !k.contains('/') || (k.starts_with("holdout/") && k.matches('/').count() == 1);
            let metrics = v
                .metrics
                .iter()
                .filter(|(k, _)| headline(k))
                .map(|(k, x)| format!("{k} {x:.4}"))
                .collect::<Vec<_>>()
                .join(", ");
            let verdict = match &v.rejected {
                Some(why) => (format!("rejected: {why}"), "worse"),
                None => ("new model".to_string(), "better"),
            };
            vec![
                (v.retraining.to_string(), ""),
                (format!("{y:04}-{m:02}-{d:02} {:02}:{:02}", minute / 60, minute % 60), ""),
                (v.apply_step.to_string(), ""),
                (v.version.to_string(), ""),
                verdict,
                (metrics, ""),
            ]
        })
        .collect();
    html::table(&header, &rows)
}
