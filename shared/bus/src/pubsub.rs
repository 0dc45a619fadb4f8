//! Typed and raw publish-subscribe over `[u8]` with a [`MsgHeader`], paired with an event service.

use crate::qos::{self, TopicQos};
use crate::{Bus, BusError, Deadline, Ipc, Result, service_name, signal_slice, termination_requested};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};
use mb2c_msgs::Message;
use std::marker::PhantomData;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// The fixed-size header beside every bincode payload.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("mb2c_bus::MsgHeader")]
pub struct MsgHeader {
    /// Per-publisher sequence number, from 0.
    pub seq: u64,
    /// Publisher's wall clock at send, ns since the Unix epoch (recorded as MCAP `publish_time`).
    pub publish_time_ns: u64,
}

/// Wall-clock time in ns since the Unix epoch (bus timestamps only; cores use simulated time).
pub fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// Which service a raw port connects to: the topic plus what the attributes must say.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawTopic {
    pub topic: &'static str,
    pub type_name: &'static str,
    pub schema_version: u16,
}

impl RawTopic {
    pub fn of<M: Message>() -> Self {
        Self { topic: M::TOPIC, type_name: M::TYPE_NAME, schema_version: M::SCHEMA_VERSION }
    }
}

type PubSubService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], MsgHeader>;

pub(crate) fn attribute_verifier(
    topic: &str,
    type_name: &str,
    codec: &str,
    schema_version: u16,
) -> Result<AttributeVerifier> {
    let bad = |what: &str, e: &dyn std::fmt::Debug| BusError::InvalidName {
        what: "service attribute",
        name: format!("{topic}: {what}"),
        reason: format!("{e:?}"),
    };
    let mut verifier = AttributeVerifier::new();
    for (key, value) in
        [("type", type_name.to_string()), ("codec", codec.to_string()), ("schema_version", schema_version.to_string())]
    {
        let k = key.try_into().map_err(|e| bad(key, &e))?;
        let v = value.as_str().try_into().map_err(|e| bad(&value, &e))?;
        verifier = verifier.require(&k, &v).map_err(|e| bad(key, &e))?;
    }
    Ok(verifier)
}

pub(crate) fn describe_attributes(set: &AttributeSet) -> String {
    let parts: Vec<String> = set.iter().map(|a| format!("{}={}", a.key(), a.value())).collect();
    if parts.is_empty() { "no attributes".into() } else { parts.join(", ") }
}

pub(crate) fn found_attributes(bus: &Bus, topic: &str, pattern: MessagingPattern) -> String {
    match service_name(topic).ok().and_then(|name| Ipc::details(&name, bus.iceoryx_config(), pattern).ok().flatten()) {
        Some(details) => describe_attributes(details.static_details.attributes()),
        None => "unknown attributes (the service vanished)".into(),
    }
}

/// Retries a service open/create a few times over transient states (a service being removed by
/// its last user, or a creator that has not finished yet).
pub(crate) fn with_retries<T, E: Copy>(
    mut attempt: impl FnMut() -> std::result::Result<T, E>,
    transient: impl Fn(E) -> bool,
) -> std::result::Result<T, E> {
    let mut delay = Duration::from_millis(1);
    for _ in 0..8 {
        match attempt() {
            Err(e) if transient(e) => std::thread::sleep(delay),
            other => return other,
        }
        delay *= 2;
    }
    attempt()
}

