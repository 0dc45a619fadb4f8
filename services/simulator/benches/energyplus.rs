//! EnergyPlus backend speed: steps per second under the rule-based policy, against the EnergyPlus
//! command line running the same per-run building over the same period (target: ≤ 10 % overhead).
//!
//! `cargo bench -p mb2c-simulator --bench energyplus -- [rounds] [month] [chicago|fresno] [spins]`
//! (defaults: 5 rounds, January, Chicago), optionally followed by a comma-separated list of
//! `spin_iterations` to compare (default: the default value, then 0 = park at once). Each round
//! runs the backend once per hand-off variant, then the command line. Wall and CPU time are reported (CPU from /proc: this process's for the backend,
//! its waited-for children's for the command line), as median [min–max] over the rounds. On a
//! shared machine wall time follows the load; CPU time is the steadier comparison.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{Forecast, Setpoints};
use mb2c_simulator::energyplus::{
    DEFAULT_SPIN_ITERATIONS, EnergyPlusBackend, EnergyPlusConfig, RUN_INPUT_FILE, locate_engine,
};
use mb2c_simulator::{Backend, Period};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

/// (own, children's) user + system CPU seconds so far.
fn cpu_seconds() -> (f64, f64) {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("/proc/self/stat");
    // Fields after the parenthesised command name; utime is field 14 of the whole line.
    let rest = &stat[stat.rfind(')').expect("stat format") + 2..];
    let f: Vec<f64> = rest.split_whitespace().map(|x| x.parse().unwrap_or(0.0)).collect();
    // The kernel's USER_HZ is 100 on Linux.
    let tick = 0.01;
    ((f[11] + f[12]) * tick, (f[13] + f[14]) * tick)
}

/// Resident set size of this process (MB).
fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(f64::NAN);
    kb / 1024.0
}

struct Sample {
    wall_s: f64,
    cpu_s: f64,
    /// Backend only: the stepping phase (after the initial observation).
    stepping_s: f64,
}

fn backend_run(weather: &Path, period: Period, out: &Path, spin: u32) -> (Sample, u64) {
    let mut config = EnergyPlusConfig::new(repo("data/energyplus/5ZoneAutoDXVAV_25.2.epJSON"), weather, period, out);
    config.spin_iterations = spin;
    let policy = RuleBased::default();
    let (cpu0, _) = cpu_seconds();
    let t0 = Instant::now();
    let mut backend = EnergyPlusBackend::new(config).expect("EnergyPlus backend");
    let t1 = Instant::now();
    let mut forecast = Forecast { stamp: Default::default(), steps: Vec::new() };
    let mut setpoints = Setpoints::default();
    while !backend.is_done() {
        backend.forecast_into(1, &mut forecast);
        policy.decide_from_forecast(&forecast, &mut setpoints).expect("forecast");
        backend.step(&setpoints, false).expect("step");
    }
    let stepping_s = t1.elapsed().as_secs_f64();
    let steps = backend.steps_taken();
    backend.finish().expect("finish");
    let wall_s = t0.elapsed().as_secs_f64();
    let (cpu1, _) = cpu_seconds();
    (Sample { wall_s, cpu_s: cpu1 - cpu0, stepping_s }, steps)
}

fn cli_run(engine: &Path, weather: &Path, input: &Path, out: &Path) -> Sample {
    let (_, child0) = cpu_seconds();
    let t0 = Instant::now();
    let status = Command::new(engine.join("energyplus"))
        .arg("-d")
        .arg(out)
        .arg("-w")
        .arg(weather)
        .arg(input)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("run energyplus");
    let wall_s = t0.elapsed().as_secs_f64();
    assert!(status.success(), "energyplus failed: {status}");
    let (_, child1) = cpu_seconds();
    Sample { wall_s, cpu_s: child1 - child0, stepping_s: f64::NAN }
}

