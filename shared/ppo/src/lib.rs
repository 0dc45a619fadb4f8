//! Proximal policy optimisation (Schulman et al., 2017) for the building, native: the clipped
//! surrogate objective, generalised advantage estimation, a diagonal Gaussian policy and a separate
//! value network on the project's own dense layers and Adam (`mb2c-model`), running normalisation
//! of observations and rewards, and vectorised environments stepped across the cores.
//!
//! - [`PpoConfig`]: hyper-parameters, Stable-Baselines3's defaults unless stated ([`config`]).
//! - [`Env`] / [`VecEnv`]: environments stepped in parallel (rayon), deterministic whatever the
//!   thread timing: every environment owns its random stream, results are gathered in order.
//! - [`Ppo`]: rollouts, GAE ([`gae()`]), the update; bit-identical for the same seed.
//! - [`building`]: the building's observation features and the map from the Gaussian's sample to
//!   setpoints (clipped to the bounds, deadband restored); [`file`]: the versioned policy file.

pub mod building;
pub mod config;
pub mod env;
pub mod file;
pub mod gae;
pub mod normalise;
pub mod policy;
pub mod ppo;

pub use building::{FeatureLayout, PolicyLayout, setpoints_from_action};
pub use config::PpoConfig;
pub use env::{Env, EnvError, EpisodeEnd, Transition, VecEnv};
pub use file::{PolicyController, PolicyFile, PolicyFileError, PolicyInfo};
pub use gae::gae;
pub use normalise::{ReturnScaler, RunningMeanStd};
pub use policy::GaussianPolicy;
pub use ppo::{Ppo, UpdateStats};

// ChaCha8 streams of the seed, one purpose each.
pub(crate) const INIT_STREAM: u64 = 1;
pub(crate) const SHUFFLE_STREAM: u64 = 2;
/// Environment i's reset draws and action noise use stream `ENV_STREAM + i`.
pub(crate) const ENV_STREAM: u64 = 1 << 32;