fn open_pubsub(bus: &Bus, topic: RawTopic, q: &TopicQos) -> Result<PubSubService> {
    let name = service_name(topic.topic)?;
    let verifier = attribute_verifier(topic.topic, topic.type_name, mb2c_codec::CODEC_ID, topic.schema_version)?;
    let expected = describe_attributes(verifier.required_attributes());
    let result = with_retries(
        || {
            bus.node()
                .service_builder(&name)
                .publish_subscribe::<[u8]>()
                .user_header::<MsgHeader>()
                .enable_safe_overflow(false)
                .subscriber_max_buffer_size(q.subscriber_buffer)
                .history_size(q.history)
                .subscriber_max_borrowed_samples(q.max_borrowed_samples)
                .max_subscribers(q.max_subscribers)
                .max_publishers(q.max_publishers)
                .max_nodes(q.max_nodes)
                .open_or_create_with_attributes(&verifier)
        },
        |e| {
            matches!(
                e,
                PublishSubscribeOpenOrCreateError::SystemInFlux
                    | PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                        PublishSubscribeOpenError::IsMarkedForDestruction | PublishSubscribeOpenError::HangsInCreation
                    )
            )
        },
    );
    result.map_err(|e| match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            PublishSubscribeOpenError::IncompatibleAttributes,
        ) => BusError::AttributeMismatch {
            topic: topic.topic.into(),
            expected,
            found: found_attributes(bus, topic.topic, MessagingPattern::PublishSubscribe),
        },
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(PublishSubscribeOpenError::IncompatibleTypes) => {
            BusError::Service {
                topic: topic.topic.into(),
                pattern: "publish-subscribe",
                reason: "the existing service has a different payload or header type (not [u8] + mb2c_bus::MsgHeader)"
                    .into(),
            }
        }
        other => BusError::Service {
            topic: topic.topic.into(),
            pattern: "publish-subscribe",
            reason: format!(
                "{other:?} (the existing service may use different QoS; all processes must use mb2c_bus::qos)"
            ),
        },
    })
}

pub(crate) type EventService = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

pub(crate) fn open_event(bus: &Bus, name: &str) -> Result<EventService> {
    let service = service_name(name)?;
    with_retries(
        || {
            bus.node()
                .service_builder(&service)
                .event()
                .max_listeners(qos::EVENT_MAX_LISTENERS)
                .max_notifiers(qos::EVENT_MAX_NOTIFIERS)
                .max_nodes(qos::EVENT_MAX_NODES)
                .open_or_create()
        },
        |e| {
            use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
            matches!(
                e,
                EventOpenOrCreateError::SystemInFlux
                    | EventOpenOrCreateError::EventOpenError(
                        EventOpenError::IsMarkedForDestruction | EventOpenError::HangsInCreation
                    )
            )
        },
    )
    .map_err(|e| BusError::Service { topic: name.into(), pattern: "event", reason: format!("{e:?}") })
}

pub(crate) fn notifier(bus: &Bus, name: &str) -> Result<Notifier<Ipc>> {
    open_event(bus, name)?.notifier_builder().create().map_err(|e| BusError::Port {
        topic: name.into(),
        port: "notifier",
        reason: format!("{e:?}"),
    })
}

pub(crate) fn listener(bus: &Bus, name: &str) -> Result<Listener<Ipc>> {
    open_event(bus, name)?.listener_builder().create().map_err(|e| BusError::Port {
        topic: name.into(),
        port: "listener",
        reason: format!("{e:?}"),
    })
}

/// Consumes every pending notification of `listener` (so a WaitSet does not wake again for them).
pub(crate) fn drain(listener: &Listener<Ipc>, topic: &str) -> Result<()> {
    listener.try_wait(|_| {}).map(|_| ()).map_err(|e| BusError::Io {
        topic: topic.into(),
        operation: "draining events",
        reason: format!("{e:?}"),
    })
}

/// Blocks on `listener` for at most `timeout` (in signal-check slices). Returns Ok(()) when a
/// notification arrived or time is up; the caller re-checks its data source either way.
pub(crate) fn wait_listener(listener: &Listener<Ipc>, topic: &str, timeout: Duration) -> Result<()> {
    use iceoryx2::port::listener::ListenerWaitError;
    if termination_requested() {
        return Err(BusError::TerminationRequested);
    }
    match listener.timed_wait(|_| {}, signal_slice(timeout)) {
        Ok(_) => Ok(()),
        // A signal interrupted the wait; the latch tells whether it was a termination request.
        Err(ListenerWaitError::InterruptSignal) => {
            if termination_requested() {
                Err(BusError::TerminationRequested)
            } else {
                Ok(())
            }
        }
        Err(e) => {
            Err(BusError::Io { topic: topic.into(), operation: "waiting for an event", reason: format!("{e:?}") })
        }
    }
}

