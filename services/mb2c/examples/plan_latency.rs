//! Decision latency of a recorded run, from its `plan` topic, split by whether an in-situ
//! retraining was running at the time: the controlled comparison of the trainer's effect on the
//! decision, within one run (same machine, same load, same minutes).
//!
//! ```sh
//! cargo run --release -p mb2c --example plan_latency -- RECORDING.mcap
//! ```
//!
//! A retraining runs from the recorder's receipt of its snapshot's newest observation
//! (`model.stamp.step`) to its receipt of the verdict (`model`). Fallback plans (no decision) are
//! left out. Percentiles are nearest-rank.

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
    let path = std::env::args().nth(1).ok_or_else(|| anyhow::anyhow!("usage: plan_latency RECORDING.mcap"))?;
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
    let (mut during, mut outside) = (Vec::new(), Vec::new());
    let mut fallbacks = 0;
    for m in rec.messages::<Plan>()? {
        let (raw, plan) = m?;
        if plan.fallback.is_some() {
            fallbacks += 1;
            continue;
        }
        let busy = windows.iter().any(|&(start, end)| (start..=end).contains(&raw.log_time));
        if busy { during.push(plan.latency.total_ms) } else { outside.push(plan.latency.total_ms) }
    }
    let secs: Vec<String> = windows.iter().map(|(s, e)| format!("{:.1} s", (e - s) as f64 / 1e9)).collect();
    println!("{path}: {} retraining(s) ({}), {fallbacks} fallback plan(s)", windows.len(), secs.join(", "));
    let all: Vec<f64> = during.iter().chain(&outside).copied().collect();
    println!("{}", line("all decisions", all));
    println!("{}", line("during a retraining", during));
    println!("{}", line("no retraining running", outside));
    Ok(())
}
