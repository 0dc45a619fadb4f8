//! Recovery of damaged or truncated recordings (a killed recorder leaves no summary and maybe a
//! partial last chunk).

use crate::{RecordingError, Result, io_err, mcap_err};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Read};
use std::path::{Path, PathBuf};

/// What survived of one topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicRecovery {
    pub messages: u64,
    pub first_log_time: u64,
    pub last_log_time: u64,
}

/// Outcome of [`check_and_recover`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecoveryReport {
    pub input: PathBuf,
    pub output: PathBuf,
    /// The input is intact: every record parses, every chunk, the data section and the summary
    /// section match their CRCs, the footer and the end magic are in place with nothing after
    /// them, and the reader (`info`, `export`, `train`) reads every message through the summary's
    /// indexes. Recovery then only re-wrote it.
    pub input_complete: bool,
    /// Why the input is not complete although its records could be read (a damaged summary,
    /// footer or end magic, bytes after the end, …), if that is the case.
    pub damage: Option<String>,
    /// Why reading stopped before the footer (truncation, a corrupt chunk, …), if it did.
    pub stopped_early: Option<String>,
    /// Bytes of the input read before recovery stopped.
    pub bytes_read: u64,
    pub input_bytes: u64,
    pub messages: u64,
    pub per_topic: BTreeMap<String, TopicRecovery>,
    /// Latest log time among the recovered messages (ns since the epoch): the data is complete up
    /// to here.
    pub intact_until_log_time: u64,
    pub metadata_records: u64,
    pub attachments: u64,
}

impl std::fmt::Display for RecoveryReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "input:  {} ({} bytes, {})",
            self.input.display(),
            self.input_bytes,
            if self.input_complete { "complete" } else { "incomplete" }
        )?;
        if let Some(reason) = &self.damage {
            writeln!(f, "        damaged: {reason}")?;
        }
        if let Some(reason) = &self.stopped_early {
            writeln!(f, "        stopped after reading {} bytes: {reason}", self.bytes_read)?;
        }
        writeln!(f, "output: {}", self.output.display())?;
        writeln!(
            f,
            "recovered {} messages, {} metadata records, {} attachments; intact until log time {} ns",
            self.messages, self.metadata_records, self.attachments, self.intact_until_log_time
        )?;
        for (topic, t) in &self.per_topic {
            writeln!(
                f,
                "  {topic:<12} {:>9} messages, log time {} .. {}",
                t.messages, t.first_log_time, t.last_log_time
            )?;
        }
        Ok(())
    }
}

/// Reads `input` as far as it is intact — every record up to the first damaged or missing one;
/// a chunk counts only if it is complete and its CRC matches — and writes everything readable to
/// `output` as a valid, finished recording (fresh indexes and statistics). Works on finished files
/// too (then it is a verified copy).
pub fn check_and_recover(input: impl AsRef<Path>, output: impl AsRef<Path>) -> Result<RecoveryReport> {
    let input = input.as_ref();
    let output = output.as_ref();
    if input == output {
        return Err(RecordingError::Invalid {
            path: output.into(),
            reason: "output must differ from the input".into(),
        });
    }
    let mut file = File::open(input).map_err(io_err(input))?;
    let input_bytes = file.metadata().map_err(io_err(input))?.len();
    let out_file = File::create(output).map_err(io_err(output))?;
    let writer = mcap::WriteOptions::new()
        .profile(crate::PROFILE)
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(BufWriter::new(out_file))
        .map_err(mcap_err(output))?;

    let mut salvage = Salvage {
        writer,
        schemas: HashMap::new(),
        channels: HashMap::new(),
        footer_seen: false,
        report: RecoveryReport { input: input.into(), output: output.into(), input_bytes, ..Default::default() },
    };
    // A partial chunk must not yield anything: validate each chunk before reading from it.
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(1 << 30);
    let mut reader = LinearReader::new_with_options(options);
    let mut consumed: u64 = 0;
    let mut at_eof = false;

    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(event) => event,
            Err(e) => {
                salvage.report.stopped_early = Some(format!("unreadable record: {e}"));
                break;
            }
        };
        match event {
            LinearReadEvent::ReadRequest(n) => {
                if at_eof {
                    salvage.report.stopped_early = Some("the file ends inside a record (truncated)".into());
                    break;
                }
                let buf = reader.insert(n);
                let read = file.read(buf).map_err(io_err(input))?;
                reader.notify_read(read);
                consumed += read as u64;
                at_eof = read == 0;
            }
            LinearReadEvent::Record { data, opcode } => {
                let record = match mcap::parse_record(opcode, data) {
                    Ok(record) => record,
                    Err(e) => {
                        salvage.report.stopped_early =
                            Some(format!("record with opcode {opcode:#04x} does not parse: {e}"));
                        break;
                    }
                };
                salvage.record(record).map_err(mcap_err(output))?;
            }
        }
    }
    let Salvage { mut writer, mut report, footer_seen, .. } = salvage;
    report.bytes_read = consumed;
    if !footer_seen && report.stopped_early.is_none() {
        report.stopped_early = Some("the file ends without a footer (its writer did not finish)".into());
    }
    if footer_seen && report.stopped_early.is_none() {
        match verify(input, report.messages) {
            Ok(()) => report.input_complete = true,
            Err(reason) => report.damage = Some(reason),
        }
    }
    writer.finish().map_err(mcap_err(output))?;
    drop(writer);
    tracing::info!(input = %input.display(), output = %output.display(), messages = report.messages, "recovered recording");
    Ok(report)
}