/// Publishes already-encoded payloads with a caller-chosen header (replay), or is the engine of
/// the typed [`Publisher`].
pub struct RawPublisher {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, [u8], MsgHeader>,
    notifier: Notifier<Ipc>,
    service: PubSubService,
    topic: RawTopic,
    max_bytes: usize,
    undelivered: u64,
}

/// Event id a new publisher sends on its topic's event service, so that subscribers blocked in a
/// wait attach to it right away (samples use the default id 0).
pub(crate) const NEW_PUBLISHER_EVENT: usize = 1;

impl std::fmt::Debug for RawPublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawPublisher").field("topic", &self.topic.topic).finish()
    }
}

impl RawPublisher {
    pub(crate) fn new(bus: &Bus, topic: RawTopic) -> Result<Self> {
        let q = qos::for_topic(topic.topic);
        let service = open_pubsub(bus, topic, &q)?;
        let name = topic.topic;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(q.initial_max_bytes)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &BackpressureInfo| {
                if info.elapsed_time < qos::DELIVERY_TIMEOUT {
                    BackpressureAction::Retry
                } else {
                    tracing::error!(
                        topic = name,
                        receiver = info.receiver_port_id,
                        waited_s = info.elapsed_time.as_secs_f64(),
                        "a subscriber's buffer stayed full; giving up delivery to it"
                    );
                    BackpressureAction::DiscardDataAndFail
                }
            })
            .create()
            .map_err(|e| BusError::Port { topic: name.into(), port: "publisher", reason: format!("{e:?}") })?;
        let notifier = notifier(bus, name)?;
        // Waiting subscribers wake, attach to this publisher and so get back-pressure semantics
        // before the first burst (see "Connections" in the crate docs).
        notifier.notify_with_custom_event_id(EventId::new(NEW_PUBLISHER_EVENT)).map_err(|e| BusError::Io {
            topic: name.into(),
            operation: "announcing the publisher",
            reason: format!("{e:?}"),
        })?;
        Ok(Self { publisher, notifier, service, topic, max_bytes: q.max_bytes, undelivered: 0 })
    }

    pub fn topic(&self) -> RawTopic {
        self.topic
    }

    /// Messages that reached fewer subscribers than were registered when they were sent.
    pub fn undelivered(&self) -> u64 {
        self.undelivered
    }

    /// Subscribers registered on the topic now (of any process).
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Connects subscribers that appeared since the last send and hands them the history
    /// (sending does this too). Call it after a late subscriber joined if nothing is sent soon.
    pub fn update_connections(&self) -> Result<()> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher.update_connections().map_err(|e| BusError::Io {
            topic: self.topic.topic.into(),
            operation: "updating connections",
            reason: format!("{e:?}"),
        })
    }

    /// Sends `bytes` with exactly `header` (replay keeps the recorded seq and publish time).
    pub fn publish_bytes(&mut self, bytes: &[u8], header: MsgHeader) -> Result<()> {
        self.publish_with(bytes.len(), header, |out| {
            for (d, &b) in out.iter_mut().zip(bytes) {
                d.write(b);
            }
            Ok(bytes.len())
        })
    }

    /// Loans `len` bytes, lets `fill` initialise them (returning how many it wrote, which must be
    /// `len`), sets the header, sends and notifies.
    pub(crate) fn publish_with(
        &mut self,
        len: usize,
        header: MsgHeader,
        fill: impl FnOnce(&mut [std::mem::MaybeUninit<u8>]) -> Result<usize>,
    ) -> Result<()> {
        let topic = self.topic.topic;
        if len > self.max_bytes {
            return Err(BusError::TooLarge { topic: topic.into(), len, max: self.max_bytes });
        }
        let mut sample = self.publisher.loan_slice_uninit(len).map_err(|e| BusError::Io {
            topic: topic.into(),
            operation: "loaning a sample",
            reason: format!("{e:?}"),
        })?;
        let written = fill(sample.payload_mut())?;
        if written != len {
            return Err(BusError::Protocol {
                topic: topic.into(),
                reason: format!("encoder wrote {written} bytes into a {len}-byte sample"),
            });
        }
        *sample.user_header_mut() = header;
        // SAFETY: `fill` initialised all `len` bytes (checked just above).
        let sample = unsafe { sample.assume_init() };
        let delivered = sample.send().map_err(|e| BusError::Io {
            topic: topic.into(),
            operation: "sending",
            reason: format!("{e:?} (a subscriber did not read for {:?})", qos::DELIVERY_TIMEOUT),
        })?;
        let subscribers = self.service.dynamic_config().number_of_subscribers();
        if delivered < subscribers {
            // Usually a subscriber that joined a moment ago; otherwise one that never attached
            // and whose buffer is full (iceoryx2 then drops instead of back-pressuring).
            self.undelivered += 1;
            if self.undelivered.is_power_of_two() {
                tracing::warn!(
                    topic,
                    seq = header.seq,
                    delivered,
                    subscribers,
                    total = self.undelivered,
                    "message not delivered to every subscriber"
                );
            }
        }
        self.notifier.notify().map_err(|e| BusError::Io {
            topic: topic.into(),
            operation: "notifying",
            reason: format!("{e:?}"),
        })?;
        Ok(())
    }
}

