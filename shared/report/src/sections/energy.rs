//! Daily heating, cooling (thermal, delivered to the zones) and HVAC electricity, every run side
//! by side.

use super::Section;
use crate::{Context, Mark, ReportError};
use mb2c_msgs::EpisodeKpis;

pub struct Energy;

/// A plotted quantity: its id, its title and how to read it from an episode's KPIs.
type Quantity = (&'static str, &'static str, fn(&EpisodeKpis) -> f64);
impl Section for Energy {
    fn id(&self) -> &'static str {
        "energy"
    }
    fn title(&self) -> &'static str {
        "Energy per day"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let quantities: [Quantity; 3] = [
            ("heating", "Heating delivered to the zones", |k| k.building.heating_kwh),
            ("cooling", "Cooling delivered to the zones", |k| k.building.cooling_kwh),
            ("electricity", "HVAC electricity (fans, compressor, reheat)", |k| k.hvac_electricity_kwh),
        ];
        let mut out = String::new();
        for (id, title, value) in quantities {
            out.push_str(&daily_bars(ctx, id, title, value)?);
        }
        Ok(Some(out))
    }
}

/// One bar per run and day, the runs of a day side by side within 80 % of it.
fn daily_bars(ctx: &Context, id: &str, title: &str, value: fn(&EpisodeKpis) -> f64) -> Result<String, ReportError> {
    let n = ctx.runs.len() as f64;
    let width = 0.8 / n;
    let mut plot = ctx.plot(format!("energy-{id}"), format!("{title}, per day"), "kWh/day");
    let mut totals = Vec::new();
    for (i, run) in ctx.runs.iter().enumerate() {
        let offset = 0.1 + i as f64 * width;
        let bars = run
            .days
            .iter()
            .map(|d| {
                let x = d.day_index as f64 + offset;
                (x, x + width, value(&d.kpis))
            })
            .collect();
        plot = plot.mark(Mark::Bars { label: Some(run.label.clone()), color: ctx.color(i), bars });
        totals.push(format!("{} {:.1} kWh", run.label, value(&run.kpis)));
    }
    plot.height = 200;
    plot.note = Some(format!("Whole run: {}", totals.join(", ")));
    plot.to_html()
}
