//! Batched `[f32]` request-response for the planner↔predictor rollouts.
//!
//! One iceoryx2 request-response service `<name>` with `[f32]` payloads and a [`RolloutHeader`]
//! on both directions (the wire types are in `mb2c_msgs::rollout`), plus two event services, `<name>/request` (the client notifies after
//! sending, the server waits) and `<name>/response` (the server notifies after responding or when
//! it comes up, the client waits). Requests are written straight into the loaned request slice
//! and responses read in place: no copy, no serialisation. Segments are allocated once for the
//! largest batch ([`BatchConfig`], `Static` strategy, so no lost-sample-on-reallocate case).
//!
//! Why request-response rather than a pair of pub/sub topics: the response goes to the requesting
//! client only, the pending response tells whether the server is still connected (a dead
//! predictor is an error, not a silent timeout), and the request stays owned by the client until
//! the response arrives. Both move the same bytes through shared memory; measured round trips are
//! in the crate README.

use crate::pubsub::{
    attribute_verifier, describe_attributes, found_attributes, listener, notifier, now_ns, wait_listener, with_retries,
};
use crate::qos;
use crate::{Bus, BusError, Deadline, Ipc, Result, service_name};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::request_mut::RequestMut;
use iceoryx2::request_mut_uninit::RequestMutUninit;
use iceoryx2::response::Response;
use iceoryx2::response_mut::ResponseMut;
use iceoryx2::response_mut_uninit::ResponseMutUninit;
use iceoryx2::service::builder::request_response::{RequestResponseOpenError, RequestResponseOpenOrCreateError};
use mb2c_msgs::rollout::{ROLLOUT_SCHEMA_VERSION, ROLLOUT_TYPE_NAME};
use mb2c_msgs::{RolloutHeader, RolloutLayout};
use std::mem::MaybeUninit;
use std::time::Duration;

const F32_CODEC: &str = "f32le";

/// Event id the server sends on `<name>/response` when it comes up (responses use the default 0).
const SERVER_READY_EVENT: usize = 1;

/// Largest payloads, in f32 values. Both sides should use the same numbers (the client's request
/// segment and the server's response segment are sized from them, once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchConfig {
    pub max_request_floats: usize,
    pub max_response_floats: usize,
}

impl Default for BatchConfig {
    fn default() -> Self {
        Self { max_request_floats: qos::BATCH_DEFAULT_MAX_FLOATS, max_response_floats: qos::BATCH_DEFAULT_MAX_FLOATS }
    }
}

impl BatchConfig {
    /// Exactly enough for `layout`.
    pub fn for_layout(layout: &RolloutLayout) -> Self {
        Self { max_request_floats: layout.request_len().max(1), max_response_floats: layout.response_len().max(1) }
    }
}

type Pending = PendingResponse<Ipc, [f32], RolloutHeader, [f32], RolloutHeader>;
type RrService =
    iceoryx2::service::port_factory::request_response::PortFactory<Ipc, [f32], RolloutHeader, [f32], RolloutHeader>;

fn open_batch_service(bus: &Bus, name: &str) -> Result<RrService> {
    let service = service_name(name)?;
    let verifier = attribute_verifier(name, ROLLOUT_TYPE_NAME, F32_CODEC, ROLLOUT_SCHEMA_VERSION)?;
    let expected = describe_attributes(verifier.required_attributes());
    with_retries(
        || {
            bus.node()
                .service_builder(&service)
                .request_response::<[f32], [f32]>()
                .request_user_header::<RolloutHeader>()
                .response_user_header::<RolloutHeader>()
                .enable_safe_overflow_for_requests(false)
                .enable_safe_overflow_for_responses(false)
                .max_clients(qos::BATCH_MAX_CLIENTS)
                .max_servers(qos::BATCH_MAX_SERVERS)
                .max_active_requests_per_client(qos::BATCH_MAX_ACTIVE_REQUESTS_PER_CLIENT)
                .max_response_buffer_size(qos::BATCH_MAX_RESPONSE_BUFFER)
                .max_loaned_requests(qos::BATCH_MAX_LOANED_REQUESTS)
                .max_borrowed_responses_per_pending_response(qos::BATCH_MAX_BORROWED_RESPONSES)
                .max_nodes(qos::BATCH_MAX_NODES)
                .open_or_create_with_attributes(&verifier)
        },
        |e| {
            matches!(
                e,
                RequestResponseOpenOrCreateError::SystemInFlux
                    | RequestResponseOpenOrCreateError::RequestResponseOpenError(
                        RequestResponseOpenError::IsMarkedForDestruction | RequestResponseOpenError::HangsInCreation
                    )
            )
        },
    )
    .map_err(|e| match e {
        RequestResponseOpenOrCreateError::RequestResponseOpenError(
            RequestResponseOpenError::IncompatibleAttributes,
        ) => BusError::AttributeMismatch {
            topic: name.into(),
            expected,
            found: found_attributes(bus, name, MessagingPattern::RequestResponse),
        },
        other => BusError::Service {
            topic: name.into(),
            pattern: "request-response",
            reason: format!("{other:?} (all processes must use mb2c_bus::qos)"),
        },
    })
}

