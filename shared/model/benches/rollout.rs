//! One MPPI decision's rollouts with the paper's defaults: M = 5 members, K = 1000 samples,
//! H = 20 steps, 47 → 200 → 200 → 25 (5 zones), split across the rayon pool (both cores).
//! 5.44 × 10⁹ multiply-adds; throughput is reported as FLOP/s. Target ≈ 42 ms, floor ≈ 26 ms.
//!
//! The `decision+disagreement` case adds the members' disagreement per sample and step.
//!
//! `cargo bench -p mb2c-model --bench rollout`

use criterion::{Criterion, Throughput, criterion_group};
use mb2c_model::{Dataset, Ensemble, EnsembleMode, Mlp, MlpShape, Normalisation, TrainingInfo, VariableNames};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

const ZONES: usize = 5;
const MEMBERS: usize = 5;
const SAMPLES: usize = 1000;
const HORIZON: usize = 20;

fn ensemble() -> Ensemble {
    let names = VariableNames::for_zones(&(1..=ZONES).map(|i| format!("SPACE{i}-1")).collect::<Vec<_>>());
    let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
    // Statistics from a few random rows: a rollout's cost does not depend on the values.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut data = Dataset::new(names.clone());
    for i in 0..64u64 {
        let row = |n: usize, rng: &mut ChaCha8Rng| (0..n).map(|_| rng.random_range(0.0..30.0)).collect::<Vec<f32>>();
        let (st, ac, en, nx) = (row(s, &mut rng), row(a, &mut rng), row(e, &mut rng), row(s, &mut rng));
        data.push(i, i * 900, &st, &ac, &en, &nx).unwrap();
    }
    let rows: Vec<usize> = (0..64).collect();
    let norm = Normalisation::from_rows(&data, &rows);
    let shape = MlpShape::new(s + a + e, vec![200, 200], s);
    let members = (0..MEMBERS).map(|_| Mlp::xavier(shape.clone(), &mut rng)).collect();
    let info = TrainingInfo::untrained();
    Ensemble::new(names, shape, norm, members, EnsembleMode::Weighted, info).unwrap()
}

fn decision(c: &mut Criterion) {
    let mut model = ensemble();
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let state: Vec<f32> = (0..s).map(|_| rng.random_range(0.0..30.0)).collect();
    let env: Vec<f32> = (0..HORIZON * e).map(|_| rng.random_range(0.0..30.0)).collect();
    let actions: Vec<f32> = (0..SAMPLES * HORIZON * a).map(|_| rng.random_range(18.0..27.0)).collect();
    let mut out = vec![0.0f32; SAMPLES * HORIZON * s];
    model.prepare_rollouts(SAMPLES);
    let flops = 2 * MEMBERS * SAMPLES * HORIZON * model.shape().multiply_adds();
    let mut group = c.benchmark_group("rollout");
    group.sample_size(30);
    group.throughput(Throughput::Elements(flops as u64));
    group.bench_function(
        format!("decision M{MEMBERS} K{SAMPLES} H{HORIZON} threads{}", rayon::current_num_threads()),
        |b| {
            b.iter(|| {
                model.rollout_into(&state, &env, black_box(&actions), SAMPLES, HORIZON, &mut out).unwrap();
                black_box(&out);
            })
        },
    );
    // The same decision with the members' disagreement (the planner's penalty on).
    let mut disagreement = vec![0.0f32; SAMPLES * HORIZON];
    group.bench_function(
        format!("decision+disagreement M{MEMBERS} K{SAMPLES} H{HORIZON} threads{}", rayon::current_num_threads()),
        |b| {
            b.iter(|| {
                let actions = black_box(&actions);
                model
                    .rollout_with_disagreement_into(
                        &state,
                        &env,
                        actions,
                        SAMPLES,
                        HORIZON,
                        &mut out,
                        &mut disagreement,
                    )
                    .unwrap();
                black_box((&out, &disagreement));
            })
        },
    );
    group.finish();
}

/// CPU time (user + system) this process has used, in seconds, from `/proc/self/stat` (Linux;
/// clock ticks of 10 ms, so only sums over many decisions are meaningful). On a loaded machine
/// wall time says how long we waited for a core; CPU time says what the work itself costs.
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may contain spaces).
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let (utime, stime): (f64, f64) = (fields.get(11)?.parse().ok()?, fields.get(12)?.parse().ok()?);
    Some((utime + stime) / 100.0)
}

