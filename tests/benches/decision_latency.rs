//! Decision latency across the planner and predictor processes: MPPI (one iteration) in this
//! process over `RemoteRollouts`, the ensemble (M = 5, 47 → 200 → 200 → 25, 5 zones) served by
//! `PredictorCore` in a child process (this same binary re-executed with `--serve`), over the
//! iceoryx2 shared-memory batch service.
//!
//! `cargo bench -p mb2c-e2e --bench decision_latency [-- --decisions N] [-- --only-default]
//! [-- --steady-weights] [-- --penalty P] [-- --penalty-ab ROUNDS] [-- --planner-ab ROUNDS]` (the predictor child reads
//! `MB2C_ROLLOUT_PARTS_PER_THREAD` as the service does): with `--steady-weights` the
//! predictor first sees two observations, so its weights are the paper's steady state (the member
//! with the largest recent error weighs 0 and is skipped), instead of the uniform weights of a
//! predictor that has seen nothing yet. `--penalty P` is the ensemble-disagreement penalty
//! (`controller.disagreement_penalty`; default the main job's, with p > 0 the predictor also
//! returns the members' disagreement); `--penalty-ab ROUNDS` measures only K = 1000, H = 20,
//! alternating p = 0 and the penalty, ROUNDS times each, so that the penalty's cost is read within
//! one run on one machine state; `--planner-ab ROUNDS` likewise alternates the paper's MPPI (one
//! iteration of K = 1000) with the converged candidates at the same 1000 rollouts per decision
//! (five iterations of 200: MPPI with λ and σ adapted, and CEM), ROUNDS times each;
//! `--kernel-ab ROUNDS` alternates the main job's planner (the converged MPPI) over two predictor
//! children, one with the dense layers through `gemm` and one through the packed kernel (AVX-512 or AVX2)
//! (`mb2c_model::kernel`; the default where the CPU prefers it), ROUNDS times each.
//!
//! Prints, per configuration (K, H): p50, p99, min and max of the decision time, the median
//! model/selection/bus split, the bus's share of the decision, and GFLOP/s at the p50
//! (2 · M · K · H · multiply-adds of one network pass). The paper's configuration is K = 1000,
//! H = 20 (10.9 GFLOP); then the sweeps K ∈ {10, 100, 1000, 10000} × H = 20 and
//! H ∈ {5, 10, 20, 40} × K = 1000.

