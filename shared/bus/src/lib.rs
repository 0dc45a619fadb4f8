//! iceoryx2 glue for mb2c: typed publish-subscribe with paired events, batched `[f32]` rollout
//! services, multi-source waits with deadlines, clean shutdown on SIGINT/SIGTERM, and cleanup of
//! a run's leftover shared-memory resources.
//!
//! # Pieces
//! - [`Bus`]: one iceoryx2 node (`ipc::Service`) in a *domain*. The domain becomes iceoryx2's
//!   `global.prefix`, so two runs (or two tests) with different domains never see each other.
//! - [`Publisher<M>`] / [`Subscriber<M>`]: one `[u8]` publish-subscribe service per topic
//!   ([`mb2c_msgs::Message::TOPIC`]), user header [`MsgHeader`], payload = the bincode bytes of `M`
//!   (see `mb2c-codec`), encoded straight into the loaned shared-memory slice. Every pub/sub service
//!   is paired with an **event service of the same name**: the publisher notifies after each send,
//!   so subscribers block on the event instead of polling.
//! - [`RawPublisher`] / [`RawSubscriber`]: the same services without decoding, for the recorder
//!   and replay (bytes and header are passed through unchanged; received bytes are borrowed from
//!   shared memory).
//! - [`Waiter`]: an iceoryx2 WaitSet over several subscribers / batch ports with a deadline; tells
//!   which sources are readable.
//! - [`BatchClient`] / [`BatchServer`]: request-response over `[f32]` with a
//!   [`RolloutHeader`](mb2c_msgs::rollout::RolloutHeader), for the planner↔predictor rollouts. Requests and responses are written and read in place.
//! - [`qos`]: every QoS number, in one place, used identically by every process.
//! - [`cleanup_domain`]: removes dead nodes' resources (and, when nobody is alive in the domain,
//!   every stale service) of a domain.
//!
//! # Service attributes
//! Pub/sub services carry `type` = `M::TYPE_NAME`, `codec` = [`mb2c_codec::CODEC_ID`] and
//! `schema_version` = `M::SCHEMA_VERSION`; every opener requires them, so two processes that
//! disagree on a message type fail at connect time with [`BusError::AttributeMismatch`], which
//! names the topic and both sides' values. The batch service carries `type` =
//! [`ROLLOUT_TYPE_NAME`](mb2c_msgs::rollout::ROLLOUT_TYPE_NAME), `codec` = `f32le` and
//! `schema_version` = [`ROLLOUT_SCHEMA_VERSION`](mb2c_msgs::rollout::ROLLOUT_SCHEMA_VERSION).
//!
//! # Connections (an iceoryx2 property to know)
//! A subscriber attaches to a publisher that appeared after it only when it next receives, checks
//! for samples or waits in a [`Waiter`] (iceoryx2 connects receivers lazily). Until then the
//! publisher can fill the subscriber's buffer ([`qos::TopicQos::subscriber_buffer`]), and iceoryx2
//! *drops* further messages to it ("no connected receiver") instead of back-pressuring. But the
//! subscriber maps the publisher's data segment only when it attaches, and the segment goes with
//! the publisher: what a publisher sent is lost to a subscriber that first reads after the
//! publisher's process exited (iceoryx2 logs "Lost chunk"; `tests/bus.rs`, both cases). Once
//! attached, a full buffer back-pressures the publisher (lossless). To keep that window short, a
//! new publisher announces itself on the topic's event service, so subscribers blocked in
//! `receive_timeout` / `Waiter::wait` wake and attach at once (and such waits re-check at least
//! every 200 ms anyway). A subscriber that sits idle without waiting should call
//! `update_connections()`. `Publisher::raw_undelivered()` counts messages that reached fewer
//! subscribers than were registered (logged as a warning).
//! Late subscribers get a topic's history when the publisher next sends (or calls
//! `update_connections()`).
//!
//! # Termination
//! With signal handling on (the default), SIGINT/SIGTERM set a process-wide latch
//! ([`termination_requested`]). Blocking calls return promptly after a signal:
//! `receive_timeout` with [`BusError::TerminationRequested`], [`Waiter::wait`] with
//! [`Wake::TerminationRequested`]. Non-blocking calls (`try_receive`, `publish`) keep working, so a
//! service can drain and publish its last messages before exiting. A signal delivered to another
//! thread than the waiting one is noticed within [`qos::SIGNAL_CHECK_INTERVAL`].

