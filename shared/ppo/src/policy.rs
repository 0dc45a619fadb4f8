//! The diagonal Gaussian policy and the value network.

use mb2c_model::{Mlp, MlpShape, Workspace};
use rand_chacha::ChaCha8Rng;

/// ½ log 2π.
const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_8;

/// π(u | o) = N(μ_θ(o), diag σ²) with a state-independent log σ (SB3's `DiagGaussianDistribution`),
/// and V_φ(o), a separate network. Observations are already normalised.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianPolicy {
    pub actor: Mlp,
    pub log_std: Vec<f32>,
    pub critic: Mlp,
}

impl GaussianPolicy {
    /// Xavier-initialised networks; the action layer scaled by 0.01 so that the first mean action
    /// is near 0, the middle of the action space (SB3 uses orthogonal initialisation, gain 0.01 on
    /// that layer, for the same purpose).
    pub fn new(
        observation_dim: usize,
        action_dim: usize,
        hidden: &[usize],
        log_std_init: f32,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let mut actor = Mlp::xavier(MlpShape::new(observation_dim, hidden.to_vec(), action_dim), rng);
        actor.scale_output_layer(0.01);
        let critic = Mlp::xavier(MlpShape::new(observation_dim, hidden.to_vec(), 1), rng);
        Self { actor, log_std: vec![log_std_init; action_dim], critic }
    }

    pub fn observation_dim(&self) -> usize {
        self.actor.shape().input
    }
    pub fn action_dim(&self) -> usize {
        self.actor.shape().output
    }

    /// log π(u | μ, σ) of one row.
    pub fn log_prob(&self, mean: &[f32], action: &[f32]) -> f64 {
        let mut lp = 0.0f64;
        for ((&m, &u), &s) in mean.iter().zip(action).zip(&self.log_std) {
            let z = (u as f64 - m as f64) / (s as f64).exp();
            lp -= 0.5 * z * z + s as f64 + HALF_LOG_2PI;
        }
        lp
    }

    /// Entropy of the Gaussian (the same for every observation).
    pub fn entropy(&self) -> f64 {
        self.log_std.iter().map(|&s| 0.5 + HALF_LOG_2PI + s as f64).sum()
    }

    /// Draws u = μ + σ ε, ε ~ N(0, I) from `rng`, into `action`; returns log π(u).
    pub fn sample(&self, mean: &[f32], rng: &mut ChaCha8Rng, action: &mut [f32]) -> f64 {
        use rand_distr::{Distribution, StandardNormal};
        for ((u, &m), &s) in action.iter_mut().zip(mean).zip(&self.log_std) {
            let e: f32 = StandardNormal.sample(rng);
            *u = m + s.exp() * e;
        }
        self.log_prob(mean, action)
    }

    /// μ of `batch` normalised observations (the deterministic action), in `ws`.
    pub fn mean<'w>(&self, observations: &[f32], batch: usize, ws: &'w mut Workspace) -> &'w [f32] {
        self.actor.forward(observations, batch, ws)
    }

    /// V of `batch` normalised observations, in `ws`.
    pub fn value<'w>(&self, observations: &[f32], batch: usize, ws: &'w mut Workspace) -> &'w [f32] {
        self.critic.forward(observations, batch, ws)
    }
}
