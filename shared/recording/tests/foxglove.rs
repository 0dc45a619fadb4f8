//! The Foxglove export, read back by an independent decoder: the `mcap` crate's own message
//! stream (not this crate's reader) and the `jsonschema` validator. Every message of every
//! channel must be JSON that validates against the channel's schema, and against the schema the
//! source recording carries when its numbers are finite.

use mb2c_msgs::*;
use mb2c_recording::*;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("mb2c-foxglove-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const YEAR: i32 = 1991;
/// As the 5-zone office, so that the shipped Foxglove layout's paths can be checked here.
const ZONES: usize = 5;
const MEMBERS: usize = 5;

fn stamp(step: u64) -> Stamp {
    Stamp { run_id: "fox".into(), step, sim_time_s: step * 900 }
}

fn setpoints() -> Setpoints {
    Setpoints::uniform(ZONES, 21.0, 24.0)
}

fn env_step(occupied: bool) -> EnvironmentStep {
    EnvironmentStep {
        environment: Environment { outdoor_temperature_c: -3.5, solar_altitude_deg: -12.0, ..Default::default() },
        occupied: vec![occupied; ZONES],
    }
}

/// A recording with messages of every type, every enum variant and `Option` both ways, and
/// (if `nan`) a non-finite number in a prediction.
fn write_recording(path: &Path, nan: bool) {
    let run = RunMetadata { run_id: "fox".into(), seed: 3, ..Default::default() };
    let mut w = RecordingWriter::create(path, &run).unwrap();
    let t = |step: u64| 1_800_000_000_000_000_000 + step;
    let building = BuildingInfo {
        stamp: stamp(0),
        backend: "embedded".into(),
        building: "5ZoneAutoDXVAV".into(),
        weather: "Chicago Ohare Intl Ap".into(),
        zones: (0..ZONES)
            .map(|z| ZoneInfo { name: format!("Z{z}"), floor_area_m2: 100.0, volume_m3: 250.0, design_occupants: 8.0 })
            .collect(),
        bounds: SetpointBounds::default(),
        step_seconds: 900,
        episode_steps: 4,
        start_year: YEAR,
        start_month: 1,
        start_day: 1,
    };
    w.write(&building, 0, t(0), t(0)).unwrap();
    let start = EpisodeEvent { stamp: stamp(0), kind: EpisodeEventKind::Start, kpis: None, reason: None };
    w.write(&start, 0, t(1), t(1)).unwrap();
    for step in 0..4u64 {
        let obs = Observation {
            stamp: stamp(step),
            zones: vec![
                ZoneState {
                    air_temperature_c: 20.5,
                    relative_humidity_pct: 35.0,
                    pmv: -0.4,
                    heating_kwh: 0.2,
                    cooling_kwh: 0.0
                };
                ZONES
            ],
            environment: env_step(step > 1),
            occupants: vec![3.0; ZONES],
            hvac_electricity_kwh: 0.7,
            applied: setpoints(),
            fallback: step == 2,
        };
        w.write(&obs, step, t(10 * step + 2), t(10 * step + 2)).unwrap();
        let forecast = Forecast { stamp: stamp(step), steps: vec![env_step(true); 3] };
        w.write(&forecast, step, t(10 * step + 3), t(10 * step + 3)).unwrap();
        let action = Action { stamp: stamp(step), setpoints: setpoints(), controller: "mppi".into() };
        w.write(&action, step, t(10 * step + 4), t(10 * step + 4)).unwrap();
        let plan = Plan {
            stamp: stamp(step),
            planner: "mppi".into(),
            sequence: vec![setpoints(); 3],
            iterations: 1,
            samples: 1000,
            cost_min: 1.0,
            cost_mean: 2.0,
            cost_max: 3.0,
            effective_sample_size: 41.5,
            model_version: 1,
            latency: Latency { inference_ms: 40.0, selection_ms: 5.0, bus_ms: 0.1, total_ms: 45.1 },
            noise_seed: u64::MAX,
            fallback: Some("a test reason".into()),
            disagreement: (step % 2 == 1).then_some(PlanDisagreement { horizon_sum: 1.5, first_step: 0.1 }),
        };
        w.write(&plan, step, t(10 * step + 5), t(10 * step + 5)).unwrap();
        let weights = EnsembleWeights {
            stamp: stamp(step),
            model_version: 1,
            weights: vec![1.0 / MEMBERS as f64; MEMBERS],
            member_errors: vec![0.01; MEMBERS],
        };
        w.write(&weights, step, t(10 * step + 6), t(10 * step + 6)).unwrap();
        let mut predicted = vec![20.0; 5 * ZONES];
        if nan && step == 1 {
            predicted[3] = f64::NAN;
            predicted[4] = f64::INFINITY;
        }
        let prediction = Prediction {
            stamp: stamp(step),
            model_version: 1,
            predicted_state: predicted.clone(),
            member_predictions: predicted.repeat(MEMBERS),
        };
        w.write(&prediction, step, t(10 * step + 7), t(10 * step + 7)).unwrap();
    }
    for (retraining, rejected) in [(1, None), (2, Some("worse than the model in use".to_string()))] {
        let update = ModelUpdate {
            stamp: stamp(2),
            retraining,
            apply_step: 3,
            version: 2,
            parent_version: 1,
            rejected: rejected.clone(),
            metrics: vec![("val_mse".into(), 0.25)],
            model_file: if rejected.is_none() { vec![0, 1, 2, 255] } else { Vec::new() },
        };
        w.write(&update, retraining, t(50 + retraining), t(50 + retraining)).unwrap();
    }
    let kpis = EpisodeKpis { steps: 4, zones: vec![ZoneKpis::default(); ZONES], ..Default::default() };
    let end = EpisodeEvent { stamp: stamp(4), kind: EpisodeEventKind::End, kpis: Some(kpis), reason: None };
    w.write(&end, 1, t(60), t(60)).unwrap();
    let aborted =
        EpisodeEvent { stamp: stamp(4), kind: EpisodeEventKind::Aborted, kpis: None, reason: Some("stop".into()) };
    w.write(&aborted, 2, t(61), t(61)).unwrap();
    w.add_f32_topic("rollouts", &BTreeMap::from([("shape".into(), "K,H,S".into())])).unwrap();
    w.write_f32("rollouts", 0, t(62), t(62), &[1.0, 2.0]).unwrap();
    w.finish().unwrap();
}

/// Validators of the source recording's schemas, by topic.
fn recorded_validators(path: &Path) -> HashMap<String, jsonschema::Validator> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary
        .channels
        .values()
        .filter_map(|c| {
            let schema = c.schema.as_ref()?;
            let json: Value = serde_json::from_slice(&schema.data).unwrap();
            Some((c.topic.clone(), jsonschema::validator_for(&json).unwrap()))
        })
        .collect()
}

