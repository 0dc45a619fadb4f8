//! Environments and their vectorised stepping.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

pub type EnvError = Box<dyn std::error::Error + Send + Sync>;

/// How a transition ended its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeEnd {
    /// The episode goes on.
    No,
    /// A terminal state: nothing follows, nothing is bootstrapped.
    Terminal,
    /// A time limit: the state has a future, so its value is bootstrapped (γ V(s_final) is added
    /// to the reward, as SB3 does for `TimeLimit.truncated`).
    Truncated,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub reward: f64,
    pub end: EpisodeEnd,
}

/// A deterministic environment: its only randomness is the stream it is handed.
pub trait Env: Send {
    fn observation_dim(&self) -> usize;
    fn action_dim(&self) -> usize;
    /// Starts an episode and writes its first observation.
    fn reset(&mut self, rng: &mut ChaCha8Rng, observation: &mut [f32]) -> Result<(), EnvError>;
    /// Applies `action` (the policy's unclipped Gaussian sample; the environment maps it into its
    /// action space) and writes the next observation (on an episode's end: its final one).
    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> Result<Transition, EnvError>;
}

/// `n` environments with one random stream each (stream `ENV_STREAM + i` of the seed: resets and
/// the policy's action noise for env i), stepped in parallel across rayon's threads. Observations
/// are gathered in environment order, so the results do not depend on the thread count or timing.
pub struct VecEnv<E> {
    envs: Vec<E>,
    rngs: Vec<ChaCha8Rng>,
    observation_dim: usize,
    action_dim: usize,
    /// Row i: env i's current observation (raw, before normalisation).
    pub observations: Vec<f32>,
    /// Row i: env i's final observation of the episode its last step ended (else stale).
    pub final_observations: Vec<f32>,
    pub transitions: Vec<Transition>,
    results: Vec<Option<EnvError>>,
}

impl<E: Env> VecEnv<E> {
    pub fn new(envs: Vec<E>, seed: u64) -> Result<Self, EnvError> {
        let first = envs.first().ok_or("no environments")?;
        let (observation_dim, action_dim) = (first.observation_dim(), first.action_dim());
        if envs.iter().any(|e| e.observation_dim() != observation_dim || e.action_dim() != action_dim) {
            return Err("environments of different sizes".into());
        }
        let n = envs.len();
        let rngs = (0..n)
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(crate::ENV_STREAM + i as u64);
                rng
            })
            .collect();
        let mut v = Self {
            envs,
            rngs,
            observation_dim,
            action_dim,
            observations: vec![0.0; n * observation_dim],
            final_observations: vec![0.0; n * observation_dim],
            transitions: vec![Transition { reward: 0.0, end: EpisodeEnd::No }; n],
            results: (0..n).map(|_| None).collect(),
        };
        for i in 0..n {
            let row = &mut v.observations[i * observation_dim..(i + 1) * observation_dim];
            v.envs[i].reset(&mut v.rngs[i], row)?;
        }
        Ok(v)
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }
    pub fn observation_dim(&self) -> usize {
        self.observation_dim
    }
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }
    pub fn envs(&self) -> &[E] {
        &self.envs
    }
    /// Env i's random stream (the policy's action noise for env i is drawn from it).
    pub fn rng_mut(&mut self, i: usize) -> &mut ChaCha8Rng {
        &mut self.rngs[i]
    }

    /// Steps every environment with its row of `actions`, in parallel; an environment whose
    /// episode ended leaves its final observation in `final_observations` and is reset.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        let (od, ad) = (self.observation_dim, self.action_dim);
        self.envs
            .par_iter_mut()
            .zip(self.rngs.par_iter_mut())
            .zip(self.observations.par_chunks_exact_mut(od))
            .zip(self.final_observations.par_chunks_exact_mut(od))
            .zip(actions.par_chunks_exact(ad))
            .zip(self.transitions.par_iter_mut())
            .zip(self.results.par_iter_mut())
            .for_each(|((((((env, rng), obs), last), action), transition), result)| {
                let outcome = env.step(action, obs).and_then(|t| {
                    if t.end != EpisodeEnd::No {
                        last.copy_from_slice(obs);
                        env.reset(rng, obs)?;
                    }
                    Ok(t)
                });
                match outcome {
                    Ok(t) => *transition = t,
                    Err(e) => *result = Some(e),
                }
            });
        match self.results.iter_mut().find_map(Option::take) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
