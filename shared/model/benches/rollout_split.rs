//! How a rollout's split across the rayon pool copes with a slowed core: the paper's decision
//! (M = 5, K = 1000, H = 20, 47 → 200 → 200 → 25) with one share per pool thread (the default before 2026-12-23)
//! against four per thread (which an idle thread steals from a slowed one), measured
//! decision by decision in alternation (A B, B A, …) so that the machine's load falls on both
//! alike; first as it is, then with a busy loop pinned to the last CPU (`taskset`), as when the
//! host gives one of the VM's cores to a neighbour.
//!
//! `cargo bench -p mb2c-model --bench rollout_split [-- --decisions N] [-- --no-hog] [-- --samples K]`
//! (`--samples 200`: one iteration of the five-iteration planners at the same 1000 rollouts).
//!
//! Prints per phase and split: median, p90, p99 and max of the decision's rollout time, and the
//! GFLOP/s at the median; then the ratio of the medians and of the p90s (four / one share).

use mb2c_model::Ensemble;
use std::process::{Child, Command};
use std::time::Instant;

const ZONES: usize = 5;
const MEMBERS: usize = 5;
const DEFAULT_SAMPLES: usize = 1000;
const HORIZON: usize = 20;

struct Inputs {
    samples: usize,
    state: Vec<f32>,
    environment: Vec<f32>,
    actions: Vec<f32>,
    out: Vec<f32>,
}

fn inputs(model: &Ensemble, samples: usize) -> Inputs {
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    Inputs {
        samples,
        state: (0..s).map(|i| 20.0 + (i % 5) as f32 * 0.1).collect(),
        environment: (0..HORIZON * e).map(|i| ((i * 7 % 11) as f32 - 5.0) / 3.0).collect(),
        actions: (0..samples * HORIZON * a).map(|i| 18.0 + (i * 13 % 17) as f32 * 0.5).collect(),
        out: vec![0.0; samples * HORIZON * s],
    }
}

fn decide(model: &mut Ensemble, x: &mut Inputs) -> f64 {
    let start = Instant::now();
    model.rollout_into(&x.state, &x.environment, &x.actions, x.samples, HORIZON, &mut x.out).expect("shapes");
    start.elapsed().as_secs_f64() * 1e3
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

/// Busy loop pinned to the last CPU, until dropped.
struct Hog(Child);

impl Hog {
    fn start() -> std::io::Result<Self> {
        let cpu = std::thread::available_parallelism().map_or(1, |n| n.get()) - 1;
        let child =
            Command::new("taskset").args(["-c", &cpu.to_string(), "sh", "-c", "while :; do :; done"]).spawn()?;
        Ok(Self(child))
    }
}

impl Drop for Hog {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn phase(name: &str, models: &mut [(String, Ensemble)], x: &mut Inputs, decisions: usize, flop: f64) {
    let mut times = vec![Vec::with_capacity(decisions); models.len()];
    for (_, model) in models.iter_mut() {
        for _ in 0..3 {
            decide(model, x);
        }
    }
    for d in 0..decisions {
        // Alternate which split goes first, so neither always follows the other.
        for j in 0..models.len() {
            let i = if d % 2 == 0 { j } else { models.len() - 1 - j };
            times[i].push(decide(&mut models[i].1, x));
        }
    }
    let mut medians = Vec::new();
    for ((label, _), t) in models.iter().zip(&mut times) {
        t.sort_by(f64::total_cmp);
        let p50 = quantile(t, 0.5);
        println!(
            "| {name:<14} | {label:<24} | {decisions:>4} | {p50:>8.2} | {:>8.2} | {:>8.2} | {:>8.2} | {:>7.1} |",
            quantile(t, 0.9),
            quantile(t, 0.99),
            t[t.len() - 1],
            flop / (p50 * 1e-3) / 1e9
        );
        medians.push((p50, quantile(t, 0.9)));
    }
    let ((m0, q0), (m1, q1)) = (medians[0], medians[1]);
    println!(
        "| {name:<14} | four / one share         |      | {:>8.3} | {:>8.3} |          |          |         |",
        m1 / m0,
        q1 / q0
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let decisions = args
        .iter()
        .position(|a| a == "--decisions")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(60);
    let hog = !args.iter().any(|a| a == "--no-hog");
    let samples: usize = args
        .iter()
        .position(|a| a == "--samples")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_SAMPLES);
    let base = mb2c_testkit::random_ensemble(ZONES, &[200, 200], MEMBERS, 1);
    let flop = 2.0 * (MEMBERS * samples * HORIZON * base.shape().multiply_adds()) as f64;
    let mut one = base.clone();
    one.set_rollout_parts_per_thread(1);
    let mut four = base;
    four.set_rollout_parts_per_thread(4);
    let mut models = vec![
        (format!("one share per thread ({})", one.rollout_parts(samples)), one),
        (format!("four per thread ({})", four.rollout_parts(samples)), four),
    ];
    for (_, m) in models.iter_mut() {
        m.prepare_rollouts(samples);
    }
    let mut x = inputs(&models[0].1, samples);
    println!(
        "rollout split, M = {MEMBERS}, K = {samples}, H = {HORIZON}, {:.2} GFLOP per decision, rayon threads {}",
        flop / 1e9,
        rayon::current_num_threads()
    );
    println!(
        "| phase          | split                    |    n |  p50 ms  |  p90 ms  |  p99 ms  |  max ms  | GFLOP/s |"
    );
    println!(
        "|----------------|--------------------------|-----:|---------:|---------:|---------:|---------:|--------:|"
    );
    phase("as it is", &mut models, &mut x, decisions, flop);
    if hog {
        match Hog::start() {
            Ok(_hog) => {
                phase("one core busy", &mut models, &mut x, decisions, flop);
            }
            Err(e) => eprintln!("no busy loop (taskset: {e}); the slowed-core phase is skipped"),
        }
    }
}