use anyhow::Context;
use mb2c_bus::BatchConfig;
use mb2c_bus::{Bus, BusError, qos};
use mb2c_model::Ensemble;
use mb2c_msgs::RolloutLayout;
use mb2c_msgs::{BuildingInfo, Layout, SetpointBounds};
use mb2c_planner::remote::RemoteRollouts;
use mb2c_planner::{Cem, CemConfig, Mppi, MppiConfig, NoiseStd, PlanInput, Planner, RewardCost, RolloutDims};
use mb2c_predictor::{PredictorCore, PredictorSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const ZONES: usize = 5;
const MEMBERS: usize = 5;
const HIDDEN: [usize; 2] = [200, 200];
const MAX_SAMPLES: usize = 10_000;
const MAX_HORIZON: usize = 40;
const READY: &str = "decision-latency-server-ready";

fn building() -> BuildingInfo {
    BuildingInfo {
        backend: "bench".into(),
        building: "5ZoneAutoDXVAV".into(),
        weather: "bench".into(),
        ..mb2c_testkit::building("bench", ZONES)
    }
}

/// Xavier-initialised members with statistics of plausible rows: a rollout's cost does not
/// depend on the parameter values.
fn ensemble() -> Ensemble {
    mb2c_testkit::random_ensemble(ZONES, &HIDDEN, MEMBERS, 1)
}

fn dims() -> RolloutDims {
    RolloutDims::for_layout(Layout::new(ZONES))
}

/// The child: serve rollouts until stdin closes (the parent exiting or dropping the pipe).
/// Two observations, so that the paper's weighting has a history: after them the member with
/// the largest recent error weighs 0 (min-max normalisation), as in a running predictor, and the
/// rollouts skip it.
fn observe_two_steps(core: &mut PredictorCore) -> anyhow::Result<Vec<f64>> {
    use mb2c_msgs::{EnvironmentStep, Observation, Setpoints, Stamp, ZoneState};
    let observation = |step: u64, t: f64| Observation {
        stamp: Stamp { run_id: "bench".into(), step, sim_time_s: step * 900 },
        zones: (0..ZONES)
            .map(|z| ZoneState {
                air_temperature_c: t + z as f64 * 0.1,
                relative_humidity_pct: 40.0,
                pmv: -0.2,
                heating_kwh: 0.3,
                cooling_kwh: 0.0,
            })
            .collect(),
        environment: EnvironmentStep { occupied: vec![true; ZONES], ..Default::default() },
        occupants: vec![10.0; ZONES],
        hvac_electricity_kwh: 1.0,
        applied: Setpoints::uniform(ZONES, 21.1, 23.3),
        fallback: false,
    };
    core.observe(&observation(0, 21.0))?;
    Ok(core.observe(&observation(1, 21.3))?.weights)
}

fn serve(domain: &str, model_path: &str, steady_weights: bool, layers: Option<&str>) -> anyhow::Result<()> {
    let mut model = Ensemble::load(std::path::Path::new(model_path))?;
    match layers {
        Some("gemm") => model.set_packed_layers(false),
        Some("packed") => model.set_packed_layers(true),
        _ => {}
    }
    eprintln!(
        "predictor on {domain}: dense layers through {}",
        if model.packed_layers() { "the packed kernel" } else { "gemm" }
    );
    let bus = Bus::new(domain, "predictor")?;
    // Room for the members' disagreement, which a penalised planner asks for (as the predictor
    // service makes room when the scenario's penalty is above 0).
    let layout = RolloutLayout::for_zones(Layout::new(ZONES), MAX_SAMPLES, MAX_HORIZON, true);
    let server = bus.batch_server(qos::ROLLOUT_SERVICE, BatchConfig::for_layout(&layout))?;
    // The service's own setting: `MB2C_ROLLOUT_PARTS_PER_THREAD` cuts each rollout into that many
    // shares per thread (the A/B of the tail latency).
    let settings = PredictorSettings {
        rollout_parts_per_thread: mb2c_predictor::shell::rollout_parts_from_env(),
        ..Default::default()
    };
    let mut core = PredictorCore::new(&building(), settings, model, 1, MAX_SAMPLES)?;
    if steady_weights {
        let weights = observe_two_steps(&mut core)?;
        eprintln!("predictor: steady-state weights {weights:.3?}");
    }
    std::thread::spawn(|| {
        let mut sink = String::new();
        while std::io::stdin().read_line(&mut sink).map(|n| n > 0).unwrap_or(false) {}
        mb2c_bus::request_termination();
    });
    println!("{READY}");
    std::io::stdout().flush()?;
    loop {
        match server.receive_timeout(Duration::from_secs(1)) {
            Ok(Some(request)) => mb2c_predictor::shell::serve_one(&mut core, &server, &request)?,
            Ok(None) => {}
            Err(BusError::TerminationRequested) => return Ok(()),
            Err(e) => return Err(e.into()),
        }
    }
}

struct Stats {
    p50: f64,
    p99: f64,
    min: f64,
    max: f64,
}

fn stats(mut v: Vec<f64>) -> Stats {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Stats { p50: at(0.5), p99: at(0.99), min: v[0], max: v[v.len() - 1] }
}

fn median(v: &[f64]) -> f64 {
    stats(v.to_vec()).p50
}

/// The planners the bench measures: the paper's MPPI (one iteration of K samples), and the
/// converged candidates at the same K rollouts per decision split over five iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Variant {
    /// One MPPI iteration of K samples (the main job's default planner).
    Mppi,
    /// The main job's default (`mb2c_scenario`'s): five MPPI iterations of K / 5 samples, λ
    /// adapted to 20 effective samples, σ adapted between the iterations (floor 0.05 °C).
    MppiConverged,
    /// Five CEM iterations of K / 5 samples, the best 10 % as elites.
    Cem,
}

impl Variant {
    fn label(self) -> &'static str {
        match self {
            Variant::Mppi => "mppi 1×K",
            Variant::MppiConverged => "mppi 5×K/5 adapted",
            Variant::Cem => "cem 5×K/5",
        }
    }

    fn planner(self, samples: usize, horizon: usize, cost: RewardCost) -> anyhow::Result<Box<dyn Planner>> {
        let mppi = MppiConfig {
            samples,
            horizon,
            noise_std: NoiseStd::Uniform(1.0),
            temperature: 1.0,
            iterations: 1,
            seed: 7,
            projected_update: false,
            noise_correlation: 0.0,
            ..MppiConfig::default()
        };
        Ok(match self {
            Variant::Mppi => Box::new(Mppi::new(mppi, ZONES, cost)?),
            // The main job's MPPI exactly as the scenario's defaults configure it, at this K and H.
            Variant::MppiConverged => {
                let shipped = mb2c_planner::controllers::mppi_config(&mb2c_scenario::Scenario::default());
                let iterations = shipped.iterations as usize;
                Box::new(Mppi::new(
                    MppiConfig { samples: samples / iterations, horizon, seed: 7, ..shipped },
                    ZONES,
                    cost,
                )?)
            }
            Variant::Cem => Box::new(Cem::new(
                CemConfig {
                    samples: samples / 5,
                    horizon,
                    elites: samples / 50,
                    iterations: 5,
                    seed: 7,
                    ..CemConfig::default()
                },
                ZONES,
                cost,
            )?),
        })
    }
}

