//! Foxglove export: the recording's messages re-encoded as JSON, on the simulated clock.
//!
//! Foxglove cannot decode the recorder's `x-bincode2` payloads, but it reads JSON messages
//! described by JSON Schemas, which every mb2c recording already carries. The export writes one
//! channel per bincode topic with message encoding [`JSON_ENCODING`] and the topic's recorded
//! schema (encoding `jsonschema`), and every message's JSON form (serde's: structs are objects,
//! unit enum variants their name as a string, `Option::None` null, tuples arrays, byte vectors
//! arrays of numbers).
//!
//! # Time
//! Log and publish times are the message's simulated instant, `stamp.sim_time_s`, counted from
//! 1 January 00:00 of the episode's first year (`building.start_year`) and written as Unix
//! nanoseconds, so Foxglove's time axis shows the simulated days. The simulator's clock is local
//! standard time without time zone: Foxglove shows it as UTC. A recording without a `building`
//! message counts from 1970.
//!
//! # Non-finite numbers
//! JSON has no NaN or infinity; serde_json writes them as `null`. mb2c's messages normally hold
//! finite numbers only (setpoints are validated, the planner's cost statistics skip invalid
//! samples), but a diverging model's `prediction` or a faulty build could put NaN in one. So that
//! such a message still validates against its channel's schema (and Foxglove plots a gap), the exported schema is the recorded one with `null` admitted wherever a `number` is
//! (the only change; integers, strings and structure are untouched): `null` in a number field
//! means "not finite". Finite data validates against the recorded schema unchanged (tested).

use crate::dispatch::{decode_json, decode_stamp};
use crate::reader::Recording;
use crate::{BINCODE_ENCODING, PROFILE, RecordingError, Result, SCHEMA_ENCODING, io_err, mcap_err};
use mb2c_msgs::BuildingInfo;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Message encoding of the exported channels (Foxglove's name for JSON).
pub const JSON_ENCODING: &str = "json";
/// Metadata record of the export describing its time base.
pub const FOXGLOVE_METADATA_NAME: &str = "mb2c.foxglove";

/// One exported topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoxgloveTopic {
    /// MCAP topic (with the leading '/').
    pub topic: String,
    pub type_name: String,
    pub messages: u64,
}

/// What [`export_foxglove`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoxgloveExport {
    pub path: PathBuf,
    pub topics: Vec<FoxgloveTopic>,
    pub messages: u64,
    /// Topics not exported (raw `f32` batches: no schema Foxglove could use), with their counts.
    pub skipped: Vec<(String, u64)>,
    /// The calendar year simulated time counts from.
    pub epoch_year: i32,
}

/// The recorded schema with `null` admitted wherever a `number` is (see the module docs).
pub fn admit_null_numbers(schema: &mut Value) {
    match schema {
        Value::Object(map) => {
            match map.get_mut("type") {
                Some(t) if *t == "number" => *t = serde_json::json!(["number", "null"]),
                Some(Value::Array(types))
                    if types.iter().any(|t| t == "number") && !types.iter().any(|t| t == "null") =>
                {
                    types.push(Value::from("null"));
                }
                _ => {}
            }
            // Property names are data, not keywords: a property called "type" is walked like any.
            for value in map.values_mut() {
                admit_null_numbers(value);
            }
        }
        Value::Array(items) => items.iter_mut().for_each(admit_null_numbers),
        _ => {}
    }
}

/// Unix nanoseconds of `sim_time_s` seconds after 1 January 00:00 of `year`.
pub fn simulated_unix_ns(year: i32, sim_time_s: u64) -> u64 {
    let days = days_from_civil(i64::from(year), 1, 1);
    // Years before 1970 are clamped to the epoch: MCAP times are unsigned.
    let start_s = (days * 86_400).max(0) as u64;
    start_s.saturating_add(sim_time_s).saturating_mul(1_000_000_000)
}

