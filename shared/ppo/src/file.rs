//! The policy file: the model file's framing (`mb2c_model::frame`: magic, version, length,
//! FNV-1a checksum) around a bincode payload of the deterministic controller: the policy network,
//! its log σ, the observation normalisation and the layout it was trained for.

use crate::building::{PolicyLayout, setpoints_from_action};
use crate::config::PpoConfig;
use crate::normalise::RunningMeanStd;
use mb2c_model::file::{MAX_HIDDEN_LAYERS, MAX_WIDTH};
use mb2c_model::{FrameError, Mlp, MlpShape, Workspace};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const MAGIC: [u8; 8] = *b"MB2C-PPO";
/// Bumped on any change of [`PolicyPayload`] (bincode is positional) or of what its observation
/// means. 2: each forecast row carries the time of day (`mb2c_msgs::CLOCK_VARIABLES`).
pub const FORMAT_VERSION: u32 = 2;

#[derive(Debug, thiserror::Error)]
pub enum PolicyFileError {
    #[error("not a readable mb2c policy file: {0}")]
    Frame(FrameError),
    #[error("policy file payload does not decode: {0}")]
    Decode(mb2c_codec::CodecError),
    #[error("cannot encode the policy: {0}")]
    Encode(mb2c_codec::CodecError),
    #[error("policy file is inconsistent: {0}")]
    Inconsistent(String),
    #[error("the policy does not fit this building: {0}")]
    Layout(String),
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}: {error}")]
    InFile { path: PathBuf, error: Box<PolicyFileError> },
}

impl From<FrameError> for PolicyFileError {
    fn from(e: FrameError) -> Self {
        Self::Frame(e)
    }
}

/// How the policy was trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyInfo {
    pub config: PpoConfig,
    /// Environment steps of training.
    pub steps: u64,
    /// What it was trained on (site, period), for people.
    pub trained_on: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PolicyPayload {
    layout: PolicyLayout,
    shape: MlpShape,
    actor: Vec<f32>,
    log_std: Vec<f32>,
    observation_mean: Vec<f64>,
    observation_var: Vec<f64>,
    clip_observation: f32,
    normalize_observations: bool,
    info: PolicyInfo,
}

/// A trained policy as a controller: normalised observation → mean action → setpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyFile {
    pub layout: PolicyLayout,
    pub actor: Mlp,
    pub log_std: Vec<f32>,
    pub observation_stats: RunningMeanStd,
    pub clip_observation: f32,
    pub normalize_observations: bool,
    pub info: PolicyInfo,
}

impl PolicyFile {
    /// The controller of a trainer's current policy.
    pub fn from_trainer(ppo: &crate::Ppo, layout: PolicyLayout, trained_on: String) -> Self {
        let config = ppo.config().clone();
        Self {
            layout,
            actor: ppo.policy().actor.clone(),
            log_std: ppo.policy().log_std.clone(),
            observation_stats: ppo.observation_stats().clone(),
            clip_observation: config.clip_observation,
            normalize_observations: config.normalize_observations,
            info: PolicyInfo { steps: ppo.steps(), trained_on, config },
        }
    }

    pub fn to_bytes(&self) -> Result<Vec<u8>, PolicyFileError> {
        let payload = PolicyPayload {
            layout: self.layout.clone(),
            shape: self.actor.shape().clone(),
            actor: self.actor.parameters().to_vec(),
            log_std: self.log_std.clone(),
            observation_mean: self.observation_stats.mean.clone(),
            observation_var: self.observation_stats.var.clone(),
            clip_observation: self.clip_observation,
            normalize_observations: self.normalize_observations,
            info: self.info.clone(),
        };
        let body = mb2c_codec::encode(&payload).map_err(PolicyFileError::Encode)?;
        Ok(mb2c_model::frame(MAGIC, FORMAT_VERSION, &body))
    }

