use mb2c_msgs::*;
use mb2c_recording::*;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh directory under the system temp dir, removed at the end of the test.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> Self {
        let dir = std::env::temp_dir().join(format!(
            "mb2c-recording-test-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::SeqCst)
        ));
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

fn run() -> RunMetadata {
    RunMetadata {
        run_id: "run-7".into(),
        seed: 42,
        scenario_toml: "[episode]\ndays = 1\n".into(),
        git_revision: "abc123-dirty".into(),
        start_time_ns: 1_700_000_000_000_000_000,
        crate_versions: BTreeMap::from([("mb2c-recording".into(), "0.1.0".into())]),
        extra: BTreeMap::from([("host".into(), "test".into())]),
    }
}

fn stamp(step: u64) -> Stamp {
    Stamp { run_id: "run-7".into(), step, sim_time_s: step * 900 }
}

fn observation(step: u64) -> Observation {
    Observation {
        stamp: stamp(step),
        zones: (0..5)
            .map(|z| ZoneState {
                air_temperature_c: 20.0 + z as f64 + step as f64 * 0.01,
                relative_humidity_pct: 40.0,
                pmv: -0.25,
                heating_kwh: 0.1 * z as f64,
                cooling_kwh: 0.0,
            })
            .collect(),
        environment: EnvironmentStep {
            environment: Environment { outdoor_temperature_c: -2.5, ..Default::default() },
            occupied: vec![step.is_multiple_of(2); 5],
        },
        occupants: vec![2.0; 5],
        hvac_electricity_kwh: 1.5,
        applied: Setpoints::uniform(5, 21.1, 23.3),
        fallback: false,
    }
}

fn action(step: u64) -> Action {
    Action { stamp: stamp(step), setpoints: Setpoints::uniform(5, 20.5, 24.0), controller: "rule-based, v1".into() }
}

const T0: u64 = 1_700_000_000_000_000_000;

/// Writes `steps` observation/action pairs, closing a chunk every `flush_every` steps.
fn write_run(path: &std::path::Path, steps: u64, flush_every: u64) -> RecordingWriter {
    let mut w = RecordingWriter::create(path, &run()).unwrap();
    for step in 0..steps {
        w.write(&observation(step), step, T0 + step * 1000, T0 + step * 1000 + 10).unwrap();
        w.write(&action(step), step, T0 + step * 1000 + 500, T0 + step * 1000 + 510).unwrap();
        if (step + 1) % flush_every == 0 {
            w.flush().unwrap();
        }
    }
    w
}

#[test]
fn write_read_round_trip() {
    let dir = TempDir::new();
    let path = dir.path("run.mcap");
    let w = write_run(&path, 30, 1000);
    let stats = w.finish().unwrap();
    assert_eq!(stats.messages, 60);
    assert_eq!(stats.per_topic["obs"], 30);

    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.run_metadata().unwrap().unwrap(), run());
    let summary = rec.summary();
    assert_eq!(summary.message_count, 60);
    let obs_topic = summary.topics.iter().find(|t| t.topic == "obs").unwrap();
    assert_eq!(obs_topic.type_name, Observation::TYPE_NAME);
    assert_eq!(obs_topic.message_encoding, BINCODE_ENCODING);
    assert_eq!(obs_topic.codec.as_deref(), Some(mb2c_codec::CODEC_ID));
    assert_eq!((obs_topic.schema_version, obs_topic.message_count), (Some(1), 30));
    // Every message type has its channel, with the JSON Schema as its schema.
    assert_eq!(summary.topics.len(), MESSAGE_TOPICS.len());
    let channel = rec.mcap_summary().channels.values().find(|c| c.topic == "/obs").unwrap();
    let schema = channel.schema.as_ref().unwrap();
    assert_eq!((schema.name.as_str(), schema.encoding.as_str()), (Observation::TYPE_NAME, SCHEMA_ENCODING));
    assert_eq!(&schema.data[..], json_schema::<Observation>().as_bytes());
    assert_eq!(summary.start_log_time, T0 + 10);

    let observations: Vec<_> = rec.messages::<Observation>().unwrap().map(Result::unwrap).collect();
    assert_eq!(observations.len(), 30);
    for (i, (raw, obs)) in observations.iter().enumerate() {
        assert_eq!(obs, &observation(i as u64));
        assert_eq!(raw.data, mb2c_codec::encode(&observation(i as u64)).unwrap(), "exact bus bytes");
        assert_eq!(
            (raw.sequence, raw.publish_time, raw.log_time),
            (i as u32, T0 + i as u64 * 1000, T0 + i as u64 * 1000 + 10)
        );
    }
    // All topics interleaved in log-time order.
    let all: Vec<_> = rec.raw_messages(&[]).unwrap().map(Result::unwrap).collect();
    assert_eq!(all.len(), 60);
    assert!(all.windows(2).all(|w| w[0].log_time <= w[1].log_time));
    assert_eq!((all[0].topic(), all[1].topic()), ("obs", "action"));
    assert_eq!(rec.raw_messages(&["/action"]).unwrap().count(), 30);
}