/// The recovered file being written, with the input's schema and channel ids mapped to the
/// output's, and what was recovered so far.
struct Salvage {
    writer: mcap::Writer<BufWriter<File>>,
    /// Input schema id → output schema id.
    schemas: HashMap<u16, u16>,
    /// Input channel id → (output channel id, topic without the leading '/').
    channels: HashMap<u16, (u16, String)>,
    footer_seen: bool,
    report: RecoveryReport,
}

impl Salvage {
    /// Copies one record of the input (indexes, statistics and summary records are skipped: the
    /// writer regenerates them).
    fn record(&mut self, record: Record<'_>) -> mcap::McapResult<()> {
        let (writer, report) = (&mut self.writer, &mut self.report);
        match record {
            Record::Schema { header, data } => {
                let id = writer.add_schema(&header.name, &header.encoding, &data)?;
                self.schemas.insert(header.id, id);
            }
            Record::Channel(channel) => {
                // Schema 0 = no schema; an unknown schema id means the schema record was lost.
                let schema_id =
                    if channel.schema_id == 0 { Some(0) } else { self.schemas.get(&channel.schema_id).copied() };
                if let Some(schema_id) = schema_id {
                    let id =
                        writer.add_channel(schema_id, &channel.topic, &channel.message_encoding, &channel.metadata)?;
                    self.channels.insert(channel.id, (id, channel.topic.trim_start_matches('/').to_string()));
                }
            }
            Record::Message { header, data } => {
                if let Some((id, topic)) = self.channels.get(&header.channel_id) {
                    writer
                        .write_to_known_channel(&mcap::records::MessageHeader { channel_id: *id, ..header }, &data)?;
                    report.messages += 1;
                    let t = report.per_topic.entry(topic.clone()).or_default();
                    if t.messages == 0 {
                        t.first_log_time = header.log_time;
                    }
                    t.messages += 1;
                    t.first_log_time = t.first_log_time.min(header.log_time);
                    t.last_log_time = t.last_log_time.max(header.log_time);
                    report.intact_until_log_time = report.intact_until_log_time.max(header.log_time);
                }
            }
            Record::Metadata(metadata) => {
                writer.write_metadata(&metadata)?;
                report.metadata_records += 1;
            }
            Record::Attachment { header, data, .. } => {
                writer.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data: Cow::Borrowed(&data),
                })?;
                report.attachments += 1;
            }
            Record::Footer(_) => self.footer_seen = true,
            // Indexes, statistics and summary records are regenerated by the writer.
            _ => {}
        }
        Ok(())
    }
}

/// The checks that make a finished file "complete" beyond what recovery needs: a strict linear
/// pass (end magic, nothing after it, data-section and summary-section CRCs) and the reader's own
/// path (the summary, then every message through the chunk indexes), which must yield the
/// `messages` the linear pass found. The reader is what `info`, `export` and `train` use, so a
/// file called complete here is one they accept.
fn verify(path: &Path, messages: u64) -> std::result::Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read it again: {e}"))?;
    let options = LinearReaderOptions::default()
        .with_check_finishes_after_end_magic(true)
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_record_length_limit(1 << 30);
    let mut reader = LinearReader::new_with_options(options);
    let mut offset = 0usize;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| format!("{e}"))? {
            LinearReadEvent::ReadRequest(n) => {
                let take = n.min(bytes.len() - offset);
                reader.insert(take).copy_from_slice(&bytes[offset..offset + take]);
                reader.notify_read(take);
                offset += take;
            }
            LinearReadEvent::Record { data, opcode } => {
                mcap::parse_record(opcode, data).map_err(|e| format!("record with opcode {opcode:#04x}: {e}"))?;
            }
        }
    }
    let recording = crate::Recording::open(path).map_err(|e| format!("the reader rejects it: {e}"))?;
    let mut read = 0u64;
    for message in recording.raw_messages(&[]).map_err(|e| format!("the reader rejects it: {e}"))? {
        message.map_err(|e| format!("the reader rejects it: {e}"))?;
        read += 1;
    }
    if read != messages || recording.summary().message_count != messages {
        return Err(format!(
            "the summary indexes {read} messages and counts {}, the data section holds {messages}",
            recording.summary().message_count
        ));
    }
    Ok(())
}