    /// Reads a policy file's bytes: header, checksum, then consistency of every size and number.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, PolicyFileError> {
        let body = mb2c_model::unframe(bytes, MAGIC, FORMAT_VERSION)?;
        let p: PolicyPayload = mb2c_codec::decode(body).map_err(PolicyFileError::Decode)?;
        let bad = |m: String| Err(PolicyFileError::Inconsistent(m));
        let features = &p.layout.features;
        if features.zones != p.layout.zone_names.len() || features.forecast_offsets.is_empty() {
            return bad(format!(
                "{} zone names for {} zones, {} forecast offsets",
                p.layout.zone_names.len(),
                features.zones,
                features.forecast_offsets.len()
            ));
        }
        if p.shape.hidden.len() > MAX_HIDDEN_LAYERS
            || p.shape.hidden.iter().any(|&w| w > MAX_WIDTH)
            || features.zones > MAX_WIDTH
        {
            return bad(format!(
                "network of hidden layers {:?} exceeds {MAX_HIDDEN_LAYERS} layers of {MAX_WIDTH}",
                p.shape.hidden
            ));
        }
        let (od, ad) = (features.observation_dim(), features.action_dim());
        if p.shape.input != od || p.shape.output != ad {
            return bad(format!(
                "network {}→{} does not fit {od} observations and {ad} actions",
                p.shape.input, p.shape.output
            ));
        }
        if p.log_std.len() != ad || p.observation_mean.len() != od || p.observation_var.len() != od {
            return bad(format!(
                "{} log σ, {} means, {} variances for {ad} actions and {od} observations",
                p.log_std.len(),
                p.observation_mean.len(),
                p.observation_var.len()
            ));
        }
        let finite = p.actor.iter().chain(&p.log_std).all(|v| v.is_finite())
            && p.observation_mean.iter().all(|v| v.is_finite())
            && p.observation_var.iter().all(|v| v.is_finite() && *v >= 0.0);
        if !finite || p.clip_observation.is_nan() || p.clip_observation <= 0.0 {
            return bad("a parameter or normalisation statistic is not finite (or a variance negative)".into());
        }
        let count = p.shape.parameter_count();
        let len = p.actor.len();
        let actor = Mlp::from_parameters(p.shape, p.actor).ok_or_else(|| {
            PolicyFileError::Inconsistent(format!("the network has {len} parameters, its shape needs {count}"))
        })?;
        Ok(Self {
            layout: p.layout,
            actor,
            log_std: p.log_std,
            observation_stats: RunningMeanStd { mean: p.observation_mean, var: p.observation_var, count: 1.0 },
            clip_observation: p.clip_observation,
            normalize_observations: p.normalize_observations,
            info: p.info,
        })
    }

    /// Reads a policy file's bytes and refuses it unless it was trained for `expected`.
    pub fn from_bytes_for(bytes: &[u8], expected: &PolicyLayout) -> Result<Self, PolicyFileError> {
        let policy = Self::from_bytes(bytes)?;
        policy.layout.check_matches(expected).map_err(PolicyFileError::Layout)?;
        Ok(policy)
    }

    pub fn save(&self, path: &Path) -> Result<(), PolicyFileError> {
        let bytes = self.to_bytes()?;
        std::fs::write(path, bytes).map_err(|source| PolicyFileError::Io { path: path.to_path_buf(), error: source })
    }

    /// Reads the policy file at `path` for a building of `expected`'s layout; errors name the file.
    pub fn load_for(path: &Path, expected: &PolicyLayout) -> Result<Self, PolicyFileError> {
        let bytes =
            std::fs::read(path).map_err(|source| PolicyFileError::Io { path: path.to_path_buf(), error: source })?;
        Self::from_bytes_for(&bytes, expected)
            .map_err(|e| PolicyFileError::InFile { path: path.to_path_buf(), error: Box::new(e) })
    }

    /// A controller's buffers for this policy.
    pub fn controller(self) -> PolicyController {
        let od = self.layout.features.observation_dim();
        PolicyController {
            workspace: Workspace::for_inference(self.actor.shape(), 1),
            raw: vec![0.0; od],
            normalised: vec![0.0; od],
            policy: self,
        }
    }
}

/// The deterministic policy (the Gaussian's mean) with its buffers: allocation-free per decision.
#[derive(Debug, Clone)]
pub struct PolicyController {
    policy: PolicyFile,
    workspace: Workspace,
    raw: Vec<f32>,
    normalised: Vec<f32>,
}

impl PolicyController {
    pub fn policy(&self) -> &PolicyFile {
        &self.policy
    }

    /// Setpoints (zone-major heating, cooling) for the flat state and forecast environment.
    pub fn decide(&mut self, state: &[f32], forecast_env: &[f32], out: &mut [f64]) -> Result<(), String> {
        let p = &self.policy;
        p.layout.features.write_observation(state, forecast_env, &mut self.raw)?;
        if p.normalize_observations {
            p.observation_stats.normalise(&self.raw, p.clip_observation, &mut self.normalised);
        } else {
            self.normalised.copy_from_slice(&self.raw);
        }
        let mean = p.actor.forward(&self.normalised, 1, &mut self.workspace);
        if out.len() != mean.len() {
            return Err(format!("{} setpoints asked for, the policy has {} actions", out.len(), mean.len()));
        }
        setpoints_from_action(mean, &p.layout.bounds, out);
        Ok(())
    }
}