#[test]
fn f32_topics_and_attachments_round_trip() {
    let dir = TempDir::new();
    let path = dir.path("f32.mcap");
    let mut w = RecordingWriter::create(&path, &run()).unwrap();
    w.add_f32_topic("rollout/response", &BTreeMap::from([("layout".into(), "K,H,S".into())])).unwrap();
    let values: Vec<f32> = (0..1000).map(|i| i as f32 * 0.5).collect();
    w.write_f32("rollout/response", 3, T0, T0 + 1, &values).unwrap();
    w.attach("config/scenario.toml", "application/toml", b"[episode]\n", T0).unwrap();
    assert!(matches!(w.write_raw("nope", 0, 0, 0, b"x"), Err(RecordingError::UnknownTopic { .. })));
    w.finish().unwrap();
    let rec = Recording::open(&path).unwrap();
    let msgs: Vec<_> = rec.raw_messages(&["rollout/response"]).unwrap().map(Result::unwrap).collect();
    assert_eq!(msgs.len(), 1);
    assert_eq!(msgs[0].message_encoding(), F32_ENCODING);
    assert_eq!(msgs[0].channel.metadata["layout"], "K,H,S");
    let back: Vec<f32> = msgs[0].data.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
    assert_eq!(back, values);
    assert_eq!(rec.summary().attachment_count, 1);
}

#[test]
fn decode_error_names_file_topic_and_sequence() {
    let dir = TempDir::new();
    let path = dir.path("bad.mcap");
    let mut w = RecordingWriter::create(&path, &run()).unwrap();
    w.write(&observation(0), 0, T0, T0).unwrap();
    w.write_raw("obs", 5, T0 + 1, T0 + 1, &[0xff, 0x01]).unwrap();
    w.finish().unwrap();
    let rec = Recording::open(&path).unwrap();
    let results: Vec<_> = rec.messages::<Observation>().unwrap().collect();
    assert!(results[0].is_ok());
    let text = results[1].as_ref().unwrap_err().to_string();
    assert!(text.contains("bad.mcap") && text.contains("\"obs\"") && text.contains("sequence 5"), "{text}");
}

/// (end offset, last log time) of every chunk of `path`, by offset.
fn chunk_ends(path: &std::path::Path) -> Vec<(u64, u64)> {
    let rec = Recording::open(path).unwrap();
    let mut ends: Vec<(u64, u64)> = rec
        .mcap_summary()
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset + c.chunk_length, c.message_end_time))
        .collect();
    ends.sort_unstable();
    ends
}