/// Publishes `M` on `M::TOPIC`: encodes straight into the loaned shared-memory slice.
pub struct Publisher<M: Message> {
    raw: RawPublisher,
    next_seq: u64,
    _message: PhantomData<fn(&M)>,
}

impl<M: Message> std::fmt::Debug for Publisher<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher").field("topic", &M::TOPIC).field("next_seq", &self.next_seq).finish()
    }
}

impl<M: Message> Publisher<M> {
    pub(crate) fn new(bus: &Bus) -> Result<Self> {
        Ok(Self { raw: RawPublisher::new(bus, RawTopic::of::<M>())?, next_seq: 0, _message: PhantomData })
    }

    /// Encodes and sends `message`; returns the header it was sent with.
    pub fn publish(&mut self, message: &M) -> Result<MsgHeader> {
        let codec_err = |source| BusError::Codec { topic: M::TOPIC.into(), source };
        let len = mb2c_codec::encoded_size(message).map_err(codec_err)?;
        let header = MsgHeader { seq: self.next_seq, publish_time_ns: now_ns() };
        self.raw
            .publish_with(len, header, |out| mb2c_codec::encode_into_uninit_slice(message, out).map_err(codec_err))?;
        self.next_seq += 1;
        Ok(header)
    }

    /// See [`RawPublisher::update_connections`].
    pub fn update_connections(&self) -> Result<()> {
        self.raw.update_connections()
    }

    /// See [`RawPublisher::undelivered`].
    pub fn raw_undelivered(&self) -> u64 {
        self.raw.undelivered()
    }

    /// Sequence number the next message will carry.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }
}

/// A received sample, borrowed from shared memory until dropped.
pub struct RawSample {
    sample: Sample<Ipc, [u8], MsgHeader>,
}

impl RawSample {
    pub fn header(&self) -> MsgHeader {
        *self.sample.user_header()
    }
    pub fn bytes(&self) -> &[u8] {
        self.sample.payload()
    }
}

impl std::fmt::Debug for RawSample {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawSample").field("header", &self.header()).field("len", &self.bytes().len()).finish()
    }
}

/// Receives the bytes of a topic as they were sent, without decoding.
pub struct RawSubscriber {
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [u8], MsgHeader>,
    listener: Listener<Ipc>,
    topic: RawTopic,
}

impl std::fmt::Debug for RawSubscriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawSubscriber").field("topic", &self.topic.topic).finish()
    }
}

impl RawSubscriber {
    pub(crate) fn new(bus: &Bus, topic: RawTopic) -> Result<Self> {
        let q = qos::for_topic(topic.topic);
        let service = open_pubsub(bus, topic, &q)?;
        // The listener first: a notification sent between the two creations is not lost.
        let listener = listener(bus, topic.topic)?;
        let subscriber =
            service.subscriber_builder().buffer_size(q.subscriber_buffer).history_request(q.history).create().map_err(
                |e| BusError::Port { topic: topic.topic.into(), port: "subscriber", reason: format!("{e:?}") },
            )?;
        Ok(Self { subscriber, listener, topic })
    }

