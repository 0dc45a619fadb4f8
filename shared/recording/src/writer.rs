//! Writing recordings: [`RecordingWriter`] (synchronous) and [`BackgroundWriter`] (a writer
//! thread behind a bounded queue, so that disk stalls never stall the bus reader directly).

use crate::{
    BINCODE_ENCODING, F32_ENCODING, FLUSH_INTERVAL, PROFILE, RUN_METADATA_NAME, RecordingError, Result, RunMetadata,
    SCHEMA_ENCODING, io_err, mcap_err,
};
use mb2c_msgs::Message;
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::Instant;

/// Compressed chunk size target: large enough for good zstd ratios, small enough that a crash
/// loses little (the time-based flush bounds it anyway).
const CHUNK_SIZE: u64 = 1024 * 1024;

/// Counters of a writer.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WriterStats {
    pub messages: u64,
    /// Payload bytes written (before compression).
    pub payload_bytes: u64,
    /// Chunk closes forced by the flush interval or by `flush()`.
    pub flushes: u64,
    pub per_topic: BTreeMap<String, u64>,
}

/// Writes an mb2c recording (see the crate docs for the format).
pub struct RecordingWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// Bus topic (no leading '/') → MCAP channel id.
    channels: HashMap<String, u16>,
    f32_scratch: Vec<u8>,
    last_flush: Instant,
    /// Messages written since the last flush (nothing to flush otherwise).
    unflushed: bool,
    stats: WriterStats,
}

impl std::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter").field("path", &self.path).field("stats", &self.stats).finish()
    }
}

fn mcap_topic(topic: &str) -> String {
    format!("/{}", topic.trim_start_matches('/'))
}

