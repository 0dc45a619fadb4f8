//! One plot: a declarative description (time axis, marks) drawn with plotters' SVG backend into
//! an HTML `<figure>`. Sections build [`Plot`]s; only this module talks to plotters.

use crate::{ReportError, html};
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::prelude::*;
use plotters::style::Color as _;
use std::fmt::Write as _;

/// Width of every plot (px); the page scales them down on narrow screens.
pub const WIDTH: u32 = 1160;
const LEFT_AXIS_PX: u32 = 64;
const RIGHT_MARGIN_PX: u32 = 44;

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Color(pub u8, pub u8, pub u8);

impl Color {
    pub const HEATING: Color = Color(214, 39, 40);
    pub const COOLING: Color = Color(31, 119, 180);
    pub const TEMPERATURE: Color = Color(20, 20, 20);
    pub const BASELINE: Color = Color(140, 140, 140);
    pub const OCCUPIED: Color = Color(255, 187, 60);
    pub const COMFORT: Color = Color(44, 160, 44);
    pub const ALERT: Color = Color(200, 0, 90);
    /// Distinct colours for runs and ensemble members (Tableau 10, without grey).
    pub const SERIES: [Color; 9] = [
        Color(31, 119, 180),
        Color(255, 127, 14),
        Color(44, 160, 44),
        Color(214, 39, 40),
        Color(148, 103, 189),
        Color(140, 86, 75),
        Color(227, 119, 194),
        Color(188, 189, 34),
        Color(23, 190, 207),
    ];

    pub fn series(i: usize) -> Color {
        Self::SERIES[i % Self::SERIES.len()]
    }

    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }

    fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// Something drawn in a plot. x is in days since 1 January 00:00 of the plot's year.
#[derive(Debug, Clone)]
pub enum Mark {
    /// A polyline per segment (a gap between segments is left open).
    Line { label: Option<String>, color: Color, width: u32, segments: Vec<Vec<(f64, f64)>> },
    /// Shaded x-intervals over the whole height.
    Spans { label: Option<String>, color: Color, opacity: f64, spans: Vec<(f64, f64)> },
    /// A shaded horizontal band.
    Band { label: Option<String>, color: Color, opacity: f64, y: (f64, f64) },
    /// Bars from 0: (x from, x to, height).
    Bars { label: Option<String>, color: Color, bars: Vec<(f64, f64, f64)> },
    /// A dashed horizontal line.
    Level { label: Option<String>, color: Color, y: f64 },
}

impl Mark {
    /// One unbroken line.
    pub fn line(label: impl Into<String>, color: Color, width: u32, points: Vec<(f64, f64)>) -> Self {
        Mark::Line { label: Some(label.into()), color, width, segments: vec![points] }
    }

    fn label(&self) -> Option<(&str, Color)> {
        match self {
            Mark::Line { label, color, .. }
            | Mark::Spans { label, color, .. }
            | Mark::Band { label, color, .. }
            | Mark::Bars { label, color, .. }
            | Mark::Level { label, color, .. } => label.as_deref().map(|l| (l, *color)),
        }
    }

    /// Data points this mark draws (what the browser test expects to find as SVG elements).
    fn is_data(&self) -> bool {
        match self {
            Mark::Line { segments, .. } => segments.iter().any(|s| s.len() >= 2),
            Mark::Bars { bars, .. } => !bars.is_empty(),
            _ => false,
        }
    }

    fn y_extent(&self, extent: &mut (f64, f64)) {
        let mut add = |y: f64| {
            if y.is_finite() {
                *extent = (extent.0.min(y), extent.1.max(y));
            }
        };
        match self {
            Mark::Line { segments, .. } => segments.iter().flatten().for_each(|p| add(p.1)),
            Mark::Bars { bars, .. } => {
                add(0.0);
                bars.iter().for_each(|b| add(b.2));
            }
            Mark::Band { y, .. } => {
                add(y.0);
                add(y.1);
            }
            Mark::Level { y, .. } => add(*y),
            Mark::Spans { .. } => {}
        }
    }
}

/// A plot over simulated time.
#[derive(Debug, Clone)]
pub struct Plot {
    /// Unique in the report (the figure's id).
    pub id: String,
    pub title: String,
    /// Calendar year of x = 0.
    pub year: i32,
    /// x range, days since 1 January of `year`.
    pub x: (f64, f64),
    /// y range; from the marks (with a margin) if `None`.
    pub y: Option<(f64, f64)>,
    pub y_desc: String,
    pub height: u32,
    pub marks: Vec<Mark>,
    /// A line of text under the plot (statistics, what is not shown).
    pub note: Option<String>,
    /// x is a time of day (0 … 1 day): the axis shows hours, no dates.
    pub time_of_day: bool,
}

