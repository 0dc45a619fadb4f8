//! The recorder service: subscribes to every topic of a run and writes each message, exactly as
//! it was sent, to one MCAP file. It stops after the episode's end (having drained everything
//! published before it) or on SIGINT/SIGTERM, and always finishes the file (summary and index);
//! the writer flushes every few seconds, so even a killed recorder leaves a recoverable file.

use anyhow::Context;
use mb2c_bus::{Bus, RawSubscriber, RawTopic, Wake};
use mb2c_msgs::{
    Action, BuildingInfo, EnsembleWeights, EpisodeEvent, EpisodeEventKind, Forecast, Message, ModelUpdate, Observation,
    Plan, Prediction,
};
use mb2c_recording::{BackgroundWriter, RecordingWriter, RunMetadata};
use mb2c_scenario::ServiceArgs;
use std::path::Path;
use std::time::{Duration, Instant};

pub const SERVICE: &str = "recorder";

/// Every message topic of the system, in the order of `mb2c_msgs::MESSAGE_TOPICS`.
pub fn all_topics() -> Vec<RawTopic> {
    let topics = vec![
        RawTopic::of::<BuildingInfo>(),
        RawTopic::of::<Observation>(),
        RawTopic::of::<Forecast>(),
        RawTopic::of::<Action>(),
        RawTopic::of::<EpisodeEvent>(),
        RawTopic::of::<Plan>(),
        RawTopic::of::<EnsembleWeights>(),
        RawTopic::of::<Prediction>(),
        RawTopic::of::<ModelUpdate>(),
    ];
    debug_assert!(topics.iter().map(|t| t.topic).eq(mb2c_msgs::MESSAGE_TOPICS.iter().copied()));
    topics
}

/// Runs the recorder until the episode ends or a termination signal arrives.
pub fn run(args: &ServiceArgs, out: &Path) -> anyhow::Result<()> {
    let scenario = args.load_scenario()?;
    let span = tracing::info_span!("service", name = SERVICE, run = %args.run_id);
    let _guard = span.enter();

    let bus = Bus::new(&args.domain, SERVICE)?;
    let topics = all_topics();
    let subscribers: Vec<RawSubscriber> = topics.iter().map(|t| bus.raw_subscriber(*t)).collect::<Result<_, _>>()?;
    let metadata = RunMetadata {
        run_id: args.run_id.clone(),
        seed: scenario.seed,
        scenario_toml: scenario.to_toml(),
        git_revision: env!("MB2C_GIT_REVISION").to_string(),
        start_time_ns: mb2c_bus::now_ns(),
        crate_versions: crate_versions(),
        extra: Default::default(),
    };
    let writer = RecordingWriter::create(out, &metadata)
        .with_context(|| format!("cannot create recording {}", out.display()))?;
    // Disk stalls must never stall the bus: the file is written on its own thread.
    let mut writer = BackgroundWriter::spawn(writer, 4096)?;
    mb2c_scenario::announce_ready(SERVICE);
    tracing::info!(file = %out.display(), topics = topics.len(), "recording");

    let waiter = bus.waiter()?;
    let sources: Vec<&dyn mb2c_bus::Waitable> = subscribers.iter().map(|s| s as &dyn mb2c_bus::Waitable).collect();
    let mut set = waiter.attach(&sources)?;
    let episode_index = topics.iter().position(|t| t.topic == EpisodeEvent::TOPIC).expect("episode is a topic");
    let mut finished = false;
    loop {
        let wake = set.wait(Duration::from_secs(1))?;
        // Drain everything that is there, whatever woke us.
        finished |= drain(&topics, &subscribers, episode_index, &mut writer)?.episode_over;
        if finished {
            // Other services may still publish what they decided before they saw the end (the
            // planner's last plan, the predictor's last prediction): keep draining until the bus
            // has been quiet for END_QUIET, within END_DRAIN_LIMIT.
            let until = Instant::now() + END_DRAIN_LIMIT;
            while Instant::now() < until {
                match set.wait(END_QUIET)? {
                    Wake::Ready(_) => {
                        drain(&topics, &subscribers, episode_index, &mut writer)?;
                    }
                    Wake::Timeout | Wake::TerminationRequested => break,
                }
            }
            tracing::info!("episode over: finishing the recording");
            break;
        }
        if wake == Wake::TerminationRequested {
            // The simulator, stopped by the same signal (or just before us by the launcher),
            // publishes `episode` aborted on its way out: wait for it, so that the recording
            // says how the run ended.
            let until = Instant::now() + ABORT_WAIT;
            let mut seen = false;
            while !seen && Instant::now() < until {
                set.wait_ignoring_termination(until.saturating_duration_since(Instant::now()).min(END_QUIET))?;
                seen = drain(&topics, &subscribers, episode_index, &mut writer)?.episode_over;
            }
            if seen {
                tracing::warn!("termination requested: the episode's end is recorded, finishing the recording");
            } else {
                tracing::warn!(
                    wait_ms = ABORT_WAIT.as_millis() as u64,
                    "termination requested: no episode end came, finishing the recording"
                );
            }
            break;
        }
    }
    let stats = writer.finish()?;
    tracing::info!(stats = ?stats, file = %out.display(), "recording finished");
    Ok(())
}

/// How long the bus must be quiet after the episode's end before the file is finished.
const END_QUIET: Duration = Duration::from_millis(300);
/// The longest a recorder told to stop waits for the simulator's `episode` aborted.
const ABORT_WAIT: Duration = Duration::from_millis(1000);
/// The longest the recorder keeps draining after the episode's end.
const END_DRAIN_LIMIT: Duration = Duration::from_secs(5);

struct Drained {
    episode_over: bool,
}

/// Writes every sample waiting on any topic; notes an episode end or abort.
fn drain(
    topics: &[RawTopic],
    subscribers: &[RawSubscriber],
    episode_index: usize,
    writer: &mut BackgroundWriter,
) -> anyhow::Result<Drained> {
    let mut episode_over = false;
    for (index, (topic, sub)) in topics.iter().zip(subscribers).enumerate() {
        while let Some(sample) = sub.try_receive()? {
            let header = sample.header();
            writer.write_raw(topic.topic, header.seq, header.publish_time_ns, mb2c_bus::now_ns(), sample.bytes())?;
            if index == episode_index {
                let event: EpisodeEvent = mb2c_codec::decode(sample.bytes())?;
                episode_over |= matches!(event.kind, EpisodeEventKind::End | EpisodeEventKind::Aborted);
            }
        }
    }
    Ok(Drained { episode_over })
}

/// Versions of what produced the recording (the wire-relevant dependencies are pinned).
fn crate_versions() -> std::collections::BTreeMap<String, String> {
    [
        ("mb2c", env!("CARGO_PKG_VERSION")),
        ("iceoryx2", "0.10.0"),
        ("bincode", "2.0.1"),
        ("mcap", "0.26"),
        ("codec", mb2c_codec::CODEC_ID),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect()
}
