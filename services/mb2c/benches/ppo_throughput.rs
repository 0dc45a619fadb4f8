//! PPO throughput on the embedded building: environment steps per second, training included
//! (rollouts of 8 environments across the cores + the SB3-default update: 10 epochs of batch 64),
//! evaluations excluded. `cargo bench -p mb2c --bench ppo_throughput [-- ROLLOUTS]` prints the
//! median and spread over the rollouts (each 8 × 2048 steps by default).

use mb2c::ppo_env::{building_envs, training_scenario};
use mb2c_ppo::{Ppo, PpoConfig, VecEnv};
use mb2c_scenario::Scenario;
use std::time::Instant;

fn main() {
    let rollouts: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(5);
    let month =
        Scenario::from_toml("[simulator]\nweather = \"fresno\"\nstart = \"01-01\"\ndays = 31\n", "<bench>").unwrap();
    let window = training_scenario(&month, 60).unwrap();
    let config = PpoConfig { seed: 1, ..PpoConfig::default() };
    let (envs, _) = building_envs(&window, config.n_envs, 7).unwrap();
    let mut envs = VecEnv::new(envs, config.seed).unwrap();
    let mut ppo = Ppo::new(config.clone(), envs.observation_dim(), envs.action_dim()).unwrap();
    let per_rollout = config.rollout_steps() as f64;
    let mut rates = Vec::new();
    let mut last = Instant::now();
    ppo.learn(&mut envs, (rollouts * config.rollout_steps()) as u64, |_, _| {
        rates.push(per_rollout / last.elapsed().as_secs_f64());
        last = Instant::now();
        Ok(())
    })
    .unwrap();
    rates.sort_by(f64::total_cmp);
    println!(
        "PPO on the embedded building, {} threads, {} rollouts of {} steps: median {:.0} steps/s (min {:.0}, max {:.0})",
        rayon::current_num_threads(),
        rates.len(),
        per_rollout,
        rates[rates.len() / 2],
        rates[0],
        rates[rates.len() - 1]
    );
}
