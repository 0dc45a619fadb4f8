//! The model file: a small fixed header, then the ensemble as bincode through `mb2c-codec`.
//!
//! ```text
//! offset  size  field
//! 0       8     magic "MB2C-ENN"
//! 8       4     format version (u32 little-endian)
//! 12      8     payload length in bytes (u64 little-endian)
//! 20      8     FNV-1a 64 checksum of the payload (u64 little-endian)
//! 28      …     payload: `mb2c_codec::encode(&ModelPayload)`
//! ```
//! The header is read before any decoding so that a foreign, truncated or corrupted file is
//! named as such; the payload is then checked for consistency (shapes, finite numbers) before an
//! [`Ensemble`] is built, so that no later prediction can fail on what was loaded.

use crate::dataset::{LayoutMismatch, Normalisation, VariableNames};
use crate::ensemble::Ensemble;
use crate::info::TrainingInfo;
use crate::mlp::{Mlp, MlpShape};
use crate::weighting::EnsembleMode;
use mb2c_hash::fnv1a;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const MAGIC: [u8; 8] = *b"MB2C-ENN";
/// Bumped on any change of [`ModelPayload`] (bincode is positional).
/// 3: the training settings gained `min_steps`.
pub const FORMAT_VERSION: u32 = 3;
const HEADER_LEN: usize = 28;
/// Sanity limits on a loaded network (far above any real model); policy files use them too.
pub const MAX_HIDDEN_LAYERS: usize = 64;
pub const MAX_WIDTH: usize = 1 << 16;

/// Why a model file could not be read or written. Each message carries its cause's text, so
/// the cause is not also given as `source()`: a report of the chain (`anyhow`'s `{:#}`) would
/// repeat it.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    #[error("not a readable mb2c model file: {0}")]
    Frame(FrameError),
    #[error("model file payload does not decode: {0}")]
    Decode(mb2c_codec::CodecError),
    #[error("cannot encode the model: {0}")]
    Encode(mb2c_codec::CodecError),
    #[error("model file is inconsistent: {0}")]
    Inconsistent(String),
    #[error("the model does not fit this building: {0}")]
    Layout(LayoutMismatch),
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}: {error}")]
    InFile { path: PathBuf, error: Box<ModelFileError> },
}

impl From<FrameError> for ModelFileError {
    fn from(e: FrameError) -> Self {
        Self::Frame(e)
    }
}

impl From<LayoutMismatch> for ModelFileError {
    fn from(e: LayoutMismatch) -> Self {
        Self::Layout(e)
    }
}

/// Everything in a model file after the header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelPayload {
    pub names: VariableNames,
    pub shape: MlpShape,
    pub normalisation: Normalisation,
    pub mode: EnsembleMode,
    pub info: TrainingInfo,
    /// Each member's flat parameters (per layer: row-major in × out weights, then biases).
    pub members: Vec<Vec<f32>>,
}

/// Why a framed file's header refused it (the header of [`frame`]): model and policy files
/// (`mb2c-ppo`) both report it as their `Frame` error.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("{len} bytes are too short (the header alone is {HEADER_LEN})")]
    TooShort { len: usize },
    #[error("the first bytes are {found:?}, expected {expected:?}")]
    BadMagic { found: [u8; 8], expected: [u8; 8] },
    #[error("format version {found} is not supported (this build reads version {supported})")]
    UnsupportedVersion { found: u32, supported: u32 },
    #[error("truncated or padded: the header announces {expected} payload bytes, {found} follow")]
    Length { expected: u64, found: usize },
    #[error("corrupted: payload checksum {found:#018x}, header says {expected:#018x}")]
    Checksum { expected: u64, found: u64 },
}