/// Refuses a port whose data segment would not fit: past [`qos::BATCH_MAX_PAYLOAD_BYTES`] per
/// payload, or larger than the free space of the shared-memory file system. iceoryx2 creates the
/// segment as a sparse file and only fails (or the machine runs out of memory) when it is touched.
fn check_segment(name: &str, port: &'static str, floats: usize) -> Result<()> {
    let payload_bytes = (floats as u64).saturating_mul(4);
    let segment_bytes = payload_bytes.saturating_mul(qos::BATCH_SEGMENT_SLOTS);
    let too_large =
        |limit: String| BusError::SegmentTooLarge { topic: name.into(), port, payload_bytes, segment_bytes, limit };
    if payload_bytes > qos::BATCH_MAX_PAYLOAD_BYTES {
        return Err(too_large(format!(
            "payloads are limited to {} bytes (mb2c_bus::qos)",
            qos::BATCH_MAX_PAYLOAD_BYTES
        )));
    }
    if let Some(free) = shm_free_bytes()
        && segment_bytes > free
    {
        return Err(too_large(format!("{SHM_DIR} has {free} bytes free")));
    }
    Ok(())
}

const SHM_DIR: &str = "/dev/shm";

/// Free bytes of the file system iceoryx2 puts its segments on (None where it cannot be asked).
fn shm_free_bytes() -> Option<u64> {
    let path = std::ffi::CString::new(SHM_DIR).ok()?;
    let mut stat = MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: `path` is NUL-terminated and `stat` is written by statvfs before it is read.
    if unsafe { libc::statvfs(path.as_ptr(), stat.as_mut_ptr()) } != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so it filled `stat`.
    let stat = unsafe { stat.assume_init() };
    Some(stat.f_bavail.saturating_mul(stat.f_frsize))
}

fn io(name: &str, operation: &'static str, e: impl std::fmt::Debug) -> BusError {
    BusError::Io { topic: name.into(), operation, reason: format!("{e:?}") }
}

/// The planner's side: one request in flight at a time.
pub struct BatchClient {
    service: RrService,
    client: Client<Ipc, [f32], RolloutHeader, [f32], RolloutHeader>,
    request_notifier: Notifier<Ipc>,
    response_listener: Listener<Ipc>,
    pending: Option<Pending>,
    name: String,
    next_request_id: u64,
    max_request_floats: usize,
}

impl std::fmt::Debug for BatchClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchClient").field("name", &self.name).field("in_flight", &self.pending.is_some()).finish()
    }
}

