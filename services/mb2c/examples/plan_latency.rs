//! Decision latency of a recorded run, from its `plan` topic, split by whether an in-situ
//! retraining was running at the time: the controlled comparison of the trainer's effect on the
//! decision, within one run (same machine, same load, same minutes).
//!
//! ```sh
//! cargo run --release -p mb2c --example plan_latency -- RECORDING.mcap [--cpu CPU.txt]
//! ```
//!
//! A retraining runs from the recorder's receipt of its snapshot's newest observation
//! (`model.stamp.step`) to its receipt of the verdict (`model`). Fallback plans (no decision) are
//! left out. Percentiles are nearest-rank.
//!
//! Then where the slowest 5 % of decisions spend their time against the others (medians of the
//! plan's inference / selection / bus split), how many ensemble members had a weight (members at
//! weight 0 are not rolled out, so fewer members is less work), and how often a slow decision
//! follows another (bursts point at the machine, not at the decision). With `--cpu FILE` (what
//! `scripts/lib/cpu-sampler.sh` wrote during the run) also the machine's steal and idle time
//! within each group's decisions: steal is the hypervisor giving our vCPUs to another guest.

use mb2c_msgs::{ModelUpdate, Observation, Plan};
use mb2c_recording::Recording;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn line(name: &str, mut ms: Vec<f64>) -> String {
    ms.sort_by(f64::total_cmp);
    let (p50, p99) = (percentile(&ms, 50.0), percentile(&ms, 99.0));
    format!(
        "{name:<22} n {:>5}  p50 {p50:>7.1} ms  p90 {:>7.1} ms  p99 {p99:>7.1} ms  max {:>7.1} ms  p99/p50 {:.2}",
        ms.len(),
        percentile(&ms, 90.0),
        ms.last().copied().unwrap_or(f64::NAN),
        p99 / p50
    )
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let usage = || anyhow::anyhow!("usage: plan_latency RECORDING.mcap [--cpu CPU.txt]");
    let path = args.get(1).ok_or_else(usage)?.clone();
    let cpu = match args.iter().position(|a| a == "--cpu") {
        Some(i) => Some(CpuSamples::read(args.get(i + 1).ok_or_else(usage)?)?),
        None => None,
    };
    let rec = Recording::open(std::path::Path::new(&path))?;
    let obs_time: std::collections::HashMap<u64, u64> = rec
        .messages::<Observation>()?
        .map(|m| m.map(|(raw, o)| (o.stamp.step, raw.log_time)))
        .collect::<Result<_, _>>()?;
    let mut windows = Vec::new();
    for m in rec.messages::<ModelUpdate>()? {
        let (raw, update) = m?;
        if let Some(&start) = obs_time.get(&update.stamp.step) {
            windows.push((start, raw.log_time));
        }
    }
    let weighted: std::collections::HashMap<u64, usize> = rec
        .messages::<mb2c_msgs::EnsembleWeights>()?
        .map(|m| m.map(|(_, w)| (w.stamp.step, w.weights.iter().filter(|&&x| x > 0.0).count())))
        .collect::<Result<_, _>>()?;
    let (mut during, mut outside) = (Vec::new(), Vec::new());
    let mut decisions = Vec::new();
    let mut fallbacks = 0;
    for m in rec.messages::<Plan>()? {
        let (raw, plan) = m?;
        if plan.fallback.is_some() {
            fallbacks += 1;
            continue;
        }
        let busy = windows.iter().any(|&(start, end)| (start..=end).contains(&raw.log_time));
        let end_us = raw.publish_time / 1000;
        let start_us = end_us.saturating_sub((plan.latency.total_ms * 1000.0) as u64);
        let machine = cpu.as_ref().and_then(|c| c.shares(start_us, end_us));
        decisions.push(Decision { latency: plan.latency, weighted: weighted.get(&plan.stamp.step).copied(), machine });
        if busy { during.push(plan.latency.total_ms) } else { outside.push(plan.latency.total_ms) }
    }
    let secs: Vec<String> = windows.iter().map(|(s, e)| format!("{:.1} s", (e - s) as f64 / 1e9)).collect();
    println!("{path}: {} retraining(s) ({}), {fallbacks} fallback plan(s)", windows.len(), secs.join(", "));
    let all: Vec<f64> = during.iter().chain(&outside).copied().collect();
    println!("{}", line("all decisions", all));
    println!("{}", line("during a retraining", during));
    println!("{}", line("no retraining running", outside));
    print_slowest(&decisions);
    Ok(())
}

