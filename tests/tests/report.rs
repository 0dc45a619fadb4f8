//! `mb2c run` writes the report of its run beside the recording and prints its path; the page is
//! self-contained (no scripts, nothing to fetch) and holds every plot with its data drawn as SVG;
//! `mb2c report` on the same recording writes the same page.

use mb2c_e2e::{Scratch, run_mb2c};
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

/// The `<figure>` with this id, up to its end.
fn figure<'h>(html: &'h str, id: &str) -> &'h str {
    let start = html.find(&format!("<figure class=\"plot\" id=\"{id}\"")).unwrap_or_else(|| panic!("no figure {id}"));
    let end = html[start..].find("</figure>").expect("a closed figure");
    &html[start..start + end]
}

#[test]
fn run_writes_a_self_contained_report_with_every_plot() {
    let scratch = Scratch::new("report");
    let scenario = scratch.write(
        "scenario.toml",
        "name = \"report\"\n[simulator]\nstart = \"01-10\"\ndays = 2\n[controller]\nkind = \"rule-based\"\n[recording]\ndir = \"recordings\"\n",
    );
    let recording = scratch.path("rb.mcap");
    let (stdout, _) = mb2c_e2e::run_scenario(Path::new(EXE), &scratch, &scenario, &recording, Duration::from_secs(120));
    assert!(stdout.lines().any(|l| l.starts_with("report: ") && l.contains("rb.html (")), "{stdout}");
    let html = std::fs::read_to_string(scratch.path("rb.html")).unwrap();
    for needle in ["<script", "<link", "<img", "src=", "url(", "@import", "href=\"http"] {
        assert!(!html.contains(needle), "the report contains {needle:?}");
    }

    let mut ids: Vec<String> =
        (0..5).flat_map(|z| [format!("zone-{z}-temperature"), format!("zone-{z}-pmv")]).collect();
    ids.extend(
        [
            "energy-heating",
            "energy-cooling",
            "energy-electricity",
            "hours-comfort",
            "hours-energy",
            "hours-violations",
            "weather-temperature",
            "weather-sun",
        ]
        .map(String::from),
    );
    ids.extend(["planner-latency-0", "fallback"].map(String::from));
    assert_eq!(html.matches("<figure class=\"plot\"").count(), ids.len(), "one figure each, no more");
    for id in &ids {
        let f = figure(&html, id);
        assert!(f.contains("<svg") && f.contains("</svg>"), "{id} has no SVG");
        let marks: usize =
            f.split("data-marks=\"").nth(1).and_then(|s| s.split('"').next()).and_then(|n| n.parse().ok()).unwrap();
        assert!(marks >= 1, "{id} has no data");
        // Data lines are polylines in a series colour (the axes are black, the grid #E1E1E1); bars
        // are rectangles (besides the background).
        let data_lines = f
            .split("<polyline")
            .skip(1)
            .filter(|p| !p.contains("stroke=\"#000000\"") && !p.contains("stroke=\"#E1E1E1\""))
            .filter(|p| {
                p.split("points=\"")
                    .nth(1)
                    .is_some_and(|pts| pts.trim_start().split(' ').filter(|x| x.contains(',')).count() >= 2)
            })
            .count();
        let rects = f.matches("<rect").count();
        assert!(
            data_lines + rects.saturating_sub(1) >= marks,
            "{id}: {data_lines} lines, {rects} rects for {marks} marks"
        );
    }
    // Two days of daily bars.
    assert!(figure(&html, "energy-heating").matches("<rect").count() >= 3);
    // A rule-based run has no ensemble, and its planner no importance weights.
    assert!(!html.contains("id=\"ensemble\"") && !html.contains("planner-ess"));
    assert!(html.contains("<td>HVAC electricity (kWh)</td>"));

    let again = scratch.path("again.html");
    let out = run_mb2c(
        Path::new(EXE),
        &["report", "rb.mcap", "--out", again.to_str().unwrap()],
        &scratch.0,
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "mb2c report failed: {}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(&again).unwrap() == html, "mb2c report and mb2c run wrote different pages");
    let missing = run_mb2c(Path::new(EXE), &["report", "missing.mcap"], &scratch.0, Duration::from_secs(60));
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("missing.mcap"), "the error names the file");
}
