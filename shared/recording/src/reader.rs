//! Reading finished recordings: metadata, summary, messages in log-time order (raw or typed).

use crate::{BINCODE_ENCODING, RUN_METADATA_NAME, RecordingError, Result, RunMetadata, io_err, mcap_err};
use mb2c_codec::CodecError;
use mb2c_msgs::Message;
use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One recorded message with its channel.
#[derive(Debug, Clone)]
pub struct RawMessage {
    pub channel: Arc<mcap::Channel<'static>>,
    pub sequence: u32,
    /// Receive time at the recorder (ns since the Unix epoch).
    pub log_time: u64,
    /// Publisher's send time (ns since the Unix epoch).
    pub publish_time: u64,
    /// The bytes exactly as they crossed the bus.
    pub data: Vec<u8>,
}

impl RawMessage {
    /// Bus topic (the MCAP topic without its leading '/').
    pub fn topic(&self) -> &str {
        self.channel.topic.trim_start_matches('/')
    }
    /// Schema name (the message type), or "" for schema-less channels.
    pub fn type_name(&self) -> &str {
        self.channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("")
    }
    pub fn message_encoding(&self) -> &str {
        &self.channel.message_encoding
    }
    /// The channel's `schema_version` metadata, if it has one.
    pub fn schema_version(&self) -> Option<u16> {
        self.channel.metadata.get("schema_version").and_then(|v| v.parse().ok())
    }
}

/// Decodes a recorded payload of `M` written with schema `version` (the channel's; `None`: no
/// version recorded, read as this build's): this build's layout, or [`Message::Previous`]
/// converted when it is `M`'s previous version.
pub(crate) fn decode_recorded<M: Message>(version: Option<u16>, bytes: &[u8]) -> std::result::Result<M, CodecError> {
    if version.is_some() && version == M::PREVIOUS_VERSION {
        Ok(mb2c_codec::decode::<M::Previous>(bytes)?.into())
    } else {
        mb2c_codec::decode::<M>(bytes)
    }
}

/// Per-topic part of [`RecordingSummary`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    pub topic: String,
    pub type_name: String,
    pub message_encoding: String,
    pub schema_version: Option<u16>,
    pub codec: Option<String>,
    pub message_count: u64,
}

/// What a recording holds, from its statistics record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingSummary {
    pub topics: Vec<TopicSummary>,
    pub message_count: u64,
    pub chunk_count: u32,
    pub attachment_count: u32,
    pub metadata_count: u32,
    /// First and last log time (ns since the epoch); 0 when empty.
    pub start_log_time: u64,
    pub end_log_time: u64,
}

/// A finished MCAP recording, loaded into memory.
pub struct Recording {
    path: PathBuf,
    bytes: Vec<u8>,
    summary: mcap::Summary,
    metadata: Vec<mcap::records::Metadata>,
}

impl std::fmt::Debug for Recording {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recording").field("path", &self.path).field("bytes", &self.bytes.len()).finish()
    }
}

pub(crate) fn normalise_topic(topic: &str) -> String {
    format!("/{}", topic.trim_start_matches('/'))
}

impl Recording {
    /// Opens a finished recording (one with a summary section). An unfinished one (a killed
    /// writer) gives [`RecordingError::NoSummary`]: run [`crate::check_and_recover`] first.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let bytes = std::fs::read(&path).map_err(io_err(&path))?;
        let summary = match mcap::Summary::read(&bytes) {
            Ok(Some(summary)) => summary,
            Ok(None) => return Err(RecordingError::NoSummary { path }),
            // A file cut short has no valid footer: same advice.
            Err(mcap::McapError::BadMagic) | Err(mcap::McapError::UnexpectedEof) => {
                return Err(RecordingError::NoSummary { path });
            }
            Err(e) => return Err(mcap_err(&path)(e)),
        };
        // Decompression allocates a chunk index's uncompressed size before anything is checked:
        // a flipped bit in the summary asked for 35 TB and aborted `info` (found by the fuzz
        // harness). The writer's chunks hold ~2 s of messages.
        if let Some(index) = summary.chunk_indexes.iter().find(|c| c.uncompressed_size > MAX_CHUNK_UNCOMPRESSED_BYTES) {
            return Err(RecordingError::Invalid {
                path,
                reason: format!(
                    "the chunk at offset {} claims {} uncompressed bytes (at most {MAX_CHUNK_UNCOMPRESSED_BYTES})",
                    index.chunk_start_offset, index.uncompressed_size
                ),
            });
        }
        let mut metadata = Vec::with_capacity(summary.metadata_indexes.len());
        for index in &summary.metadata_indexes {
            metadata.push(mcap::read::metadata(&bytes, index).map_err(mcap_err(&path))?);
        }
        Ok(Self { path, bytes, summary, metadata })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The whole file.
    pub(crate) fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// All metadata records, in file order.
    pub fn metadata(&self) -> &[mcap::records::Metadata] {
        &self.metadata
    }

