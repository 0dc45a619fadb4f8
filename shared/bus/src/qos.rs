//! Every quality-of-service number of the bus, in one place.
//!
//! iceoryx2 treats the settings of whoever opens an existing service as *minimum requirements*
//! against the creator's, so every process must use exactly these values; they are compiled into
//! this crate and not configurable at run time on purpose.
//!
//! All message topics are **lossless**: no safe overflow (a full subscriber buffer is never
//! overwritten), and publishers retry until delivered — bounded by [`DELIVERY_TIMEOUT`], after
//! which `publish` fails naming the topic instead of blocking forever behind a stuck subscriber.

use std::time::Duration;

/// How long a publisher retries delivering to a subscriber whose buffer stays full.
pub const DELIVERY_TIMEOUT: Duration = Duration::from_secs(10);

/// Longest single blocking wait; waits re-check the signal latch at least this often.
pub const SIGNAL_CHECK_INTERVAL: Duration = Duration::from_millis(200);

/// Publish-subscribe settings of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    /// Samples a subscriber can hold unread before the publisher back-pressures. Sized for the
    /// recorder, the slowest reader.
    pub subscriber_buffer: usize,
    /// Samples kept for late subscribers (e.g. the recorder starting after `building` was sent).
    pub history: usize,
    /// Slice size a publisher preallocates (bytes); bigger messages grow the segment (PowerOfTwo).
    pub initial_max_bytes: usize,
    /// Hard limit for one message (bytes); `publish` refuses bigger ones.
    pub max_bytes: usize,
    pub max_subscribers: usize,
    pub max_publishers: usize,
    pub max_borrowed_samples: usize,
    pub max_nodes: usize,
}

const KIB: usize = 1024;
const MIB: usize = 1024 * 1024;

const SMALL: TopicQos = TopicQos {
    subscriber_buffer: 128,
    history: 0,
    initial_max_bytes: 4 * KIB,
    max_bytes: 4 * MIB,
    max_subscribers: 8,
    max_publishers: 2,
    max_borrowed_samples: 4,
    max_nodes: 20,
};

/// The QoS of a topic. Topics not in the table (tests, tools) get the defaults of small lossless
/// messages.
pub const fn for_topic(topic: &str) -> TopicQos {
    match topic.as_bytes() {
        // Once per run; everybody, including a recorder that starts late, needs it.
        b"building" => TopicQos { subscriber_buffer: 16, history: 1, ..SMALL },
        // Start/End markers: a late subscriber still learns that an episode started.
        b"episode" => TopicQos { subscriber_buffer: 32, history: 2, initial_max_bytes: 8 * KIB, ..SMALL },
        // Up to one per step (obs, action, plan, weights, prediction); the recorder may lag a little.
        b"obs" | b"action" | b"weights" | b"prediction" => TopicQos { subscriber_buffer: 256, ..SMALL },
        // H environment steps: ~1.3 kB for H = 20 and 5 zones.
        b"forecast" | b"plan" => TopicQos { subscriber_buffer: 256, initial_max_bytes: 16 * KIB, ..SMALL },
        // Whole model files (a few MB); rare, so a small buffer keeps shared memory modest.
        b"model" => TopicQos {
            subscriber_buffer: 4,
            history: 1,
            initial_max_bytes: 8 * MIB,
            max_bytes: 256 * MIB,
            max_subscribers: 6,
            max_borrowed_samples: 2,
            ..SMALL
        },
        _ => SMALL,
    }
}

/// Event-service settings (one event service per pub/sub topic and two per batch service).
pub const EVENT_MAX_LISTENERS: usize = 16;
pub const EVENT_MAX_NOTIFIERS: usize = 16;
pub const EVENT_MAX_NODES: usize = 36;

/// Name of the planner↔predictor rollout service (one per domain).
pub const ROLLOUT_SERVICE: &str = "rollout";

/// Request-response settings of the batch (rollout) services.
pub const BATCH_MAX_CLIENTS: usize = 2;
pub const BATCH_MAX_SERVERS: usize = 2;
/// One request in flight per client is the protocol; one more lets a client send the next request
/// while it still holds the previous response.
pub const BATCH_MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = 2;
pub const BATCH_MAX_RESPONSE_BUFFER: usize = 2;
pub const BATCH_MAX_LOANED_REQUESTS: usize = 1;
pub const BATCH_MAX_BORROWED_RESPONSES: usize = 2;
pub const BATCH_MAX_NODES: usize = 8;

/// Default largest batch: 10 000 samples × 40 steps × 25 values (f32), i.e. 40 MB each way.
pub const BATCH_DEFAULT_MAX_FLOATS: usize = 10_000 * 40 * 25;

/// Largest payload of a batch (rollout) port: 64 MiB, 1.6× the default batch. A port's segment
/// holds [`BATCH_SEGMENT_SLOTS`] payloads; both are checked before the segment is created, so an
/// oversized batch is an error, not a sparse file of terabytes in /dev/shm.
pub const BATCH_MAX_PAYLOAD_BYTES: u64 = 64 << 20;
/// Payloads one batch port's data segment holds, as iceoryx2 0.10 sizes it for the settings above
/// (measured: `shared/bus/tests/bus.rs`, `batch_segment_size_matches_the_estimate`).
pub const BATCH_SEGMENT_SLOTS: u64 = 48;
