//! Waiting on several sources at once with a deadline (an iceoryx2 WaitSet over the paired
//! event listeners).

use crate::pubsub::{RawSubscriber, Subscriber, drain};
use crate::{BatchClient, BatchServer, BusError, Deadline, Ipc, Result, signal_slice, termination_requested};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use mb2c_msgs::Message;
use std::time::Duration;

mod sealed {
    pub trait Sealed {}
}

/// Something a [`Waiter`] can wait on: a subscriber (typed or raw) or a batch port.
pub trait Waitable: sealed::Sealed {
    #[doc(hidden)]
    fn event_listener(&self) -> &Listener<Ipc>;
    /// True if data can be taken without blocking.
    fn is_ready(&self) -> Result<bool>;
    /// The topic or service name, for errors.
    fn wait_name(&self) -> &str;
}

impl sealed::Sealed for RawSubscriber {}
impl Waitable for RawSubscriber {
    fn event_listener(&self) -> &Listener<Ipc> {
        self.listener()
    }
    fn is_ready(&self) -> Result<bool> {
        self.has_samples()
    }
    fn wait_name(&self) -> &str {
        self.topic().topic
    }
}

impl<M: Message> sealed::Sealed for Subscriber<M> {}
impl<M: Message> Waitable for Subscriber<M> {
    fn event_listener(&self) -> &Listener<Ipc> {
        self.raw().listener()
    }
    fn is_ready(&self) -> Result<bool> {
        self.has_samples()
    }
    fn wait_name(&self) -> &str {
        M::TOPIC
    }
}

impl sealed::Sealed for BatchServer {}
impl Waitable for BatchServer {
    fn event_listener(&self) -> &Listener<Ipc> {
        self.request_listener()
    }
    fn is_ready(&self) -> Result<bool> {
        self.has_requests()
    }
    fn wait_name(&self) -> &str {
        self.name()
    }
}

impl sealed::Sealed for BatchClient {}
impl Waitable for BatchClient {
    fn event_listener(&self) -> &Listener<Ipc> {
        self.response_listener()
    }
    fn is_ready(&self) -> Result<bool> {
        Ok(self.has_response())
    }
    fn wait_name(&self) -> &str {
        self.name()
    }
}

/// Which attached sources (by attach index) have data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReadySet(u64);

impl ReadySet {
    pub fn contains(&self, index: usize) -> bool {
        index < 64 && self.0 & (1 << index) != 0
    }
    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }
    pub fn len(&self) -> usize {
        self.0.count_ones() as usize
    }
    /// Indices in ascending order.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        (0..64).filter(|&i| self.contains(i))
    }
}

/// Outcome of [`WaiterSet::wait`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// These sources have data (at least one).
    Ready(ReadySet),
    /// The deadline passed with nothing to read.
    Timeout,
    /// SIGINT/SIGTERM was received (see [`crate::termination_requested`]).
    TerminationRequested,
}

/// Owns an iceoryx2 WaitSet. Attach sources with [`Waiter::attach`], then call
/// [`WaiterSet::wait`] as often as needed.
///
/// ```no_run
/// # fn main() -> Result<(), mb2c_bus::BusError> {
/// # use mb2c_bus::*; use mb2c_msgs::*; use std::time::Duration;
/// let bus = Bus::new("run42_", "planner")?;
/// let obs = bus.subscriber::<Observation>()?;
/// let forecast = bus.subscriber::<Forecast>()?;
/// let waiter = bus.waiter()?;
/// let mut set = waiter.attach(&[&obs, &forecast])?;
/// match set.wait(Duration::from_secs(5))? {
///     Wake::Ready(ready) if ready.contains(0) => { let _ = obs.try_receive()?; }
///     Wake::Ready(_) => { let _ = forecast.try_receive()?; }
///     Wake::Timeout => {}
///     Wake::TerminationRequested => return Ok(()),
/// }
/// # Ok(()) }
/// ```
pub struct Waiter {
    waitset: WaitSet<Ipc>,
}

impl std::fmt::Debug for Waiter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Waiter").field("attachments", &self.waitset.len()).finish()
    }
}

impl Waiter {
    pub fn new() -> Result<Self> {
        // Signal handling off: the latch in `signals` is the only consumer of signals.
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| BusError::Wait { reason: format!("cannot create a WaitSet: {e:?}") })?;
        Ok(Self { waitset })
    }

    /// Attaches `sources` (at most 64); their positions are the indices a [`ReadySet`] reports.
    pub fn attach<'w, 'a>(&'w self, sources: &[&'a dyn Waitable]) -> Result<WaiterSet<'w, 'a>> {
        if sources.is_empty() || sources.len() > 64 {
            return Err(BusError::Wait { reason: format!("can wait on 1 to 64 sources, not {}", sources.len()) });
        }
        let mut guards = Vec::with_capacity(sources.len());
        for source in sources {
            let guard = self
                .waitset
                .attach_notification(source.event_listener())
                .map_err(|e| BusError::Wait { reason: format!("cannot attach {:?}: {e:?}", source.wait_name()) })?;
            guards.push(guard);
        }
        Ok(WaiterSet { waiter: self, _guards: guards, sources: sources.to_vec() })
    }
}

/// Sources attached to a [`Waiter`]; detached when dropped.
pub struct WaiterSet<'w, 'a> {
    waiter: &'w Waiter,
    _guards: Vec<WaitSetGuard<'w, 'a, Ipc>>,
    sources: Vec<&'a dyn Waitable>,
}

impl WaiterSet<'_, '_> {
    /// Blocks until at least one source has data, the deadline passes, or a termination signal
    /// arrives. Returns at once if data is already buffered (even if its notification was consumed
    /// earlier). Pending notifications are drained, so the WaitSet never spins.
    pub fn wait(&mut self, timeout: Duration) -> Result<Wake> {
        self.wait_inner(timeout, true)
    }

    /// [`Self::wait`] that goes on waiting after a termination signal (it never returns
    /// [`Wake::TerminationRequested`]): for a service that, told to stop, still waits a bounded
    /// time for its peers' last messages.
    pub fn wait_ignoring_termination(&mut self, timeout: Duration) -> Result<Wake> {
        self.wait_inner(timeout, false)
    }

    fn wait_inner(&mut self, timeout: Duration, stop_on_termination: bool) -> Result<Wake> {
        let deadline = Deadline::after(timeout);
        loop {
            let mut ready = 0u64;
            for (i, source) in self.sources.iter().enumerate() {
                // Drain first, then look: a sample arriving after the check re-notifies.
                drain(source.event_listener(), source.wait_name())?;
                if source.is_ready()? {
                    ready |= 1 << i;
                }
            }
            if ready != 0 {
                return Ok(Wake::Ready(ReadySet(ready)));
            }
            if stop_on_termination && termination_requested() {
                return Ok(Wake::TerminationRequested);
            }
            let Some(left) = deadline.remaining() else {
                return Ok(Wake::Timeout);
            };
            let result = self
                .waiter
                .waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, signal_slice(left))
                .map_err(|e| BusError::Wait { reason: format!("WaitSet failed: {e:?}") })?;
            match result {
                WaitSetRunResult::Interrupt
                | WaitSetRunResult::TerminationRequest
                | WaitSetRunResult::StopRequest
                | WaitSetRunResult::AllEventsHandled => {}
            }
        }
    }

    pub fn len(&self) -> usize {
        self.sources.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }
}
