//! Per zone: the air temperature against the applied heating and cooling setpoints with the
//! occupied hours shaded, and the PMV of the occupied steps against the comfort band.

use super::{Section, spans};
use crate::{Color, Context, Mark, ReportError, Run, step_line};
use mb2c_msgs::Observation;

pub struct Zones;

impl Section for Zones {
    fn id(&self) -> &'static str {
        "zones"
    }
    fn title(&self) -> &'static str {
        "Zones: temperature, setpoints, comfort"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let run = ctx.primary();
        let mut out = String::new();
        if let Some(b) = ctx.baseline() {
            out.push_str(&format!(
                "<p>{} in colour, the baseline {} in grey. Observation t holds the temperature and PMV at t and the setpoints \
                 and occupancy of the step before it.</p>\n",
                crate::html::escape(&run.label),
                crate::html::escape(&b.label)
            ));
        }
        for (zone, info) in run.building.zones.iter().enumerate() {
            out.push_str(&format!("<h3>{}</h3>\n", crate::html::escape(&info.name)));
            out.push_str(&temperature_plot(ctx, zone)?);
            out.push_str(&pmv_plot(ctx, zone)?);
        }
        Ok(Some(out))
    }
}

/// Observations after step 0 (each closes a step).
fn closed_steps(run: &Run) -> impl Iterator<Item = &Observation> {
    run.observations.iter().filter(|o| o.stamp.step > 0)
}

fn temperature_plot(ctx: &Context, zone: usize) -> Result<String, ReportError> {
    let run = ctx.primary();
    let name = &run.building.zones[zone].name;
    let step = run.step_s();
    let occupied = spans(step, closed_steps(run).map(|o| (o.stamp.sim_time_s, o.environment.occupied[zone])));
    let setpoint = |f: fn(&Observation) -> &Vec<f64>| {
        step_line(closed_steps(run).map(|o| {
            let t = o.stamp.sim_time_s;
            (ctx.x(t - step.min(t)), ctx.x(t), f(o)[zone])
        }))
    };
    let temperature = |r: &Run| -> Vec<(f64, f64)> {
        r.observations
            .iter()
            .map(|o| (ctx.x(o.stamp.sim_time_s), o.zones.get(zone).map_or(f64::NAN, |z| z.air_temperature_c)))
            .collect()
    };
    let mut plot = ctx
        .plot(format!("zone-{zone}-temperature"), format!("{name}: air temperature and setpoints"), "°C")
        .mark(Mark::Spans { label: Some("occupied".into()), color: Color::OCCUPIED, opacity: 0.22, spans: occupied })
        .mark(Mark::line("heating setpoint", Color::HEATING, 1, setpoint(|o| &o.applied.heating_c)))
        .mark(Mark::line("cooling setpoint", Color::COOLING, 1, setpoint(|o| &o.applied.cooling_c)));
    if let Some(b) = ctx.baseline() {
        plot = plot.mark(Mark::line(format!("air, {}", b.label), Color::BASELINE, 1, temperature(b)));
    }
    plot = plot.mark(Mark::line(format!("air, {}", run.label), Color::TEMPERATURE, 1, temperature(run)));
    plot.height = 230;
    let k = run.kpis.zones.get(zone);
    plot.note = k.map(|k| {
        format!(
            "{}: mean occupied air temperature {:.2} °C, {:.1} K·h outside the setpoint band while occupied",
            run.label, k.mean_occupied_temperature_c, k.discomfort_degree_hours
        )
    });
    plot.to_html()
}

/// The PMV of the occupied steps, one line piece per occupied stretch.
fn occupied_pmv(ctx: &Context, run: &Run, zone: usize) -> Vec<Vec<(f64, f64)>> {
    let mut segments: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for o in closed_steps(run) {
        let occupied = o.environment.occupied.get(zone).copied().unwrap_or(false);
        match (occupied, o.zones.get(zone)) {
            (true, Some(z)) => {
                if !open {
                    segments.push(Vec::new());
                    open = true;
                }
                if let Some(s) = segments.last_mut() {
                    s.push((ctx.x(o.stamp.sim_time_s), z.pmv))
                }
            }
            _ => open = false,
        }
    }
    segments
}

fn pmv_plot(ctx: &Context, zone: usize) -> Result<String, ReportError> {
    let run = ctx.primary();
    let name = &run.building.zones[zone].name;
    let limit = run.pmv_limit();
    let mut plot = ctx
        .plot(format!("zone-{zone}-pmv"), format!("{name}: PMV while occupied"), "PMV")
        .mark(Mark::Band {
            label: Some(format!("|PMV| ≤ {limit}")),
            color: Color::COMFORT,
            opacity: 0.13,
            y: (-limit, limit),
        })
        .mark(Mark::Level { label: None, color: Color::COMFORT, y: 0.0 });
    let mut note = Vec::new();
    let runs: Vec<&Run> = ctx.baseline().into_iter().chain(std::iter::once(run)).collect();
    for r in runs {
        let color = if std::ptr::eq(r, run) { Color::series(ctx.primary) } else { Color::BASELINE };
        plot = plot.mark(Mark::Line {
            label: Some(r.label.clone()),
            color,
            width: 1,
            segments: occupied_pmv(ctx, r, zone),
        });
        if let Some(k) = r.kpis.zones.get(zone) {
            note.push(format!(
                "{}: {:.2} % of occupied steps beyond ±{limit}, PMV mean {:.2} ± {:.2}, {:.2} PMV·h",
                r.label,
                100.0 * k.violation_rate,
                k.pmv_mean,
                k.pmv_std,
                k.pmv_hours
            ));
        }
    }
    plot.height = 170;
    plot.note = Some(note.join("; "));
    plot.to_html()
}
