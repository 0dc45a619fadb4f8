//! The shadow evaluation in the run report: a [`mb2c_report::Section`] that plots what
//! [`crate::shadow::shadow`] found over the recorded run it shadowed.
//!
//! For every model shadowed (the model in use and the candidate): its one-step and H-step
//! prediction errors over time, its one-step predicted air temperature of each zone beside the
//! measured one, and, when a planner was shadowed, the setpoints it would have chosen beside the
//! recorded ones; a table of the RMS errors and the action agreement leads.

use crate::shadow::{ShadowReport, StepResult, Track};
use mb2c_msgs::{Observation, Setpoints};
use mb2c_report::{Color, Context, Mark, Plot, ReportError, Section, html, step_line};

/// The shadow's part of the page.
pub struct ShadowSection {
    report: ShadowReport,
}

impl ShadowSection {
    pub fn new(report: ShadowReport) -> Self {
        Self { report }
    }
}

impl Section for ShadowSection {
    fn id(&self) -> &'static str {
        "shadow"
    }
    fn title(&self) -> &'static str {
        "Shadow evaluation: what other models and planners would have predicted and chosen"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let run = ctx.primary();
        body(&self.report, &run.observations, ctx.year(), run.step_s())
    }
}

/// The section's HTML from the shadow and the run's observations (`year`: of the time axis'
/// zero; `step_s`: the control step), or `None` when nothing was shadowed.
pub fn body(
    report: &ShadowReport,
    observations: &[Observation],
    year: i32,
    step_s: u64,
) -> Result<Option<String>, ReportError> {
    if report.tracks.is_empty() {
        return Ok(None);
    }
    let axis = Axis::new(report, year, step_s);
    let mut out = format!(
        "<p>Decision steps {}–{} of run {}; the recorded actions drove the building, each model saw the recorded \
         observations in order. Errors are RMS over zones: the one-step prediction of observation t+1 and the \
         {}-step open-loop prediction of observation t+{} through the applied actions and the real weather, both \
         plotted at the time of the observation predicted.</p>\n",
        report.steps.start,
        report.steps.end.saturating_sub(1),
        html::escape(&report.run_id),
        report.horizon,
        report.horizon
    );
    out.push_str(&summary_table(report));
    out.push_str(&error_plot(&axis, report, Quantity::Temperature)?);
    out.push_str(&error_plot(&axis, report, Quantity::Pmv)?);
    for (zone, name) in report.zones.iter().enumerate() {
        out.push_str(&format!("<h3>{}</h3>\n", html::escape(name)));
        out.push_str(&prediction_plot(&axis, report, observations, zone)?);
        if report.controller.is_some() {
            out.push_str(&action_plot(&axis, report, zone)?);
        }
    }
    Ok(Some(out))
}

/// The shadowed period on the time axis (a day of a month-long run gets its own axis).
struct Axis {
    year: i32,
    step_s: u64,
    range: (f64, f64),
}

impl Axis {
    fn new(report: &ShadowReport, year: i32, step_s: u64) -> Self {
        let step_s = step_s.max(1);
        let times = report.tracks.iter().flat_map(|t| &t.steps).map(|s| s.sim_time_s);
        let (first, last) = times.fold((u64::MAX, 0), |(lo, hi), t| (lo.min(t), hi.max(t)));
        let first = first.min(last);
        let end = last + (report.horizon as u64).max(1) * step_s;
        Self { year, step_s, range: (mb2c_report::days(first), mb2c_report::days(end)) }
    }

    fn x(&self, sim_time_s: u64) -> f64 {
        mb2c_report::days(sim_time_s)
    }

    /// The time of the observation `steps` steps after decision `s`.
    fn after(&self, s: &StepResult, steps: usize) -> f64 {
        self.x(s.sim_time_s + steps as u64 * self.step_s)
    }

    fn plot(&self, id: String, title: String, y_desc: &str) -> Plot {
        Plot::new(id, title, self.year, self.range, y_desc)
    }
}

#[derive(Clone, Copy)]
enum Quantity {
    Temperature,
    Pmv,
}

impl Quantity {
    fn of(self, e: &crate::shadow::Errors) -> f64 {
        match self {
            Quantity::Temperature => e.temperature_c,
            Quantity::Pmv => e.pmv,
        }
    }
}

fn versions(track: &Track) -> String {
    let mut versions: Vec<u64> = track.steps.iter().map(|s| s.model_version).collect();
    versions.dedup();
    versions.iter().map(u64::to_string).collect::<Vec<_>>().join("→")
}

