//! The planner↔predictor rollout wire types: the header of every request and response of the
//! `rollout` batch service (`mb2c_bus::BatchClient` / `BatchServer`), its status codes, and where
//! things are in the flat `[f32]` payloads. Unlike the other messages these are not bincode: the
//! header is a `#[repr(C)]` iceoryx2 user header and the payloads are raw `f32`s in shared memory.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// `type` attribute of batch services. The names keep their `mb2c_bus::` prefix from when these
/// types lived in the bus crate: they identify the service to iceoryx2, not a Rust path.
pub const ROLLOUT_TYPE_NAME: &str = "mb2c_bus::Rollout";
/// Bumped whenever [`RolloutHeader`] or [`RolloutLayout`] changes (3: the disagreement flag).
pub const ROLLOUT_SCHEMA_VERSION: u16 = 3;

/// Header of rollout requests and responses. The response echoes `request_id`, `step`,
/// `iteration` and the dimensions, and sets `model_version` to the model that produced it.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("mb2c_bus::RolloutHeader")]
pub struct RolloutHeader {
    /// Unique per client, set by the bus's `BatchClient`; echoed by the server.
    pub request_id: u64,
    /// Control step the rollout is planned for.
    pub step: u64,
    /// Request: the model the planner expects (0 = any); response: the model used.
    pub model_version: u64,
    /// Sender's wall clock at send (ns since the epoch), set by the bus; gives the bus latency.
    pub send_time_ns: u64,
    /// MPPI/CEM iteration within the step.
    pub iteration: u32,
    /// K: number of sampled action sequences.
    pub samples: u32,
    /// H: steps per sequence.
    pub horizon: u32,
    pub state_dim: u32,
    pub action_dim: u32,
    pub env_dim: u32,
    /// Response: 0 = ok, anything else = the server could not compute it (payload is empty); see
    /// [`rollout_status`].
    pub status: u32,
    /// Request: what to return besides the predicted states ([`rollout_flags`]); echoed.
    pub flags: u32,
    /// Response: the server's wall clock when it took the request (ns since the epoch; 0 = not
    /// measured). With the two `send_time_ns` it splits the round trip into bus time and compute.
    pub receive_time_ns: u64,
}

/// Values of [`RolloutHeader::status`], shared by the predictor (which sets them) and the planner
/// (which reports them).
pub mod rollout_status {
    pub const OK: u32 = 0;
    /// The dimensions in the header do not match the payload or the server's model.
    pub const BAD_REQUEST: u32 = 1;
    /// The batch exceeds what the server's buffers were sized for.
    pub const CAPACITY: u32 = 2;
    /// The server has no model loaded yet.
    pub const NO_MODEL: u32 = 3;
    /// The model failed while computing the rollout.
    pub const FAILED: u32 = 4;
    /// The model predicted NaN or infinite states.
    pub const NON_FINITE: u32 = 5;

    /// A short description of a status value, for error messages.
    pub fn describe(status: u32) -> &'static str {
        match status {
            OK => "ok",
            BAD_REQUEST => "the request's dimensions do not fit the payload or the model",
            CAPACITY => "the batch exceeds the server's buffers",
            NO_MODEL => "no model is loaded",
            FAILED => "the model failed",
            NON_FINITE => "the model predicted non-finite states (NaN or infinity)",
            _ => "unknown status",
        }
    }
}

/// Bits of [`RolloutHeader::flags`].
pub mod rollout_flags {
    /// Also return the ensemble members' disagreement about every sample and step (see
    /// [`super::RolloutLayout`]); costs the server a little, so only a planner that uses it asks.
    pub const DISAGREEMENT: u32 = 1;
    /// Every bit a server understands; a request with others is refused.
    pub const KNOWN: u32 = DISAGREEMENT;
}

impl RolloutHeader {
    pub fn layout(&self) -> RolloutLayout {
        RolloutLayout {
            samples: self.samples as usize,
            horizon: self.horizon as usize,
            state_dim: self.state_dim as usize,
            action_dim: self.action_dim as usize,
            env_dim: self.env_dim as usize,
            disagreement: self.flags & rollout_flags::DISAGREEMENT != 0,
        }
    }
}

/// Where things are in the flat `[f32]` payloads (all row-major):
/// - request: initial state `[S]`, then the environment forecast `[H][E]`, then the action
///   samples `[K][H][A]`;
/// - response: predicted states `[K][H][S]` (state after applying step h's action), then, if
///   `disagreement`, the members' disagreement about every step `[K][H]`
///   (`mb2c_model::Ensemble::rollout_with_disagreement_into`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutLayout {
    pub samples: usize,
    pub horizon: usize,
    pub state_dim: usize,
    pub action_dim: usize,
    pub env_dim: usize,
    /// The response carries the disagreement ([`rollout_flags::DISAGREEMENT`]).
    pub disagreement: bool,
}

impl RolloutLayout {
    /// `samples × horizon` rollouts of the zones of `layout`.
    pub fn for_zones(layout: crate::Layout, samples: usize, horizon: usize, disagreement: bool) -> Self {
        Self {
            samples,
            horizon,
            state_dim: layout.state_dim(),
            action_dim: layout.action_dim(),
            env_dim: layout.environment_dim(),
            disagreement,
        }
    }
    pub fn request_len(&self) -> usize {
        self.state_dim + self.horizon * self.env_dim + self.samples * self.horizon * self.action_dim
    }
    pub fn response_len(&self) -> usize {
        self.predicted_len() + if self.disagreement { self.samples * self.horizon } else { 0 }
    }
    /// The predicted states' part of a response.
    pub fn predicted_len(&self) -> usize {
        self.samples * self.horizon * self.state_dim
    }
    /// (predicted states, the disagreement if the layout has it) of a response payload.
    pub fn split_response<'a>(&self, payload: &'a [f32]) -> Option<(&'a [f32], Option<&'a [f32]>)> {
        if payload.len() != self.response_len() {
            return None;
        }
        let (predicted, rest) = payload.split_at(self.predicted_len());
        Some((predicted, self.disagreement.then_some(rest)))
    }
    pub fn split_response_mut<'a>(&self, payload: &'a mut [f32]) -> Option<(&'a mut [f32], Option<&'a mut [f32]>)> {
        if payload.len() != self.response_len() {
            return None;
        }
        let (predicted, rest) = payload.split_at_mut(self.predicted_len());
        Some((predicted, self.disagreement.then_some(rest)))
    }
    /// (initial state, environment, actions) of a request payload.
    pub fn split_request<'a>(&self, payload: &'a [f32]) -> Option<(&'a [f32], &'a [f32], &'a [f32])> {
        if payload.len() != self.request_len() {
            return None;
        }
        let (state, rest) = payload.split_at(self.state_dim);
        let (env, actions) = rest.split_at(self.horizon * self.env_dim);
        Some((state, env, actions))
    }
    pub fn split_request_mut<'a>(
        &self,
        payload: &'a mut [f32],
    ) -> Option<(&'a mut [f32], &'a mut [f32], &'a mut [f32])> {
        if payload.len() != self.request_len() {
            return None;
        }
        let (state, rest) = payload.split_at_mut(self.state_dim);
        let (env, actions) = rest.split_at_mut(self.horizon * self.env_dim);
        Some((state, env, actions))
    }
}
