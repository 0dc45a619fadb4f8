//! A recording's summary for the CLI (`mb2c info`).

use crate::dispatch::decode_stamp;
use crate::reader::Recording;
use crate::{RUN_METADATA_NAME, Result};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// One topic in [`Info`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub topic: String,
    pub schema_name: String,
    pub message_encoding: String,
    pub schema_version: Option<u16>,
    pub messages: u64,
    /// The largest message's payload, bytes (what the bus's segment for the topic must hold).
    pub max_bytes: u64,
    /// Control step and simulated time (s) of the first and last message (decoded stamps).
    pub first_step: Option<u64>,
    pub last_step: Option<u64>,
    pub first_sim_time_s: Option<u64>,
    pub last_sim_time_s: Option<u64>,
}

/// What [`info`] reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Info {
    pub path: PathBuf,
    pub file_bytes: u64,
    pub messages: u64,
    pub chunks: u32,
    pub attachments: u32,
    pub start_log_time_ns: u64,
    pub end_log_time_ns: u64,
    pub topics: Vec<TopicInfo>,
    /// Metadata records (name → key/value), in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
}

impl Info {
    /// First and last control step and simulated time over the `obs` topic (or all topics if no
    /// observation was recorded).
    pub fn period(&self) -> Option<(u64, u64, u64, u64)> {
        let pick = |t: &&TopicInfo| t.first_step.is_some();
        let topics: Vec<&TopicInfo> = match self.topics.iter().find(|t| t.topic == "obs").filter(pick) {
            Some(obs) => vec![obs],
            None => self.topics.iter().filter(pick).collect(),
        };
        Some((
            topics.iter().filter_map(|t| t.first_step).min()?,
            topics.iter().filter_map(|t| t.last_step).max()?,
            topics.iter().filter_map(|t| t.first_sim_time_s).min()?,
            topics.iter().filter_map(|t| t.last_sim_time_s).max()?,
        ))
    }
}

/// Summarises a finished recording: topics, counts, schema names, period, metadata.
pub fn info(path: impl AsRef<Path>) -> Result<Info> {
    let path = path.as_ref();
    let recording = Recording::open(path)?;
    let summary = recording.summary();
    let mut topics: Vec<TopicInfo> = summary
        .topics
        .iter()
        .map(|t| TopicInfo {
            topic: t.topic.clone(),
            schema_name: t.type_name.clone(),
            message_encoding: t.message_encoding.clone(),
            schema_version: t.schema_version,
            messages: t.message_count,
            max_bytes: 0,
            first_step: None,
            last_step: None,
            first_sim_time_s: None,
            last_sim_time_s: None,
        })
        .collect();
    // First and last message per topic, in log-time order; only their stamps are decoded.
    let mut ends: BTreeMap<String, (crate::RawMessage, crate::RawMessage)> = BTreeMap::new();
    let mut max_bytes: BTreeMap<String, u64> = BTreeMap::new();
    for message in recording.raw_messages(&[])? {
        let message = message?;
        let largest = max_bytes.entry(message.topic().to_string()).or_default();
        *largest = (*largest).max(message.data.len() as u64);
        match ends.get_mut(message.topic()) {
            Some((_, last)) => *last = message,
            None => {
                ends.insert(message.topic().to_string(), (message.clone(), message));
            }
        }
    }
    for topic in &mut topics {
        topic.max_bytes = max_bytes.get(&topic.topic).copied().unwrap_or(0);
        if let Some((first, last)) = ends.get(&topic.topic) {
            if let Some(Ok(stamp)) = decode_stamp(first) {
                topic.first_step = Some(stamp.step);
                topic.first_sim_time_s = Some(stamp.sim_time_s);
            }
            if let Some(Ok(stamp)) = decode_stamp(last) {
                topic.last_step = Some(stamp.step);
                topic.last_sim_time_s = Some(stamp.sim_time_s);
            }
        }
    }
    Ok(Info {
        path: path.to_path_buf(),
        file_bytes: std::fs::metadata(path).map(|m| m.len()).unwrap_or(0),
        messages: summary.message_count,
        chunks: summary.chunk_count,
        attachments: summary.attachment_count,
        start_log_time_ns: summary.start_log_time,
        end_log_time_ns: summary.end_log_time,
        topics,
        metadata: recording.metadata().iter().map(|m| (m.name.clone(), m.metadata.clone())).collect(),
    })
}

impl fmt::Display for Info {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "recording  {}", self.path.display())?;
        writeln!(
            f,
            "size       {:.2} MB, {} chunks, {} attachments",
            self.file_bytes as f64 / 1e6,
            self.chunks,
            self.attachments
        )?;
        let span = self.end_log_time_ns.saturating_sub(self.start_log_time_ns) as f64 / 1e9;
        writeln!(f, "messages   {} over {span:.3} s of wall-clock time", self.messages)?;
        if let Some((first, last, t0, t1)) = self.period() {
            writeln!(
                f,
                "period     steps {first}..={last}, simulated time {t0} s .. {t1} s (day {:.2} .. {:.2})",
                t0 as f64 / 86400.0,
                t1 as f64 / 86400.0
            )?;
        }
        writeln!(f, "topics")?;
        writeln!(
            f,
            "  {:<12} {:>9}  {:<28} {:<11} {:>7} {:>10}  steps",
            "topic", "messages", "schema", "encoding", "version", "max bytes"
        )?;
        for t in &self.topics {
            let steps = match (t.first_step, t.last_step) {
                (Some(a), Some(b)) => format!("{a}..={b}"),
                _ => "-".into(),
            };
            let version = t.schema_version.map(|v| v.to_string()).unwrap_or_else(|| "-".into());
            writeln!(
                f,
                "  {:<12} {:>9}  {:<28} {:<11} {:>7} {:>10}  {steps}",
                t.topic, t.messages, t.schema_name, t.message_encoding, version, t.max_bytes
            )?;
        }
        for (name, map) in &self.metadata {
            writeln!(f, "metadata   {name}")?;
            for (k, v) in map {
                // Long values (the scenario TOML) are shown by their first line and size.
                let shown = if v.contains('\n') || v.len() > 80 {
                    format!(
                        "{} … ({} bytes)",
                        v.lines().next().unwrap_or("").chars().take(60).collect::<String>(),
                        v.len()
                    )
                } else {
                    v.clone()
                };
                writeln!(f, "  {k:<22} {shown}")?;
            }
        }
        if self.metadata.iter().all(|(n, _)| n != RUN_METADATA_NAME) {
            writeln!(f, "(no {RUN_METADATA_NAME} record)")?;
        }
        Ok(())
    }
}