/// The file layout above around any payload: `magic`, `version`, length, FNV-1a checksum, body.
/// Model files and policy files (`mb2c-ppo`) share it.
pub fn frame(magic: [u8; 8], version: u32, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(&magic);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a(body).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// The payload of a [`frame`]d file, after checking its magic, version, length and checksum
/// (before any decoding, so that a foreign, truncated or corrupted file is named as such).
pub fn unframe(bytes: &[u8], magic: [u8; 8], version: u32) -> Result<&[u8], FrameError> {
    if bytes.len() < HEADER_LEN {
        return Err(FrameError::TooShort { len: bytes.len() });
    }
    let field = |at: usize, len: usize| &bytes[at..at + len];
    let found: [u8; 8] = field(0, 8).try_into().expect("8 bytes");
    if found != magic {
        return Err(FrameError::BadMagic { found, expected: magic });
    }
    let found = u32::from_le_bytes(field(8, 4).try_into().expect("4 bytes"));
    if found != version {
        return Err(FrameError::UnsupportedVersion { found, supported: version });
    }
    let expected = u64::from_le_bytes(field(12, 8).try_into().expect("8 bytes"));
    let body = &bytes[HEADER_LEN..];
    if expected != body.len() as u64 {
        return Err(FrameError::Length { expected, found: body.len() });
    }
    let checksum = u64::from_le_bytes(field(20, 8).try_into().expect("8 bytes"));
    let found = fnv1a(body);
    if found != checksum {
        return Err(FrameError::Checksum { expected: checksum, found });
    }
    Ok(body)
}

impl Ensemble {
    /// The model file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, ModelFileError> {
        let payload = ModelPayload {
            names: self.names().clone(),
            shape: self.shape().clone(),
            normalisation: self.normalisation().clone(),
            mode: self.mode(),
            info: self.info().clone(),
            members: self.members().iter().map(|m| m.parameters().to_vec()).collect(),
        };
        let body = mb2c_codec::encode(&payload).map_err(ModelFileError::Encode)?;
        Ok(frame(MAGIC, FORMAT_VERSION, &body))
    }

    /// Reads a model file's bytes, checking header, checksum and consistency.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelFileError> {
        let body = unframe(bytes, MAGIC, FORMAT_VERSION)?;
        let payload: ModelPayload = mb2c_codec::decode(body).map_err(ModelFileError::Decode)?;
        Self::from_payload(payload)
    }

    /// Reads a model file's bytes and checks that it was trained for `expected` variables.
    pub fn from_bytes_for(bytes: &[u8], expected: &VariableNames) -> Result<Self, ModelFileError> {
        let model = Self::from_bytes(bytes)?;
        model.names().check_matches(expected)?;
        Ok(model)
    }

    fn from_payload(p: ModelPayload) -> Result<Self, ModelFileError> {
        // Shapes first, so that no count below can overflow on a crafted file.
        let fits = p.shape.input == p.names.input_dim() && p.shape.output == p.names.state_dim();
        if !fits || p.shape.hidden.len() > MAX_HIDDEN_LAYERS || p.shape.hidden.iter().any(|&w| w > MAX_WIDTH) {
            return Err(ModelFileError::Inconsistent(format!(
                "network {}→{:?}→{} does not fit {} inputs and {} state variables (or exceeds {MAX_HIDDEN_LAYERS} \
                 hidden layers of at most {MAX_WIDTH})",
                p.shape.input,
                p.shape.hidden,
                p.shape.output,
                p.names.input_dim(),
                p.names.state_dim()
            )));
        }
        let count = p.shape.parameter_count();
        let mut members = Vec::with_capacity(p.members.len());
        for (i, params) in p.members.into_iter().enumerate() {
            let len = params.len();
            let mlp = Mlp::from_parameters(p.shape.clone(), params).ok_or_else(|| {
                ModelFileError::Inconsistent(format!("member {i} has {len} parameters, its shape needs {count}"))
            })?;
            members.push(mlp);
        }
        Ensemble::new(p.names, p.shape, p.normalisation, members, p.mode, p.info).map_err(ModelFileError::Inconsistent)
    }

    /// Writes the model file to `path`.
    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        let bytes = self.to_bytes()?;
        std::fs::write(path, bytes).map_err(|source| ModelFileError::Io { path: path.to_path_buf(), error: source })
    }

    /// Reads a model file from `path`; errors name the file.
    pub fn load(path: &Path) -> Result<Self, ModelFileError> {
        let bytes =
            std::fs::read(path).map_err(|source| ModelFileError::Io { path: path.to_path_buf(), error: source })?;
        Self::from_bytes(&bytes).map_err(|e| ModelFileError::InFile { path: path.to_path_buf(), error: Box::new(e) })
    }
}