mod batch;
mod pubsub;
pub mod qos;
mod signals;
mod wait;

pub use batch::{
    BatchClient, BatchConfig, BatchRequest, BatchResponse, BatchServer, RequestLoan, RequestLoanUninit, ResponseLoan,
    ResponseLoanUninit,
};
pub use pubsub::{MsgHeader, Publisher, RawPublisher, RawSample, RawSubscriber, RawTopic, Subscriber, now_ns};
pub use signals::{request_termination, signal_exit_code, termination_requested, termination_signal};
pub use wait::{ReadySet, Waitable, Waiter, WaiterSet, Wake};

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState};
use iceoryx2::prelude::*;
use std::time::Duration;

/// The iceoryx2 service flavour every mb2c process uses (inter-process, single-threaded ports).
pub type Ipc = ipc::Service;

/// Everything that can go wrong on the bus; every variant names the topic (service) involved.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("invalid domain {domain:?}: {reason}")]
    InvalidDomain { domain: String, reason: String },
    #[error("invalid name {name:?} for {what}: {reason}")]
    InvalidName { what: &'static str, name: String, reason: String },
    #[error("cannot create iceoryx2 node {node:?} in domain {domain:?}: {reason}")]
    Node { domain: String, node: String, reason: String },
    #[error(
        "topic {topic:?}: the existing service was created with different attributes (this process expects {expected}; the service has {found}) — the processes were built from different message definitions"
    )]
    AttributeMismatch { topic: String, expected: String, found: String },
    #[error("topic {topic:?}: cannot open or create the {pattern} service: {reason}")]
    Service { topic: String, pattern: &'static str, reason: String },
    #[error(
        "topic {topic:?}: a {port} for payloads of {payload_bytes} bytes needs about {segment_bytes} bytes of shared memory; {limit}"
    )]
    SegmentTooLarge { topic: String, port: &'static str, payload_bytes: u64, segment_bytes: u64, limit: String },
    #[error("topic {topic:?}: cannot create a {port}: {reason}")]
    Port { topic: String, port: &'static str, reason: String },
    #[error("topic {topic:?}: {operation} failed: {reason}")]
    Io { topic: String, operation: &'static str, reason: String },
    #[error("topic {topic:?}: message of {len} bytes exceeds the topic's maximum of {max} bytes")]
    TooLarge { topic: String, len: usize, max: usize },
    #[error("topic {topic:?}: {source}")]
    Codec {
        topic: String,
        #[source]
        source: mb2c_codec::CodecError,
    },
    #[error("topic {topic:?}: {reason}")]
    Protocol { topic: String, reason: String },
    #[error("topic {topic:?}: no server is connected")]
    NoServer { topic: String },
    #[error("termination requested (SIGINT/SIGTERM)")]
    TerminationRequested,
    #[error("waiter: {reason}")]
    Wait { reason: String },
    #[error("cleanup of domain {domain:?}: {reason}")]
    Cleanup { domain: String, reason: String },
}

impl BusError {
    /// True if the error only reports a SIGINT/SIGTERM (a clean shutdown, not a failure).
    pub fn is_termination(&self) -> bool {
        matches!(self, BusError::TerminationRequested)
    }
}

pub type Result<T, E = BusError> = std::result::Result<T, E>;

/// How to join the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusConfig {
    /// iceoryx2 `global.prefix`: unique per run and per test (e.g. `t<pid>_<n>_`). Letters, digits,
    /// `-`, `_` and `.` only, at most 64 bytes.
    pub domain: String,
    /// Install the SIGINT/SIGTERM latch (see [`termination_requested`]). Off only for processes
    /// that handle signals themselves.
    pub handle_signals: bool,
}

impl BusConfig {
    pub fn new(domain: impl Into<String>) -> Self {
        Self { domain: domain.into(), handle_signals: true }
    }

    /// The iceoryx2 configuration of this domain. Starts from iceoryx2's built-in defaults (not
    /// from a config file that may or may not exist on the machine), so every process agrees.
    pub fn iceoryx_config(&self) -> Result<Config> {
        let bad = |reason: &str| BusError::InvalidDomain { domain: self.domain.clone(), reason: reason.into() };
        if self.domain.is_empty() {
            return Err(bad("empty"));
        }
        if self.domain.len() > 64 {
            return Err(bad("longer than 64 bytes"));
        }
        if !self.domain.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.')) {
            return Err(bad("only ASCII letters, digits, '-', '_' and '.' are allowed"));
        }
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(self.domain.as_bytes()).map_err(|e| bad(&format!("not a valid file name prefix ({e:?})")))?;
        Ok(config)
    }
}