    pub fn topic(&self) -> RawTopic {
        self.topic
    }

    /// The next sample if one is buffered; never blocks.
    pub fn try_receive(&self) -> Result<Option<RawSample>> {
        let sample = self.subscriber.receive().map_err(|e| BusError::Io {
            topic: self.topic.topic.into(),
            operation: "receiving",
            reason: format!("{e:?}"),
        })?;
        Ok(sample.map(|sample| RawSample { sample }))
    }

    /// The next sample, waiting on the paired event for at most `timeout`. `Ok(None)` when the
    /// deadline passes; `Err(TerminationRequested)` after SIGINT/SIGTERM.
    pub fn receive_timeout(&self, timeout: Duration) -> Result<Option<RawSample>> {
        let deadline = Deadline::after(timeout);
        loop {
            if let Some(sample) = self.try_receive()? {
                return Ok(Some(sample));
            }
            let Some(left) = deadline.remaining() else {
                return Ok(None);
            };
            wait_listener(&self.listener, self.topic.topic, left)?;
        }
    }

    /// Attaches this subscriber to publishers that appeared since its last receive. Receiving,
    /// `has_samples` and [`crate::Waiter`] do this too; see the crate docs ("Connections").
    pub fn update_connections(&self) -> Result<()> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.subscriber.update_connections().map_err(|e| BusError::Io {
            topic: self.topic.topic.into(),
            operation: "updating connections",
            reason: format!("{e:?}"),
        })
    }

    /// True if a sample is buffered.
    pub fn has_samples(&self) -> Result<bool> {
        self.subscriber.has_samples().map_err(|e| BusError::Io {
            topic: self.topic.topic.into(),
            operation: "checking for samples",
            reason: format!("{e:?}"),
        })
    }

    pub(crate) fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }
}

/// Receives and decodes `M` from `M::TOPIC`.
pub struct Subscriber<M: Message> {
    raw: RawSubscriber,
    _message: PhantomData<fn() -> M>,
}

impl<M: Message> std::fmt::Debug for Subscriber<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subscriber").field("topic", &M::TOPIC).finish()
    }
}

impl<M: Message> Subscriber<M> {
    pub(crate) fn new(bus: &Bus) -> Result<Self> {
        Ok(Self { raw: RawSubscriber::new(bus, RawTopic::of::<M>())?, _message: PhantomData })
    }

    fn decode(sample: RawSample) -> Result<(MsgHeader, M)> {
        let header = sample.header();
        let message = mb2c_codec::decode::<M>(sample.bytes())
            .map_err(|source| BusError::Codec { topic: format!("{} (seq {})", M::TOPIC, header.seq), source })?;
        Ok((header, message))
    }

    /// The next message if one is buffered; never blocks.
    pub fn try_receive(&self) -> Result<Option<M>> {
        Ok(self.try_receive_with_header()?.map(|(_, m)| m))
    }

    pub fn try_receive_with_header(&self) -> Result<Option<(MsgHeader, M)>> {
        self.raw.try_receive()?.map(Self::decode).transpose()
    }

    /// The next message, blocking on the paired event for at most `timeout` (no polling).
    /// `Ok(None)` when the deadline passes; `Err(TerminationRequested)` after SIGINT/SIGTERM.
    pub fn receive_timeout(&self, timeout: Duration) -> Result<Option<M>> {
        Ok(self.receive_timeout_with_header(timeout)?.map(|(_, m)| m))
    }

    pub fn receive_timeout_with_header(&self, timeout: Duration) -> Result<Option<(MsgHeader, M)>> {
        self.raw.receive_timeout(timeout)?.map(Self::decode).transpose()
    }

    pub fn has_samples(&self) -> Result<bool> {
        self.raw.has_samples()
    }

    /// See [`RawSubscriber::update_connections`].
    pub fn update_connections(&self) -> Result<()> {
        self.raw.update_connections()
    }

    pub fn raw(&self) -> &RawSubscriber {
        &self.raw
    }
}