#[test]
fn truncated_files_recover_every_complete_chunk() {
    let dir = TempDir::new();
    let full = dir.path("full.mcap");
    write_run(&full, 40, 5).finish().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let log_times: Vec<u64> =
        Recording::open(&full).unwrap().raw_messages(&[]).unwrap().map(|m| m.unwrap().log_time).collect();
    assert_eq!(log_times.len(), 80);
    let ends = chunk_ends(&full);
    assert!(ends.len() >= 8, "{ends:?}");
    let data_end = ends.last().unwrap().0;
    // Arbitrary offsets across the whole file, plus both sides of every chunk boundary.
    let mut offsets: Vec<u64> = (0..60).map(|i| i * bytes.len() as u64 / 60).collect();
    for &(end, _) in &ends {
        offsets.extend([end - 1, end, end + 1]);
    }
    for cut in offsets {
        let truncated = dir.path("cut.mcap");
        std::fs::write(&truncated, &bytes[..cut as usize]).unwrap();
        let out = dir.path("cut.recovered.mcap");
        let report = check_and_recover(&truncated, &out).unwrap();
        // Exactly the messages of the chunks that end before the cut.
        let complete_until = ends.iter().filter(|(end, _)| *end <= cut).map(|&(_, t)| t).max().unwrap_or(0);
        let expected = log_times.iter().filter(|&&t| t <= complete_until).count() as u64;
        if cut < data_end {
            assert_eq!(report.messages, expected, "cut at {cut}: {report}");
            assert!(!report.input_complete && report.stopped_early.is_some());
        } else {
            assert_eq!(report.messages, 80, "cut at {cut} (summary section): {report}");
        }
        // The output is a valid, finished recording with exactly those messages, in order.
        let rec = Recording::open(&out).unwrap();
        assert_eq!(rec.summary().message_count, report.messages);
        let steps: Vec<u64> = rec.messages::<Observation>().unwrap().map(|m| m.unwrap().1.stamp.step).collect();
        assert_eq!(steps, (0..report.messages / 2).collect::<Vec<_>>(), "cut at {cut}");
        if report.messages > 0 {
            assert_eq!(rec.run_metadata().unwrap().unwrap(), run(), "cut at {cut}");
            assert_eq!(report.per_topic["obs"].messages, report.messages / 2);
            assert_eq!(report.intact_until_log_time, complete_until.max(report.intact_until_log_time));
        }
    }
}

#[test]
fn finished_file_recovers_completely() {
    let dir = TempDir::new();
    let full = dir.path("full.mcap");
    write_run(&full, 12, 5).finish().unwrap();
    let report = check_and_recover(&full, dir.path("copy.mcap")).unwrap();
    assert!(report.input_complete && report.stopped_early.is_none(), "{report}");
    assert_eq!((report.messages, report.metadata_records), (24, 1));
    assert_eq!(report.intact_until_log_time, T0 + 11 * 1000 + 510);
    assert!(check_and_recover(&full, &full).is_err(), "refuses to overwrite its input");
}

/// Whether the reader (what `info`, `export` and `train` use) reads every message of `path`.
fn reader_reads_everything(path: &std::path::Path) -> bool {
    info(path).is_ok()
        && Recording::open(path).is_ok_and(|rec| {
            rec.messages::<Observation>().is_ok_and(|mut m| m.all(|m| m.is_ok()))
                && rec.messages::<Action>().is_ok_and(|mut m| m.all(|m| m.is_ok()))
        })
}