impl Plot {
    pub fn new(
        id: impl Into<String>,
        title: impl Into<String>,
        year: i32,
        x: (f64, f64),
        y_desc: impl Into<String>,
    ) -> Self {
        Self {
            id: id.into(),
            title: title.into(),
            year,
            x,
            y: None,
            y_desc: y_desc.into(),
            height: 240,
            marks: Vec::new(),
            note: None,
            time_of_day: false,
        }
    }

    /// A plot over the hours of one day (x from 0 to 1 day, labelled every three hours).
    pub fn over_the_day(id: impl Into<String>, title: impl Into<String>, y_desc: impl Into<String>) -> Self {
        Self { time_of_day: true, ..Self::new(id, title, 2001, (0.0, 1.0), y_desc) }
    }

    pub fn mark(mut self, mark: Mark) -> Self {
        self.marks.push(mark);
        self
    }

    /// The y range drawn: the given one, or the marks' extent with 5 % margins.
    pub fn y_range(&self) -> (f64, f64) {
        if let Some(y) = self.y {
            return y;
        }
        let mut extent = (f64::INFINITY, f64::NEG_INFINITY);
        self.marks.iter().for_each(|m| m.y_extent(&mut extent));
        if !extent.0.is_finite() {
            return (0.0, 1.0);
        }
        let span = (extent.1 - extent.0).max(1e-9);
        let pad = 0.05 * span;
        let lo = if extent.0 == 0.0 { 0.0 } else { extent.0 - pad };
        let hi = if span < 1e-6 { extent.1 + 1.0 } else { extent.1 + pad };
        (lo, hi)
    }

    /// The `<figure>`: title and legend in HTML, the plot as inline SVG.
    pub fn to_html(&self) -> Result<String, ReportError> {
        let mut svg = String::new();
        self.draw(&mut svg).map_err(|e| ReportError::Plot { plot: self.id.clone(), reason: e.to_string() })?;
        let data_marks = self.marks.iter().filter(|m| m.is_data()).count();
        let mut out = String::new();
        let _ = write!(
            out,
            "<figure class=\"plot\" id=\"{}\" data-marks=\"{data_marks}\"><figcaption><b>{}</b>",
            html::escape(&self.id),
            html::escape(&self.title)
        );
        for (label, color) in self.marks.iter().filter_map(Mark::label) {
            let _ = write!(out, " <span class=\"key\" style=\"--c:{}\">{}</span>", color.hex(), html::escape(label));
        }
        out.push_str("</figcaption>\n");
        out.push_str(&svg);
        if let Some(note) = &self.note {
            let _ = write!(out, "\n<p class=\"note\">{}</p>", html::escape(note));
        }
        out.push_str("</figure>\n");
        Ok(out)
    }

    fn draw(&self, svg: &mut String) -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::with_string(svg, (WIDTH, self.height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (x0, x1) = (self.x.0, self.x.1.max(self.x.0 + 1e-6));
        let (y0, y1) = self.y_range();
        let (keys, step) =
            if self.time_of_day { ((0..=8).map(|k| f64::from(k) / 8.0).collect(), 0.125) } else { time_keys(x0, x1) };
        let mut chart = ChartBuilder::on(&root)
            .margin_top(6)
            .margin_right(RIGHT_MARGIN_PX)
            .x_label_area_size(26)
            .y_label_area_size(LEFT_AXIS_PX)
            .build_cartesian_2d(TimeAxis { range: (x0, x1), keys }, y0..y1)?;
        let year = self.year;
        chart
            .configure_mesh()
            .x_label_formatter(&|x| if self.time_of_day { clock_label(*x) } else { date_label(year, *x, step) })
            .y_label_formatter(&|y| number_label(*y, y1 - y0))
            .y_labels(6)
            .y_desc(self.y_desc.as_str())
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 13))
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(TRANSPARENT)
            .draw()?;
        // Pixels per day: lines are thinned to what the plot can show.
        let px = f64::from(WIDTH - LEFT_AXIS_PX - RIGHT_MARGIN_PX);
        let bucket = (x1 - x0) / px;
        for mark in &self.marks {
            match mark {
                Mark::Spans { color, opacity, spans, .. } => {
                    let style = color.rgb().mix(*opacity).filled();
                    chart.draw_series(spans.iter().map(|&(a, b)| Rectangle::new([(a, y0), (b, y1)], style)))?;
                }
                Mark::Band { color, opacity, y, .. } => {
                    let style = color.rgb().mix(*opacity).filled();
                    chart.draw_series(std::iter::once(Rectangle::new([(x0, y.0), (x1, y.1)], style)))?;
                }
                Mark::Bars { color, bars, .. } => {
                    let style = color.rgb().filled();
                    chart.draw_series(bars.iter().map(|&(a, b, h)| Rectangle::new([(a, 0.0), (b, h)], style)))?;
                }
                Mark::Level { color, y, .. } => {
                    let style = color.rgb().stroke_width(1);
                    chart.draw_series(DashedLineSeries::new([(x0, *y), (x1, *y)], 6, 4, style))?;
                }
                Mark::Line { color, width, segments, .. } => {
                    let style = color.rgb().stroke_width(*width);
                    for segment in segments.iter().filter(|s| s.len() >= 2) {
                        chart.draw_series(std::iter::once(PathElement::new(thin(segment, bucket), style)))?;
                    }
                }
            }
        }
        root.present()?;
        Ok(())
    }
}

