//! The frontier plot of one site-month (SVG, readable in any browser): HVAC electricity against
//! the violation rate and against discomfort, each run a point, each family a line.

use super::Outcome;
use super::pareto::{self, Point};
use plotters::prelude::*;

/// A family's runs on one panel: (x, y) points in the order they are joined.
struct Series {
    name: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
    /// Draw the points only (the rule-based runs off the frontier).
    points_only: bool,
}

const FAMILY_COLORS: [(&str, RGBColor); 4] = [
    ("MB-ENN-MPPI", RGBColor(0xd6, 0x27, 0x28)),
    ("MB-DNN-RS", RGBColor(0xff, 0x7f, 0x0e)),
    ("GT-MPPI", RGBColor(0x2c, 0xa0, 0x2c)),
    ("MB-ENN-RS", RGBColor(0x94, 0x67, 0xbd)),
];
const RULE_BASED: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const GREY: RGBColor = RGBColor(0xa0, 0xa0, 0xa0);

/// The two panels of `outcomes` (one site-month) as an SVG document.
pub fn svg(title: &str, outcomes: &[&Outcome]) -> anyhow::Result<String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (1240, 540)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(plot_error)?;
        let (left, right) = root.split_horizontally(620);
        let violation = |o: &Outcome| 100.0 * o.kpis.building.violation_rate;
        let discomfort = |o: &Outcome| o.kpis.building.pmv_hours;
        panel(&left, &series(outcomes, violation), "violation rate (% of occupied zone-steps, |PMV| > limit)")?;
        panel(&right, &series(outcomes, discomfort), "discomfort (Σ max(0, |PMV| − limit) · h)")?;
        root.present().map_err(plot_error)?;
    }
    Ok(text)
}

fn plot_error<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing the frontier plot: {e:?}")
}

/// The rule-based runs (all, grey), the rule-based frontier (efficient on the violation axis,
/// joined), and each model-based family joined in knob order.
fn series(outcomes: &[&Outcome], x: impl Fn(&Outcome) -> f64) -> Vec<Series> {
    let energy = |o: &Outcome| o.kpis.hvac_electricity_kwh;
    let rule: Vec<&Outcome> = outcomes.iter().copied().filter(|o| o.family == "rule-based").collect();
    let mut out = Vec::new();
    if !rule.is_empty() {
        out.push(Series {
            name: "rule-based runs".into(),
            color: GREY,
            points: rule.iter().map(|o| (x(o), energy(o))).collect(),
            points_only: true,
        });
        let efficient =
            pareto::efficient(&rule.iter().map(|o| Point { violation: x(o), energy: energy(o) }).collect::<Vec<_>>());
        out.push(Series {
            name: "rule-based frontier".into(),
            color: RULE_BASED,
            points: efficient.iter().map(|p| (p.violation, p.energy)).collect(),
            points_only: false,
        });
        if let Some(paper) = rule.iter().find(|o| o.label == super::report::paper_rule_label()) {
            out.push(Series {
                name: "the paper's rule-based".into(),
                color: BLACK,
                points: vec![(x(paper), energy(paper))],
                points_only: true,
            });
        }
    }
    for (family, color) in FAMILY_COLORS {
        let mut runs: Vec<&Outcome> = outcomes.iter().copied().filter(|o| o.family == family).collect();
        if runs.is_empty() {
            continue;
        }
        runs.sort_by(|a, b| a.knob_value().total_cmp(&b.knob_value()));
        // The comfort knob's runs make the family's line; a run at another penalty is a point of
        // its own (a lighter shade), not a step along that line.
        let (extra, line): (Vec<&Outcome>, Vec<&Outcome>) =
            runs.into_iter().partition(|o| matches!(o.knob, Some(super::Knob::Penalty(_))));
        if !line.is_empty() {
            out.push(Series {
                name: family.into(),
                color,
                points: line.iter().map(|o| (x(o), energy(o))).collect(),
                points_only: false,
            });
        }
        let RGBColor(r, g, b) = color;
        let light = RGBColor(r / 2 + 128, g / 2 + 128, b / 2 + 128);
        for o in extra {
            out.push(Series {
                name: format!("{family}, {}", o.label),
                color: light,
                points: vec![(x(o), energy(o))],
                points_only: true,
            });
        }
    }
    out
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    series: &[Series],
    x_label: &str,
) -> anyhow::Result<()> {
    let all: Vec<(f64, f64)> = series.iter().flat_map(|s| s.points.iter().copied()).collect();
    if all.is_empty() {
        return Ok(());
    }
    let span = |values: Vec<f64>| {
        let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        let pad = ((hi - lo) * 0.08).max(hi.abs() * 0.01).max(1e-3);
        ((lo - pad).max(0.0), hi + pad)
    };
    let (x0, x1) = span(all.iter().map(|p| p.0).collect());
    let (y0, y1) = span(all.iter().map(|p| p.1).collect());
    let mut chart = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("HVAC electricity (kWh)")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(plot_error)?;
    for s in series {
        let color = s.color;
        let size = if s.points_only { 3 } else { 5 };
        let drawn =
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, size, color.filled()))).map_err(plot_error)?;
        if s.points_only {
            drawn.label(s.name.clone()).legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))
                .map_err(plot_error)?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(plot_error)?;
    Ok(())
}