/// A process's (or thread's) connection to one domain: an iceoryx2 node.
///
/// Ports created from it are single-threaded (`ipc::Service`): create a `Bus` per thread that
/// talks on the bus.
pub struct Bus {
    node: Node<Ipc>,
    config: Config,
    domain: String,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus").field("domain", &self.domain).field("node", &self.node.name().as_str()).finish()
    }
}

impl Bus {
    /// Joins `domain` as node `node_name`, with SIGINT/SIGTERM handling.
    pub fn new(domain: &str, node_name: &str) -> Result<Self> {
        Self::with_config(&BusConfig::new(domain), node_name)
    }

    pub fn with_config(config: &BusConfig, node_name: &str) -> Result<Self> {
        logging::install();
        let iox_config = config.iceoryx_config()?;
        let name = NodeName::new(node_name).map_err(|e| BusError::InvalidName {
            what: "node",
            name: node_name.into(),
            reason: format!("{e:?} (at most 128 bytes)"),
        })?;
        if config.handle_signals {
            signals::install();
        }
        // The node never looks at signals itself: iceoryx2's check consumes the signal, and the
        // latch in `signals` must be the only consumer.
        let node = NodeBuilder::new()
            .name(&name)
            .config(&iox_config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| BusError::Node {
                domain: config.domain.clone(),
                node: node_name.into(),
                reason: format!("{e:?}"),
            })?;
        restrict_management_segment(&config.domain);
        Ok(Self { node, config: iox_config, domain: config.domain.clone() })
    }

    pub fn domain(&self) -> &str {
        &self.domain
    }

    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    pub fn iceoryx_config(&self) -> &Config {
        &self.config
    }

    /// True once SIGINT or SIGTERM was received (or [`request_termination`] was called).
    pub fn termination_requested(&self) -> bool {
        termination_requested()
    }

    /// Typed publisher of `M` on `M::TOPIC`.
    pub fn publisher<M: mb2c_msgs::Message>(&self) -> Result<Publisher<M>> {
        Publisher::new(self)
    }

    /// Typed subscriber of `M` on `M::TOPIC`.
    pub fn subscriber<M: mb2c_msgs::Message>(&self) -> Result<Subscriber<M>> {
        Subscriber::new(self)
    }

    /// Publisher of already-encoded bytes (replay).
    pub fn raw_publisher(&self, topic: RawTopic) -> Result<RawPublisher> {
        RawPublisher::new(self, topic)
    }

    /// Subscriber that hands out the bytes as sent (recorder).
    pub fn raw_subscriber(&self, topic: RawTopic) -> Result<RawSubscriber> {
        RawSubscriber::new(self, topic)
    }

    /// Client side (planner) of a batch service named `name`.
    pub fn batch_client(&self, name: &str, config: BatchConfig) -> Result<BatchClient> {
        BatchClient::new(self, name, config)
    }