fn summary_table(report: &ShadowReport) -> String {
    let h = report.horizon;
    let mut header: Vec<String> =
        ["model", "file", "versions", "1-step °C", "1-step PMV", "1-step kWh"].iter().map(|s| s.to_string()).collect();
    header.extend([format!("{h}-step °C"), format!("{h}-step PMV"), format!("{h}-step kWh")]);
    if let Some(controller) = &report.controller {
        header.extend([
            format!("{controller}: steps as recorded"),
            "mean |Δheating| K".into(),
            "mean |Δcooling| K".into(),
        ]);
    }
    let rows: Vec<Vec<(String, &'static str)>> = report
        .tracks
        .iter()
        .map(|t| {
            let mut row = vec![
                (t.label.clone(), ""),
                (t.origin.clone(), ""),
                (versions(t), ""),
                (format!("{:.3}", t.one_step.temperature_c), "num"),
                (format!("{:.3}", t.one_step.pmv), "num"),
                (format!("{:.4}", t.one_step.energy_kwh), "num"),
                (format!("{:.3}", t.horizon.temperature_c), "num"),
                (format!("{:.3}", t.horizon.pmv), "num"),
                (format!("{:.4}", t.horizon.energy_kwh), "num"),
            ];
            if let Some(a) = t.actions {
                row.extend([
                    (format!("{} of {}", a.same_steps, a.steps), "num"),
                    (format!("{:.2}", a.mean_abs_heating_k), "num"),
                    (format!("{:.2}", a.mean_abs_cooling_k), "num"),
                ]);
            }
            row
        })
        .collect();
    let mut out = html::table(&header, &rows);
    if let Some(check) = &report.prediction_check {
        out.push_str(&format!(
            "<p>The model in use re-computes {} recorded predictions; largest difference {:.2e}.</p>\n",
            check.compared, check.max_abs_difference
        ));
    }
    out
}

/// Per model: the one-step error (thin) and the H-step error (thick) of `quantity` over time.
fn error_plot(axis: &Axis, report: &ShadowReport, quantity: Quantity) -> Result<String, ReportError> {
    let (id, name, unit) = match quantity {
        Quantity::Temperature => ("shadow-temperature-error", "air temperature", "°C"),
        Quantity::Pmv => ("shadow-pmv-error", "PMV", "PMV"),
    };
    let h = report.horizon;
    let mut plot = axis.plot(id.into(), format!("Prediction error of the {name} (RMS over zones)"), unit);
    let mut notes = Vec::new();
    for (i, track) in report.tracks.iter().enumerate() {
        let color = Color::series(i);
        let one = track.steps.iter().filter_map(|s| Some((axis.after(s, 1), quantity.of(s.one_step.as_ref()?))));
        let far = track.steps.iter().filter_map(|s| Some((axis.after(s, h), quantity.of(s.horizon.as_ref()?))));
        plot = plot.mark(Mark::line(format!("{}, 1-step", track.label), color, 1, one.collect()));
        plot = plot.mark(Mark::line(format!("{}, {h}-step", track.label), color, 2, far.collect()));
        notes.push(format!(
            "{}: 1-step {:.3}, {h}-step {:.3} {unit}",
            track.label,
            quantity.of(&track.one_step),
            quantity.of(&track.horizon)
        ));
    }
    plot.y = Some((0.0, plot.y_range().1.max(1e-3)));
    plot.height = 200;
    plot.note = Some(format!("RMS over the shadowed steps: {}", notes.join("; ")));
    plot.to_html()
}

/// One zone's measured air temperature and each model's one-step prediction of it.
fn prediction_plot(
    axis: &Axis,
    report: &ShadowReport,
    observations: &[Observation],
    zone: usize,
) -> Result<String, ReportError> {
    let (start, end) = (report.steps.start, report.steps.end);
    let measured: Vec<(f64, f64)> = observations
        .iter()
        .filter(|o| (start..=end).contains(&o.stamp.step))
        .filter_map(|o| Some((axis.x(o.stamp.sim_time_s), o.zones.get(zone)?.air_temperature_c)))
        .collect();
    let name = &report.zones[zone];
    let mut plot = axis
        .plot(format!("shadow-zone-{zone}-prediction"), format!("{name}: measured and predicted air temperature"), "°C")
        .mark(Mark::line("measured", Color::TEMPERATURE, 2, measured));
    for (i, track) in report.tracks.iter().enumerate() {
        let predicted = track
            .steps
            .iter()
            .filter_map(|s| Some((axis.after(s, 1), *s.predicted_temperature_c.get(zone)?)))
            .collect();
        plot = plot.mark(Mark::line(format!("{}, 1-step prediction", track.label), Color::series(i), 1, predicted));
    }
    plot.height = 180;
    plot.to_html()
}

/// One zone's recorded heating and cooling setpoints (grey) and those each shadow planner chose.
fn action_plot(axis: &Axis, report: &ShadowReport, zone: usize) -> Result<String, ReportError> {
    let step = axis.step_s;
    let line = |actions: &mut dyn Iterator<Item = (u64, &Setpoints)>, heating: bool| {
        step_line(actions.filter_map(|(t, s)| {
            let value = if heating { s.heating_c.get(zone) } else { s.cooling_c.get(zone) };
            Some((axis.x(t), axis.x(t + step), *value?))
        }))
    };
    let recorded = |heating| line(&mut report.recorded_actions.iter().map(|a| (a.sim_time_s, &a.setpoints)), heating);
    let controller = report.controller.as_deref().unwrap_or("planner");
    let name = &report.zones[zone];
    let mut plot = axis
        .plot(
            format!("shadow-zone-{zone}-actions"),
            format!("{name}: setpoints recorded and chosen by {controller}"),
            "°C",
        )
        .mark(Mark::line("recorded heating", Color::BASELINE, 2, recorded(true)))
        .mark(Mark::line("recorded cooling", Color::BASELINE, 2, recorded(false)));
    for (i, track) in report.tracks.iter().enumerate() {
        let chosen = || track.steps.iter().filter_map(|s| Some((s.sim_time_s, s.action.as_ref()?)));
        let color = Color::series(i);
        plot = plot.mark(Mark::line(format!("{}: heating", track.label), color, 1, line(&mut chosen(), true)));
        plot = plot.mark(Mark::line(format!("{}: cooling", track.label), color, 1, line(&mut chosen(), false)));
    }
    plot.height = 180;
    plot.note =
        Some("Recorded: the setpoints the run's controller chose (the applied ones differ on fallback steps).".into());
    plot.to_html()
}