struct Decision {
    latency: mb2c_msgs::Latency,
    /// Members with a weight above 0 at the decision's step.
    weighted: Option<usize>,
    /// The machine's (steal, idle) shares of its CPU time during the decision.
    machine: Option<(f64, f64)>,
}

/// `scripts/lib/cpu-sampler.sh`'s lines: µs since the epoch, then the `cpu` line's counters.
struct CpuSamples(Vec<(u64, [u64; 8])>);

impl CpuSamples {
    fn read(path: &str) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{path}: {e}"))?;
        let mut samples = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let fields: Vec<u64> =
                line.split_whitespace().map(str::parse).collect::<Result<_, _>>().map_err(|e| {
                    anyhow::anyhow!("{path}, line {}: not 9 whole numbers (time, 8 counters): {e}", i + 1)
                })?;
            // The sampler killed mid-line leaves a short last line: skip it.
            if let Some((&t, counters)) = fields.split_first()
                && let Ok(counters) = <[u64; 8]>::try_from(counters)
            {
                samples.push((t, counters));
            }
        }
        Ok(Self(samples))
    }

    /// (steal, idle + iowait) as shares of all CPU time between the last sample at or before
    /// `start_us` and the first at or after `end_us`; `None` outside the samples.
    fn shares(&self, start_us: u64, end_us: u64) -> Option<(f64, f64)> {
        let first = self.0.partition_point(|(t, _)| *t <= start_us).checked_sub(1)?;
        let last = self.0.partition_point(|(t, _)| *t < end_us);
        let (a, b) = (&self.0[first].1, &self.0.get(last)?.1);
        let delta = |i: usize| b[i].saturating_sub(a[i]) as f64;
        let total: f64 = (0..8).map(delta).sum();
        (total > 0.0).then(|| (delta(7) / total, (delta(3) + delta(4)) / total))
    }
}

/// The slowest 5 % against the rest; `decisions` in step order.
fn print_slowest(decisions: &[Decision]) {
    let mut totals: Vec<f64> = decisions.iter().map(|d| d.latency.total_ms).collect();
    totals.sort_by(f64::total_cmp);
    let threshold = percentile(&totals, 95.0);
    let slow = |l: &mb2c_msgs::Latency| l.total_ms > threshold;
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        percentile(&v, 50.0)
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    for (name, want_slow) in [("slowest 5 %", true), ("the other 95 %", false)] {
        let group: Vec<&Decision> = decisions.iter().filter(|d| slow(&d.latency) == want_slow).collect();
        let members: Vec<f64> = group.iter().filter_map(|d| d.weighted.map(|m| m as f64)).collect();
        let machine: Vec<(f64, f64)> = group.iter().filter_map(|d| d.machine).collect();
        let cpu = if machine.is_empty() {
            String::new()
        } else {
            let steal: Vec<f64> = machine.iter().map(|m| m.0).collect();
            let stolen = steal.iter().filter(|&&s| s > 0.0).count();
            format!(
                "  steal {:.1} % of CPU time (in {:.0} % of them)  idle {:.1} %",
                100.0 * mean(&steal),
                100.0 * stolen as f64 / steal.len() as f64,
                100.0 * mean(&machine.iter().map(|m| m.1).collect::<Vec<_>>())
            )
        };
        println!(
            "{name:<22} n {:>5}  median inference {:>6.1} ms  selection {:>5.1} ms  bus {:>5.2} ms  members with a weight: mean {:.2}{cpu}",
            group.len(),
            median(group.iter().map(|d| d.latency.inference_ms).collect()),
            median(group.iter().map(|d| d.latency.selection_ms).collect()),
            median(group.iter().map(|d| d.latency.bus_ms).collect()),
            mean(&members),
        );
    }
    let slow_steps: Vec<usize> = (0..decisions.len()).filter(|&i| slow(&decisions[i].latency)).collect();
    let after_slow = slow_steps.iter().filter(|&&i| i > 0 && slow(&decisions[i - 1].latency)).count();
    println!(
        "slow decisions (> p95 {threshold:.1} ms) that follow a slow one: {after_slow} of {} ({:.0} %; {:.0} % if they were independent)",
        slow_steps.len(),
        100.0 * after_slow as f64 / slow_steps.len().max(1) as f64,
        100.0 * slow_steps.len() as f64 / decisions.len().max(1) as f64,
    );
}