    /// Server side (predictor) of a batch service named `name`.
    pub fn batch_server(&self, name: &str, config: BatchConfig) -> Result<BatchServer> {
        BatchServer::new(self, name, config)
    }

    /// A WaitSet to wait on several subscribers at once (see [`Waiter`]).
    pub fn waiter(&self) -> Result<Waiter> {
        Waiter::new()
    }

    /// Removes the resources of dead nodes in this domain (see [`cleanup_domain`]).
    pub fn cleanup_dead_nodes(&self) -> CleanupReport {
        let state = self.node.try_cleanup_dead_nodes();
        CleanupReport {
            dead_nodes_removed: state.cleanups as usize,
            dead_nodes_failed: state.failed_cleanups as usize,
            ..CleanupReport::default()
        }
    }
}

/// Where iceoryx2 0.10 keeps its POSIX shared memory (`shm_open` names) on Linux.
const SHM_DIR: &str = "/dev/shm";

/// iceoryx2 0.10 creates each domain's node-counter segment (`<prefix>…global_mgmt`) with
/// `enable_global_access(true)` hard-coded (`node/global_management_segment.rs`), i.e. mode 0666,
/// and no config key or builder option changes it. Every process of a domain runs as the same
/// user, so owner read-write (0600, what iceoryx2 gives every other segment) is all it needs:
/// taken back here, right after the node that may have created it.
fn restrict_management_segment(domain: &str) {
    use std::os::unix::fs::PermissionsExt;
    let prefix = domain.as_bytes();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.as_encoded_bytes();
        if !(name.starts_with(prefix) && name.ends_with(b"global_mgmt")) {
            continue;
        }
        let Ok(meta) = entry.metadata() else { continue };
        if meta.permissions().mode() & 0o077 != 0 {
            // Fails harmlessly for a segment another user owns (not ours to change).
            let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

/// Files of `domain` left in shared memory (iceoryx2's segments and its service and node
/// directories' entries are all named with the domain as prefix).
pub fn domain_files(domain: &str) -> Vec<std::path::PathBuf> {
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter(|e| e.file_name().as_encoded_bytes().starts_with(domain.as_bytes()))
        .map(|e| e.path())
        .collect()
}

pub(crate) fn service_name(topic: &str) -> Result<ServiceName> {
    ServiceName::new(topic).map_err(|e| BusError::InvalidName {
        what: "service",
        name: topic.into(),
        reason: format!("{e:?} (at most 255 bytes)"),
    })
}

/// What [`cleanup_domain`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanupReport {
    pub alive_nodes: usize,
    pub dead_nodes_removed: usize,
    pub dead_nodes_failed: usize,
    /// Services removed because no live node remained in the domain.
    pub stale_services_removed: usize,
    /// The domain's small persistent management segment (iceoryx2's node counter) was removed,
    /// which leaves nothing of the domain in shared memory.
    pub management_segment_removed: bool,
}

/// Cleans a domain up after its processes ended or crashed: removes every dead node's resources
/// and, if no live node is left in the domain, force-removes every remaining service (stale static
/// configs of a process killed while creating a service would otherwise make the next run's open
/// fail) and the domain's management segment. Safe while processes of the domain are alive: live
/// nodes and services are then left alone. Do not call it while a process of the domain is being
/// started (the check for live nodes and the removal are not atomic).
pub fn cleanup_domain(domain: &str) -> Result<CleanupReport> {
    let config = BusConfig { domain: domain.into(), handle_signals: false }.iceoryx_config()?;
    let err = |reason: String| BusError::Cleanup { domain: domain.into(), reason };
    let mut report = CleanupReport::default();
    let mut dead = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => report.alive_nodes += 1,
            NodeState::Dead(view) => dead.push(view),
            // Owned by another user or half-created: nothing we may touch.
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| err(format!("cannot list nodes: {e:?}")))?;
    for view in dead {
        match view.try_remove_stale_resources() {
            Ok(()) => report.dead_nodes_removed += 1,
            Err(e) => {
                tracing::warn!(domain, error = ?e, "cannot remove a dead node's resources");
                report.dead_nodes_failed += 1;
            }
        }
    }
    if report.alive_nodes == 0 {
        let mut stale = Vec::new();
        Ipc::list(&config, |details| {
            use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as Static;
            let pattern = match details.static_details.messaging_pattern() {
                Static::PublishSubscribe(_) => Some(MessagingPattern::PublishSubscribe),
                Static::Event(_) => Some(MessagingPattern::Event),
                Static::RequestResponse(_) => Some(MessagingPattern::RequestResponse),
                Static::Blackboard(_) => Some(MessagingPattern::Blackboard),
                #[allow(unreachable_patterns)]
                _ => None,
            };
            if let Some(pattern) = pattern {
                stale.push((*details.static_details.name(), pattern));
            }
            CallbackProgression::Continue
        })
        .map_err(|e| err(format!("cannot list services: {e:?}")))?;
        if !stale.is_empty() {
            // force_remove_service lives on a node; a temporary one in the same domain is enough.
            let node = NodeBuilder::new()
                .config(&config)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<Ipc>()
                .map_err(|e| err(format!("cannot create a node: {e:?}")))?;
            for (name, pattern) in stale {
                // SAFETY: no live node exists in this domain, so nobody uses the service.
                match unsafe { node.force_remove_service(&name, pattern) } {
                    Ok(true) => report.stale_services_removed += 1,
                    Ok(false) => {}
                    Err(e) => {
                        tracing::warn!(domain, service = name.as_str(), error = ?e, "cannot remove a stale service")
                    }
                }
            }
        }
        // SAFETY: no live node exists in this domain (checked above), so no process uses it.
        report.management_segment_removed =
            unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Ipc>(&config) }.unwrap_or(false);
    }
    Ok(report)
}