struct Decoded {
    /// topic → (log time, JSON) in file order.
    messages: BTreeMap<String, Vec<(u64, Value)>>,
    schemas: HashMap<String, Value>,
}

/// Reads the export with the `mcap` crate alone and validates every message against its
/// channel's schema.
fn decode_and_validate(path: &Path) -> Decoded {
    let bytes = std::fs::read(path).unwrap();
    let mut messages: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    let mut validators: HashMap<String, jsonschema::Validator> = HashMap::new();
    let mut schemas = HashMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let channel = &message.channel;
        assert_eq!(channel.message_encoding, "json", "{}", channel.topic);
        let schema = channel.schema.as_ref().unwrap_or_else(|| panic!("{} has no schema", channel.topic));
        assert_eq!(schema.encoding, "jsonschema");
        let validator = validators.entry(channel.topic.clone()).or_insert_with(|| {
            let json: Value = serde_json::from_slice(&schema.data).unwrap();
            schemas.insert(channel.topic.clone(), json.clone());
            jsonschema::validator_for(&json)
                .unwrap_or_else(|e| panic!("{}: schema does not compile: {e}", channel.topic))
        });
        let value: Value = serde_json::from_slice(&message.data)
            .unwrap_or_else(|e| panic!("{} seq {}: not JSON: {e}", channel.topic, message.sequence));
        let errors: Vec<String> =
            validator.iter_errors(&value).map(|e| format!("{} at {}", e, e.instance_path())).collect();
        assert!(errors.is_empty(), "{} seq {}: {errors:?}", channel.topic, message.sequence);
        assert_eq!(message.log_time, message.publish_time);
        messages.entry(channel.topic.clone()).or_default().push((message.log_time, value));
    }
    Decoded { messages, schemas }
}