fn stats(v: impl Iterator<Item = f64>) -> (f64, f64, f64) {
    let mut v: Vec<f64> = v.collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 };
    (median, v[0], v[n - 1])
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let rounds: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(5);
    let month: u32 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let weather = repo(match args.get(2).map(String::as_str) {
        Some("fresno") => "data/weather/USA_CA_Fresno.Air.Terminal.723890_TMY3.epw",
        _ => "data/weather/USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw",
    });
    // Hand-off variants: spin iterations before parking (the default first).
    let spins: Vec<u32> = match args.get(3) {
        Some(list) => list.split(',').map(|s| s.parse().expect("spin iterations")).collect(),
        None => vec![DEFAULT_SPIN_ITERATIONS, 0],
    };
    let period = Period::month(1991, month);
    let engine = match locate_engine(None) {
        Ok(e) => e.dir,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let scratch = std::env::temp_dir().join(format!("mb2c-energyplus-bench-{}", std::process::id()));
    let mut backend: Vec<Vec<Sample>> = spins.iter().map(|_| Vec::new()).collect();
    let mut cli = Vec::new();
    let mut steps = 0;
    for round in 0..rounds {
        let dir = scratch.join(format!("round-{round}"));
        let mut line = format!("round {round}:");
        for (v, &spin) in spins.iter().enumerate() {
            let (s, n) = backend_run(&weather, period, &dir.join(format!("spin-{spin}")), spin);
            steps = n;
            line += &format!(" backend (spin {spin}) {:.3} s,", s.wall_s);
            backend[v].push(s);
        }
        // The same per-run building the backend wrote, so that both run the same input.
        let input = dir.join(format!("spin-{}", spins[0])).join(RUN_INPUT_FILE);
        let c = cli_run(&engine, &weather, &input, &dir.join("cli"));
        eprintln!("{line} command line {:.3} s; RSS {:.0} MB", c.wall_s, rss_mb());
        cli.push(c);
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    println!("resident memory after {} backend runs: {:.0} MB", rounds * spins.len(), rss_mb());
    // What a spin iteration costs here (one pause instruction and a load).
    let t = Instant::now();
    for _ in 0..1_000_000 {
        std::hint::spin_loop();
    }
    let spin_ns = t.elapsed().as_secs_f64() * 1e3;
    println!(
        "one spin iteration: {spin_ns:.1} ns (default {DEFAULT_SPIN_ITERATIONS} ≈ {:.0} µs)",
        spin_ns * f64::from(DEFAULT_SPIN_ITERATIONS) / 1e3
    );
    println!("EnergyPlus, {steps} steps (1991-{month:02}, {}), {rounds} rounds: median [min–max]", weather.display());
    let line = |name: &str, v: &[Sample]| {
        let (w, w0, w1) = stats(v.iter().map(|s| s.wall_s));
        let (c, c0, c1) = stats(v.iter().map(|s| s.cpu_s));
        println!(
            "  {name:<24} wall {w:.3} s [{w0:.3}–{w1:.3}] = {:.0} steps/s; CPU {c:.2} s [{c0:.2}–{c1:.2}]",
            steps as f64 / w
        );
        (w, c)
    };
    let (cli_wall, cli_cpu) = line("command line", &cli);
    for (v, &spin) in spins.iter().enumerate() {
        let (wall, cpu) = line(&format!("backend (spin {spin})"), &backend[v]);
        let (stepping, s0, s1) = stats(backend[v].iter().map(|s| s.stepping_s));
        println!(
            "  {:<24} stepping {stepping:.3} s [{s0:.3}–{s1:.3}] = {:.0} steps/s ({:.0} µs per step); \
             overhead vs command line: wall {:+.1} %, CPU {:+.1} %",
            "",
            steps as f64 / stepping,
            1e6 * stepping / steps as f64,
            100.0 * (wall / cli_wall - 1.0),
            100.0 * (cpu / cli_cpu - 1.0)
        );
    }
}