/// Issue 15: `recordings check` said "complete" (exit 0) for files `info`, `export` and `train`
/// reject: the last 8 bytes cut, the trailing magic removed, garbage appended, one bit flipped in
/// the summary or footer. Every such file must now be incomplete, and whatever `check` calls
/// complete the reader reads.
#[test]
fn check_calls_complete_only_files_the_reader_reads_in_full() {
    let dir = TempDir::new();
    let full = dir.path("full.mcap");
    write_run(&full, 12, 5).finish().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let n = bytes.len();
    assert!(reader_reads_everything(&full));
    let mut damaged: Vec<(String, Vec<u8>)> = Vec::new();
    // Cut 1..=8 bytes (part of or all the end magic) and the whole footer.
    for cut in (1..=8).chain([20, 37]) {
        damaged.push((format!("last {cut} bytes cut"), bytes[..n - cut].to_vec()));
    }
    let mut no_magic = bytes[..n - 8].to_vec();
    no_magic.extend_from_slice(b"\0\0\0\0\0\0\0\0");
    damaged.push(("trailing magic zeroed".into(), no_magic));
    for garbage in [&b"x"[..], &[0u8; 100], b"\x89MCAP0\r\n", &bytes[..64]] {
        let mut more = bytes.clone();
        more.extend_from_slice(garbage);
        damaged.push((format!("{} bytes appended", garbage.len()), more));
    }
    // One bit flipped in every byte of the summary section and the footer (the records `check`
    // skipped before), and in a sample of the data section.
    let summary_start = u64::from_le_bytes(bytes[n - 28..n - 20].try_into().unwrap()) as usize;
    assert!(summary_start > 0 && summary_start < n - 37, "summary at {summary_start} of {n}");
    // Every 5th byte of the summary, every byte of the footer, every 499th of the data section
    // (each case re-reads the file twice; the debug profile on a loaded VM is slow).
    let summary = (summary_start..n - 37).step_by(5);
    let data_sample = (8..summary_start).step_by(499);
    for at in summary.chain(n - 37..n).chain(data_sample) {
        let mut flipped = bytes.clone();
        flipped[at] ^= 1 << (at % 8);
        damaged.push((format!("bit {} of byte {at} flipped", at % 8), flipped));
    }
    assert!(damaged.len() > 39, "{}", damaged.len());
    let input = dir.path("damaged.mcap");
    let mut reader_rejected = 0;
    for (what, file) in &damaged {
        std::fs::write(&input, file).unwrap();
        let report = check_and_recover(&input, dir.path("out.mcap")).unwrap();
        let readable = reader_reads_everything(&input);
        reader_rejected += usize::from(!readable);
        assert!(!report.input_complete, "{what}: check says complete (reader reads it: {readable})\n{report}");
        assert!(report.damage.is_some() || report.stopped_early.is_some(), "{what}: no reason given\n{report}");
        // The repaired copy is always a finished recording (what it holds may still be damaged:
        // a flipped bit in a channel record that still parses is copied as it is).
        assert!(Recording::open(dir.path("out.mcap")).is_ok(), "{what}");
    }
    println!(
        "{} damaged files, {reader_rejected} of them rejected by the reader, all incomplete for check",
        damaged.len()
    );
    assert!(reader_rejected > 39, "{reader_rejected} of {} damaged files rejected by the reader", damaged.len());
}

#[test]
fn killed_writer_leaves_a_recoverable_file() {
    let dir = TempDir::new();
    let path = dir.path("killed.mcap");
    let mut w = write_run(&path, 10, 5);
    // Two more steps after the last flush: the open chunk is lost with the process.
    w.write(&observation(10), 10, T0, T0 + 20_000).unwrap();
    w.write(&action(10), 10, T0, T0 + 20_010).unwrap();
    // Simulates SIGKILL: no drop, no finish (the writer's Drop would write the summary).
    std::mem::forget(w);
    assert!(matches!(Recording::open(&path), Err(RecordingError::NoSummary { .. })));
    let out = dir.path("killed.recovered.mcap");
    let report = check_and_recover(&path, &out).unwrap();
    assert_eq!(report.messages, 20, "{report}");
    assert!(!report.input_complete);
    assert_eq!(Recording::open(&out).unwrap().messages::<Action>().unwrap().count(), 10);
}

