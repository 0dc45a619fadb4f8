//! `mb2c run` with no model: it collects exploration data before the controlled period, trains
//! the ensemble on that recording, controls the period with MPPI over the predictor, runs the
//! rule-based baseline of the same period, and prints both KPI rows and the comparison. The
//! in-situ trainer's window starts with the collected data. Small sizes (two days of data, a tiny
//! network, K = 32, H = 4, two controlled days) keep it fast; the defaults only differ in size.

use mb2c_e2e::{Scratch, run_mb2c};
use mb2c_msgs::{Action, ModelUpdate, Observation};
use mb2c_recording::Recording;
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

#[test]
fn run_without_a_model_collects_trains_controls_and_compares() {
    let scratch = Scratch::new("main-job");
    let scenario = scratch.write(
        "scenario.toml",
        "name = \"job\"\nseed = 3\n\
         [simulator]\nstart = \"01-10\"\ndays = 2\naction_deadline_ms = 10000\n\
         [controller]\nkind = \"mppi\"\nsamples = 32\nhorizon = 4\n\
         [controller.cem]\nelites = 4\n\
         [model]\ncollect_days = 2\nmembers = 2\nhidden = [16]\nepochs = 3\nmin_steps = 0\nbatch_size = 64\ndir = \"models\"\n\
         [trainer]\nretrain_every_days = 1\nwindow_days = 3\napply_after_steps = 2\n\
         [recording]\ndir = \"recordings\"\n",
    );
    let recording = scratch.path("mppi.mcap");
    let (stdout, _) = mb2c_e2e::run_scenario(Path::new(EXE), &scratch, &scenario, &recording, Duration::from_secs(300));

    // 1. The collection: two exploration days ending the day before 10 January.
    assert!(stdout.contains("collecting 2 days of exploration data (01-08 1991)"), "{stdout}");
    let collected: Vec<_> = std::fs::read_dir(scratch.path("recordings")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(collected.len(), 1, "{collected:?}");
    let data = Recording::open(&collected[0]).unwrap();
    let data_obs = mb2c_e2e::read_all::<Observation>(&data);
    assert_eq!(data_obs.len(), 2 * 96 + 1);
    assert!(mb2c_e2e::read_all::<Action>(&data).iter().all(|a| a.controller == "exploration"));

    // 2. The model, named after its data.
    let stem = collected[0].file_stem().unwrap().to_string_lossy().into_owned();
    let model = scratch.path(&format!("models/{stem}.M2.enn"));
    assert!(model.is_file(), "no model at {}:\n{stdout}", model.display());
    assert!(stdout.contains(&format!("model: models/{stem}.M2.enn")), "{stdout}");

    // 3. The controlled days, by MPPI, without fallback.
    let controlled = Recording::open(&recording).unwrap();
    let actions = mb2c_e2e::read_all::<Action>(&controlled);
    assert_eq!(actions.len(), 2 * 96);
    assert!(actions.iter().all(|a| a.controller == "mppi"));
    assert!(mb2c_e2e::read_all::<Observation>(&controlled).iter().all(|o| !o.fallback));
    // The retraining after the first controlled day has the collected days in its window too:
    // on the run alone (one day, all of it held out) it would have too little data.
    let verdicts = mb2c_e2e::read_all::<ModelUpdate>(&controlled);
    assert_eq!(verdicts.iter().map(|v| (v.retraining, v.apply_step)).collect::<Vec<_>>(), [(1, 98)]);
    assert!(!verdicts[0].rejected.as_deref().unwrap_or("").contains("too little data"), "{:?}", verdicts[0].rejected);

    // 4. The baseline of the same day, and both rows with the comparison.
    let baseline = Recording::open(scratch.path("mppi.baseline.mcap")).unwrap();
    let rule_actions = mb2c_e2e::read_all::<Action>(&baseline);
    assert_eq!(rule_actions.len(), 2 * 96);
    assert!(rule_actions.iter().all(|a| a.controller == "rule-based"));
    assert_eq!(rule_actions[0].stamp.sim_time_s, actions[0].stamp.sim_time_s, "the same period");
    assert!(stdout.contains("job-chicago-19910110-2d-mppi-s3"), "{stdout}");
    assert!(stdout.contains("job-chicago-19910110-2d-rule-based-s3"), "{stdout}");
    assert!(stdout.contains("vs rule-based: HVAC electricity"), "{stdout}");

    // 5. `mb2c train` on the same recording: held-out report, and the same file from the same seed.
    let train = |out: &str| {
        let args =
            ["train", "--from", collected[0].to_str().unwrap(), "--out", out, "--members", "2", "--hidden", "16"];
        let more =
            ["--epochs", "3", "--min-steps", "0", "--batch", "64", "--seed", "3", "--validation-days", "1", "--quiet"];
        let args: Vec<&str> = args.iter().chain(&more).copied().collect();
        let out = run_mb2c(Path::new(EXE), &args, &scratch.0, Duration::from_secs(120));
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "mb2c train failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        stdout
    };
    let report = train("a.enn");
    assert!(report.contains("trained M = 2, hidden [16], 3 epochs"), "{report}");
    assert!(report.contains("wrote a.enn") && report.contains("held-out newest days"), "{report}");
    train("b.enn");
    assert_eq!(std::fs::read(scratch.path("a.enn")).unwrap(), std::fs::read(scratch.path("b.enn")).unwrap());

    // 6. The Foxglove export of the controlled run: every message JSON that its channel's schema
    // validates, read with the `mcap` crate alone.
    foxglove_export_validates(&scratch, &recording);

    // 7. The shadow of the controlled run: the model in use (the run's file, then the retrained
    // model from its apply step) re-computes the recorded predictions; a candidate is scored.
    shadow_of_the_run(&scratch, &recording, &model, verdicts[0].is_new_model());
}

fn foxglove_export_validates(scratch: &Scratch, recording: &Path) {
    let out = scratch.path("mppi.foxglove.mcap");
    let args = ["recordings", "export", recording.to_str().unwrap(), "--foxglove", out.to_str().unwrap()];
    let run = run_mb2c(Path::new(EXE), &args, &scratch.0, Duration::from_secs(60));
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(run.status.success(), "export failed:\n{stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    let bytes = std::fs::read(&out).unwrap();
    let mut validators = std::collections::HashMap::new();
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let channel = &message.channel;
        assert_eq!(channel.message_encoding, "json");
        let schema = channel.schema.as_ref().expect("every exported channel has its schema");
        let validator = validators.entry(channel.topic.clone()).or_insert_with(|| {
            let json: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            jsonschema::validator_for(&json).unwrap()
        });
        let value: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        let errors: Vec<String> =
            validator.iter_errors(&value).map(|e| format!("{e} at {}", e.instance_path())).collect();
        assert!(errors.is_empty(), "{} seq {}: {errors:?}", channel.topic, message.sequence);
        // Simulated time: 10 January 1991 00:00 UTC + the step's 15 minutes.
        if channel.topic == "/obs" {
            let step = value["stamp"]["step"].as_u64().unwrap();
            assert_eq!(message.log_time, (663_465_600 + step * 900) * 1_000_000_000);
        }
        *counts.entry(channel.topic.clone()).or_default() += 1;
    }
    for topic in ["/building", "/obs", "/forecast", "/action", "/plan", "/weights", "/prediction", "/model", "/episode"]
    {
        assert!(counts.get(topic).copied().unwrap_or(0) > 0, "{topic} missing from the export: {counts:?}");
    }
    assert_eq!(counts["/obs"], 2 * 96 + 1);
}

fn shadow_of_the_run(scratch: &Scratch, recording: &Path, model: &Path, retrained: bool) {
    let out = scratch.path("shadow.json");
    let args = [
        "shadow",
        recording.to_str().unwrap(),
        "--model",
        "a.enn",
        "--controller",
        "mppi",
        "--day",
        "1",
        "--horizon",
        "4",
        "--out",
        out.to_str().unwrap(),
    ];
    let run = run_mb2c(Path::new(EXE), &args, &scratch.0, Duration::from_secs(300));
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(run.status.success(), "shadow failed:\n{stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    println!("{stdout}");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let tracks = report["tracks"].as_array().unwrap();
    assert_eq!(tracks.len(), 2, "the model in use and the candidate");
    assert_eq!(tracks[0]["label"], "in use");
    assert_eq!(tracks[0]["origin"], model.strip_prefix(&scratch.0).unwrap_or(model).to_str().unwrap());
    // Day 1 = steps 96..192; the retrained model (apply step 98) takes over within it.
    let steps = tracks[0]["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 96);
    assert_eq!(steps[0]["step"], 96);
    assert_eq!(steps[0]["model_version"], 1);
    let version = if retrained { 2 } else { 1 };
    assert_eq!(steps[2]["model_version"], version, "the retrained model from its apply step on (if it was accepted)");
    // The shadow's predictions are the predictor's: every recorded prediction of the day.
    let check = &report["prediction_check"];
    assert!(check["compared"].as_u64().unwrap() >= 95, "{check}");
    assert!(check["max_abs_difference"].as_f64().unwrap() < 1e-4, "{check}");
    for track in tracks {
        assert_eq!(track["one_step_count"], 96, "{}", track["label"]);
        assert_eq!(track["horizon_count"], 93, "{}: no 4-step prediction past the run's end", track["label"]);
        assert!(track["one_step"]["temperature_c"].as_f64().unwrap() > 0.0);
        assert_eq!(track["actions"]["steps"], 96);
    }
    assert!(stdout.contains("in use") && stdout.contains("candidate"), "{stdout}");
    // ... and its report: the recorded run's plots with the shadow's after them.
    let html = std::fs::read_to_string(scratch.path("shadow.html")).expect("the shadow's report beside its JSON");
    assert!(stdout.lines().any(|l| l.starts_with("report: ") && l.contains("shadow.html")), "{stdout}");
    for id in ["zone-0-temperature", "shadow-temperature-error", "shadow-zone-4-prediction", "shadow-zone-4-actions"] {
        assert!(html.contains(&format!("id=\"{id}\"")), "no figure {id} in the shadow's report");
    }
}
