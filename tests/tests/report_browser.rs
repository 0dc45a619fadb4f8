//! The report in a real browser: headless Chromium (Debian's package, `scripts/setup-browser.sh`;
//! `MB2C_CHROMIUM` names another) opens the page `mb2c run` wrote for an MPPI day over the
//! predictor, with its rule-based baseline, and:
//! - nothing reaches the console as an error, and no script exception is thrown;
//! - every figure's SVG is laid out (a box of real size) and draws its data marks;
//! - a screenshot of the page is not blank.
//!
//! The same checks run first on two pages built to fail them (a console error; an empty page),
//! so a broken listener or a blind screenshot check cannot pass unnoticed. The browser is driven
//! over the DevTools protocol by `support/cdp.rs`.

#[path = "support/cdp.rs"]
mod cdp;

use cdp::{Browser, Tab};
use mb2c_e2e::{Scratch, run_mb2c};
use std::path::{Path, PathBuf};
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

fn chromium() -> PathBuf {
    if let Some(path) = std::env::var_os("MB2C_CHROMIUM") {
        return PathBuf::from(path);
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .into_iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
        .expect("no Chromium: run scripts/setup-browser.sh (scripts/test.sh does) or set MB2C_CHROMIUM")
}

fn launch(profile: &Path) -> Browser {
    Browser::launch(&chromium(), profile, (1280, 1600)).expect("Chromium starts")
}

/// Opens `file` in a new tab; returns the tab and what the page complained of while loading
/// (console errors, log entries of level error, exceptions).
fn open(browser: &mut Browser, file: &Path) -> (Tab, Vec<String>) {
    let tab = browser.new_tab().expect("a tab");
    browser.navigate(&tab, file).unwrap();
    // Errors arrive as events after the load: give the page a moment to report them.
    browser.pump(Duration::from_millis(300)).unwrap();
    let complaints = browser.complaints(&tab);
    (tab, complaints)
}

/// Per figure: id, its SVG's laid-out size, its data-marks attribute, and how many drawn
/// elements (polyline, path, rect, circle with a box of real size) the SVG holds.
const FIGURES_JS: &str = r#"JSON.stringify(Array.from(document.querySelectorAll('figure.plot')).map(f => {
  const svg = f.querySelector('svg');
  const box = svg ? svg.getBoundingClientRect() : {width: 0, height: 0};
  const drawn = svg ? Array.from(svg.querySelectorAll('polyline, path, rect, circle, line')).filter(e => {
    const b = e.getBBox(); return b.width > 0 || b.height > 0; }).length : 0;
  return {id: f.id, width: box.width, height: box.height, marks: Number(f.dataset.marks || 0), drawn};
}))"#;

#[derive(Debug)]
struct FigureCheck {
    id: String,
    width: f64,
    height: f64,
    marks: u64,
    drawn: u64,
}

fn figures(browser: &mut Browser, tab: &Tab) -> Vec<FigureCheck> {
    let value = browser.evaluate(tab, FIGURES_JS).unwrap();
    let list: serde_json::Value = serde_json::from_str(value.as_str().unwrap()).unwrap();
    list.as_array()
        .unwrap()
        .iter()
        .map(|f| FigureCheck {
            id: f["id"].as_str().unwrap().to_string(),
            width: f["width"].as_f64().unwrap(),
            height: f["height"].as_f64().unwrap(),
            marks: f["marks"].as_u64().unwrap(),
            drawn: f["drawn"].as_u64().unwrap(),
        })
        .collect()
}

/// The share of the screenshot's pixels that are not the page's background (the top-left pixel).
fn ink(browser: &mut Browser, tab: &Tab) -> f64 {
    let png = browser.screenshot(tab).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut pixels).unwrap();
    let channels = frame.color_type.samples();
    let pixels = &pixels[..frame.buffer_size()];
    let background = &pixels[..channels];
    let inked = pixels.chunks_exact(channels).filter(|p| p != &background).count();
    inked as f64 / (pixels.len() / channels) as f64
}