/// A time axis (days) whose ticks are at given days (midnights, or every 6 h): plotters' own
/// f64 axis puts them at round numbers, and its key-point wrapper has no value formatter.
struct TimeAxis {
    range: (f64, f64),
    keys: Vec<f64>,
}

impl Ranged for TimeAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = self.range;
        let t = (value - a) / (b - a);
        limit.0 + (f64::from(limit.1 - limit.0) * t).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        let every = self.keys.len().div_ceil(hint.max_num_points().max(1)).max(1);
        self.keys.iter().copied().step_by(every).collect()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.range.0..self.range.1
    }
}

impl ValueFormatter<f64> for TimeAxis {
    fn format(value: &f64) -> String {
        format!("{value}")
    }
}

/// Keeps, per x bucket of `width`, the first, lowest, highest and last point (in order): the
/// line looks the same at the plot's resolution with at most four points per pixel column.
pub fn thin(points: &[(f64, f64)], width: f64) -> Vec<(f64, f64)> {
    if points.len() <= 4 || width.is_nan() || width <= 0.0 {
        return points.to_vec();
    }
    let mut out =
        Vec::with_capacity(points.len().min(4 * (1 + ((points[points.len() - 1].0 - points[0].0) / width) as usize)));
    let mut start = 0;
    while start < points.len() {
        let column = (points[start].0 / width).floor();
        let mut end = start + 1;
        while end < points.len() && (points[end].0 / width).floor() == column {
            end += 1;
        }
        let bucket = &points[start..end];
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in bucket.iter().enumerate() {
            if p.1 < bucket[lo].1 {
                lo = i;
            }
            if p.1 > bucket[hi].1 {
                hi = i;
            }
        }
        let mut keep = [0, lo.min(hi), lo.max(hi), bucket.len() - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for i in keep {
            if i != last {
                out.push(bucket[i]);
                last = i;
            }
        }
        start = end;
    }
    out
}

/// A step line from (from, to, value) intervals: consecutive equal values merge, so a setpoint
/// that changes twice a day is six points a day rather than one per control step.
pub fn step_line(intervals: impl IntoIterator<Item = (f64, f64, f64)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut current: Option<(f64, f64, f64)> = None;
    let flush = |out: &mut Vec<(f64, f64)>, (a, b, v): (f64, f64, f64)| {
        out.push((a, v));
        out.push((b, v));
    };
    for (a, b, v) in intervals {
        current = match current {
            Some((ca, cb, cv)) if cv == v && (a - cb).abs() < 1e-9 => Some((ca, b, cv)),
            Some(c) => {
                flush(&mut out, c);
                Some((a, b, v))
            }
            None => Some((a, b, v)),
        };
    }
    if let Some(c) = current {
        flush(&mut out, c);
    }
    out
}

/// Tick positions for a time axis (days) and their spacing: 6 h for a few days, then 1, 2 or
/// 7 days, then about monthly.
fn time_keys(x0: f64, x1: f64) -> (Vec<f64>, f64) {
    let span = x1 - x0;
    let step = match span {
        s if s <= 3.0 => 0.25,
        s if s <= 12.0 => 1.0,
        s if s <= 45.0 => 2.0,
        s if s <= 120.0 => 7.0,
        _ => 30.0,
    };
    let mut keys = Vec::new();
    let mut k = (x0 / step).ceil() * step;
    while k <= x1 + 1e-9 {
        keys.push(k);
        k += step;
    }
    (keys, step)
}

const MONTHS: [&str; 12] = ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"];

fn is_leap(year: i32) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

/// Calendar (year, month 1–12, day 1–31) of `day` days after 1 January of `year` (may be negative).
pub fn civil_date(mut year: i32, mut day: i64) -> (i32, u32, u32) {
    let days_in = |y: i32| if is_leap(y) { 366 } else { 365 };
    while day < 0 {
        year -= 1;
        day += days_in(year);
    }
    while day >= days_in(year) {
        day -= days_in(year);
        year += 1;
    }
    let lengths = [31, if is_leap(year) { 29 } else { 28 }, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let mut month = 0;
    while day >= lengths[month] {
        day -= lengths[month];
        month += 1;
    }
    (year, month as u32 + 1, day as u32 + 1)
}

/// "Jan 10" (whole days) or "Jan 10 06:00" (sub-day ticks).
pub fn date_label(year: i32, x: f64, step: f64) -> String {
    let minutes = (x * 1440.0).round() as i64;
    let (day, minute) = (minutes.div_euclid(1440), minutes.rem_euclid(1440));
    let (_, month, dom) = civil_date(year, day);
    let date = format!("{} {dom}", MONTHS[month as usize - 1]);
    if step < 1.0 { format!("{date} {:02}:{:02}", minute / 60, minute % 60) } else { date }
}

/// `HH:MM` of a time of day given in days.
fn clock_label(x: f64) -> String {
    let minutes = (x * 1440.0).round() as i64;
    format!("{:02}:{:02}", minutes / 60, minutes % 60)
}

fn number_label(y: f64, span: f64) -> String {
    let decimals = match span.abs() {
        s if s >= 20.0 => 0,
        s if s >= 2.0 => 1,
        s if s >= 0.2 => 2,
        _ => 3,
    };
    format!("{y:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates_cross_months_years_and_leap_days() {
        assert_eq!(civil_date(1991, 0), (1991, 1, 1));
        assert_eq!(civil_date(1991, 31), (1991, 2, 1));
        assert_eq!(civil_date(1992, 59), (1992, 2, 29));
        assert_eq!(civil_date(1991, 365), (1992, 1, 1));
        assert_eq!(civil_date(1991, -1), (1990, 12, 31));
        assert_eq!(civil_date(1991, -60), (1990, 11, 2));
        assert_eq!(date_label(1991, 9.25, 0.25), "Jan 10 06:00");
        assert_eq!(date_label(1991, 9.0, 1.0), "Jan 10");
    }

    #[test]
    fn thinning_keeps_each_columns_extremes_in_order() {
        let points: Vec<(f64, f64)> = (0..1000).map(|i| (i as f64 / 100.0, ((i * 37) % 101) as f64)).collect();
        let thin = thin(&points, 1.0);
        assert!(thin.len() <= 4 * 10, "{}", thin.len());
        assert!(thin.windows(2).all(|w| w[0].0 <= w[1].0), "x order kept");
        for column in 0..10 {
            let col: Vec<_> = points.iter().filter(|p| p.0.floor() as usize == column).collect();
            let kept: Vec<_> = thin.iter().filter(|p| p.0.floor() as usize == column).collect();
            let max = col.iter().map(|p| p.1).fold(f64::MIN, f64::max);
            let min = col.iter().map(|p| p.1).fold(f64::MAX, f64::min);
            assert!(kept.iter().any(|p| p.1 == max) && kept.iter().any(|p| p.1 == min));
            assert_eq!(kept.first().unwrap().0, col.first().unwrap().0);
            assert_eq!(kept.last().unwrap().0, col.last().unwrap().0);
        }
        assert_eq!(super::thin(&points[..3], 1.0), points[..3].to_vec());
    }

    #[test]
    fn step_lines_merge_equal_neighbours() {
        let line = step_line([(0.0, 1.0, 21.0), (1.0, 2.0, 21.0), (2.0, 3.0, 18.0), (3.0, 4.0, 21.0)]);
        assert_eq!(line, [(0.0, 21.0), (2.0, 21.0), (2.0, 18.0), (3.0, 18.0), (3.0, 21.0), (4.0, 21.0)]);
        assert!(step_line([]).is_empty());
    }

    #[test]
    fn a_plot_renders_its_marks_as_svg() {
        let plot = Plot::new("t", "Test", 1991, (0.0, 2.0), "°C")
            .mark(Mark::Spans {
                label: Some("occupied".into()),
                color: Color::OCCUPIED,
                opacity: 0.3,
                spans: vec![(0.3, 0.7)],
            })
            .mark(Mark::line("air", Color::TEMPERATURE, 2, vec![(0.0, 20.0), (1.0, 22.0), (2.0, 21.0)]))
            .mark(Mark::Bars { label: None, color: Color::HEATING, bars: vec![(0.1, 0.9, 5.0)] });
        let html = plot.to_html().unwrap();
        assert!(html.starts_with("<figure class=\"plot\" id=\"t\" data-marks=\"2\">"), "{html}");
        assert!(html.contains("<svg") && html.contains("<polyline"), "{html}");
        assert!(html.contains("--c:#ffbb3c\">occupied</span>"), "{html}");
        assert!(html.contains("Jan 1 06:00"), "time axis labels: {html}");
        assert_eq!(plot.y_range().0, 0.0, "bars start the axis at 0");
    }
}