/// Runs `decisions` decisions of K rollouts of H steps (after 3 warm-up ones) and prints one
/// table row.
#[allow(clippy::too_many_arguments)]
fn measure(
    remote: &mut RemoteRollouts,
    variant: Variant,
    samples: usize,
    horizon: usize,
    decisions: usize,
    multiply_adds: usize,
    evaluated_members: usize,
    penalty: f64,
    tag: &str,
) -> anyhow::Result<()> {
    let cost = RewardCost::new(&mb2c_control::Reward::PAPER)?.with_disagreement_penalty(penalty)?;
    let mut planner = variant.planner(samples, horizon, cost)?;
    let d = dims();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let state: Vec<f32> = (0..d.state).map(|_| rng.random_range(0.0..30.0)).collect();
    let env: Vec<f32> = (0..horizon * d.environment).map(|_| rng.random_range(0.0..30.0)).collect();
    let occupied: Vec<bool> = (0..horizon * ZONES).map(|i| i % 3 != 0).collect();
    let origin = Instant::now();
    let clock = move || origin.elapsed().as_nanos() as u64;
    let (mut total, mut model, mut selection, mut bus, mut share) = (vec![], vec![], vec![], vec![], vec![]);
    for step in 0..(decisions + 3) as u64 {
        let input = PlanInput {
            step,
            state: &state,
            forecast_env: &env,
            occupied: &occupied,
            bounds: SetpointBounds::default(),
            zones: ZONES,
            clock: Some(&clock),
        };
        let out = planner.plan(&input, remote)?;
        if step < 3 {
            continue;
        }
        let ms = |ns: Option<u64>| ns.unwrap_or(0) as f64 / 1e6;
        let t = &out.timing;
        total.push(ms(t.total_ns));
        model.push(ms(t.model_ns));
        selection.push(ms(t.selection_ns));
        bus.push(ms(t.bus_ns));
        share.push(ms(t.bus_ns) / ms(t.total_ns));
    }
    let s = stats(total);
    // Only members with a weight are rolled out (a running predictor gives the worst one 0).
    let gflop = 2.0 * (evaluated_members * samples * horizon * multiply_adds) as f64 / 1e9;
    println!(
        "| {:<25} | {penalty:>3} | {samples:>5} | {horizon:>2} | {decisions:>3} | {:>8.2} | {:>8.2} | {:>7.2} | {:>8.2} | {:>7.2} | {:>7.2} | {:>6.3} | {:>5.2} % | {:>6.2} | {:>6.1} |",
        format!("{}{tag}", variant.label()),
        s.p50,
        s.p99,
        s.min,
        s.max,
        median(&model),
        median(&selection),
        median(&bus),
        100.0 * median(&share),
        gflop,
        gflop / (s.p50 / 1e3),
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--serve") {
        let layers = args.iter().position(|a| a == "--layers").and_then(|j| args.get(j + 1)).map(String::as_str);
        return serve(&args[i + 1], &args[i + 2], args.iter().any(|a| a == "--steady-weights"), layers);
    }
    let value = |flag: &str| {
        args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).and_then(|v| v.parse::<usize>().ok())
    };
    let decisions = value("--decisions").unwrap_or(40);
    let only_default = args.iter().any(|a| a == "--only-default");
    let penalty = match args.iter().position(|a| a == "--penalty") {
        Some(i) => args.get(i + 1).and_then(|v| v.parse::<f64>().ok()).context("--penalty takes a number")?,
        None => mb2c_scenario::DEFAULT_DISAGREEMENT_PENALTY,
    };
    let ab_rounds = value("--penalty-ab");
    let planner_rounds = value("--planner-ab");
    let kernel_rounds = value("--kernel-ab");

    let model = ensemble();
    let multiply_adds = model.shape().multiply_adds();
    let dir = std::env::temp_dir().join(format!("mb2c-decision-latency-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let model_path = dir.join("bench.enn");
    model.save(&model_path)?;
    let domain = format!("bench_dl_{}_", std::process::id());

    let steady_weights = args.iter().any(|a| a == "--steady-weights");
    let spawn = |domain: &str, layers: Option<&str>| -> anyhow::Result<std::process::Child> {
        let mut child = Command::new(std::env::current_exe()?)
            .args(["--serve", domain, model_path.to_str().expect("a UTF-8 temp path")])
            .args(steady_weights.then_some("--steady-weights"))
            .args(layers.map(|l| ["--layers", l]).into_iter().flatten())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()?;
        let mut lines = BufReader::new(child.stdout.take().expect("piped")).lines();
        match lines.next() {
            Some(Ok(line)) if line == READY => Ok(child),
            other => anyhow::bail!("the predictor child did not start: {other:?}"),
        }
    };
    let gemm_domain = format!("{domain}gemm_");
    let mut children = vec![spawn(&domain, kernel_rounds.map(|_| "packed"))?];
    if kernel_rounds.is_some() {
        children.push(spawn(&gemm_domain, Some("gemm"))?);
    }
    let result = (|| -> anyhow::Result<()> {
        let connect = |bus: &Bus| -> anyhow::Result<RemoteRollouts> {
            let remote = RemoteRollouts::connect(bus, dims(), MAX_SAMPLES, MAX_HORIZON, Duration::from_secs(30))?;
            anyhow::ensure!(remote.wait_for_server(Duration::from_secs(10))?, "no predictor server");
            Ok(remote)
        };
        let bus = Bus::new(&domain, "planner")?;
        let mut remote = connect(&bus)?;
        // The steady state's zero weight skips one member (see `observe_two_steps`).
        let evaluated = if steady_weights { MEMBERS - 1 } else { MEMBERS };
        println!(
            "decision latency, planner (MPPI, 1 iteration, unless named; disagreement penalty p) ↔ predictor child process, M = {MEMBERS} ({evaluated} with a weight), {} → {:?} → {} ({multiply_adds} multiply-adds per pass), rayon threads {}",
            dims().state + dims().action + dims().environment,
            HIDDEN,
            dims().state,
            rayon::current_num_threads()
        );
        println!(
            "| planner                   |   p |     K |  H |   n |  p50 ms  |  p99 ms  |  min ms | max ms   | model ms | select ms | bus ms | bus share | GFLOP | GFLOP/s |"
        );
        println!(
            "|:--------------------------|----:|------:|---:|----:|---------:|---------:|--------:|---------:|--------:|--------:|-------:|--------:|-------:|-------:|"
        );
        if let Some(rounds) = kernel_rounds {
            let gemm_bus = Bus::new(&gemm_domain, "planner")?;
            let mut gemm_remote = connect(&gemm_bus)?;
            for round in 0..rounds {
                // The two orders in turn, so that neither always runs second.
                for packed in [round % 2 == 0, round % 2 == 1] {
                    let (r, tag) = if packed { (&mut remote, " packed") } else { (&mut gemm_remote, " gemm") };
                    measure(r, Variant::MppiConverged, 1000, 20, decisions, multiply_adds, evaluated, penalty, tag)?;
                }
            }
            return Ok(());
        }
        let mut measure = |v, k, h, n, p| measure(&mut remote, v, k, h, n, multiply_adds, evaluated, p, "");
        if let Some(rounds) = ab_rounds {
            for _ in 0..rounds {
                measure(Variant::Mppi, 1000, 20, decisions, 0.0)?;
                measure(Variant::Mppi, 1000, 20, decisions, penalty)?;
            }
            return Ok(());
        }
        if let Some(rounds) = planner_rounds {
            for _ in 0..rounds {
                for variant in [Variant::Mppi, Variant::MppiConverged, Variant::Cem] {
                    measure(variant, 1000, 20, decisions, penalty)?;
                }
            }
            return Ok(());
        }
        measure(Variant::Mppi, 1000, 20, decisions, penalty)?;
        if only_default {
            return Ok(());
        }
        for k in [10, 100, 1000, 10_000] {
            let n = if k >= 10_000 { decisions.div_ceil(4) } else { decisions };
            measure(Variant::Mppi, k, 20, n, penalty)?;
        }
        for h in [5, 10, 20, 40] {
            measure(Variant::Mppi, 1000, h, decisions, penalty)?;
        }
        Ok(())
    })();
    for mut child in children {
        drop(child.stdin.take());
        let _ = child.wait();
    }
    let _ = mb2c_bus::cleanup_domain(&domain);
    let _ = mb2c_bus::cleanup_domain(&gemm_domain);
    let _ = std::fs::remove_dir_all(&dir);
    result
}
