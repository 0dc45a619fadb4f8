//! PPO on problems with known answers, determinism, and the policy file.

use mb2c_model::Workspace;
use mb2c_msgs::SetpointBounds;
use mb2c_ppo::{
    Env, EnvError, EpisodeEnd, PolicyFile, PolicyFileError, PolicyLayout, Ppo, PpoConfig, Transition, VecEnv,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// x' = x + a, a = clip(u, −1, 1), reward −(x² + a²), episodes of 40 steps from x₀ ~ U(−1, 1),
/// truncated (the state has a future): a discounted linear-quadratic regulator.
struct Lqr {
    x: f64,
    t: usize,
}

const LENGTH: usize = 40;
const GAMMA: f64 = 0.9;

impl Env for Lqr {
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reset(&mut self, rng: &mut ChaCha8Rng, observation: &mut [f32]) -> Result<(), EnvError> {
        self.x = rng.random_range(-1.0..1.0);
        self.t = 0;
        observation[0] = self.x as f32;
        Ok(())
    }
    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> Result<Transition, EnvError> {
        let a = (action[0] as f64).clamp(-1.0, 1.0);
        let reward = -(self.x * self.x + a * a);
        self.x += a;
        self.t += 1;
        observation[0] = self.x as f32;
        Ok(Transition { reward, end: if self.t == LENGTH { EpisodeEnd::Truncated } else { EpisodeEnd::No } })
    }
}

/// The discounted Riccati equation P = 1 + γP − γ²P²/(1 + γP) by fixed-point iteration; the
/// optimal policy is a = −K x with K = γP / (1 + γP).
fn optimal_gain() -> f64 {
    let mut p = 1.0f64;
    for _ in 0..10_000 {
        p = 1.0 + GAMMA * p - GAMMA * GAMMA * p * p / (1.0 + GAMMA * p);
    }
    GAMMA * p / (1.0 + GAMMA * p)
}

/// Discounted return of `policy` from x₀ over one episode.
fn episode_return(x0: f64, policy: &mut dyn FnMut(f64) -> f64) -> f64 {
    let (mut x, mut total, mut discount) = (x0, 0.0, 1.0);
    for _ in 0..LENGTH {
        let a = policy(x).clamp(-1.0, 1.0);
        total += discount * -(x * x + a * a);
        x += a;
        discount *= GAMMA;
    }
    total
}

fn lqr_config(seed: u64) -> PpoConfig {
    // Stable-Baselines3's defaults but for the discount and shorter rollouts.
    PpoConfig { n_envs: 4, n_steps: 256, gamma: GAMMA, seed, ..PpoConfig::default() }
}

fn lqr_envs(seed: u64, n: usize) -> VecEnv<Lqr> {
    VecEnv::new((0..n).map(|_| Lqr { x: 0.0, t: 0 }).collect(), seed).unwrap()
}

/// The trained policy's mean action at `x`.
fn mean_action(ppo: &Ppo, x: f64) -> f64 {
    let mut normalised = [0.0f32];
    ppo.observation_stats().normalise(&[x as f32], ppo.config().clip_observation, &mut normalised);
    let mut ws = Workspace::for_inference(ppo.policy().actor.shape(), 1);
    ppo.policy().mean(&normalised, 1, &mut ws)[0] as f64
}

#[test]
fn ppo_learns_the_linear_quadratic_optimum() {
    let k = optimal_gain();
    assert!((0.5..0.7).contains(&k), "K = {k}");
    let config = lqr_config(7);
    let mut envs = lqr_envs(config.seed, config.n_envs);
    let mut ppo = Ppo::new(config, 1, 1).unwrap();
    ppo.learn(&mut envs, 150_000, |_, _| Ok(())).unwrap();
    let starts = [-0.9, -0.5, -0.2, 0.3, 0.6, 0.95];
    let optimal: f64 = starts.iter().map(|&x0| episode_return(x0, &mut |x| -k * x)).sum();
    let idle: f64 = starts.iter().map(|&x0| episode_return(x0, &mut |_| 0.0)).sum();
    let learned: f64 = starts.iter().map(|&x0| episode_return(x0, &mut |x| mean_action(&ppo, x))).sum();
    // Doing nothing costs about 6× the optimum; the learned policy must come within 5 % of it
    // (measured: 3.3 %). The optimum's return is flat in the gain near K, so the gain itself is
    // only checked for its shape: no action at x = 0, pushing back towards 0 everywhere, more so
    // farther out.
    assert!(idle < 5.0 * optimal, "idle {idle}, optimal {optimal}");
    assert!(learned >= 1.05 * optimal, "learned return {learned}, optimal {optimal} (idle {idle})");
    assert!(mean_action(&ppo, 0.0).abs() < 0.05);
    let actions: Vec<f64> = [-0.9, -0.6, -0.3, 0.3, 0.6, 0.9].iter().map(|&x| mean_action(&ppo, x)).collect();
    assert!(actions.windows(2).all(|w| w[1] < w[0]), "not decreasing in x: {actions:?}");
    assert!(actions[..3].iter().all(|&a| a > 0.0) && actions[3..].iter().all(|&a| a < 0.0), "{actions:?}");
}

#[test]
fn the_same_seed_gives_the_same_policy_bit_for_bit() {
    let train = |seed: u64, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let config = lqr_config(seed);
            let mut envs = lqr_envs(seed, config.n_envs);
            let mut ppo = Ppo::new(config, 1, 1).unwrap();
            let mut history = Vec::new();
            ppo.learn(&mut envs, 2 * 512, |_, s| {
                history.push(s.policy_loss.to_bits());
                Ok(())
            })
            .unwrap();
            (ppo.policy().clone(), ppo.observation_stats().clone(), history)
        })
    };
    let a = train(3, 1);
    let b = train(3, 4);
    assert_eq!(a.0, b.0, "one thread and four gave different policies");
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    let c = train(4, 2);
    assert_ne!(a.0, c.0, "another seed gave the same policy");
}