#[test]
fn every_exported_message_validates_against_its_channel_schema() {
    let dir = TempDir::new("valid");
    let (source, out) = (dir.path("run.mcap"), dir.path("run.foxglove.mcap"));
    write_recording(&source, false);
    let export = export_foxglove(&source, &out).unwrap();
    assert_eq!(export.epoch_year, YEAR);
    assert_eq!(export.skipped, vec![("/rollouts".to_string(), 1)]);
    let decoded = decode_and_validate(&out);
    let total: usize = decoded.messages.values().map(Vec::len).sum();
    assert_eq!(total as u64, export.messages);
    assert_eq!(export.messages, 2 + 4 * 6 + 2 + 2, "every bincode message, no f32 batch");
    for topic in ["/building", "/obs", "/forecast", "/action", "/plan", "/weights", "/prediction", "/model", "/episode"]
    {
        assert!(decoded.messages.contains_key(topic), "{topic} missing");
    }

    // The schemas the recording itself carries validate the same JSON (all numbers finite).
    let recorded = recorded_validators(&source);
    for (topic, messages) in &decoded.messages {
        for (_, value) in messages {
            let errors: Vec<String> = recorded[topic].iter_errors(value).map(|e| e.to_string()).collect();
            assert!(errors.is_empty(), "{topic}: the recorded schema rejects {value}: {errors:?}");
        }
    }

    // Times are the simulated instants: 1 January 1991 00:00 UTC + step × 15 min.
    let jan_1_1991_s = 662_688_000u64;
    for (time, value) in &decoded.messages["/obs"] {
        let step = value["stamp"]["step"].as_u64().unwrap();
        assert_eq!(*time, (jan_1_1991_s + step * 900) * 1_000_000_000);
    }
    // Enum variants are their names; Option is null or the value; tuples are arrays.
    let kinds: Vec<&str> = decoded.messages["/episode"].iter().map(|(_, v)| v["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["Start", "End", "Aborted"]);
    assert!(decoded.messages["/episode"][0].1["kpis"].is_null());
    assert_eq!(decoded.messages["/episode"][1].1["kpis"]["steps"], 4);
    assert_eq!(decoded.messages["/model"][0].1["metrics"][0], serde_json::json!(["val_mse", 0.25]));
    assert_eq!(decoded.messages["/model"][0].1["model_file"], serde_json::json!([0, 1, 2, 255]));
    assert_eq!(decoded.messages["/plan"][0].1["noise_seed"], u64::MAX);
    // The run metadata is carried over.
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let names: Vec<String> =
        summary.metadata_indexes.iter().map(|i| mcap::read::metadata(&bytes, i).unwrap().name).collect();
    assert_eq!(names, [RUN_METADATA_NAME, FOXGLOVE_METADATA_NAME]);
    assert!(decoded.schemas.contains_key("/obs"));
}

#[test]
fn non_finite_numbers_become_null_which_the_exported_schema_admits() {
    let dir = TempDir::new("nan");
    let (source, out) = (dir.path("run.mcap"), dir.path("run.foxglove.mcap"));
    write_recording(&source, true);
    export_foxglove(&source, &out).unwrap();
    let decoded = decode_and_validate(&out);
    let (_, value) = &decoded.messages["/prediction"][1];
    assert!(value["predicted_state"][3].is_null() && value["predicted_state"][4].is_null(), "{value}");
    assert_eq!(value["predicted_state"][2], 20.0);
    // The recorded schema, unchanged, would reject it: that is the one difference.
    let recorded = recorded_validators(&source);
    assert!(!recorded["/prediction"].is_valid(value));
    // Integers and strings stay strict in the exported schema.
    let schema = &decoded.schemas["/prediction"];
    let mut bad = value.clone();
    bad["model_version"] = Value::Null;
    assert!(!jsonschema::validator_for(schema).unwrap().is_valid(&bad));
}

#[test]
fn null_is_admitted_only_where_a_number_is() {
    let mut schema = serde_json::json!({
        "type": "object",
        "properties": {
            "x": {"type": "number", "format": "double"},
            "n": {"type": "integer"},
            "o": {"type": ["number", "null"]},
            "type": {"type": "string"},
            "list": {"type": "array", "items": {"type": "number"}}
        }
    });
    admit_null_numbers(&mut schema);
    assert_eq!(schema["properties"]["x"]["type"], serde_json::json!(["number", "null"]));
    assert_eq!(schema["properties"]["n"]["type"], "integer");
    assert_eq!(schema["properties"]["o"]["type"], serde_json::json!(["number", "null"]));
    assert_eq!(schema["properties"]["type"]["type"], "string");
    assert_eq!(schema["properties"]["list"]["items"]["type"], serde_json::json!(["number", "null"]));
    assert_eq!(schema["type"], "object");
}

#[test]
fn simulated_time_counts_from_the_first_years_new_year() {
    assert_eq!(simulated_unix_ns(1970, 0), 0);
    assert_eq!(simulated_unix_ns(1991, 0), 662_688_000 * 1_000_000_000);
    // 2000 is a leap year: 1 March 2000 is day 60 of the year.
    assert_eq!(simulated_unix_ns(2000, 60 * 86_400), 951_868_800 * 1_000_000_000);
    assert_eq!(simulated_unix_ns(1960, 5), 5_000_000_000, "before the epoch: clamped to it");
}

/// The value at a Foxglove message path such as `/obs.zones[0].air_temperature_c`.
fn resolve<'v>(messages: &'v BTreeMap<String, Vec<(u64, Value)>>, path: &str) -> Option<&'v Value> {
    let (topic, rest) = path.split_at(path.find('.')?);
    let mut value = &messages.get(topic)?.first()?.1;
    for part in rest.trim_start_matches('.').split('.') {
        let (field, indexes) = part.split_at(part.find('[').unwrap_or(part.len()));
        value = value.get(field)?;
        for index in indexes.split(['[', ']']).filter(|s| !s.is_empty()) {
            value = value.get(index.parse::<usize>().ok()?)?;
        }
    }
    Some(value)
}

