//! Run ids and recording names from short parts: an EPW deep in a long directory gives a run the
//! recorder accepts and a file name within the file system's 255 bytes. (A scenario name that looks
//! like an option is refused at load: `mb2c-scenario`'s limits test.)

use mb2c_e2e::{Scratch, run_scenario};
use mb2c_msgs::{BuildingInfo, Observation};
use mb2c_recording::Recording;
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

#[test]
fn an_epw_in_a_long_directory_records_a_run() {
    let scratch = Scratch::new("names");
    // Six components of 200 bytes: a path of over 1200 bytes, each component within the limit.
    let mut dir = scratch.0.clone();
    for i in 0..6 {
        dir.push(format!("{i}{}", "weather-files-of-the-project-".repeat(7)));
    }
    std::fs::create_dir_all(&dir).unwrap();
    let source =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/weather/USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw");
    let epw = dir.join(format!("{}.epw", "USA_IL_Chicago-OHare.Intl.AP.725300_TMY3-a-copy-with-a-long-name".repeat(3)));
    std::fs::copy(&source, &epw).unwrap();
    assert!(epw.as_os_str().len() > 1200);

    let scenario = scratch.write(
        "scenario.toml",
        &format!(
            "name = \"run-id\"\nseed = 2\n[simulator]\nweather = \"{}\"\nstart = \"01-10\"\ndays = 1\n\
             [controller]\nkind = \"rule-based\"\n[recording]\ndir = \"recordings\"\n",
            epw.display()
        ),
    );
    // No --out: the recording is named after the run id, in recording.dir.
    let args = ["run", scenario.to_str().unwrap(), "--quiet"];
    let out = mb2c_e2e::run_mb2c(Path::new(EXE), &args, &scratch.0, Duration::from_secs(120));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "mb2c run failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    // The run also writes its report beside the recording: only the recording counts here.
    let files: Vec<_> = std::fs::read_dir(scratch.path("recordings"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let name = files[0].file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.len() <= 255, "{name}");
    assert!(name.starts_with("run-id-chicago-ohare-intl-ap-19910110-1d-rule-based-s2_"), "{name}");

    let recording = Recording::open(&files[0]).unwrap();
    let observations = mb2c_e2e::read_all::<Observation>(&recording);
    assert_eq!(observations.len(), 97);
    assert_eq!(observations[0].stamp.run_id, "run-id-chicago-ohare-intl-ap-19910110-1d-rule-based-s2");
    assert_eq!(mb2c_e2e::read_all::<BuildingInfo>(&recording)[0].weather, "Chicago Ohare Intl Ap");

    // The same scenario with an --out name: the run id is the same (it depends on the scenario only).
    let named = scratch.path("named.mcap");
    let (stdout, _) = run_scenario(Path::new(EXE), &scratch, &scenario, &named, Duration::from_secs(120));
    let again = mb2c_e2e::read_all::<Observation>(&Recording::open(&named).unwrap());
    assert_eq!(again[0].stamp.run_id, observations[0].stamp.run_id, "{stdout}");
}
