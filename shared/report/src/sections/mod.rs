//! The report's sections, one per concern. A section turns a [`Context`] into HTML (plots via
//! [`crate::Plot`], tables via [`crate::html::table`]) or into nothing when the recordings lack
//! its topics.

mod energy;
mod ensemble;
mod hours;
mod kpis;
mod planner;
mod weather;
mod zones;

pub use energy::Energy;
pub use ensemble::Ensemble;
pub use hours::{HourlyProfile, Hours};
pub use kpis::Kpis;
pub use planner::{Fallback, Planner};
pub use weather::Weather;
pub use zones::Zones;

use crate::{Context, ReportError};

/// One part of the page.
pub trait Section {
    /// The section's anchor (unique in the page).
    fn id(&self) -> &'static str;
    fn title(&self) -> &'static str;
    /// The section's HTML, or `None` when the runs hold nothing for it.
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError>;
}

/// The sections of every report, in page order.
pub fn default_sections() -> Vec<Box<dyn Section>> {
    vec![
        Box::new(Kpis),
        Box::new(Zones),
        Box::new(Energy),
        Box::new(Hours),
        Box::new(Weather),
        Box::new(Ensemble),
        Box::new(Planner),
        Box::new(Fallback),
    ]
}

/// Merges the steps where a flag holds into (from, to) spans on the time axis; `steps` yields
/// (step end time in s, flag) for each step of `step_s` seconds, in order.
pub(crate) fn spans(step_s: u64, steps: impl IntoIterator<Item = (u64, bool)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(u64, u64)> = Vec::new();
    for (end, flag) in steps {
        if !flag {
            continue;
        }
        let start = end.saturating_sub(step_s);
        match out.last_mut() {
            Some(last) if last.1 == start => last.1 = end,
            _ => out.push((start, end)),
        }
    }
    out.into_iter().map(|(a, b)| (crate::days(a), crate::days(b))).collect()
}

/// Quantile `q` (0–1) of `values` by nearest rank; NaN when empty.
pub(crate) fn quantile(values: &[f64], q: f64) -> f64 {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted.sort_by(f64::total_cmp);
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 50.0);
        assert_eq!(quantile(&v, 0.99), 99.0);
        assert_eq!(quantile(&v, 1.0), 100.0);
        assert_eq!(quantile(&[3.0, f64::NAN, 1.0], 0.0), 1.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn flagged_steps_merge_into_spans() {
        let day = 86_400;
        let steps = [(900, true), (1800, true), (2700, false), (3600, true), (day, false)];
        let s = spans(900, steps);
        assert_eq!(s, [(0.0, 1800.0 / day as f64), (2700.0 / day as f64, 3600.0 / day as f64)]);
        assert!(spans(900, [(900, false)]).is_empty());
    }
}
