//! The PPO loop: collect `n_steps × n_envs` transitions with the current policy, estimate
//! advantages with GAE, then `n_epochs` passes of minibatch Adam steps on the clipped surrogate
//! (Schulman et al., 2017, Algorithm 1; Stable-Baselines3's `PPO.train` step by step).
//!
//! Every buffer is allocated when the trainer is built; a rollout and an update allocate nothing
//! but what rayon's tasks take. Only the environments run in parallel; the networks' passes and
//! every reduction run in one thread in a fixed order, so the same seed gives the same policy bit
//! for bit.

use crate::config::PpoConfig;
use crate::env::{Env, EnvError, EpisodeEnd, VecEnv};
use crate::normalise::{ReturnScaler, RunningMeanStd};
use crate::policy::GaussianPolicy;
use mb2c_model::{Adam, AdamConfig, Workspace};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// What one rollout and update did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    /// Environment steps collected so far, this rollout included.
    pub steps: u64,
    /// Mean undiscounted raw reward of the episodes that ended in this rollout (NaN if none did).
    pub episode_reward: f64,
    pub episodes: usize,
    /// Means over the update's minibatches (the last epoch's).
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    /// 1 − Var(return − V) / Var(return) over the rollout, before the update.
    pub explained_variance: f64,
}

/// Rollout storage, environment-major (row `i · n_steps + t`).
struct Rollout {
    observations: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f64>,
    values: Vec<f64>,
    rewards: Vec<f64>,
    dones: Vec<bool>,
    advantages: Vec<f64>,
    returns: Vec<f64>,
}

/// Minibatch scratch and the networks' workspaces.
struct Scratch {
    /// Current observations of every environment, normalised.
    current: Vec<f32>,
    final_normalised: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f64>,
    ended: Vec<bool>,
    episode_rewards: Vec<f64>,
    infer_actor: Workspace,
    infer_critic: Workspace,
    train_actor: Workspace,
    train_critic: Workspace,
    order: Vec<usize>,
    batch_obs: Vec<f32>,
    batch_actions: Vec<f32>,
    d_mean: Vec<f32>,
    d_value: Vec<f32>,
    d_log_std: Vec<f32>,
    batch_adv: Vec<f64>,
}

pub struct Ppo {
    config: PpoConfig,
    policy: GaussianPolicy,
    observation_stats: RunningMeanStd,
    returns: ReturnScaler,
    adam_actor: Adam,
    adam_critic: Adam,
    adam_log_std: Adam,
    shuffle: ChaCha8Rng,
    steps: u64,
    started: bool,
    rollout: Rollout,
    scratch: Scratch,
}

impl Ppo {
    pub fn new(config: PpoConfig, observation_dim: usize, action_dim: usize) -> Result<Self, String> {
        config.validate()?;
        let mut init = ChaCha8Rng::seed_from_u64(config.seed);
        init.set_stream(crate::INIT_STREAM);
        let mut shuffle = ChaCha8Rng::seed_from_u64(config.seed);
        shuffle.set_stream(crate::SHUFFLE_STREAM);
        let policy = GaussianPolicy::new(observation_dim, action_dim, &config.hidden, config.log_std_init, &mut init);
        let adam =
            AdamConfig { learning_rate: config.learning_rate, epsilon: config.adam_epsilon, ..AdamConfig::default() };
        let (n, t) = (config.n_envs, config.n_steps);
        let rows = n * t;
        let b = config.batch_size.min(rows);
        let actor_shape = policy.actor.shape().clone();
        let critic_shape = policy.critic.shape().clone();
        Ok(Self {
            adam_actor: Adam::new(adam, actor_shape.parameter_count()),
            adam_critic: Adam::new(adam, critic_shape.parameter_count()),
            adam_log_std: Adam::new(adam, action_dim),
            observation_stats: RunningMeanStd::new(observation_dim),
            returns: ReturnScaler::new(n, config.gamma, config.clip_reward),
            shuffle,
            steps: 0,
            started: false,
            rollout: Rollout {
                observations: vec![0.0; rows * observation_dim],
                actions: vec![0.0; rows * action_dim],
                log_probs: vec![0.0; rows],
                values: vec![0.0; rows],
                rewards: vec![0.0; rows],
                dones: vec![false; rows],
                advantages: vec![0.0; rows],
                returns: vec![0.0; rows],
            },
            scratch: Scratch {
                current: vec![0.0; n * observation_dim],
                final_normalised: vec![0.0; n * observation_dim],
                actions: vec![0.0; n * action_dim],
                rewards: vec![0.0; n],
                ended: vec![false; n],
                episode_rewards: vec![0.0; n],
                infer_actor: Workspace::for_inference(&actor_shape, n),
                infer_critic: Workspace::for_inference(&critic_shape, n),
                train_actor: Workspace::for_training(&actor_shape, b),
                train_critic: Workspace::for_training(&critic_shape, b),
                order: (0..rows).collect(),
                batch_obs: vec![0.0; b * observation_dim],
                batch_actions: vec![0.0; b * action_dim],
                d_mean: vec![0.0; b * action_dim],
                d_value: vec![0.0; b],
                d_log_std: vec![0.0; action_dim],
                batch_adv: vec![0.0; b],
            },
            policy,
            config,
        })
    }