#[test]
fn the_shipped_layouts_plots_show_exported_numbers() {
    let layout_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/foxglove/mb2c-5zone-layout.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(&layout_path).unwrap()).unwrap();
    let dir = TempDir::new("layout");
    let (source, out) = (dir.path("run.mcap"), dir.path("run.foxglove.mcap"));
    write_recording(&source, false);
    export_foxglove(&source, &out).unwrap();
    let decoded = decode_and_validate(&out);
    let panels = layout["configById"].as_object().unwrap();
    let mut plotted = 0;
    for (id, config) in panels {
        if !id.starts_with("Plot!") {
            continue;
        }
        assert!(config["foxglovePanelTitle"].is_string(), "{id} has no title");
        for path in config["paths"].as_array().unwrap() {
            assert_eq!(path["timestampMethod"], "receiveTime", "{id}: plotted on the (simulated) log time");
            let value = path["value"].as_str().unwrap();
            let found =
                resolve(&decoded.messages, value).unwrap_or_else(|| panic!("{id}: {value} is not in the export"));
            assert!(found.is_number(), "{id}: {value} is {found}, not a number");
            plotted += 1;
        }
    }
    assert!(plotted >= 40, "{plotted} plotted series");
    // Every panel of the tabs exists, and every panel is on a tab.
    let mut on_tabs = Vec::new();
    fn leaves(node: &Value, out: &mut Vec<String>) {
        match node {
            Value::String(id) => out.push(id.clone()),
            Value::Object(split) => {
                leaves(&split["first"], out);
                leaves(&split["second"], out);
            }
            _ => panic!("not a layout node: {node}"),
        }
    }
    for tab in layout["configById"]["Tab!mb2c"]["tabs"].as_array().unwrap() {
        leaves(&tab["layout"], &mut on_tabs);
    }
    assert_eq!(layout["layout"], "Tab!mb2c");
    let mut plots: Vec<&String> = panels.keys().filter(|k| k.starts_with("Plot!")).collect();
    plots.sort();
    on_tabs.sort();
    assert_eq!(plots, on_tabs.iter().collect::<Vec<_>>());
}