    /// The `mb2c.run` record, if present.
    pub fn run_metadata(&self) -> Result<Option<RunMetadata>> {
        self.metadata
            .iter()
            .find(|m| m.name == RUN_METADATA_NAME)
            .map(|m| RunMetadata::from_map(&self.path, &m.metadata))
            .transpose()
    }

    pub fn mcap_summary(&self) -> &mcap::Summary {
        &self.summary
    }

    /// Topics with counts, and the time range.
    pub fn summary(&self) -> RecordingSummary {
        let stats = self.summary.stats.clone().unwrap_or_default();
        let mut channels: Vec<_> = self.summary.channels.values().collect();
        channels.sort_by_key(|c| c.id);
        let topics = channels
            .into_iter()
            .map(|c| TopicSummary {
                topic: c.topic.trim_start_matches('/').to_string(),
                type_name: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                message_encoding: c.message_encoding.clone(),
                schema_version: c.metadata.get("schema_version").and_then(|v| v.parse().ok()),
                codec: c.metadata.get("codec").cloned(),
                message_count: stats.channel_message_counts.get(&c.id).copied().unwrap_or(0),
            })
            .collect();
        RecordingSummary {
            topics,
            message_count: stats.message_count,
            chunk_count: stats.chunk_count,
            attachment_count: stats.attachment_count,
            metadata_count: stats.metadata_count,
            start_log_time: stats.message_start_time,
            end_log_time: stats.message_end_time,
        }
    }

    /// Messages of `topics` (bus names like `obs` or MCAP names like `/obs`; empty = all) in
    /// log-time order (ties in file order).
    pub fn raw_messages(&self, topics: &[&str]) -> Result<RawMessages<'_>> {
        let mut options = IndexedReaderOptions::new().with_order(ReadOrder::LogTime);
        if !topics.is_empty() {
            options = options.include_topics(topics.iter().map(|t| normalise_topic(t)));
        }
        let reader = IndexedReader::new_with_options(&self.summary, options).map_err(mcap_err(&self.path))?;
        Ok(RawMessages { recording: self, reader, done: false })
    }

    /// Decoded messages of `M`'s topic, in log-time order. The channel's schema name must be
    /// `M`'s and its version `M`'s or `M`'s previous one (converted, see [`Message::Previous`]);
    /// a payload that does not decode is an error naming the file, the topic and the sequence
    /// number.
    pub fn messages<M: Message>(&self) -> Result<Messages<'_, M>> {
        for channel in self.summary.channels.values() {
            if channel.topic != normalise_topic(M::TOPIC) {
                continue;
            }
            let invalid = |reason: String| RecordingError::Invalid { path: self.path.clone(), reason };
            let type_name = channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
            if type_name != M::TYPE_NAME || channel.message_encoding != BINCODE_ENCODING {
                return Err(invalid(format!(
                    "topic {:?} holds {type_name:?} as {:?}, not {} as {BINCODE_ENCODING}",
                    M::TOPIC,
                    channel.message_encoding,
                    M::TYPE_NAME
                )));
            }
            let version = channel.metadata.get("schema_version").map(String::as_str).unwrap_or("?");
            let readable = |v: Option<u16>| v.is_some_and(|v| version == v.to_string());
            if !readable(Some(M::SCHEMA_VERSION)) && !readable(M::PREVIOUS_VERSION) {
                let previous = M::PREVIOUS_VERSION.map(|v| format!(" (and {v})")).unwrap_or_default();
                return Err(invalid(format!(
                    "topic {:?} was recorded with schema version {version}, this build reads version {}{previous}",
                    M::TOPIC,
                    M::SCHEMA_VERSION
                )));
            }
        }
        Ok(Messages { raw: self.raw_messages(&[M::TOPIC])?, _message: PhantomData })
    }
}