impl BatchClient {
    pub(crate) fn new(bus: &Bus, name: &str, config: BatchConfig) -> Result<Self> {
        check_segment(name, "client", config.max_request_floats)?;
        let service = open_batch_service(bus, name)?;
        let response_listener = listener(bus, &format!("{name}/response"))?;
        let request_notifier = notifier(bus, &format!("{name}/request"))?;
        let client = service
            .client_builder()
            .initial_max_slice_len(config.max_request_floats.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| BusError::Port { topic: name.into(), port: "client", reason: format!("{e:?}") })?;
        Ok(Self {
            service,
            client,
            request_notifier,
            response_listener,
            pending: None,
            name: name.into(),
            next_request_id: 1,
            max_request_floats: config.max_request_floats,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of servers currently attached to the service.
    pub fn servers(&self) -> usize {
        self.service.dynamic_config().number_of_servers()
    }

    /// Blocks until a server is attached (event-driven: the server announces itself), or the
    /// deadline passes. Returns whether one is attached.
    pub fn wait_for_server(&self, timeout: Duration) -> Result<bool> {
        let deadline = Deadline::after(timeout);
        loop {
            if self.servers() > 0 {
                return Ok(true);
            }
            let Some(left) = deadline.remaining() else {
                return Ok(false);
            };
            wait_listener(&self.response_listener, &self.name, left)?;
        }
    }

    /// Loans a zero-initialised request slice of `len` floats. Fill it through
    /// [`RequestLoan::payload_mut`] and [`RequestLoan::send`] it. Fails if a request is still in
    /// flight (receive its response or [`cancel`](Self::cancel) it first).
    pub fn loan_request(&mut self, header: RolloutHeader, len: usize) -> Result<RequestLoan<'_>> {
        self.check_can_loan(len)?;
        let mut request = self.client.loan_slice(len).map_err(|e| io(&self.name, "loaning a request", e))?;
        *request.user_header_mut() = header;
        Ok(RequestLoan { request, client: self })
    }

    /// Like [`loan_request`](Self::loan_request) without zeroing the slice first (saves a memset
    /// of the whole payload, ~80 µs per 2 MiB here): write every element, then
    /// [`RequestLoanUninit::write_from_slice`] or `assume_init`.
    pub fn loan_request_uninit(&mut self, header: RolloutHeader, len: usize) -> Result<RequestLoanUninit<'_>> {
        self.check_can_loan(len)?;
        let mut request = self.client.loan_slice_uninit(len).map_err(|e| io(&self.name, "loaning a request", e))?;
        *request.user_header_mut() = header;
        Ok(RequestLoanUninit { request, client: self })
    }

    fn check_can_loan(&self, len: usize) -> Result<()> {
        if self.pending.is_some() {
            return Err(BusError::Protocol {
                topic: self.name.clone(),
                reason: "a request is still in flight; receive its response or cancel it first".into(),
            });
        }
        if len > self.max_request_floats {
            return Err(BusError::TooLarge {
                topic: self.name.clone(),
                len: len * 4,
                max: self.max_request_floats * 4,
            });
        }
        Ok(())
    }

    /// Convenience: loan, let `fill` write the payload in place, send.
    pub fn send_request_with(
        &mut self,
        header: RolloutHeader,
        len: usize,
        fill: impl FnOnce(&mut [f32]),
    ) -> Result<u64> {
        let mut loan = self.loan_request(header, len)?;
        fill(loan.payload_mut());
        loan.send()
    }

    /// True if the in-flight request has a response waiting.
    pub fn has_response(&self) -> bool {
        self.pending.as_ref().is_some_and(|p| p.has_response())
    }

    /// True if a request was sent and its response not yet received.
    pub fn in_flight(&self) -> bool {
        self.pending.is_some()
    }

    /// Drops the in-flight request (after a timeout); a late response to it is discarded.
    pub fn cancel(&mut self) {
        self.pending = None;
    }

    /// The response to the in-flight request if it has arrived; never blocks.
    pub fn try_receive_response(&mut self) -> Result<Option<BatchResponse>> {
        let Some(pending) = self.pending.as_ref() else {
            return Err(BusError::Protocol { topic: self.name.clone(), reason: "no request in flight".into() });
        };
        if let Some(response) = pending.receive().map_err(|e| io(&self.name, "receiving a response", e))? {
            self.pending = None;
            return Ok(Some(BatchResponse { response }));
        }
        if !pending.is_connected() {
            // The server may have responded and closed the stream in between: look once more.
            let last = pending.receive().map_err(|e| io(&self.name, "receiving a response", e))?;
            self.pending = None;
            return match last {
                Some(response) => Ok(Some(BatchResponse { response })),
                None => Err(BusError::NoServer { topic: self.name.clone() }),
            };
        }
        Ok(None)
    }

    /// Waits (event-driven) for the response to the in-flight request for at most `timeout`.
    /// `Ok(None)` on timeout (the request stays in flight); `Err(NoServer)` if no server holds it.
    pub fn receive_response_timeout(&mut self, timeout: Duration) -> Result<Option<BatchResponse>> {
        let deadline = Deadline::after(timeout);
        loop {
            if let Some(response) = self.try_receive_response()? {
                return Ok(Some(response));
            }
            let Some(left) = deadline.remaining() else {
                return Ok(None);
            };
            wait_listener(&self.response_listener, &self.name, left)?;
        }
    }

    pub(crate) fn response_listener(&self) -> &Listener<Ipc> {
        &self.response_listener
    }
}

/// A loaned, not yet sent request (see [`BatchClient::loan_request`]).
pub struct RequestLoan<'c> {
    request: RequestMut<Ipc, [f32], RolloutHeader, [f32], RolloutHeader>,
    client: &'c mut BatchClient,
}

