//! Single-thread on-CPU time of one MPPI selection (no model time), for a shared machine where
//! wall-clock figures swing with the load: each plan runs on the only worker of a one-thread rayon
//! pool, and the planner's clock is that thread's CPU clock (`CLOCK_THREAD_CPUTIME_ID`), so the
//! selection time it reports is time on a CPU, not time waiting for one.
//!
//! Prints, for each K × H, the median and the min–max over 15 plans (after 3 warm-up plans).
//! On two idle cores the wall-clock time is roughly half of this (samples are split evenly).
//!
//! `cargo bench -p mb2c-planner --bench planner_cpu`

mod common;

use common::Cheap;
use mb2c_control::Reward;
use mb2c_msgs::{Layout, SetpointBounds};
use mb2c_planner::{DynamicsRollout, Mppi, PlanInput, Planner, RewardCost, RolloutDims};

const ZONES: usize = 5;
const PLANS: usize = 15;

/// On-CPU nanoseconds of the calling thread.
fn thread_cpu_ns() -> Option<u64> {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    (rc == 0).then(|| t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64)
}

fn main() {
    if thread_cpu_ns().is_none() {
        eprintln!("no per-thread CPU clock here (clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed)");
        return;
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool");
    let dims = RolloutDims::for_layout(Layout::new(ZONES));
    println!("MPPI selection, one thread, on-CPU time per plan (A = 10, S = 25, reward cost, 1 iteration)");
    println!("{:>6} {:>4} {:>10} {:>22}", "K", "H", "median ms", "min–max ms");
    for samples in [10, 100, 1000, 10_000] {
        for horizon in [5, 10, 20, 40] {
            let cost = RewardCost::new(&Reward::PAPER).expect("valid");
            let config = common::mppi_config(samples, horizon);
            let mut planner = Mppi::new(config, ZONES, cost).expect("valid");
            let mut model = DynamicsRollout::new(Cheap(dims));
            let state: Vec<f32> = (0..dims.state).map(|i| i as f32 * 0.1).collect();
            let env = vec![0.0f32; horizon * dims.environment];
            let occupied: Vec<bool> = (0..horizon * ZONES).map(|i| i % 3 != 0).collect();
            let mut times: Vec<f64> = pool.install(|| {
                // The clock the planner splits model and selection time with: this thread's CPU time.
                let clock = || thread_cpu_ns().unwrap_or(0);
                (0..PLANS + 3)
                    .map(|step| {
                        let input = PlanInput {
                            step: step as u64,
                            state: &state,
                            forecast_env: &env,
                            occupied: &occupied,
                            bounds: SetpointBounds::default(),
                            zones: ZONES,
                            clock: Some(&clock),
                        };
                        let out = planner.plan(&input, &mut model).expect("valid problem");
                        out.timing.selection_ns.expect("a clock was given") as f64 / 1e6
                    })
                    .skip(3)
                    .collect()
            });
            times.sort_by(f64::total_cmp);
            println!(
                "{samples:>6} {horizon:>4} {:>10.3} {:>10.3} – {:<10.3}",
                times[PLANS / 2],
                times[0],
                times[PLANS - 1]
            );
        }
    }
}
