//! The parsers of outside input, each with valid seeds and the code a service runs on what parses.
//!
//! A target's `run` feeds one input to the parser's public entry point and, when it parses, to
//! the first consumers of the result (what a service does next with a loaded scenario, weather
//! year, building, recording, model or bus message). Errors are the expected outcome; a panic, an
//! abort or a hang is a bug.

use mb2c_building::Building;
use mb2c_building::building::{BUILTIN_BUILDING, BUILTIN_BUILDING_NAME, BUILTIN_SIZING, BUILTIN_SIZING_NAME};
use mb2c_msgs::*;
use std::path::PathBuf;

/// One parser under test.
pub struct Target {
    pub name: &'static str,
    /// Text format: token- and line-level mutations apply.
    pub text: bool,
    /// Valid inputs to mutate.
    pub seeds: fn() -> Vec<Vec<u8>>,
    /// Runs one input; must neither panic nor abort nor hang, whatever it is.
    pub run: fn(&[u8]),
}

/// Every target, in the order the harness runs them.
pub fn all() -> Vec<Target> {
    vec![
        Target { name: "scenario", text: true, seeds: scenario_seeds, run: run_scenario },
        Target { name: "epw", text: true, seeds: epw_seeds, run: run_epw },
        Target { name: "epjson", text: true, seeds: epjson_seeds, run: run_epjson },
        Target { name: "recording", text: false, seeds: recording_seeds, run: run_recording },
        Target { name: "model-file", text: false, seeds: model_seeds, run: run_model_file },
        Target { name: "model-payload", text: false, seeds: model_payload_seeds, run: run_model_payload },
        Target { name: "bus-message", text: false, seeds: message_seeds, run: run_message },
    ]
}

fn text(input: &[u8]) -> std::borrow::Cow<'_, str> {
    // Most inputs are valid UTF-8: the validating fast path, the lossy copy only when it is not.
    match std::str::from_utf8(input) {
        Ok(text) => std::borrow::Cow::Borrowed(text),
        Err(_) => String::from_utf8_lossy(input),
    }
}

// ---- scenario TOML -------------------------------------------------------------------------

fn scenario_seeds() -> Vec<Vec<u8>> {
    use mb2c_scenario::{ControllerKind, Scenario};
    let mut seeds = vec![Scenario::default().to_toml().into_bytes()];
    for kind in
        [ControllerKind::RuleBased, ControllerKind::Exploration, ControllerKind::RandomShooting, ControllerKind::Cem]
    {
        let mut s = Scenario::default();
        s.controller.kind = kind;
        s.model.path = Some("models/a.enn".into());
        s.trainer.history = vec!["recordings/a.mcap".into()];
        seeds.push(s.to_toml().into_bytes());
    }
    seeds.push(
        b"name = \"chicago-january\"\nseed = 7\n[simulator]\nweather = \"fresno\"\nstart = \"07-01\"\ndays = 3\n\
          [controller]\nkind = \"mppi\"\nsamples = 200\nhorizon = 12\n[controller.mppi]\niterations = 2\n\
          [model]\nweight_history = 8\nhidden = [32, 32]\n[trainer]\nwindow_days = 10\n"
            .to_vec(),
    );
    seeds
}

fn run_scenario(input: &[u8]) {
    let Ok(scenario) = mb2c_scenario::Scenario::from_toml(&text(input), "fuzz.toml") else { return };
    // What every service does first with a loaded scenario.
    let again = mb2c_scenario::Scenario::from_toml(&scenario.to_toml(), "round trip")
        .unwrap_or_else(|e| panic!("a valid scenario does not survive its own TOML: {e}"));
    assert_eq!(again, scenario, "TOML round trip changed the scenario");
    let _ = scenario.start_month_day();
    let _ = scenario.seed_for("mppi");
    let period = mb2c_building::scenario::period(&scenario);
    let _ = mb2c_building::calendar::period_days(&period);
    let per_day = 96;
    let _ = scenario.trainer.apply_step(u64::from(scenario.simulator.days), per_day);
}

// ---- EPW weather -----------------------------------------------------------------------------

fn epw_seeds() -> Vec<Vec<u8>> {
    mb2c_weather::Epw::builtin_names()
        .into_iter()
        .map(|name| mb2c_weather::Epw::builtin_file(name).expect("a built-in name").1.as_bytes().to_vec())
        .collect()
}

fn run_epw(input: &[u8]) {
    let Ok(epw) = mb2c_weather::Epw::parse(&text(input), "fuzz.epw") else { return };
    for hour in [0.0, 0.5, 4000.25, 8759.9, 8760.0, -1.0, 1e9] {
        let _ = epw.sample(hour);
    }
    for day in [0, 1, 180, 365, 366] {
        let _ = epw.dry_bulb_at_6am_c(day);
    }
}

