//! What the planner did: decision latency against the action deadline, the effective sample
//! size of its importance weights, the ensemble's disagreement along its plans when it penalised
//! it, and the steps where the simulator fell back to the rule-based policy.

use super::{Section, quantile, spans};
use crate::{Color, Context, Mark, ReportError, Run, html, step_line};

pub struct Planner;

impl Section for Planner {
    fn id(&self) -> &'static str {
        "planner"
    }
    fn title(&self) -> &'static str {
        "Planner: decision latency and effective sample size"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let mut out = String::new();
        // The baseline's rule-based decisions take microseconds: only the compared runs are shown.
        for (i, run) in ctx.runs.iter().enumerate().filter(|&(i, r)| Some(i) != ctx.baseline && !r.plans.is_empty()) {
            out.push_str(&format!("<h3>{}</h3>\n", html::escape(&run.label)));
            out.push_str(&latency_plot(ctx, i, run)?);
            if run.plans.iter().any(|p| p.effective_sample_size > 0.0) {
                out.push_str(&ess_plot(ctx, i, run)?);
            }
            if run.plans.iter().any(|p| p.disagreement.is_some()) {
                out.push_str(&disagreement_plot(ctx, i, run)?);
            }
        }
        Ok((!out.is_empty()).then_some(out))
    }
}

fn latency_plot(ctx: &Context, i: usize, run: &Run) -> Result<String, ReportError> {
    let series = |f: fn(&mb2c_msgs::Latency) -> f64| -> Vec<(f64, f64)> {
        run.plans.iter().map(|p| (ctx.x(p.stamp.sim_time_s), f(&p.latency))).collect()
    };
    let total: Vec<f64> = run.plans.iter().map(|p| p.latency.total_ms).collect();
    let mut plot = ctx
        .plot(format!("planner-latency-{i}"), format!("{}: decision latency", run.label), "ms")
        .mark(Mark::line("model inference", Color(150, 150, 150), 1, series(|l| l.inference_ms)))
        .mark(Mark::line("total", Color::series(i), 1, series(|l| l.total_ms)));
    if let Some(deadline) = run.action_deadline_ms() {
        plot = plot.mark(Mark::Level {
            label: Some(format!("action deadline {deadline:.0} ms")),
            color: Color::ALERT,
            y: deadline,
        });
    }
    plot.height = 190;
    plot.note = Some(format!(
        "{} decisions: total p50 {:.1} ms, p95 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        total.len(),
        quantile(&total, 0.5),
        quantile(&total, 0.95),
        quantile(&total, 0.99),
        quantile(&total, 1.0)
    ));
    plot.to_html()
}

fn ess_plot(ctx: &Context, i: usize, run: &Run) -> Result<String, ReportError> {
    let ess: Vec<f64> = run.plans.iter().map(|p| p.effective_sample_size).collect();
    let points = run.plans.iter().map(|p| (ctx.x(p.stamp.sim_time_s), p.effective_sample_size)).collect();
    let samples = run.plans.first().map_or(0, |p| p.samples);
    let mut plot = ctx
        .plot(format!("planner-ess-{i}"), format!("{}: effective sample size", run.label), "ESS")
        .mark(Mark::line("effective sample size", Color::series(i), 1, points));
    plot.height = 160;
    plot.note = Some(format!(
        "of K = {samples} samples: median {:.1}, 5th percentile {:.1}, 95th {:.1}",
        quantile(&ess, 0.5),
        quantile(&ess, 0.05),
        quantile(&ess, 0.95)
    ));
    plot.to_html()
}

/// The members' spread along the plans (`mb2c_msgs::PlanDisagreement`), of runs that penalised it.
fn disagreement_plot(ctx: &Context, i: usize, run: &Run) -> Result<String, ReportError> {
    let plans = || run.plans.iter().filter_map(|p| p.disagreement.map(|d| (p.stamp.sim_time_s, d)));
    let sums: Vec<f64> = plans().map(|(_, d)| d.horizon_sum).collect();
    let points = plans().map(|(t, d)| (ctx.x(t), d.horizon_sum)).collect();
    let mut plot = ctx
        .plot(
            format!("planner-disagreement-{i}"),
            format!("{}: ensemble disagreement along the plan", run.label),
            "Δ-std",
        )
        .mark(Mark::line("Σ over the horizon", Color::series(i), 1, points));
    plot.height = 160;
    plot.note = Some(format!(
        "members' spread in Δ standard deviations, summed over the horizon (what the penalty multiplies): median {:.3}, 95th percentile {:.3}",
        quantile(&sums, 0.5),
        quantile(&sums, 0.95)
    ));
    plot.to_html()
}

/// Cumulative fallback steps of every run, the primary run's fallback steps shaded.
pub struct Fallback;

impl Section for Fallback {
    fn id(&self) -> &'static str {
        "fallback"
    }
    fn title(&self) -> &'static str {
        "Fallback steps"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let mut plot =
            ctx.plot("fallback", "Steps on which no action arrived in time (rule-based fallback applied)", "steps");
        let primary = ctx.primary();
        let marked = spans(primary.step_s(), primary.observations.iter().map(|o| (o.stamp.sim_time_s, o.fallback)));
        if !marked.is_empty() {
            plot = plot.mark(Mark::Spans {
                label: Some(format!("fallback, {}", primary.label)),
                color: Color::ALERT,
                opacity: 0.5,
                spans: marked,
            });
        }
        let mut counts = Vec::new();
        for (i, run) in ctx.runs.iter().enumerate() {
            let mut count = 0.0;
            let step = run.step_s();
            let cumulative = step_line(run.observations.iter().map(|o| {
                count += f64::from(u8::from(o.fallback));
                let t = o.stamp.sim_time_s;
                (ctx.x(t), ctx.x(t + step), count)
            }));
            plot = plot.mark(Mark::line(format!("cumulative, {}", run.label), ctx.color(i), 2, cumulative));
            counts.push(format!("{} {}", run.label, run.kpis.fallback_steps));
        }
        plot.y = Some((0.0, plot.y_range().1.max(1.0)));
        plot.height = 150;
        plot.note = Some(format!("fallback steps: {}", counts.join(", ")));
        Ok(Some(plot.to_html()?))
    }
}