impl RecordingWriter {
    /// Creates (truncates) `path`, registers one schema and channel per mb2c message type and
    /// writes the run metadata record.
    pub fn create(path: impl AsRef<Path>, run: &RunMetadata) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        }
        let file = File::create(&path).map_err(io_err(&path))?;
        let mut writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("mb2c-recording ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            // Single-threaded zstd: the recorder must not compete with the planner for cores.
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(mcap_err(&path))?;
        let mut channels = HashMap::new();
        let mut failure = None;
        mb2c_msgs::for_each_message_type(|topic, type_name, schema_version, schema| {
            if failure.is_some() {
                return;
            }
            let result = (|| {
                let schema_id = writer.add_schema(type_name, SCHEMA_ENCODING, schema.as_bytes())?;
                let metadata = BTreeMap::from([
                    ("codec".to_string(), mb2c_codec::CODEC_ID.to_string()),
                    ("schema_version".to_string(), schema_version.to_string()),
                    ("type".to_string(), type_name.to_string()),
                    ("iceoryx2.service".to_string(), topic.to_string()),
                ]);
                writer.add_channel(schema_id, &mcap_topic(topic), BINCODE_ENCODING, &metadata)
            })();
            match result {
                Ok(id) => {
                    channels.insert(topic.to_string(), id);
                }
                Err(e) => failure = Some(e),
            }
        });
        if let Some(e) = failure {
            return Err(mcap_err(&path)(e));
        }
        writer
            .write_metadata(&mcap::records::Metadata { name: RUN_METADATA_NAME.into(), metadata: run.to_map() })
            .map_err(mcap_err(&path))?;
        // Make the header, schemas and run metadata durable right away.
        writer.flush().map_err(mcap_err(&path))?;
        Ok(Self {
            path,
            writer,
            channels,
            f32_scratch: Vec::new(),
            last_flush: Instant::now(),
            unflushed: false,
            stats: WriterStats::default(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn stats(&self) -> &WriterStats {
        &self.stats
    }

    /// Adds a channel of raw little-endian `f32` arrays (`x-f32le`, no schema) for a batch topic
    /// recorded in full; `metadata` should describe the shape/layout (e.g. `shape=K,H,S`).
    pub fn add_f32_topic(&mut self, topic: &str, metadata: &BTreeMap<String, String>) -> Result<()> {
        let mut metadata = metadata.clone();
        metadata.insert("dtype".into(), "f32".into());
        metadata.insert("byte_order".into(), "little-endian".into());
        metadata.insert("iceoryx2.service".into(), topic.trim_start_matches('/').into());
        let id =
            self.writer.add_channel(0, &mcap_topic(topic), F32_ENCODING, &metadata).map_err(mcap_err(&self.path))?;
        self.channels.insert(topic.trim_start_matches('/').to_string(), id);
        Ok(())
    }

    fn channel(&self, topic: &str) -> Result<u16> {
        self.channels.get(topic).copied().ok_or_else(|| {
            let mut known: Vec<&str> = self.channels.keys().map(String::as_str).collect();
            known.sort_unstable();
            RecordingError::UnknownTopic { path: self.path.clone(), topic: topic.into(), known: known.join(", ") }
        })
    }

    /// Writes the exact bus bytes of one message. `sequence` and `publish_time_ns` come from the
    /// bus header, `log_time_ns` is the receive time.
    pub fn write_raw(
        &mut self,
        topic: &str,
        sequence: u64,
        publish_time_ns: u64,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<()> {
        let channel_id = self.channel(topic)?;
        let header = mcap::records::MessageHeader {
            channel_id,
            // MCAP sequences are 32-bit; the bus's 64-bit counter wraps here after 4 billion.
            sequence: sequence as u32,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.writer.write_to_known_channel(&header, data).map_err(mcap_err(&self.path))?;
        self.unflushed = true;
        self.stats.messages += 1;
        self.stats.payload_bytes += data.len() as u64;
        match self.stats.per_topic.get_mut(topic) {
            Some(count) => *count += 1,
            None => {
                self.stats.per_topic.insert(topic.to_string(), 1);
            }
        }
        self.flush_if_due()?;
        Ok(())
    }

    /// Encodes `message` with the codec and writes it (tools and tests; the recorder writes the
    /// received bytes with [`write_raw`](Self::write_raw)).
    pub fn write<M: Message>(
        &mut self,
        message: &M,
        sequence: u64,
        publish_time_ns: u64,
        log_time_ns: u64,
    ) -> Result<()> {
        let bytes = mb2c_codec::encode(message).map_err(|source| RecordingError::Decode {
            path: self.path.clone(),
            topic: M::TOPIC.into(),
            sequence: sequence as u32,
            source,
        })?;
        self.write_raw(M::TOPIC, sequence, publish_time_ns, log_time_ns, &bytes)
    }

    /// Writes an `f32` array to a topic added with [`add_f32_topic`](Self::add_f32_topic).
    pub fn write_f32(
        &mut self,
        topic: &str,
        sequence: u64,
        publish_time_ns: u64,
        log_time_ns: u64,
        values: &[f32],
    ) -> Result<()> {
        let mut scratch = std::mem::take(&mut self.f32_scratch);
        scratch.clear();
        scratch.reserve(values.len() * 4);
        for v in values {
            scratch.extend_from_slice(&v.to_le_bytes());
        }
        let result = self.write_raw(topic, sequence, publish_time_ns, log_time_ns, &scratch);
        self.f32_scratch = scratch;
        result
    }

    /// Stores a file (config, model) as an MCAP attachment. Closes the current chunk.
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8], time_ns: u64) -> Result<()> {
        self.writer
            .attach(&mcap::Attachment {
                log_time: time_ns,
                create_time: time_ns,
                name: name.into(),
                media_type: media_type.into(),
                data: Cow::Borrowed(data),
            })
            .map_err(mcap_err(&self.path))
    }

    /// Closes the current chunk and flushes the file: everything written so far survives a kill.
    pub fn flush(&mut self) -> Result<()> {
        self.writer.flush().map_err(mcap_err(&self.path))?;
        self.last_flush = Instant::now();
        self.unflushed = false;
        self.stats.flushes += 1;
        Ok(())
    }

    /// Flushes if the last flush is [`FLUSH_INTERVAL`] ago. Returns whether it flushed.
    pub fn flush_if_due(&mut self) -> Result<bool> {
        if self.unflushed && self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
            return Ok(true);
        }
        Ok(false)
    }

    pub(crate) fn until_flush_due(&self) -> std::time::Duration {
        if self.unflushed { FLUSH_INTERVAL.saturating_sub(self.last_flush.elapsed()) } else { FLUSH_INTERVAL }
    }

    /// Writes the summary section (indexes, statistics) and the footer.
    pub fn finish(mut self) -> Result<WriterStats> {
        self.writer.finish().map_err(mcap_err(&self.path))?;
        Ok(std::mem::take(&mut self.stats))
    }
}

enum Command {
    Message { topic: &'static str, sequence: u64, publish_time_ns: u64, log_time_ns: u64, data: Vec<u8> },
    Flush,
}

/// Counters of a [`BackgroundWriter`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BackgroundWriterStats {
    pub writer: WriterStats,
    /// Times the queue was full and the caller had to wait for the disk (no message is ever
    /// dropped: the wait back-pressures the bus, whose topics are lossless).
    pub queue_full_waits: u64,
}

/// A [`RecordingWriter`] on its own thread, fed through a bounded queue. Payload buffers are
/// recycled, so steady-state writing does not allocate. The thread also flushes on idle, so the
/// last messages before a quiet period reach the disk within [`FLUSH_INTERVAL`].
pub struct BackgroundWriter {
    path: PathBuf,
    tx: Option<SyncSender<Command>>,
    recycled: Receiver<Vec<u8>>,
    thread: Option<JoinHandle<Result<WriterStats>>>,
    queue_full_waits: u64,
}

impl std::fmt::Debug for BackgroundWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BackgroundWriter").field("path", &self.path).finish()
    }
}