/// Largest uncompressed chunk the reader accepts (the same bound as recovery's record limit).
const MAX_CHUNK_UNCOMPRESSED_BYTES: u64 = 1 << 30;

/// Iterator over [`RawMessage`]s (see [`Recording::raw_messages`]).
pub struct RawMessages<'r> {
    recording: &'r Recording,
    reader: IndexedReader,
    done: bool,
}

impl Iterator for RawMessages<'_> {
    type Item = Result<RawMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let path = &self.recording.path;
        loop {
            let event = match self.reader.next_event()? {
                Ok(event) => event,
                Err(e) => {
                    self.done = true;
                    return Some(Err(mcap_err(path)(e)));
                }
            };
            match event {
                IndexedReadEvent::ReadChunkRequest { offset, length } => {
                    let bytes = &self.recording.bytes;
                    let start = offset as usize;
                    let Some(chunk) = start.checked_add(length).and_then(|end| bytes.get(start..end)) else {
                        self.done = true;
                        return Some(Err(RecordingError::Invalid {
                            path: path.clone(),
                            reason: format!("chunk index points outside the file (offset {offset}, length {length})"),
                        }));
                    };
                    if let Err(e) = self.reader.insert_chunk_record_data(offset, chunk) {
                        self.done = true;
                        return Some(Err(mcap_err(path)(e)));
                    }
                }
                IndexedReadEvent::Message { header, data } => {
                    let Some(channel) = self.recording.summary.channels.get(&header.channel_id) else {
                        self.done = true;
                        return Some(Err(RecordingError::Invalid {
                            path: path.clone(),
                            reason: format!("message on unknown channel {}", header.channel_id),
                        }));
                    };
                    return Some(Ok(RawMessage {
                        channel: channel.clone(),
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.to_vec(),
                    }));
                }
            }
        }
    }
}

/// Iterator over decoded messages (see [`Recording::messages`]).
pub struct Messages<'r, M> {
    raw: RawMessages<'r>,
    _message: PhantomData<fn() -> M>,
}

impl<M: Message> Iterator for Messages<'_, M> {
    type Item = Result<(RawMessage, M)>;

    fn next(&mut self) -> Option<Self::Item> {
        let raw = match self.raw.next()? {
            Ok(raw) => raw,
            Err(e) => return Some(Err(e)),
        };
        Some(match decode_recorded::<M>(raw.schema_version(), &raw.data) {
            Ok(message) => Ok((raw, message)),
            Err(source) => Err(RecordingError::Decode {
                path: self.raw.recording.path.clone(),
                topic: M::TOPIC.into(),
                sequence: raw.sequence,
                source,
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::decode_recorded;
    use mb2c_msgs::{Latency, Plan, PlanDisagreement, Stamp};

    fn plan(disagreement: Option<PlanDisagreement>) -> Plan {
        Plan {
            stamp: Stamp { run_id: "r".into(), step: 3, sim_time_s: 2700 },
            planner: "mppi".into(),
            sequence: Vec::new(),
            iterations: 1,
            samples: 10,
            cost_min: 1.0,
            cost_mean: 2.0,
            cost_max: 3.0,
            effective_sample_size: 4.5,
            model_version: 2,
            latency: Latency::default(),
            noise_seed: 7,
            fallback: None,
            disagreement,
        }
    }

    /// A plan of schema version 2 is this one's without the trailing `disagreement` (bincode
    /// writes `None` as one 0 byte): read as version 2 it is the plan with no disagreement, read
    /// as version 3 it is cut short.
    #[test]
    fn plans_of_the_previous_schema_version_still_read() {
        let current = mb2c_codec::encode(&plan(None)).unwrap();
        let v2 = &current[..current.len() - 1];
        assert_eq!(decode_recorded::<Plan>(Some(2), v2).unwrap(), plan(None));
        assert_eq!(decode_recorded::<Plan>(Some(3), &current).unwrap(), plan(None));
        assert_eq!(decode_recorded::<Plan>(None, &current).unwrap(), plan(None));
        assert!(decode_recorded::<Plan>(Some(3), v2).is_err());
        let with = plan(Some(PlanDisagreement { horizon_sum: 0.5, first_step: 0.01 }));
        assert_eq!(decode_recorded::<Plan>(Some(3), &mb2c_codec::encode(&with).unwrap()).unwrap(), with);
    }
}