/// Howard Hinnant's civil date → days since 1970-01-01.
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Writes `out`: every bincode message of the recording at `path` as JSON against its recorded
/// schema (see the module docs), the run metadata and attachments copied.
pub fn export_foxglove(path: impl AsRef<Path>, out: impl AsRef<Path>) -> Result<FoxgloveExport> {
    let (path, out) = (path.as_ref(), out.as_ref());
    let recording = Recording::open(path)?;
    let epoch_year = match recording.messages::<BuildingInfo>()?.next() {
        Some(first) => first?.1.start_year,
        None => 1970,
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    }
    let file = std::fs::File::create(out).map_err(io_err(out))?;
    let mut writer = mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(concat!("mb2c-recording ", env!("CARGO_PKG_VERSION"), " (foxglove export)"))
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(BufWriter::new(file))
        .map_err(mcap_err(out))?;
    let invalid = |reason: String| RecordingError::Invalid { path: path.to_path_buf(), reason };

    // Channels: one per bincode topic, the recorded schema with nulls admitted for numbers.
    let mut channels = HashMap::new();
    let mut topics = Vec::new();
    let mut skipped = Vec::new();
    let summary = recording.summary();
    let mut recorded: Vec<_> = recording.mcap_summary().channels.values().cloned().collect();
    recorded.sort_by_key(|c| c.id);
    for channel in recorded {
        let count =
            summary.topics.iter().find(|t| format!("/{}", t.topic) == channel.topic).map_or(0, |t| t.message_count);
        let Some(schema) = channel.schema.as_ref().filter(|_| channel.message_encoding == BINCODE_ENCODING) else {
            skipped.push((channel.topic.clone(), count));
            continue;
        };
        let mut json: Value = serde_json::from_slice(&schema.data)
            .map_err(|e| invalid(format!("topic {:?}: its schema is not JSON: {e}", channel.topic)))?;
        admit_null_numbers(&mut json);
        let data = serde_json::to_vec(&json).expect("a JSON value serialises");
        let schema_id = writer.add_schema(&schema.name, SCHEMA_ENCODING, &data).map_err(mcap_err(out))?;
        let mut metadata = channel.metadata.clone();
        metadata.insert("source_encoding".into(), channel.message_encoding.clone());
        metadata.remove("codec");
        let id = writer.add_channel(schema_id, &channel.topic, JSON_ENCODING, &metadata).map_err(mcap_err(out))?;
        channels.insert(channel.id, (id, topics.len()));
        topics.push(FoxgloveTopic { topic: channel.topic.clone(), type_name: schema.name.clone(), messages: 0 });
    }

    for record in recording.metadata() {
        writer.write_metadata(record).map_err(mcap_err(out))?;
    }
    writer
        .write_metadata(&mcap::records::Metadata {
            name: FOXGLOVE_METADATA_NAME.into(),
            metadata: BTreeMap::from([
                ("time_base".to_string(), "simulated".to_string()),
                ("epoch_year".to_string(), epoch_year.to_string()),
                ("source".to_string(), path.display().to_string()),
                ("message_encoding".to_string(), JSON_ENCODING.to_string()),
            ]),
        })
        .map_err(mcap_err(out))?;
    for index in &recording.mcap_summary().attachment_indexes {
        let attachment = mcap::read::attachment(recording.bytes(), index).map_err(mcap_err(path))?;
        writer.attach(&attachment).map_err(mcap_err(out))?;
    }

    let mut messages = 0u64;
    for message in recording.raw_messages(&[])? {
        let message = message?;
        let Some(&(channel_id, topic_index)) = channels.get(&message.channel.id) else { continue };
        let decode_err = |source| RecordingError::Decode {
            path: path.to_path_buf(),
            topic: message.topic().into(),
            sequence: message.sequence,
            source,
        };
        let unknown =
            || invalid(format!("topic {:?}: unknown message type {:?}", message.topic(), message.type_name()));
        let stamp = decode_stamp(&message).ok_or_else(unknown)?.map_err(decode_err)?;
        let value = decode_json(&message).ok_or_else(unknown)?.map_err(decode_err)?;
        let time = simulated_unix_ns(epoch_year, stamp.sim_time_s);
        let header =
            mcap::records::MessageHeader { channel_id, sequence: message.sequence, log_time: time, publish_time: time };
        let data = serde_json::to_vec(&value).expect("a JSON value serialises");
        writer.write_to_known_channel(&header, &data).map_err(mcap_err(out))?;
        topics[topic_index].messages += 1;
        messages += 1;
    }
    writer.finish().map_err(mcap_err(out))?;
    Ok(FoxgloveExport { path: out.to_path_buf(), topics, messages, skipped, epoch_year })
}
