//! Run reports: recordings in, one self-contained HTML file out (inline SVG plots drawn with
//! plotters, inline style, no scripts, nothing fetched from the network).
//!
//! A report is a list of [`Section`]s rendered over a [`Context`] (the loaded [`Run`]s, which of
//! them is shown in detail and which is the baseline). Each concern is one section:
//! [`sections::default_sections`] lists them; another crate adds its own with
//! [`Report::with_section`], reading whatever topic it needs through [`Run::recording`].

mod chart;
mod data;
pub mod html;
pub mod sections;

pub use chart::{Color, Mark, Plot, civil_date, step_line, thin};
pub use data::{DEFAULT_PMV_LIMIT, Run, Verdict};
pub use sections::Section;

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Recording(#[from] mb2c_recording::RecordingError),
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("plot {plot}: {reason}")]
    Plot { plot: String, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("a report needs at least one recording")]
    NoRuns,
}

/// A simulated time (s since 1 January of the run's first year) on the time axis (days since then).
pub fn days(sim_time_s: u64) -> f64 {
    sim_time_s as f64 / 86_400.0
}

/// The runs a report shows.
pub struct Context<'a> {
    pub runs: &'a [Run],
    /// The run shown in detail (zones, planner, ensemble); the others are compared with it.
    pub primary: usize,
    /// The run the others are measured against (KPI deltas, grey in plots).
    pub baseline: Option<usize>,
}

impl<'a> Context<'a> {
    /// `runs[0]` in detail unless it is the baseline (then the next one).
    pub fn new(runs: &'a [Run], baseline: Option<usize>) -> Result<Self, ReportError> {
        if runs.is_empty() {
            return Err(ReportError::NoRuns);
        }
        let baseline = baseline.filter(|&b| b < runs.len());
        let primary = if baseline == Some(0) && runs.len() > 1 { 1 } else { 0 };
        Ok(Self { runs, primary, baseline })
    }

    pub fn primary(&self) -> &'a Run {
        &self.runs[self.primary]
    }

    pub fn baseline(&self) -> Option<&'a Run> {
        self.baseline.filter(|&b| b != self.primary).map(|b| &self.runs[b])
    }

    /// Calendar year of x = 0 on every time axis.
    pub fn year(&self) -> i32 {
        self.primary().building.start_year
    }

    /// Days since 1 January of [`Self::year`] of a simulated time.
    pub fn x(&self, sim_time_s: u64) -> f64 {
        days(sim_time_s)
    }

    /// The period every run covers, on the time axis.
    pub fn x_range(&self) -> (f64, f64) {
        let first = self.runs.iter().map(|r| r.first_last_s().0).min().unwrap_or(0);
        let last = self.runs.iter().map(|r| r.first_last_s().1).max().unwrap_or(first + 1);
        (self.x(first), self.x(last))
    }

    /// The colour of run `i` in plots: grey for the baseline.
    pub fn color(&self, i: usize) -> Color {
        if Some(i) == self.baseline { Color::BASELINE } else { Color::series(i) }
    }

    /// An empty plot over the report's period.
    pub fn plot(&self, id: impl Into<String>, title: impl Into<String>, y_desc: impl Into<String>) -> Plot {
        Plot::new(id, title, self.year(), self.x_range(), y_desc)
    }
}

/// A report: its sections, in page order.
pub struct Report {
    sections: Vec<Box<dyn Section>>,
}

impl Default for Report {
    fn default() -> Self {
        Self { sections: sections::default_sections() }
    }
}

impl Report {
    /// A section after the default ones (e.g. the shadow evaluation's).
    pub fn with_section(mut self, section: Box<dyn Section>) -> Self {
        self.sections.push(section);
        self
    }

    /// The page. Sections with nothing to show (their topics are absent) are left out.
    pub fn render(&self, ctx: &Context) -> Result<String, ReportError> {
        let mut page_sections = Vec::new();
        for section in &self.sections {
            if let Some(body) = section.render(ctx)? {
                page_sections.push(html::PageSection { id: section.id().into(), title: section.title().into(), body });
            }
        }
        let p = ctx.primary();
        let b = &p.building;
        let (first, last) = p.first_last_s();
        let days = (last - first) as f64 / 86_400.0;
        let (y, m, d) = civil_date(ctx.year(), (first / 86_400) as i64);
        let title =
            format!("mb2c report: {}", ctx.runs.iter().map(|r| r.label.as_str()).collect::<Vec<_>>().join(" vs "));
        let subtitle = format!(
            "{} building, {} backend, weather {}; {y:04}-{m:02}-{d:02}, {days:.1} days of {}-minute steps; run {}",
            b.building,
            b.backend,
            b.weather,
            b.step_seconds / 60,
            p.run_id()
        );
        Ok(html::page(&title, &subtitle, &page_sections))
    }
}

/// Loads the recordings (`labels[i]` names run i where given), renders the default report with
/// `baseline` (an index into `recordings`) as the baseline, and writes it to `out`. Returns the
/// number of bytes written.
pub fn write_report(
    recordings: &[PathBuf],
    labels: &[String],
    baseline: Option<usize>,
    out: &Path,
) -> Result<u64, ReportError> {
    Report::default().write(recordings, labels, baseline, out)
}

impl Report {
    /// [`write_report`] with this report's sections.
    pub fn write(
        &self,
        recordings: &[PathBuf],
        labels: &[String],
        baseline: Option<usize>,
        out: &Path,
    ) -> Result<u64, ReportError> {
        let mut runs = Vec::with_capacity(recordings.len());
        for (i, path) in recordings.iter().enumerate() {
            let run = Run::load(path)?;
            runs.push(match labels.get(i) {
                Some(label) => run.with_label(label.clone()),
                None => run,
            });
        }
        unique_labels(&mut runs);
        let ctx = Context::new(&runs, baseline)?;
        let page = self.render(&ctx)?;
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| ReportError::Io { path: dir.to_path_buf(), source })?;
        }
        std::fs::write(out, &page).map_err(|source| ReportError::Io { path: out.to_path_buf(), source })?;
        Ok(page.len() as u64)
    }
}

/// Appends " (2)", " (3)", … to repeated labels, so legends and table columns stay distinct.
fn unique_labels(runs: &mut [Run]) {
    let originals: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
    for i in 1..runs.len() {
        let earlier = originals[..i].iter().filter(|l| **l == originals[i]).count();
        if earlier > 0 {
            runs[i].label = format!("{} ({})", originals[i], earlier + 1);
        }
    }
}
