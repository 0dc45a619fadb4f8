//! A PPO policy through the real processes for a day: trained briefly in process on the days
//! before, saved as a policy file, named in the scenario (`controller.kind = "ppo"`), run by the
//! planner service with no predictor, recorded to MCAP, and equal to the in-process run.

use mb2c::ppo_train::{self, PpoRun};
use mb2c_e2e::Scratch;
use mb2c_msgs::{Action, Observation};
use mb2c_ppo::PpoConfig;
use mb2c_recording::Recording;
use mb2c_scenario::Scenario;
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");

#[test]
fn a_day_of_a_ppo_policy_through_the_processes() {
    let scratch = Scratch::new("ppo");
    let day = Scenario::from_toml(
        "name = \"e2e-ppo\"\nseed = 5\n[simulator]\nstart = \"01-10\"\ndays = 1\n[run]\nbaseline = false\n",
        "<test>",
    )
    .unwrap();
    // Two rollouts of 2 × 96 steps on the 3 days before: enough to leave the initial policy.
    let run = PpoRun {
        config: PpoConfig { n_envs: 2, n_steps: 96, batch_size: 64, n_epochs: 2, seed: 3, ..PpoConfig::default() },
        steps: 2 * 2 * 96,
        evaluate_every: 2 * 96,
        train_days: 3,
        episode_days: 1,
    };
    let policy = scratch.path("policy.ppo");
    let mut points = Vec::new();
    let outcome = ppo_train::train(&day, &run, &policy, true, |e| points.push(e.steps)).unwrap();
    // The untrained policy first, then after each rollout that crosses a multiple of 192.
    assert_eq!(points, vec![0, 192, 384]);
    assert_eq!(outcome.evaluations.len(), 3);
    assert_eq!(outcome.evaluations[0].training_episode_reward, None, "no rollout before the first evaluation");
    assert!(outcome.evaluations[1].training_episode_reward.is_some_and(f64::is_finite));

    let scenario = ppo_train::ppo_scenario(&day, &policy).unwrap();
    let scenario_path = scratch.write("ppo.toml", &scenario.to_toml());
    let recording = scratch.path("ppo.mcap");
    let (stdout, stderr) =
        mb2c_e2e::run_scenario(Path::new(EXE), &scratch, &scenario_path, &recording, Duration::from_secs(240));
    assert!(!stderr.contains("predictor"), "a PPO policy needs no predictor:\n{stderr}");

    let rec = Recording::open(&recording).unwrap();
    let observations: Vec<Observation> = mb2c_e2e::read_all::<Observation>(&rec);
    let actions: Vec<Action> = mb2c_e2e::read_all::<Action>(&rec);
    assert_eq!((observations.len(), actions.len()), (97, 96));
    for (a, obs) in actions.iter().zip(&observations[1..]) {
        assert_eq!(a.controller, "ppo");
        assert!(!obs.fallback, "step {} used the fallback:\n{stdout}\n{stderr}", a.stamp.step);
        assert_eq!(obs.applied, a.setpoints);
    }
    // The policy acts: not the rule-based schedule's two setpoint pairs.
    assert!(actions.iter().any(|a| a.setpoints.heating_c.iter().any(|&h| h != 18.3 && h != 21.1)));
    let reference = mb2c::inprocess::run(&scenario, &mb2c::launch::run_id(&scenario)).unwrap();
    assert_eq!(actions, reference.actions);
    assert_eq!(observations, reference.observations);
    assert_eq!(reference.kpis.reward, outcome.evaluations[2].kpis.reward, "the last evaluation is this run");

    // A policy file of another building is refused before the run starts, naming the file.
    let mut broken = std::fs::read(&policy).unwrap();
    let last = broken.len() - 1;
    broken[last] ^= 0xff;
    std::fs::write(&policy, broken).unwrap();
    let bad = scratch.path("bad.mcap");
    let args = ["run", scenario_path.to_str().unwrap(), "--out", bad.to_str().unwrap(), "--quiet"];
    let out = mb2c_e2e::run_mb2c(Path::new(EXE), &args, &scratch.0, Duration::from_secs(120));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a corrupted policy file ran");
    assert!(stderr.contains("policy.ppo") && stderr.contains("checksum"), "{stderr}");
}