    pub fn config(&self) -> &PpoConfig {
        &self.config
    }
    pub fn policy(&self) -> &GaussianPolicy {
        &self.policy
    }
    /// The observation normalisation (saved with the policy: the controller needs it).
    pub fn observation_stats(&self) -> &RunningMeanStd {
        &self.observation_stats
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Trains until at least `total_steps` environment steps are collected, calling `after` after
    /// every rollout's update (for evaluation and progress; an error stops training).
    pub fn learn<E: Env>(
        &mut self,
        envs: &mut VecEnv<E>,
        total_steps: u64,
        mut after: impl FnMut(&Self, &UpdateStats) -> Result<(), EnvError>,
    ) -> Result<(), EnvError> {
        if envs.len() != self.config.n_envs
            || envs.observation_dim() != self.policy.observation_dim()
            || envs.action_dim() != self.policy.action_dim()
        {
            return Err(format!(
                "{} environments of {} observations and {} actions; the trainer was built for {} of {} and {}",
                envs.len(),
                envs.observation_dim(),
                envs.action_dim(),
                self.config.n_envs,
                self.policy.observation_dim(),
                self.policy.action_dim()
            )
            .into());
        }
        while self.steps < total_steps {
            let (episode_reward, episodes) = self.collect(envs)?;
            let explained_variance = explained_variance(&self.rollout.returns, &self.rollout.values);
            let mut stats = self.update();
            stats.steps = self.steps;
            stats.episode_reward = episode_reward;
            stats.episodes = episodes;
            stats.explained_variance = explained_variance;
            tracing::debug!(?stats, "ppo update");
            after(self, &stats)?;
        }
        Ok(())
    }

    /// Normalises `raw` rows into `out` (identity but for the clip when normalisation is off).
    fn normalise(stats: &RunningMeanStd, config: &PpoConfig, raw: &[f32], out: &mut [f32]) {
        if config.normalize_observations {
            stats.normalise(raw, config.clip_observation, out);
        } else {
            out.copy_from_slice(raw);
        }
    }

    /// One rollout of `n_steps` per environment; returns the mean reward of the episodes that
    /// ended in it and their count.
    fn collect<E: Env>(&mut self, envs: &mut VecEnv<E>) -> Result<(f64, usize), EnvError> {
        let (n, t_max) = (self.config.n_envs, self.config.n_steps);
        let (od, ad) = (self.policy.observation_dim(), self.policy.action_dim());
        let s = &mut self.scratch;
        if !self.started {
            if self.config.normalize_observations {
                self.observation_stats.update(&envs.observations);
            }
            Self::normalise(&self.observation_stats, &self.config, &envs.observations, &mut s.current);
            self.started = true;
        }
        let (mut finished_sum, mut finished) = (0.0f64, 0usize);
        for t in 0..t_max {
            let mean = self.policy.mean(&s.current, n, &mut s.infer_actor);
            let values = self.policy.value(&s.current, n, &mut s.infer_critic);
            for i in 0..n {
                let row = i * t_max + t;
                let action = &mut s.actions[i * ad..(i + 1) * ad];
                self.rollout.log_probs[row] = self.policy.sample(&mean[i * ad..(i + 1) * ad], envs.rng_mut(i), action);
                self.rollout.values[row] = values[i] as f64;
                self.rollout.observations[row * od..(row + 1) * od].copy_from_slice(&s.current[i * od..(i + 1) * od]);
                self.rollout.actions[row * ad..(row + 1) * ad].copy_from_slice(action);
            }
            envs.step(&s.actions)?;
            for (i, tr) in envs.transitions.iter().enumerate() {
                s.rewards[i] = tr.reward;
                s.ended[i] = tr.end != EpisodeEnd::No;
                s.episode_rewards[i] += tr.reward;
                if s.ended[i] {
                    finished_sum += s.episode_rewards[i];
                    finished += 1;
                    s.episode_rewards[i] = 0.0;
                }
            }
            if self.config.normalize_observations {
                self.observation_stats.update(&envs.observations);
            }
            Self::normalise(&self.observation_stats, &self.config, &envs.observations, &mut s.current);
            if self.config.normalize_rewards {
                self.returns.scale(&mut s.rewards, &s.ended);
            }
            if envs.transitions.iter().any(|tr| tr.end == EpisodeEnd::Truncated) {
                Self::normalise(
                    &self.observation_stats,
                    &self.config,
                    &envs.final_observations,
                    &mut s.final_normalised,
                );
                let final_values = self.policy.value(&s.final_normalised, n, &mut s.infer_critic);
                for (i, tr) in envs.transitions.iter().enumerate() {
                    if tr.end == EpisodeEnd::Truncated {
                        s.rewards[i] += self.config.gamma * final_values[i] as f64;
                    }
                }
            }
            for i in 0..n {
                self.rollout.rewards[i * t_max + t] = s.rewards[i];
                self.rollout.dones[i * t_max + t] = s.ended[i];
            }
        }
        self.steps += (n * t_max) as u64;
        let last_values = self.policy.value(&s.current, n, &mut s.infer_critic);
        let r = &mut self.rollout;
        for (i, &last_value) in last_values.iter().enumerate().take(n) {
            let span = i * t_max..(i + 1) * t_max;
            crate::gae::gae(
                &r.rewards[span.clone()],
                &r.values[span.clone()],
                &r.dones[span.clone()],
                last_value as f64,
                self.config.gamma,
                self.config.gae_lambda,
                &mut r.advantages[span.clone()],
            );
            for k in span {
                r.returns[k] = r.advantages[k] + r.values[k];
            }
        }
        Ok((if finished > 0 { finished_sum / finished as f64 } else { f64::NAN }, finished))
    }

    /// `n_epochs` passes of minibatch steps over the rollout.
    fn update(&mut self) -> UpdateStats {
        let mut stats = UpdateStats::default();
        for epoch in 0..self.config.n_epochs {
            self.scratch.order.shuffle(&mut self.shuffle);
            let mut sums = [0.0f64; 4];
            let mut batches = 0usize;
            let rows = self.scratch.order.len();
            let b = self.config.batch_size.min(rows);
            let mut start = 0;
            while start < rows {
                let end = (start + b).min(rows);
                let m = self.minibatch_step(start, end);
                for (s, v) in sums.iter_mut().zip(m) {
                    *s += v;
                }
                batches += 1;
                start = end;
            }
            if epoch + 1 == self.config.n_epochs {
                let k = batches.max(1) as f64;
                stats.policy_loss = sums[0] / k;
                stats.value_loss = sums[1] / k;
                stats.approx_kl = sums[2] / k;
                stats.clip_fraction = sums[3] / k;
            }
        }
        stats.entropy = self.policy.entropy();
        stats
    }

    /// One Adam step on the rows `order[start..end]`; returns (policy loss, value loss, approx KL,
    /// clip fraction) of the minibatch.
    fn minibatch_step(&mut self, start: usize, end: usize) -> [f64; 4] {
        let (od, ad) = (self.policy.observation_dim(), self.policy.action_dim());
        let b = end - start;
        let cfg = &self.config;
        let (r, s) = (&self.rollout, &mut self.scratch);
        for (k, &row) in s.order[start..end].iter().enumerate() {
            s.batch_obs[k * od..(k + 1) * od].copy_from_slice(&r.observations[row * od..(row + 1) * od]);
            s.batch_actions[k * ad..(k + 1) * ad].copy_from_slice(&r.actions[row * ad..(row + 1) * ad]);
            s.batch_adv[k] = r.advantages[row];
        }
        let adv = &mut s.batch_adv[..b];
        if cfg.normalize_advantage && b > 1 {
            // torch's std is the unbiased one (n − 1), as in SB3.
            let mean = adv.iter().sum::<f64>() / b as f64;
            let std = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (b - 1) as f64).sqrt();
            for a in adv.iter_mut() {
                *a = (*a - mean) / (std + 1e-8);
            }
        }
        let inv_b = 1.0 / b as f64;
        let clip = cfg.clip_range as f64;
        let mean = self.policy.actor.forward(&s.batch_obs, b, &mut s.train_actor);
        s.d_log_std.iter_mut().for_each(|g| *g = -cfg.ent_coef);
        let (mut policy_loss, mut kl, mut clipped) = (0.0f64, 0.0f64, 0usize);
        for (k, &row) in s.order[start..end].iter().enumerate() {
            let mu = &mean[k * ad..(k + 1) * ad];
            let u = &s.batch_actions[k * ad..(k + 1) * ad];
            let log_ratio = self.policy.log_prob(mu, u) - r.log_probs[row];
            let ratio = log_ratio.exp();
            let a = s.batch_adv[k];
            let (unclipped, bounded) = (ratio * a, ratio.clamp(1.0 - clip, 1.0 + clip) * a);
            policy_loss -= unclipped.min(bounded) * inv_b;
            kl += ((ratio - 1.0) - log_ratio) * inv_b;
            if (ratio - 1.0).abs() > clip {
                clipped += 1;
            }
            // dL/d log π: −A·r/B where the unclipped term is the minimum, else 0 (the clipped
            // term's ratio is constant outside the range and equal to the unclipped one inside).
            let g = if unclipped <= bounded { -a * ratio * inv_b } else { 0.0 };
            for j in 0..ad {
                let sigma2 = (2.0 * self.policy.log_std[j] as f64).exp();
                let diff = u[j] as f64 - mu[j] as f64;
                s.d_mean[k * ad + j] = (g * diff / sigma2) as f32;
                s.d_log_std[j] += (g * (diff * diff / sigma2 - 1.0)) as f32;
            }
        }
        self.policy.actor.backward(&s.batch_obs, &s.d_mean, b, &mut s.train_actor);
        let values = self.policy.critic.forward(&s.batch_obs, b, &mut s.train_critic);
        let mut value_loss = 0.0f64;
        for (k, &row) in s.order[start..end].iter().enumerate() {
            let e = values[k] as f64 - r.returns[row];
            value_loss += e * e * inv_b;
            s.d_value[k] = (cfg.vf_coef as f64 * 2.0 * e * inv_b) as f32;
        }
        self.policy.critic.backward(&s.batch_obs, &s.d_value, b, &mut s.train_critic);
        // One norm over every parameter's gradient, as torch's clip_grad_norm_ over the policy.
        let norm = [s.train_actor.gradient(), s.train_critic.gradient(), &s.d_log_std[..]]
            .iter()
            .flat_map(|g| g.iter())
            .map(|&g| (g as f64) * (g as f64))
            .sum::<f64>()
            .sqrt();
        let max = cfg.max_grad_norm as f64;
        if norm > max {
            let scale = (max / (norm + 1e-6)) as f32;
            for g in s
                .train_actor
                .gradient_mut()
                .iter_mut()
                .chain(s.train_critic.gradient_mut())
                .chain(s.d_log_std.iter_mut())
            {
                *g *= scale;
            }
        }
        self.adam_actor.step(self.policy.actor.parameters_mut(), s.train_actor.gradient());
        self.adam_critic.step(self.policy.critic.parameters_mut(), s.train_critic.gradient());
        self.adam_log_std.step(&mut self.policy.log_std, &s.d_log_std);
        [policy_loss, value_loss, kl, clipped as f64 * inv_b]
    }
}

/// 1 − Var(y − ŷ) / Var(y) (NaN if y is constant).
fn explained_variance(y: &[f64], predicted: &[f64]) -> f64 {
    let n = y.len() as f64;
    let var = |v: &mut dyn Iterator<Item = f64>| {
        let values: Vec<f64> = v.collect();
        let mean = values.iter().sum::<f64>() / n;
        values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n
    };
    let var_y = var(&mut y.iter().copied());
    if var_y == 0.0 {
        return f64::NAN;
    }
    1.0 - var(&mut y.iter().zip(predicted).map(|(a, b)| a - b)) / var_y
}