impl RequestLoan<'_> {
    /// The request payload in shared memory (zero-initialised).
    pub fn payload_mut(&mut self) -> &mut [f32] {
        self.request.payload_mut()
    }
    pub fn header_mut(&mut self) -> &mut RolloutHeader {
        self.request.user_header_mut()
    }
    /// Sends the request, notifies the server and returns the request id.
    pub fn send(mut self) -> Result<u64> {
        let client = self.client;
        let id = client.next_request_id;
        let header = self.request.user_header_mut();
        header.request_id = id;
        header.send_time_ns = now_ns();
        let pending = self.request.send().map_err(|e| io(&client.name, "sending a request", e))?;
        if pending.number_of_server_connections() == 0 {
            return Err(BusError::NoServer { topic: client.name.clone() });
        }
        client.next_request_id += 1;
        client.pending = Some(pending);
        client.request_notifier.notify().map_err(|e| io(&client.name, "notifying the server", e))?;
        Ok(id)
    }
}

/// A loaned request whose payload is not initialised yet.
pub struct RequestLoanUninit<'c> {
    request: RequestMutUninit<Ipc, [MaybeUninit<f32>], RolloutHeader, [f32], RolloutHeader>,
    client: &'c mut BatchClient,
}

impl<'c> RequestLoanUninit<'c> {
    pub fn payload_mut(&mut self) -> &mut [MaybeUninit<f32>] {
        self.request.payload_mut()
    }
    pub fn header_mut(&mut self) -> &mut RolloutHeader {
        self.request.user_header_mut()
    }
    /// Copies `values` (exactly the loaned length) into the payload.
    pub fn write_from_slice(self, values: &[f32]) -> Result<RequestLoan<'c>> {
        if values.len() != self.request.payload().len() {
            return Err(BusError::Protocol {
                topic: self.client.name.clone(),
                reason: format!("{} values for a request of {}", values.len(), self.request.payload().len()),
            });
        }
        Ok(RequestLoan { request: self.request.write_from_slice(values), client: self.client })
    }
    /// # Safety
    /// Every element of [`payload_mut`](Self::payload_mut) must have been written.
    pub unsafe fn assume_init(self) -> RequestLoan<'c> {
        RequestLoan { request: unsafe { self.request.assume_init() }, client: self.client }
    }
}

/// A response, read in place from shared memory until dropped.
pub struct BatchResponse {
    response: Response<Ipc, [f32], RolloutHeader>,
}

impl BatchResponse {
    pub fn header(&self) -> &RolloutHeader {
        self.response.user_header()
    }
    pub fn data(&self) -> &[f32] {
        self.response.payload()
    }
}

impl std::fmt::Debug for BatchResponse {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchResponse").field("header", self.header()).field("len", &self.data().len()).finish()
    }
}

/// The predictor's side.
pub struct BatchServer {
    server: Server<Ipc, [f32], RolloutHeader, [f32], RolloutHeader>,
    request_listener: Listener<Ipc>,
    response_notifier: Notifier<Ipc>,
    name: String,
    max_response_floats: usize,
}

impl std::fmt::Debug for BatchServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchServer").field("name", &self.name).finish()
    }
}

impl BatchServer {
    pub(crate) fn new(bus: &Bus, name: &str, config: BatchConfig) -> Result<Self> {
        check_segment(name, "server", config.max_response_floats)?;
        let service = open_batch_service(bus, name)?;
        let request_listener = listener(bus, &format!("{name}/request"))?;
        let response_notifier = notifier(bus, &format!("{name}/response"))?;
        let server = service
            .server_builder()
            .initial_max_slice_len(config.max_response_floats.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| BusError::Port { topic: name.into(), port: "server", reason: format!("{e:?}") })?;
        // Wake clients blocked in wait_for_server.
        response_notifier
            .notify_with_custom_event_id(EventId::new(SERVER_READY_EVENT))
            .map_err(|e| io(name, "announcing the server", e))?;
        Ok(Self {
            server,
            request_listener,
            response_notifier,
            name: name.into(),
            max_response_floats: config.max_response_floats,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn has_requests(&self) -> Result<bool> {
        self.server.has_requests().map_err(|e| io(&self.name, "checking for requests", e))
    }

    /// The next request if one is waiting; never blocks.
    pub fn try_receive(&self) -> Result<Option<BatchRequest<'_>>> {
        let request = self.server.receive().map_err(|e| io(&self.name, "receiving a request", e))?;
        Ok(request.map(|active| BatchRequest { active, server: self }))
    }

    /// Waits (event-driven) for a request for at most `timeout`.
    pub fn receive_timeout(&self, timeout: Duration) -> Result<Option<BatchRequest<'_>>> {
        let deadline = Deadline::after(timeout);
        loop {
            if let Some(request) = self.try_receive()? {
                return Ok(Some(request));
            }
            let Some(left) = deadline.remaining() else {
                return Ok(None);
            };
            wait_listener(&self.request_listener, &self.name, left)?;
        }
    }

    pub(crate) fn request_listener(&self) -> &Listener<Ipc> {
        &self.request_listener
    }
}

/// A received request, read in place. Respond with [`loan_response`](Self::loan_response);
/// dropping it closes the request (the client then sees no more responses).
pub struct BatchRequest<'s> {
    active: ActiveRequest<Ipc, [f32], RolloutHeader, [f32], RolloutHeader>,
    server: &'s BatchServer,
}