/// An MPPI day over the predictor (model trained on four days of exploration), with its baseline:
/// the report holds every section, the ensemble and the planner's importance weights included.
fn mppi_day_report(scratch: &Scratch) -> PathBuf {
    let deadline = Duration::from_secs(240);
    let explore = run_mb2c(
        Path::new(EXE),
        &[
            "run",
            "--controller",
            "exploration",
            "--start",
            "01-04",
            "--days",
            "4",
            "--no-baseline",
            "--quiet",
            "--out",
            "explore.mcap",
        ],
        &scratch.0,
        deadline,
    );
    assert!(explore.status.success(), "exploration: {}", String::from_utf8_lossy(&explore.stderr));
    scratch.write(
        "mppi.toml",
        "name = \"browser\"\nseed = 3\n[simulator]\nstart = \"01-08\"\ndays = 1\n\
         [controller]\nkind = \"mppi\"\nsamples = 100\nhorizon = 12\n\
         [model]\nmembers = 3\nhidden = [16]\nepochs = 10\nmin_steps = 0\n[trainer]\nretrain_every_days = 0\n",
    );
    let run = run_mb2c(
        Path::new(EXE),
        &["run", "mppi.toml", "--train-from", "explore.mcap", "--quiet", "--out", "mppi.mcap"],
        &scratch.0,
        deadline,
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "mppi: {stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.lines().any(|l| l.starts_with("report: ") && l.contains("mppi.html")), "{stdout}");
    scratch.path("mppi.html")
}

#[test]
fn the_report_renders_in_headless_chromium_without_errors() {
    let scratch = Scratch::new("report-browser");
    let report = mppi_day_report(&scratch);
    let mut browser = launch(&scratch.path("profile"));

    // The checks can fail: a page with a console error, and an empty page.
    let noisy = scratch.write(
        "noisy.html",
        "<!DOCTYPE html><html><body><p>x</p><script>console.error('on purpose')</script></body></html>",
    );
    let (tab, complaints) = open(&mut browser, &noisy);
    assert!(complaints.iter().any(|c| c.contains("on purpose")), "the console listener heard nothing");
    browser.close_tab(tab).unwrap();
    let blank = scratch.write("blank.html", "<!DOCTYPE html><html><body></body></html>");
    let (tab, _) = open(&mut browser, &blank);
    assert_eq!(ink(&mut browser, &tab), 0.0, "an empty page is blank");
    browser.close_tab(tab).unwrap();

    let (tab, complaints) = open(&mut browser, &report);
    assert!(complaints.is_empty(), "the report complained: {complaints:#?}");
    let figures = figures(&mut browser, &tab);
    let ids: Vec<&str> = figures.iter().map(|f| f.id.as_str()).collect();
    for expected in [
        "zone-0-temperature",
        "zone-4-pmv",
        "energy-electricity",
        "hours-comfort",
        "hours-violations",
        "weather-sun",
        "ensemble-weights",
        "planner-latency-0",
        "planner-ess",
        "fallback",
    ] {
        assert!(ids.iter().any(|id| id.starts_with(expected)), "no figure {expected} in {ids:?}");
    }
    for f in &figures {
        assert!(f.width > 200.0 && f.height > 100.0, "{} is not laid out: {f:?}", f.id);
        assert!(f.marks >= 1 && f.drawn >= f.marks, "{} draws {} elements for {} data marks", f.id, f.drawn, f.marks);
    }
    let ink = ink(&mut browser, &tab);
    println!("{} figures laid out and drawn, {:.1} % of the screenshot inked", figures.len(), 100.0 * ink);
    assert!(ink > 0.02, "the screenshot is (nearly) blank: {:.4} of its pixels inked", ink);
    // The KPI table beside the baseline is on the page.
    let text = browser.evaluate(&tab, "document.body.innerText").unwrap();
    assert!(text.as_str().unwrap().contains("HVAC electricity (kWh)"));
    browser.close_tab(tab).unwrap();

    // The shadow evaluation of that day renders too: a candidate model and MPPI over it beside
    // the model in use and the recorded actions.
    let shadow = shadow_report(&scratch);
    let (tab, complaints) = open(&mut browser, &shadow);
    assert!(complaints.is_empty(), "the shadow's report complained: {complaints:#?}");
    let shadow_figures = self::figures(&mut browser, &tab);
    let ids: Vec<&str> = shadow_figures.iter().map(|f| f.id.as_str()).collect();
    for expected in ["zone-0-temperature", "shadow-temperature-error", "shadow-pmv-error"] {
        assert!(ids.contains(&expected), "no figure {expected} in {ids:?}");
    }
    for zone in 0..5 {
        for kind in ["prediction", "actions"] {
            let id = format!("shadow-zone-{zone}-{kind}");
            assert!(ids.contains(&id.as_str()), "no figure {id} in {ids:?}");
        }
    }
    for f in shadow_figures.iter().filter(|f| f.id.starts_with("shadow-")) {
        assert!(f.width > 200.0 && f.height > 100.0, "{} is not laid out: {f:?}", f.id);
        // Every shadow figure has a line per model and the measured or recorded line(s).
        assert!(f.marks >= 3 && f.drawn >= f.marks, "{} draws {} elements for {} data marks", f.id, f.drawn, f.marks);
    }
    let text = browser.evaluate(&tab, "document.body.innerText").unwrap();
    let text = text.as_str().unwrap();
    assert!(text.contains("candidate") && text.contains("in use") && text.contains("recorded predictions"), "{text}");
}

/// `mb2c shadow` of the MPPI day with a candidate trained on the same exploration days.
fn shadow_report(scratch: &Scratch) -> PathBuf {
    let deadline = Duration::from_secs(240);
    let args = ["train", "--from", "explore.mcap", "--out", "candidate.enn", "--members", "2", "--hidden", "16"];
    let more =
        ["--epochs", "3", "--min-steps", "0", "--batch", "64", "--seed", "5", "--validation-days", "1", "--quiet"];
    let args: Vec<&str> = args.iter().chain(&more).copied().collect();
    let train = run_mb2c(Path::new(EXE), &args, &scratch.0, deadline);
    assert!(train.status.success(), "train: {}", String::from_utf8_lossy(&train.stderr));
    let args = ["shadow", "mppi.mcap", "--model", "candidate.enn", "--controller", "mppi", "--horizon", "4"];
    let run = run_mb2c(Path::new(EXE), &args, &scratch.0, deadline);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "shadow: {stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.lines().any(|l| l.starts_with("report: ") && l.contains("mppi.shadow.html")), "{stdout}");
    scratch.path("mppi.shadow.html")
}