/// Decisions timed in interleaved rounds on a one-thread and a two-thread pool, for a shared,
/// noisy machine: the best round is the one closest to idle cores, and the two pools see the same
/// load, so their ratio is the speed-up of splitting the samples.
fn rounds(rounds: usize) {
    let model = ensemble();
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let state: Vec<f32> = (0..s).map(|_| rng.random_range(0.0..30.0)).collect();
    let env: Vec<f32> = (0..HORIZON * e).map(|_| rng.random_range(0.0..30.0)).collect();
    let actions: Vec<f32> = (0..SAMPLES * HORIZON * a).map(|_| rng.random_range(18.0..27.0)).collect();
    let flops = 2.0 * (MEMBERS * SAMPLES * HORIZON * model.shape().multiply_adds()) as f64;
    let pools: Vec<(usize, rayon::ThreadPool, Ensemble, Vec<f32>)> = [1, 2]
        .into_iter()
        .map(|threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut m = model.clone();
            pool.install(|| m.prepare_rollouts(SAMPLES));
            (threads, pool, m, vec![0.0f32; SAMPLES * HORIZON * s])
        })
        .collect();
    let mut pools = pools;
    let mut times = vec![Vec::new(); pools.len()];
    let mut cpu = vec![0.0f64; pools.len()];
    for round in 0..rounds {
        for i in 0..pools.len() {
            let i = (i + round) % pools.len();
            let (_, pool, m, out) = &mut pools[i];
            let cpu_start = process_cpu_seconds();
            let start = std::time::Instant::now();
            pool.install(|| m.rollout_into(&state, &env, black_box(&actions), SAMPLES, HORIZON, out).unwrap());
            times[i].push(start.elapsed().as_secs_f64());
            if let (Some(a), Some(b)) = (cpu_start, process_cpu_seconds()) {
                cpu[i] += b - a;
            }
            black_box(&out);
        }
    }
    // The same decision's forward passes alone (one thread, 1000 rows): what the matrix products
    // and the fused bias + ReLU cost without the input normalisation and state updates.
    let mut ws = mb2c_model::Workspace::for_inference(model.shape(), SAMPLES);
    let x: Vec<f32> = (0..SAMPLES * model.shape().input).map(|i| (i % 7) as f32 - 3.0).collect();
    let mut forward_cpu = 0.0;
    let mut forward_wall = Vec::new();
    for _ in 0..rounds {
        let cpu_start = process_cpu_seconds();
        let start = std::time::Instant::now();
        for _ in 0..HORIZON {
            for member in model.members() {
                black_box(member.forward(black_box(&x), SAMPLES, &mut ws));
            }
        }
        forward_wall.push(start.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (cpu_start, process_cpu_seconds()) {
            forward_cpu += b - a;
        }
    }
    forward_wall.sort_by(f64::total_cmp);
    println!("rollout rounds: {rounds} interleaved decisions per pool (M {MEMBERS}, K {SAMPLES}, H {HORIZON})");
    println!(
        "  forward passes only, 1 thread: best {:6.1} ms, median {:6.1} ms, CPU {:6.1} ms per decision",
        forward_wall[0] * 1e3,
        forward_wall[forward_wall.len() / 2] * 1e3,
        forward_cpu / rounds as f64 * 1e3
    );
    for (((threads, ..), t), cpu) in pools.iter().zip(&mut times).zip(&cpu) {
        t.sort_by(f64::total_cmp);
        let (best, median) = (t[0], t[t.len() / 2]);
        println!(
            "  {threads} thread(s): best {:6.1} ms ({:5.1} GFLOP/s), median {:6.1} ms ({:5.1} GFLOP/s), worst {:6.1} ms",
            best * 1e3,
            flops / best / 1e9,
            median * 1e3,
            flops / median / 1e9,
            t[t.len() - 1] * 1e3
        );
        let cpu_ms = cpu / rounds as f64 * 1e3;
        println!(
            "      CPU time {cpu_ms:6.1} ms per decision over all threads → {:6.1} ms on {threads} idle core(s) ({:5.1} GFLOP/s)",
            cpu_ms / *threads as f64,
            flops / (cpu / rounds as f64 / *threads as f64) / 1e9
        );
    }
}

/// What the disagreement costs: decisions without and with it, interleaved on a one-thread pool
/// (CPU time of one thread is what the work costs, whatever else the machine runs).
fn disagreement_rounds(rounds: usize) {
    let mut model = ensemble();
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let state: Vec<f32> = (0..s).map(|_| rng.random_range(0.0..30.0)).collect();
    let env: Vec<f32> = (0..HORIZON * e).map(|_| rng.random_range(0.0..30.0)).collect();
    let actions: Vec<f32> = (0..SAMPLES * HORIZON * a).map(|_| rng.random_range(18.0..27.0)).collect();
    let (mut out, mut disagreement) = (vec![0.0f32; SAMPLES * HORIZON * s], vec![0.0f32; SAMPLES * HORIZON]);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| model.prepare_rollouts(SAMPLES));
    let mut cpu = [Vec::new(), Vec::new()];
    for round in 0..2 * rounds {
        let with = round % 2 == 1;
        let start = process_cpu_seconds();
        pool.install(|| {
            if with {
                model.rollout_with_disagreement_into(
                    &state,
                    &env,
                    &actions,
                    SAMPLES,
                    HORIZON,
                    &mut out,
                    &mut disagreement,
                )
            } else {
                model.rollout_into(&state, &env, black_box(&actions), SAMPLES, HORIZON, &mut out)
            }
        })
        .unwrap();
        if let (Some(a), Some(b)) = (start, process_cpu_seconds()) {
            cpu[usize::from(with)].push(b - a);
        }
        black_box((&out, &disagreement));
    }
    println!("disagreement rounds: {rounds} interleaved decisions each on 1 thread (CPU time, 10 ms ticks)");
    for (label, t) in ["without", "with"].iter().zip(&mut cpu) {
        t.sort_by(f64::total_cmp);
        if let (Some(first), Some(last)) = (t.first(), t.last()) {
            let mean = t.iter().sum::<f64>() / t.len() as f64;
            println!(
                "  {label:7} disagreement: median {:6.1} ms, mean {:6.1} ms, min–max {:6.1}–{:6.1} ms",
                t[t.len() / 2] * 1e3,
                mean * 1e3,
                first * 1e3,
                last * 1e3
            );
        }
    }
}

criterion_group!(benches, decision);

fn main() {
    benches();
    rounds(40);
    disagreement_rounds(20);
    Criterion::default().configure_from_args().final_summary();
}
