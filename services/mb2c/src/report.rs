//! `mb2c report`, and the reports `mb2c run` and `mb2c compare` write after their runs.

use std::path::{Path, PathBuf};
use std::time::Instant;

/// Writes the report of `recordings` (labelled by `labels` where given; `baseline` indexes
/// `recordings`) to `out` and prints its path, size and how long it took.
pub fn write(recordings: &[PathBuf], labels: &[String], baseline: Option<usize>, out: &Path) -> anyhow::Result<()> {
    write_sections(&mb2c_report::Report::default(), recordings, labels, baseline, out)
}

/// [`write`] with the sections of `report` (the default ones and, e.g., a shadow evaluation's).
pub fn write_sections(
    report: &mb2c_report::Report,
    recordings: &[PathBuf],
    labels: &[String],
    baseline: Option<usize>,
    out: &Path,
) -> anyhow::Result<()> {
    let started = Instant::now();
    let bytes = report.write(recordings, labels, baseline, out)?;
    println!(
        "report: {} ({:.2} MB, {:.0} ms)",
        out.display(),
        bytes as f64 / 1e6,
        started.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

/// [`write`] after a run: a report that cannot be written is said on stderr, but does not undo
/// the run (its recordings are what it produced).
pub fn write_after_run(recordings: &[PathBuf], labels: &[String], baseline: Option<usize>, out: &Path) {
    if let Err(e) = write(recordings, labels, baseline, out) {
        eprintln!("warning: cannot write the report {}: {e:#}", out.display());
    }
}

/// `run.mcap` → `run.html`.
pub fn path_beside(recording: &Path) -> PathBuf {
    recording.with_extension("html")
}

/// `mb2c report REC… [--baseline REC]`: the baseline may be one of the recordings or another file.
pub fn run(
    mut recordings: Vec<PathBuf>,
    baseline: Option<PathBuf>,
    labels: Vec<String>,
    out: Option<PathBuf>,
) -> anyhow::Result<i32> {
    anyhow::ensure!(!recordings.is_empty(), "give at least one recording");
    let baseline = baseline.map(|b| match recordings.iter().position(|r| r == &b) {
        Some(i) => i,
        None => {
            recordings.push(b);
            recordings.len() - 1
        }
    });
    let out = out.unwrap_or_else(|| path_beside(&recordings[0]));
    write(&recordings, &labels, baseline, &out)?;
    Ok(0)
}