impl BatchRequest<'_> {
    pub fn header(&self) -> &RolloutHeader {
        self.active.user_header()
    }
    pub fn data(&self) -> &[f32] {
        self.active.payload()
    }
    /// False if the client went away (its response would be discarded).
    pub fn is_connected(&self) -> bool {
        self.active.is_connected()
    }

    /// Loans a zero-initialised response slice of `len` floats; its header starts as a copy of
    /// the request's header with `status` 0.
    pub fn loan_response(&self, len: usize) -> Result<ResponseLoan<'_>> {
        let name = &self.server.name;
        if len > self.server.max_response_floats {
            return Err(BusError::TooLarge {
                topic: name.clone(),
                len: len * 4,
                max: self.server.max_response_floats * 4,
            });
        }
        let mut response = self.active.loan_slice(len).map_err(|e| io(name, "loaning a response", e))?;
        *response.user_header_mut() = RolloutHeader { status: 0, ..*self.header() };
        Ok(ResponseLoan { response, server: self.server })
    }

    /// Like [`loan_response`](Self::loan_response) without zeroing the slice first.
    pub fn loan_response_uninit(&self, len: usize) -> Result<ResponseLoanUninit<'_>> {
        let name = &self.server.name;
        if len > self.server.max_response_floats {
            return Err(BusError::TooLarge {
                topic: name.clone(),
                len: len * 4,
                max: self.server.max_response_floats * 4,
            });
        }
        let mut response = self.active.loan_slice_uninit(len).map_err(|e| io(name, "loaning a response", e))?;
        *response.user_header_mut() = RolloutHeader { status: 0, ..*self.header() };
        Ok(ResponseLoanUninit { response, server: self.server })
    }

    /// Sends an empty response with a nonzero `status` (the request could not be served).
    pub fn respond_error(&self, status: u32) -> Result<()> {
        let mut loan = self.loan_response(0)?;
        loan.header_mut().status = status.max(1);
        loan.send()
    }
}

/// A loaned, not yet sent response.
pub struct ResponseLoan<'s> {
    response: ResponseMut<Ipc, [f32], RolloutHeader>,
    server: &'s BatchServer,
}

impl ResponseLoan<'_> {
    pub fn payload_mut(&mut self) -> &mut [f32] {
        self.response.payload_mut()
    }
    pub fn header_mut(&mut self) -> &mut RolloutHeader {
        self.response.user_header_mut()
    }
    /// Sends the response and notifies the client.
    pub fn send(mut self) -> Result<()> {
        let name = &self.server.name;
        self.response.user_header_mut().send_time_ns = now_ns();
        self.response.send().map_err(|e| io(name, "sending a response", e))?;
        self.server.response_notifier.notify().map_err(|e| io(name, "notifying the client", e))?;
        Ok(())
    }
}

/// A loaned response whose payload is not initialised yet.
pub struct ResponseLoanUninit<'s> {
    response: ResponseMutUninit<Ipc, [MaybeUninit<f32>], RolloutHeader>,
    server: &'s BatchServer,
}

impl<'s> ResponseLoanUninit<'s> {
    pub fn payload_mut(&mut self) -> &mut [MaybeUninit<f32>] {
        self.response.payload_mut()
    }
    pub fn header_mut(&mut self) -> &mut RolloutHeader {
        self.response.user_header_mut()
    }
    /// Copies `values` (exactly the loaned length) into the payload.
    pub fn write_from_slice(self, values: &[f32]) -> Result<ResponseLoan<'s>> {
        if values.len() != self.response.payload().len() {
            return Err(BusError::Protocol {
                topic: self.server.name.clone(),
                reason: format!("{} values for a response of {}", values.len(), self.response.payload().len()),
            });
        }
        Ok(ResponseLoan { response: self.response.write_from_slice(values), server: self.server })
    }
    /// # Safety
    /// Every element of [`payload_mut`](Self::payload_mut) must have been written.
    pub unsafe fn assume_init(self) -> ResponseLoan<'s> {
        ResponseLoan { response: unsafe { self.response.assume_init() }, server: self.server }
    }
}