/// A point in time after which a wait gives up; `Duration::MAX` (or anything that overflows the
/// clock) means never.
pub(crate) struct Deadline(Option<std::time::Instant>);

impl Deadline {
    pub(crate) fn after(timeout: Duration) -> Self {
        Self(std::time::Instant::now().checked_add(timeout))
    }

    /// Time left, or `None` once the deadline has passed.
    pub(crate) fn remaining(&self) -> Option<Duration> {
        match self.0 {
            None => Some(Duration::MAX),
            Some(at) => at.checked_duration_since(std::time::Instant::now()).filter(|d| !d.is_zero()),
        }
    }
}

/// Returns at most `d`, so that blocking waits look at the signal latch regularly even when a
/// signal is delivered to another thread than the waiting one.
pub(crate) fn signal_slice(d: Duration) -> Duration {
    d.min(qos::SIGNAL_CHECK_INTERVAL)
}

mod logging {
    use iceoryx2_log::{Log, LogLevel};
    use std::sync::Once;

    /// Forwards iceoryx2's log lines into `tracing` (target `iceoryx2`).
    struct TracingLogger;

    impl Log for TracingLogger {
        fn log(&self, level: LogLevel, origin: std::fmt::Arguments, message: std::fmt::Arguments) {
            match level {
                LogLevel::Trace => {
                    tracing::trace!(target: "iceoryx2", origin = %origin, "{message}")
                }
                LogLevel::Debug => {
                    tracing::debug!(target: "iceoryx2", origin = %origin, "{message}")
                }
                LogLevel::Info => tracing::info!(target: "iceoryx2", origin = %origin, "{message}"),
                LogLevel::Warn => tracing::warn!(target: "iceoryx2", origin = %origin, "{message}"),
                LogLevel::Error | LogLevel::Fatal => {
                    tracing::error!(target: "iceoryx2", origin = %origin, "{message}")
                }
            }
        }
    }

    static LOGGER: TracingLogger = TracingLogger;
    static ONCE: Once = Once::new();

    pub(crate) fn install() {
        ONCE.call_once(|| {
            iceoryx2_log::set_logger(&LOGGER);
        });
    }
}
