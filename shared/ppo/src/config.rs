//! PPO's hyper-parameters. Defaults are Stable-Baselines3's `PPO` and `MlpPolicy` defaults
//! (stable_baselines3/ppo/ppo.py, common/policies.py, common/vec_env/vec_normalize.py, v2.x), except
//! where a field says otherwise (the discount: tuned).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoConfig {
    /// Adam's step size (SB3: 3e-4, constant).
    pub learning_rate: f32,
    /// Adam's ε (SB3's policies pass 1e-5 to Adam, not PyTorch's 1e-8).
    pub adam_epsilon: f32,
    /// Steps per environment per rollout (SB3: 2048).
    pub n_steps: usize,
    /// Environments stepped together (not an SB3 setting; SB3's rollout is `n_steps × n_envs`).
    pub n_envs: usize,
    /// Minibatch size (SB3: 64).
    pub batch_size: usize,
    /// Passes over each rollout (SB3: 10).
    pub n_epochs: usize,
    /// Discount. 0.8, not SB3's 0.99: the one setting of the sweep on months never reported
    /// (Chicago March, Fresno November; `scripts/tune-ppo.sh`, `docs/ppo.md`) that changed PPO's
    /// reward by more than its seed-to-seed spread for the better: +12 % and +18 % over 0.99. The paper's reward
    /// is paid every step, and a 15-minute step makes 0.99 a 25-hour horizon.
    pub gamma: f64,
    /// GAE's λ (SB3: 0.95).
    pub gae_lambda: f64,
    /// Clipping ε of the probability ratio (SB3: 0.2).
    pub clip_range: f32,
    /// Entropy bonus (SB3: 0).
    pub ent_coef: f32,
    /// Value loss weight (SB3: 0.5).
    pub vf_coef: f32,
    /// Global gradient norm limit (SB3: 0.5).
    pub max_grad_norm: f32,
    /// Initial log σ of every action dimension (SB3: 0).
    pub log_std_init: f32,
    /// Hidden widths of the policy and of the value network, each its own network (SB3: [64, 64]
    /// for both). Activation: ReLU, the project's dense layers (SB3's default is tanh).
    pub hidden: Vec<usize>,
    /// Normalise advantages per minibatch (SB3: true).
    pub normalize_advantage: bool,
    /// Normalise observations and rewards with running statistics (SB3's `VecNormalize`, which its
    /// zoo uses for continuous control: clip 10, ε 1e-8).
    pub normalize_observations: bool,
    pub normalize_rewards: bool,
    pub clip_observation: f32,
    pub clip_reward: f32,
    pub seed: u64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            learning_rate: 3e-4,
            adam_epsilon: 1e-5,
            n_steps: 2048,
            n_envs: 8,
            batch_size: 64,
            n_epochs: 10,
            gamma: 0.8,
            gae_lambda: 0.95,
            clip_range: 0.2,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            log_std_init: 0.0,
            hidden: vec![64, 64],
            normalize_advantage: true,
            normalize_observations: true,
            normalize_rewards: true,
            clip_observation: 10.0,
            clip_reward: 10.0,
            seed: 0,
        }
    }
}

impl PpoConfig {
    /// Environment steps per rollout (all environments).
    pub fn rollout_steps(&self) -> usize {
        self.n_steps * self.n_envs
    }

    /// Names the first invalid field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(format!("ppo.{name} = {v} must be a positive number")) }
        };
        positive("learning_rate", self.learning_rate as f64)?;
        positive("adam_epsilon", self.adam_epsilon as f64)?;
        positive("clip_range", self.clip_range as f64)?;
        positive("max_grad_norm", self.max_grad_norm as f64)?;
        positive("clip_observation", self.clip_observation as f64)?;
        positive("clip_reward", self.clip_reward as f64)?;
        for (name, v) in [
            ("n_steps", self.n_steps),
            ("n_envs", self.n_envs),
            ("batch_size", self.batch_size),
            ("n_epochs", self.n_epochs),
        ] {
            if v == 0 {
                return Err(format!("ppo.{name} must be at least 1"));
            }
        }
        for (name, v) in [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("ppo.{name} = {v} is not in [0, 1]"));
            }
        }
        for (name, v) in [("ent_coef", self.ent_coef), ("vf_coef", self.vf_coef), ("log_std_init", self.log_std_init)] {
            if !v.is_finite() {
                return Err(format!("ppo.{name} = {v} is not a finite number"));
            }
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!("ppo.hidden = {:?} needs at least one layer, none of width 0", self.hidden));
        }
        Ok(())
    }
}
