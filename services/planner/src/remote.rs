//! [`RolloutModel`] over the bus: the predictor process computes the rollouts.
//!
//! One call = one request in flight: loan the request in shared memory, write the initial state
//! and the forecast into it, lend its action part to the planner (`io.write_actions`), send,
//! wait for the response (event-driven, with a deadline), lend the response payload to the
//! planner (`io.read_predictions`, or `io.read_rollout` with the members' disagreement when the
//! planner wants it: a header flag asks the predictor to append it) and drop it. Nothing is
//! copied or serialised; nothing is allocated per call.
//!
//! Bus time: (server receive − request send) + (client receive − response send), from the
//! headers' wall-clock stamps (`send_time_ns` both ways, `receive_time_ns` set by the server).
//! The server's compute time between its receive and its send is not bus time.

use crate::rollout::{RolloutDims, RolloutError, RolloutIo, RolloutModel, RolloutRequest, RolloutStats};
use mb2c_bus::{BatchClient, BatchConfig, Bus, BusError, now_ns, qos};
use mb2c_msgs::{RolloutHeader, RolloutLayout, rollout_flags, rollout_status};
use std::time::Duration;

/// The predictor's rollouts through a [`BatchClient`].
pub struct RemoteRollouts {
    client: BatchClient,
    dims: RolloutDims,
    max_samples: usize,
    max_horizon: usize,
    timeout: Duration,
    /// Model version the planner expects (0 = whichever the predictor serves).
    expected_version: u64,
}

impl std::fmt::Debug for RemoteRollouts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteRollouts")
            .field("service", &self.client.name())
            .field("dims", &self.dims)
            .field("max_samples", &self.max_samples)
            .field("max_horizon", &self.max_horizon)
            .field("timeout", &self.timeout)
            .finish()
    }
}

/// The request/response capacity for up to `max_samples × max_horizon` rollouts of `dims`
/// (responses without the disagreement).
pub fn batch_config(dims: RolloutDims, max_samples: usize, max_horizon: usize) -> BatchConfig {
    BatchConfig::for_layout(&layout(dims, max_samples, max_horizon, false))
}

fn layout(dims: RolloutDims, samples: usize, horizon: usize, disagreement: bool) -> RolloutLayout {
    RolloutLayout {
        samples,
        horizon,
        state_dim: dims.state,
        action_dim: dims.action,
        env_dim: dims.environment,
        disagreement,
    }
}

impl RemoteRollouts {
    /// A client of the domain's rollout service, with buffers for up to `max_samples ×
    /// max_horizon` per request; each call waits at most `timeout` for its response.
    pub fn connect(
        bus: &Bus,
        dims: RolloutDims,
        max_samples: usize,
        max_horizon: usize,
        timeout: Duration,
    ) -> Result<Self, BusError> {
        let client = bus.batch_client(qos::ROLLOUT_SERVICE, batch_config(dims, max_samples, max_horizon))?;
        Ok(Self::new(client, dims, max_samples, max_horizon, timeout))
    }

    /// Over an existing client (its request segment must fit `max_samples × max_horizon`).
    pub fn new(
        client: BatchClient,
        dims: RolloutDims,
        max_samples: usize,
        max_horizon: usize,
        timeout: Duration,
    ) -> Self {
        Self { client, dims, max_samples, max_horizon, timeout, expected_version: 0 }
    }

    /// Waits (event-driven) until a predictor serves the rollout service; false on timeout.
    pub fn wait_for_server(&self, timeout: Duration) -> Result<bool, BusError> {
        self.client.wait_for_server(timeout)
    }

    /// Asks for a specific model version (0 = any); the response reports the one used.
    pub fn set_expected_version(&mut self, version: u64) {
        self.expected_version = version;
    }

    pub fn client(&self) -> &BatchClient {
        &self.client
    }
}

fn bus_err(what: &str) -> impl Fn(BusError) -> RolloutError + '_ {
    move |e| RolloutError::Model(format!("{what}: {e}"))
}

impl RolloutModel for RemoteRollouts {
    fn dims(&self) -> RolloutDims {
        self.dims
    }

    fn rollout(&mut self, request: &RolloutRequest<'_>, io: &mut dyn RolloutIo) -> Result<RolloutStats, RolloutError> {
        request.check(self.dims)?;
        let (samples, horizon) = (request.samples, request.horizon);
        if samples > self.max_samples || horizon > self.max_horizon {
            return Err(RolloutError::Capacity {
                samples,
                horizon,
                max_samples: self.max_samples,
                max_horizon: self.max_horizon,
            });
        }
        if self.client.in_flight() {
            // The answer to an earlier request that timed out: it is of no use any more.
            self.client.cancel();
        }
        let disagreement = io.wants_disagreement();
        let layout = layout(self.dims, samples, horizon, disagreement);
        let header = RolloutHeader {
            step: request.step,
            iteration: request.iteration,
            model_version: self.expected_version,
            samples: samples as u32,
            horizon: horizon as u32,
            state_dim: self.dims.state as u32,
            action_dim: self.dims.action as u32,
            env_dim: self.dims.environment as u32,
            flags: if disagreement { rollout_flags::DISAGREEMENT } else { 0 },
            ..RolloutHeader::default()
        };
        let mut loan =
            self.client.loan_request(header, layout.request_len()).map_err(bus_err("cannot loan a rollout request"))?;
        {
            let (state, env, actions) = layout
                .split_request_mut(loan.payload_mut())
                .ok_or_else(|| RolloutError::Protocol("the loaned request has the wrong length".into()))?;
            state.copy_from_slice(request.initial_state);
            env.copy_from_slice(request.environment);
            io.write_actions(actions);
        }
        let sent_ns = now_ns();
        let id = loan.send().map_err(bus_err("cannot send the rollout request"))?;
        let response = match self.client.receive_response_timeout(self.timeout) {
            Ok(Some(response)) => response,
            Ok(None) => {
                self.client.cancel();
                return Err(RolloutError::Model(format!(
                    "no rollout response from the predictor within {} ms (step {}, iteration {})",
                    self.timeout.as_millis(),
                    request.step,
                    request.iteration
                )));
            }
            Err(e) => return Err(bus_err("waiting for the rollout response")(e)),
        };
        let received_ns = now_ns();
        let h = *response.header();
        if h.request_id != id {
            return Err(RolloutError::Protocol(format!("response to request {} while waiting for {id}", h.request_id)));
        }
        if h.status != rollout_status::OK {
            return Err(RolloutError::Model(format!(
                "the predictor refused the rollout of step {} ({samples} × {horizon}): status {} ({})",
                request.step,
                h.status,
                rollout_status::describe(h.status)
            )));
        }
        let Some((predicted, spread)) = layout.split_response(response.data()) else {
            return Err(RolloutError::Length {
                what: "predicted states (and disagreement) from the predictor",
                expected: layout.response_len(),
                got: response.data().len(),
            });
        };
        match spread {
            Some(_) => io.read_rollout(predicted, spread),
            None => io.read_predictions(predicted),
        }
        drop(response);
        let bus_ns = match h.receive_time_ns {
            0 => None,
            server_received => {
                Some(server_received.saturating_sub(sent_ns) + received_ns.saturating_sub(h.send_time_ns))
            }
        };
        Ok(RolloutStats { model_version: h.model_version, bus_ns })
    }
}
