//! `mb2c-fuzz`: runs the fuzz campaign of every target (or some) and reports throughput.
//! Exit status 0 = no panic and no hang; 1 = some; an abort kills the process (its input is in
//! `<crashes>/<target>/current.bin`, which `scripts/fuzz.sh` and the CI test report).

use clap::Parser;
use mb2c_fuzz::{BoundedAllocator, Campaign, run_target, targets};
use std::path::PathBuf;
use std::time::Duration;

#[global_allocator]
static GLOBAL: BoundedAllocator = BoundedAllocator;

#[derive(Parser)]
#[command(about = "Fuzz every parser of outside input with mutations of valid seeds")]
struct Args {
    /// Targets to run (default: all): scenario, epw, epjson, recording, model-file, model-payload, bus-message.
    #[arg(long, value_delimiter = ',')]
    targets: Vec<String>,
    /// Inputs per target.
    #[arg(long, default_value_t = 10_000)]
    inputs: u64,
    /// Wall-clock budget per target (seconds); stops a target early.
    #[arg(long)]
    seconds: Option<f64>,
    /// Mutation seed (the same seed gives the same inputs).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Per-input time limit (seconds): longer is a hang.
    #[arg(long, default_value_t = 10.0)]
    time_limit_s: f64,
    /// Where failing inputs are saved.
    #[arg(long, default_value = "target/fuzz-crashes")]
    crashes: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let all = targets::all();
    for name in &args.targets {
        anyhow::ensure!(all.iter().any(|t| t.name == name), "unknown target {name:?}");
    }
    let campaign = Campaign {
        inputs: args.inputs,
        max_seconds: args.seconds,
        seed: args.seed,
        time_limit: Duration::from_secs_f64(args.time_limit_s),
        crashes: args.crashes,
    };
    let mut failed = false;
    for target in all.iter().filter(|t| args.targets.is_empty() || args.targets.iter().any(|n| n == t.name)) {
        let report = run_target(target, &campaign)?;
        println!("{report}");
        failed |= report.panics > 0 || report.hangs > 0;
        if report.hangs > 0 {
            // The stuck worker cannot be stopped: end here with what was found.
            break;
        }
    }
    targets::remove_scratch();
    std::process::exit(i32::from(failed));
}