/// A five-zone building's layout and an untrained policy for it.
fn policy_file(zones: &[&str]) -> (PolicyLayout, PolicyFile) {
    let layout = PolicyLayout::new(zones.iter().map(|z| z.to_string()).collect(), SetpointBounds::default());
    let features = &layout.features;
    let ppo = Ppo::new(
        PpoConfig { n_envs: 1, n_steps: 8, ..PpoConfig::default() },
        features.observation_dim(),
        features.action_dim(),
    )
    .unwrap();
    let file = PolicyFile::from_trainer(&ppo, layout.clone(), "test".into());
    (layout, file)
}

#[test]
fn the_policy_file_round_trips_and_refuses_what_does_not_fit() {
    let zones = ["SPACE1-1", "SPACE2-1", "SPACE3-1", "SPACE4-1", "SPACE5-1"];
    let (layout, file) = policy_file(&zones);
    let bytes = file.to_bytes().unwrap();
    let back = PolicyFile::from_bytes_for(&bytes, &layout).unwrap();
    assert_eq!(back.to_bytes().unwrap(), bytes, "round trip changed the bytes");
    assert_eq!(back.actor, file.actor);

    use mb2c_model::FrameError as F;
    let frame = |r: Result<PolicyFile, PolicyFileError>| match r {
        Err(PolicyFileError::Frame(f)) => f,
        other => panic!("expected a header error, got {other:?}"),
    };
    assert!(matches!(frame(PolicyFile::from_bytes(&bytes[..10])), F::TooShort { len: 10 }));
    assert!(matches!(frame(PolicyFile::from_bytes(&bytes[..bytes.len() - 1])), F::Length { .. }));
    let mut flipped = bytes.clone();
    *flipped.last_mut().unwrap() ^= 1;
    assert!(matches!(frame(PolicyFile::from_bytes(&flipped)), F::Checksum { .. }));
    let mut foreign = bytes.clone();
    foreign[..8].copy_from_slice(b"MB2C-ENN");
    assert!(matches!(frame(PolicyFile::from_bytes(&foreign)), F::BadMagic { .. }));
    let mut future = bytes.clone();
    future[8..12].copy_from_slice(&99u32.to_le_bytes());
    assert!(matches!(frame(PolicyFile::from_bytes(&future)), F::UnsupportedVersion { found: 99, .. }));
    // A policy of version 1 reads forecast rows without the time of day: refused, and said so.
    let mut before_the_clock = bytes.clone();
    before_the_clock[8..12].copy_from_slice(&1u32.to_le_bytes());
    let err = PolicyFile::from_bytes(&before_the_clock).unwrap_err().to_string();
    assert!(err.contains("format version 1 is not supported (this build reads version 2)"), "{err}");

    // Another building: other zone names, fewer zones, other bounds.
    let renamed = PolicyLayout::new(zones.iter().map(|z| format!("{z}x")).collect(), SetpointBounds::default());
    assert!(matches!(PolicyFile::from_bytes_for(&bytes, &renamed), Err(PolicyFileError::Layout(_))));
    let (four, _) = policy_file(&zones[..4]);
    let err = PolicyFile::from_bytes_for(&bytes, &four).unwrap_err();
    assert!(err.to_string().contains("zones"), "{err}");
    let wider = PolicyLayout::new(
        layout.zone_names.clone(),
        SetpointBounds { heating_min_c: 15.0, ..SetpointBounds::default() },
    );
    assert!(matches!(PolicyFile::from_bytes_for(&bytes, &wider), Err(PolicyFileError::Layout(_))));

    // A file whose network does not fit its own layout (written by hand, valid header).
    let mut inconsistent = file.clone();
    inconsistent.log_std.pop();
    let bytes = inconsistent.to_bytes().unwrap();
    assert!(matches!(PolicyFile::from_bytes(&bytes), Err(PolicyFileError::Inconsistent(_))));

    // Saved and loaded from disk; errors name the file.
    let dir = std::env::temp_dir().join(format!("mb2c-ppo-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("policy.ppo");
    file.save(&path).unwrap();
    assert_eq!(PolicyFile::load_for(&path, &layout).unwrap(), back);
    let err = PolicyFile::load_for(&path, &renamed).unwrap_err();
    assert!(err.to_string().contains("policy.ppo"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_controller_returns_valid_setpoints_from_flat_inputs() {
    let zones = ["A", "B"];
    let (layout, file) = policy_file(&zones);
    let features = layout.features.clone();
    let mut controller = file.controller();
    let state = vec![21.0f32; mb2c_msgs::Layout::new(2).state_dim()];
    let forecast = vec![0.5f32; features.forecast_steps() * features.environment_dim()];
    let mut out = [0.0f64; 4];
    controller.decide(&state, &forecast, &mut out).unwrap();
    let sp = mb2c_msgs::Setpoints { heating_c: vec![out[0], out[2]], cooling_c: vec![out[1], out[3]] };
    layout.bounds.validate(&sp, 2).unwrap();
    assert!(controller.decide(&state[..3], &forecast, &mut out).is_err());
}