// ---- epJSON building -------------------------------------------------------------------------

fn epjson_seeds() -> Vec<Vec<u8>> {
    vec![BUILTIN_BUILDING.as_bytes().to_vec()]
}

fn run_epjson(input: &[u8]) {
    let _ = Building::from_text(BUILTIN_BUILDING_NAME, &text(input), Some((BUILTIN_SIZING_NAME, BUILTIN_SIZING)));
}

// ---- recordings ------------------------------------------------------------------------------

/// A few steps of the embedded building: real messages of every kind the simulator publishes.
fn simulated_messages() -> (BuildingInfo, Vec<(Observation, Forecast, Action)>) {
    let mut scenario = mb2c_scenario::Scenario::default();
    scenario.simulator.days = 1;
    let mut sim = mb2c_building::from_scenario(&scenario, "fuzz").expect("the embedded default builds");
    let info = sim.info().clone();
    let mut forecast = Forecast { stamp: Stamp::default(), steps: Vec::new() };
    let mut steps = Vec::new();
    for _ in 0..4 {
        let obs = sim.observation().clone();
        sim.forecast_into(4, &mut forecast);
        forecast.stamp = obs.stamp.clone();
        let action =
            Action { stamp: obs.stamp.clone(), setpoints: obs.applied.clone(), controller: "rule-based".into() };
        sim.step(&action.setpoints, false).expect("a step with the applied setpoints");
        steps.push((obs, forecast.clone(), action));
    }
    (info, steps)
}

fn recording_seeds() -> Vec<Vec<u8>> {
    let (info, steps) = simulated_messages();
    let path = scratch("seed.mcap");
    let run = mb2c_recording::RunMetadata {
        run_id: "fuzz".into(),
        seed: 1,
        scenario_toml: "seed = 1\n".into(),
        ..Default::default()
    };
    let mut writer = mb2c_recording::RecordingWriter::create(&path, &run).expect("a recording can be created");
    writer.write(&info, 0, 1, 1).expect("write");
    for (i, (obs, forecast, action)) in steps.iter().enumerate() {
        let t = 10 + 10 * i as u64;
        writer.write(obs, obs.stamp.step, t, t).expect("write");
        writer.write(forecast, obs.stamp.step, t + 1, t + 1).expect("write");
        writer.write(action, obs.stamp.step, t + 2, t + 2).expect("write");
        if i == 1 {
            writer.flush().expect("flush");
        }
    }
    writer.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("the seed recording");
    let _ = std::fs::remove_file(&path);
    vec![bytes]
}

/// A file of this process and thread under the system temp dir (recordings are read from files).
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mb2c-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    let thread = format!("{:?}", std::thread::current().id()).replace(|c: char| !c.is_ascii_alphanumeric(), "");
    dir.join(format!("{thread}-{name}"))
}

/// Removes this process's scratch directory.
pub fn remove_scratch() {
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("mb2c-fuzz-{}", std::process::id())));
}

fn run_recording(input: &[u8]) {
    let path = scratch("input.mcap");
    std::fs::write(&path, input).expect("the scratch file");
    if let Ok(recording) = mb2c_recording::Recording::open(&path) {
        let _ = recording.run_metadata();
        let _ = recording.summary();
        if let Ok(messages) = recording.raw_messages(&[]) {
            for m in messages.take(1000).flatten() {
                let _ = mb2c_recording::decode_json(&m);
            }
        }
        if let Ok(m) = recording.messages::<Observation>() {
            m.take(1000).for_each(drop);
        }
        let _ = mb2c_recording::info(&path);
    }
    let _ = mb2c_recording::check_and_recover(&path, scratch("recovered.mcap"));
}

// ---- model files -----------------------------------------------------------------------------

fn model_seeds() -> Vec<Vec<u8>> {
    [(2usize, &[8usize][..]), (1, &[4, 4][..]), (3, &[6][..])]
        .iter()
        .enumerate()
        .map(|(i, (zones, hidden))| {
            mb2c_testkit::random_ensemble(*zones, hidden, 2, i as u64).to_bytes().expect("a model encodes")
        })
        .collect()
}

const MODEL_HEADER_LEN: usize = 28;

fn run_model_file(input: &[u8]) {
    if let Ok(mut model) = mb2c_model::Ensemble::from_bytes(input) {
        exercise_model(&mut model);
    }
}

/// What the predictor does with a model it loaded: one prediction of every member.
fn exercise_model(model: &mut mb2c_model::Ensemble) {
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    if s + a + e > 10_000 {
        return;
    }
    let _ = model.predict_members(&vec![20.0; s], &vec![21.0; a], &vec![1.0; e]);
}

