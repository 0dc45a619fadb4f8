//! MCAP recording of the mb2c bus: writing, reading, recovery of damaged files, CSV export, a
//! Foxglove export (JSON payloads on the simulated clock, [`export_foxglove`]) and a summary for
//! the CLI.
//!
//! # File format
//! - Profile `mb2c`; zstd-compressed chunks of at most 1 MiB; chunk/message/metadata indexes,
//!   statistics and CRCs on. The writer closes the current chunk at least every
//!   [`FLUSH_INTERVAL`], so a killed recorder loses at most the last couple of seconds.
//! - One **schema** per message type: name = `M::TYPE_NAME`, encoding `jsonschema`, data = the
//!   type's JSON Schema (`mb2c_msgs::json_schema`).
//! - One **channel** per topic: topic = `/` + `M::TOPIC`, message encoding
//!   [`BINCODE_ENCODING`] (`x-bincode2`), metadata `codec` = `mb2c_codec::CODEC_ID`,
//!   `schema_version`, `type`, `iceoryx2.service` (the bus service name).
//! - Message data = **the exact bytes that crossed the bus**; `sequence` = bus header `seq`
//!   (truncated to u32), `publish_time` = bus header publish time, `log_time` = receive time (ns
//!   since the Unix epoch).
//! - Optional raw `f32` channels ([`F32_ENCODING`], `x-f32le`, no schema, shape/layout in the
//!   channel metadata) for batch topics recorded in full.
//! - A metadata record [`RUN_METADATA_NAME`] (`mb2c.run`) written first: run id, seed, scenario
//!   TOML, git revision, crate versions, start time (see [`RunMetadata`]).

mod csv;
mod dispatch;
mod foxglove;
mod info;
mod reader;
mod recover;
mod writer;

pub use csv::{MAX_ARRAY_COLUMNS, export_csv, flatten_json};
pub use dispatch::{decode_json, decode_stamp};
pub use foxglove::{
    FOXGLOVE_METADATA_NAME, FoxgloveExport, FoxgloveTopic, JSON_ENCODING, admit_null_numbers, export_foxglove,
    simulated_unix_ns,
};
pub use info::{Info, TopicInfo, info};
pub use reader::{Messages, RawMessage, RawMessages, Recording, RecordingSummary, TopicSummary};
pub use recover::{RecoveryReport, TopicRecovery, check_and_recover};
pub use writer::{BackgroundWriter, BackgroundWriterStats, RecordingWriter, WriterStats};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Channel message encoding of bincode payloads (no registered encoding exists, hence `x-`).
pub const BINCODE_ENCODING: &str = "x-bincode2";
/// Channel message encoding of raw little-endian `f32` arrays.
pub const F32_ENCODING: &str = "x-f32le";
/// Schema encoding of the message types' schemas.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Name of the run metadata record.
pub const RUN_METADATA_NAME: &str = "mb2c.run";
/// MCAP header profile.
pub const PROFILE: &str = "mb2c";
/// The writer closes the open chunk (and flushes the file) at least this often.
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

/// Errors of this crate; each names the file and, where it applies, the topic and sequence.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: MCAP error: {source}")]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("{path}: topic {topic:?}, sequence {sequence}: cannot decode: {source}")]
    Decode {
        path: PathBuf,
        topic: String,
        sequence: u32,
        #[source]
        source: mb2c_codec::CodecError,
    },
    #[error(
        "{path}: the file has no summary section (its writer did not finish, e.g. it was killed); run check_and_recover on it first"
    )]
    NoSummary { path: PathBuf },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("{path}: topic {topic:?} is not recorded by this writer (known: {known})")]
    UnknownTopic { path: PathBuf, topic: String, known: String },
    #[error("the background writer of {path} stopped: {reason}")]
    WriterGone { path: PathBuf, reason: String },
}

pub type Result<T, E = RecordingError> = std::result::Result<T, E>;

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RecordingError + '_ {
    move |source| RecordingError::Io { path: path.to_path_buf(), source }
}

pub(crate) fn mcap_err(path: &Path) -> impl FnOnce(mcap::McapError) -> RecordingError + '_ {
    move |source| RecordingError::Mcap { path: path.to_path_buf(), source }
}

/// Run-level context stored in the `mb2c.run` metadata record.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RunMetadata {
    pub run_id: String,
    pub seed: u64,
    /// The scenario file's full text.
    pub scenario_toml: String,
    /// `git describe`-style revision (with `-dirty` if the tree had changes), or empty.
    pub git_revision: String,
    /// Start of the run, ns since the Unix epoch (wall clock).
    pub start_time_ns: u64,
    /// Crate name → version of the binaries that produced the run.
    pub crate_versions: BTreeMap<String, String>,
    /// Anything else worth keeping (host, command line, …).
    pub extra: BTreeMap<String, String>,
}

impl RunMetadata {
    /// The record's key/value form. Crate versions become `version.<crate>`, extras `extra.<key>`.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut map = BTreeMap::new();
        map.insert("run_id".into(), self.run_id.clone());
        map.insert("seed".into(), self.seed.to_string());
        map.insert("scenario_toml".into(), self.scenario_toml.clone());
        map.insert("git_revision".into(), self.git_revision.clone());
        map.insert("start_time_ns".into(), self.start_time_ns.to_string());
        map.insert("codec".into(), mb2c_codec::CODEC_ID.into());
        for (k, v) in &self.crate_versions {
            map.insert(format!("version.{k}"), v.clone());
        }
        for (k, v) in &self.extra {
            map.insert(format!("extra.{k}"), v.clone());
        }
        map
    }

    /// Parses the record written by [`Self::to_map`]; `path` only names the file in errors.
    pub fn from_map(path: &Path, map: &BTreeMap<String, String>) -> Result<Self> {
        let invalid = |reason: String| RecordingError::Invalid { path: path.to_path_buf(), reason };
        let get = |key: &str| {
            map.get(key).cloned().ok_or_else(|| invalid(format!("{RUN_METADATA_NAME}: missing key {key:?}")))
        };
        let number = |key: &str| -> Result<u64> {
            get(key)?
                .parse()
                .map_err(|e| invalid(format!("{RUN_METADATA_NAME}: key {key:?} is not an unsigned integer: {e}")))
        };
        let mut crate_versions = BTreeMap::new();
        let mut extra = BTreeMap::new();
        for (k, v) in map {
            if let Some(name) = k.strip_prefix("version.") {
                crate_versions.insert(name.to_string(), v.clone());
            } else if let Some(name) = k.strip_prefix("extra.") {
                extra.insert(name.to_string(), v.clone());
            }
        }
        Ok(Self {
            run_id: get("run_id")?,
            seed: number("seed")?,
            scenario_toml: get("scenario_toml")?,
            git_revision: get("git_revision")?,
            start_time_ns: number("start_time_ns")?,
            crate_versions,
            extra,
        })
    }
}