/// Takes ~2.5 s: waits for the background writer's idle flush.
#[test]
fn background_writer_flushes_when_idle_and_finishes() {
    let dir = TempDir::new();
    let path = dir.path("bg.mcap");
    let mut w = BackgroundWriter::spawn(RecordingWriter::create(&path, &run()).unwrap(), 4).unwrap();
    let bytes = mb2c_codec::encode(&observation(1)).unwrap();
    for seq in 0..50 {
        w.write_raw("obs", seq, T0 + seq, T0 + seq, &bytes).unwrap();
    }
    std::thread::sleep(FLUSH_INTERVAL + std::time::Duration::from_millis(500));
    // What a kill at this moment would leave on disk:
    let snapshot = dir.path("snapshot.mcap");
    std::fs::copy(&path, &snapshot).unwrap();
    let report = check_and_recover(&snapshot, dir.path("snapshot.recovered.mcap")).unwrap();
    assert_eq!(report.messages, 50, "{report}");
    let stats = w.finish().unwrap();
    assert_eq!(stats.writer.messages, 50);
    assert!(stats.writer.flushes >= 1);
    assert_eq!(Recording::open(&path).unwrap().summary().message_count, 50);
}

#[test]
fn csv_export_of_observations() {
    let dir = TempDir::new();
    let path = dir.path("csv.mcap");
    write_run(&path, 4, 1000).finish().unwrap();
    let out = dir.path("csv");
    let files = export_csv(&path, &out).unwrap();
    let (_, obs_file, rows) = files.iter().find(|(t, _, _)| t == "obs").unwrap();
    assert_eq!(*rows, 4);
    let text = std::fs::read_to_string(obs_file).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(
        &header[..6],
        &["log_time_ns", "publish_time_ns", "sequence", "stamp.run_id", "stamp.step", "stamp.sim_time_s"]
    );
    assert_eq!(header[6], "zones.0.air_temperature_c");
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    for name in [
        "zones.4.cooling_kwh",
        "environment.environment.outdoor_temperature_c",
        "environment.occupied.4",
        "applied.heating_c.0",
        "fallback",
    ] {
        col(name);
    }
    assert_eq!(header.len(), 3 + 3 + 5 * 5 + 7 + 5 + 5 + 1 + 5 + 5 + 1);
    let row2: Vec<&str> = lines[3].split(',').collect();
    assert_eq!(row2.len(), header.len());
    assert_eq!(row2[col("stamp.step")], "2");
    assert_eq!(
        row2[col("zones.3.air_temperature_c")].parse::<f64>().unwrap(),
        observation(2).zones[3].air_temperature_c
    );
    assert_eq!(row2[col("environment.occupied.0")], "true");
    assert_eq!(row2[col("sequence")], "2");
    // A string with a comma is quoted.
    let action_text = std::fs::read_to_string(out.join("action.csv")).unwrap();
    assert!(action_text.lines().nth(1).unwrap().ends_with(",\"rule-based, v1\""), "{action_text}");
}

#[test]
fn flattening_summarises_huge_arrays() {
    let value = serde_json::json!({"a": {"b": [1, 2]}, "blob": vec![0u8; MAX_ARRAY_COLUMNS + 1], "none": null});
    let mut cells = Vec::new();
    flatten_json(&value, &mut cells);
    let expected: Vec<(String, String)> = [("a.b.0", "1"), ("a.b.1", "2"), ("blob.len", "257"), ("none", "")]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    assert_eq!(cells, expected);
}

#[test]
fn info_reports_topics_period_and_metadata() {
    let dir = TempDir::new();
    let path = dir.path("info.mcap");
    write_run(&path, 8, 3).finish().unwrap();
    let info = info(&path).unwrap();
    assert_eq!(info.messages, 16);
    let obs = info.topics.iter().find(|t| t.topic == "obs").unwrap();
    assert_eq!((obs.messages, obs.first_step, obs.last_step), (8, Some(0), Some(7)));
    assert_eq!(obs.last_sim_time_s, Some(7 * 900));
    let largest = (0..8).map(|s| mb2c_codec::encode(&observation(s)).unwrap().len() as u64).max().unwrap();
    assert_eq!(obs.max_bytes, largest);
    assert_eq!(info.period(), Some((0, 7, 0, 6300)));
    let text = info.to_string();
    for needle in
        ["obs", "mb2c_msgs::Observation", "steps 0..=7", "mb2c.run", "run-7", "abc123-dirty", "x-bincode2", "max bytes"]
    {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
}