fn model_payload_seeds() -> Vec<Vec<u8>> {
    model_seeds().into_iter().map(|file| file[MODEL_HEADER_LEN..].to_vec()).collect()
}

/// A mutated payload behind a valid header (length and checksum), so that the mutations reach the
/// payload's decoding and consistency checks instead of stopping at the checksum.
fn run_model_payload(body: &[u8]) {
    run_model_file(&mb2c_model::frame(mb2c_model::file::MAGIC, mb2c_model::FORMAT_VERSION, body));
}

// ---- bus messages ----------------------------------------------------------------------------

/// The first byte picks the message type (index into `MESSAGE_TOPICS`), the rest is its payload.
fn message_seeds() -> Vec<Vec<u8>> {
    let (info, steps) = simulated_messages();
    let (obs, forecast, action) = steps.last().expect("steps").clone();
    let stamp = obs.stamp.clone();
    let model = mb2c_testkit::random_ensemble(2, &[4], 2, 1).to_bytes().expect("a model encodes");
    let tagged = |tag: u8, payload: Vec<u8>| [vec![tag], payload].concat();
    vec![
        tagged(0, enc(&info)),
        tagged(1, enc(&obs)),
        tagged(2, enc(&forecast)),
        tagged(3, enc(&action)),
        tagged(
            4,
            enc(&EpisodeEvent {
                stamp: stamp.clone(),
                kind: EpisodeEventKind::Start,
                kpis: None,
                reason: Some("fuzz".into()),
            }),
        ),
        tagged(
            5,
            enc(&Plan {
                stamp: stamp.clone(),
                planner: "mppi".into(),
                sequence: vec![obs.applied.clone(); 3],
                iterations: 1,
                samples: 100,
                cost_min: 1.0,
                cost_mean: 2.0,
                cost_max: 3.0,
                effective_sample_size: 10.0,
                model_version: 1,
                latency: Latency::default(),
                noise_seed: 7,
                fallback: None,
                disagreement: Some(mb2c_msgs::PlanDisagreement { horizon_sum: 0.5, first_step: 0.1 }),
            }),
        ),
        tagged(
            6,
            enc(&EnsembleWeights {
                stamp: stamp.clone(),
                model_version: 1,
                weights: vec![0.5, 0.5],
                member_errors: vec![0.1, 0.2],
            }),
        ),
        tagged(
            7,
            enc(&Prediction {
                stamp: stamp.clone(),
                model_version: 1,
                predicted_state: vec![21.0; 10],
                member_predictions: vec![21.0; 20],
            }),
        ),
        tagged(
            8,
            enc(&ModelUpdate {
                stamp,
                retraining: 1,
                apply_step: 96,
                version: 2,
                parent_version: 1,
                rejected: None,
                metrics: vec![("val_mse".into(), 0.1)],
                model_file: model,
            }),
        ),
    ]
}

fn enc<T: serde::Serialize>(message: &T) -> Vec<u8> {
    mb2c_codec::encode(message).expect("a message encodes")
}

fn run_message(input: &[u8]) {
    let Some((&tag, payload)) = input.split_first() else { return };
    match tag % 9 {
        0 => {
            if let Ok(info) = mb2c_codec::decode::<BuildingInfo>(payload) {
                // The bounds every controller projects onto.
                let zones = info.zones.len().min(1000);
                let _ = info.bounds.validate(&Setpoints::uniform(zones, 21.0, 24.0), zones);
                let _ = info.bounds.project(21.0, 24.0);
                let _ = info.bounds.project(f64::NAN, 1e300);
            }
        }
        1 => {
            if let Ok(obs) = mb2c_codec::decode::<Observation>(payload) {
                let zones = obs.zones.len();
                if (1..1000).contains(&zones)
                    && let Ok(mut kpis) =
                        mb2c_control::KpiAccumulator::new(zones, 900, mb2c_control::Reward::PAPER, 0.7)
                {
                    let _ = kpis.push(&obs);
                    let _ = kpis.finish();
                }
            }
        }
        2 => drop(mb2c_codec::decode::<Forecast>(payload)),
        3 => {
            if let Ok(action) = mb2c_codec::decode::<Action>(payload) {
                let zones = action.setpoints.zones();
                let _ = SetpointBounds::default().validate(&action.setpoints, zones);
            }
        }
        4 => drop(mb2c_codec::decode::<EpisodeEvent>(payload)),
        5 => drop(mb2c_codec::decode::<Plan>(payload)),
        6 => drop(mb2c_codec::decode::<EnsembleWeights>(payload)),
        7 => drop(mb2c_codec::decode::<Prediction>(payload)),
        _ => {
            if let Ok(update) = mb2c_codec::decode::<ModelUpdate>(payload) {
                run_model_file(&update.model_file);
            }
        }
    }
}