impl BackgroundWriter {
    /// Moves `writer` to a new thread; `capacity` messages may be queued.
    pub fn spawn(writer: RecordingWriter, capacity: usize) -> Result<Self> {
        let path = writer.path.clone();
        let capacity = capacity.max(1);
        let (tx, rx) = sync_channel::<Command>(capacity);
        let (recycle_tx, recycled) = sync_channel::<Vec<u8>>(capacity);
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || run_writer(writer, rx, recycle_tx))
            .map_err(io_err(&path))?;
        Ok(Self { path, tx: Some(tx), recycled, thread: Some(thread), queue_full_waits: 0 })
    }

    /// Queues one message (the bytes are copied into a recycled buffer). Blocks while the queue
    /// is full.
    pub fn write_raw(
        &mut self,
        topic: &'static str,
        sequence: u64,
        publish_time_ns: u64,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<()> {
        let mut buffer = self.recycled.try_recv().unwrap_or_default();
        buffer.clear();
        buffer.extend_from_slice(data);
        self.send(Command::Message { topic, sequence, publish_time_ns, log_time_ns, data: buffer })
    }

    /// Asks the thread to close the current chunk now.
    pub fn flush(&mut self) -> Result<()> {
        self.send(Command::Flush)
    }

    fn send(&mut self, command: Command) -> Result<()> {
        let Some(tx) = &self.tx else {
            return Err(self.gone("already finished".into()));
        };
        let command = match tx.try_send(command) {
            Ok(()) => return Ok(()),
            Err(TrySendError::Full(command)) => command,
            Err(TrySendError::Disconnected(_)) => return Err(self.stopped()),
        };
        self.queue_full_waits += 1;
        if self.queue_full_waits.is_power_of_two() {
            tracing::warn!(path = %self.path.display(), waits = self.queue_full_waits, "recording queue full: waiting for the disk");
        }
        if tx.send(command).is_err() {
            return Err(self.stopped());
        }
        Ok(())
    }

    fn gone(&self, reason: String) -> RecordingError {
        RecordingError::WriterGone { path: self.path.clone(), reason }
    }

    /// The thread ended early: report its error.
    fn stopped(&mut self) -> RecordingError {
        self.tx = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => e,
            Some(Err(_)) => self.gone("the writer thread panicked".into()),
            _ => self.gone("the writer thread ended".into()),
        }
    }

    /// Writes everything queued, finishes the file and returns the counters.
    pub fn finish(mut self) -> Result<BackgroundWriterStats> {
        self.tx = None;
        let Some(thread) = self.thread.take() else {
            return Err(self.gone("already finished".into()));
        };
        let writer = thread.join().map_err(|_| self.gone("the writer thread panicked".into()))??;
        Ok(BackgroundWriterStats { writer, queue_full_waits: self.queue_full_waits })
    }
}

impl Drop for BackgroundWriter {
    fn drop(&mut self) {
        // Finish the file even if the owner forgot to: close the queue and wait for the thread.
        self.tx = None;
        if let Some(thread) = self.thread.take()
            && let Ok(Err(e)) = thread.join()
        {
            tracing::error!(path = %self.path.display(), error = %e, "recording writer failed");
        }
    }
}

fn run_writer(mut writer: RecordingWriter, rx: Receiver<Command>, recycle: SyncSender<Vec<u8>>) -> Result<WriterStats> {
    loop {
        match rx.recv_timeout(writer.until_flush_due()) {
            Ok(Command::Message { topic, sequence, publish_time_ns, log_time_ns, data }) => {
                writer.write_raw(topic, sequence, publish_time_ns, log_time_ns, &data)?;
                // Hand the buffer back; if the pool is full it is simply freed.
                let _ = recycle.try_send(data);
            }
            Ok(Command::Flush) => writer.flush()?,
            Err(RecvTimeoutError::Timeout) => {
                writer.flush_if_due()?;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    writer.finish()
}
