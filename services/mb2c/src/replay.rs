//! `mb2c replay`: publishes a recording's messages back onto the bus, bytes and headers exactly as
//! recorded, as fast as possible or paced by their recorded log times, so that subscribers (a
//! planner, a predictor, a second recorder) cannot tell it from a live run.
//!
//! A subscriber reads a sample out of the publisher's shared memory, which goes when the
//! publisher does; so after the last message the replay keeps its publishers until every
//! subscriber has gone (services leave at the replayed episode's end) or `linger` passes.
//! Exiting at once lost whole topics whose subscriber had not read yet.

use anyhow::{Context, bail};
use mb2c_bus::{Bus, MsgHeader, RawPublisher};
use mb2c_recording::Recording;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct ReplayRequest<'a> {
    pub file: &'a Path,
    pub domain: &'a str,
    /// Topics to publish (all recorded message topics if empty).
    pub topics: Vec<String>,
    /// Playback speed relative to the recorded wall-clock pace; `None` = as fast as possible.
    pub speed: Option<f64>,
    /// How long the publishers stay after the last message while subscribers remain.
    pub linger: Duration,
}

#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    pub published: BTreeMap<String, u64>,
    pub elapsed: Duration,
    /// Subscribers still there when `linger` ran out (they may not have read everything).
    pub subscribers_left: usize,
}

impl std::fmt::Display for ReplayReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total: u64 = self.published.values().sum();
        writeln!(f, "replayed {total} messages in {:.3} s", self.elapsed.as_secs_f64())?;
        if self.subscribers_left > 0 {
            writeln!(f, "  ({} subscribers were still there when the linger ran out)", self.subscribers_left)?;
        }
        for (topic, n) in &self.published {
            writeln!(f, "  {topic:<12} {n}")?;
        }
        Ok(())
    }
}

pub fn replay(request: &ReplayRequest<'_>) -> anyhow::Result<ReplayReport> {
    if let Some(speed) = request.speed
        && !(speed > 0.0 && speed.is_finite())
    {
        bail!("--speed must be a positive number, not {speed}");
    }
    let recording = Recording::open(request.file).with_context(|| format!("cannot open {}", request.file.display()))?;
    let known = mb2c_recorder::all_topics();
    let selected: Vec<_> = known
        .iter()
        .filter(|t| request.topics.is_empty() || request.topics.iter().any(|s| s == t.topic))
        .copied()
        .collect();
    for wanted in &request.topics {
        if !known.iter().any(|t| t.topic == wanted) {
            bail!("unknown topic {wanted:?}; the topics are {:?}", mb2c_msgs::MESSAGE_TOPICS);
        }
    }
    let bus = Bus::new(request.domain, "replay")?;
    let mut publishers: BTreeMap<&str, RawPublisher> = BTreeMap::new();
    for topic in &selected {
        publishers.insert(topic.topic, bus.raw_publisher(*topic)?);
    }
    let mut report = ReplayReport::default();
    let start = Instant::now();
    let mut first_log_time = None;
    for message in recording.raw_messages(&[])? {
        let message = message?;
        let Some(publisher) = publishers.get_mut(message.topic()) else { continue };
        if let Some(speed) = request.speed {
            let t0 = *first_log_time.get_or_insert(message.log_time);
            let due = Duration::from_nanos(((message.log_time.saturating_sub(t0)) as f64 / speed) as u64);
            let now = start.elapsed();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        if bus.termination_requested() {
            bail!("interrupted");
        }
        publisher.publish_bytes(
            &message.data,
            MsgHeader { seq: u64::from(message.sequence), publish_time_ns: message.publish_time },
        )?;
        *report.published.entry(message.topic().to_string()).or_default() += 1;
    }
    report.elapsed = start.elapsed();
    let until = Instant::now() + request.linger;
    loop {
        let left: usize = publishers.values().map(RawPublisher::subscribers).sum();
        if left == 0 || bus.termination_requested() {
            break;
        }
        if Instant::now() >= until {
            tracing::warn!(
                subscribers = left,
                linger_ms = request.linger.as_millis() as u64,
                "subscribers remain after the linger: they may miss messages"
            );
            report.subscribers_left = left;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(report)
}
