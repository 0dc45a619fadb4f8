//! The 20-step held-out accuracy of one training configuration on a recording, over several
//! seeds: the measurement behind every model change of issue 12.
//!
//! `cargo run --release -p mb2c-trainer --example horizon -- --from REC.mcap [--rollout-steps N]
//! [--bootstrap] [--time-of-day] [--epochs N] [--seeds 0,1,2] [--validation-days 2]`
//!
//! As `mb2c train`: the newest `--validation-days` days are held out (never trained on), the rest
//! is trained on with the paper's settings plus the options given, and the held-out days are
//! rolled out open-loop (recorded actions and environment) with the paper's online weights.
//! `--time-of-day` appends sin/cos of the time of day to the environment columns (an experiment:
//! the environment vector of the bus has no clock).

use mb2c_model::{Dataset, TrainConfig, VariableNames, WeightingConfig, train};
use mb2c_trainer::dataset::{Transitions, from_recordings};
use mb2c_trainer::evaluate::{Combination, evaluate};
use mb2c_trainer::offline::hold_out_days;
use std::path::PathBuf;
use std::time::Instant;

type AnyResult<T> = Result<T, Box<dyn std::error::Error>>;

struct Args {
    from: Vec<PathBuf>,
    config: TrainConfig,
    seeds: Vec<u64>,
    validation_days: u32,
    time_of_day: bool,
    /// Lagged temperature changes as inputs (T_t − T_{t−1}, T_t − T_{t−4} per zone).
    lags: bool,
}

fn parse() -> AnyResult<Args> {
    let mut args = Args {
        from: Vec::new(),
        config: TrainConfig::default(),
        seeds: vec![0],
        validation_days: 2,
        time_of_day: false,
        lags: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--from" => args.from.push(value()?.into()),
            "--rollout-steps" => args.config.rollout_steps = value()?.parse()?,
            "--epochs" => args.config.epochs = value()?.parse()?,
            "--lr" => args.config.adam.learning_rate = value()?.parse()?,
            "--bootstrap" => args.config.bootstrap = true,
            "--time-of-day" => args.time_of_day = true,
            "--lags" => args.lags = true,
            "--validation-days" => args.validation_days = value()?.parse()?,
            "--seeds" => args.seeds = value()?.split(',').map(str::parse).collect::<Result<_, _>>()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    if args.from.is_empty() {
        return Err("--from REC.mcap is required".into());
    }
    Ok(args)
}

/// The transitions with sin and cos of the time of day (of each step's start) as two more
/// environment columns.
fn with_time_of_day(t: &Transitions) -> Transitions {
    let names = t.data.names();
    let mut environment = names.environment.clone();
    environment.extend(["time_of_day_sin".to_string(), "time_of_day_cos".to_string()]);
    let names = VariableNames { state: names.state.clone(), action: names.action.clone(), environment };
    let mut data = Dataset::new(names);
    let mut env = Vec::new();
    for r in 0..t.len() {
        let d = &t.data;
        let phase = (d.sim_time_s(r) % 86_400) as f32 / 86_400.0 * std::f32::consts::TAU;
        env.clear();
        env.extend_from_slice(d.environment(r));
        env.extend([phase.sin(), phase.cos()]);
        data.push(d.step(r), d.sim_time_s(r), d.state(r), d.action(r), &env, d.next_state(r)).expect("same widths");
    }
    Transitions { data, segments: t.segments.clone() }
}

const LAGS: [usize; 2] = [1, 4];
const ZONE_VARS: usize = 5;

/// T_t − T_{t−lag} per zone and lag from a history of states (newest last; missing = no change).
fn lag_features(history: &[&[f32]], out: &mut Vec<f32>) {
    let now = history[history.len() - 1];
    for &lag in &LAGS {
        let then = if history.len() > lag { history[history.len() - 1 - lag] } else { now };
        for z in 0..now.len() / ZONE_VARS {
            out.push(now[z * ZONE_VARS] - then[z * ZONE_VARS]);
        }
    }
}

fn with_lags(t: &Transitions) -> Transitions {
    let names = t.data.names();
    let zones = names.state_dim() / ZONE_VARS;
    let mut environment = names.environment.clone();
    for lag in LAGS {
        environment.extend((0..zones).map(|z| format!("zone{z}/dT_lag{lag}")));
    }
    let names = VariableNames { state: names.state.clone(), action: names.action.clone(), environment };
    let mut data = Dataset::new(names);
    let mut env = Vec::new();
    let d = &t.data;
    for seg in &t.segments {
        for r in seg.clone() {
            let first = r.saturating_sub(4).max(seg.start);
            let history: Vec<&[f32]> = (first..=r).map(|q| d.state(q)).collect();
            env.clear();
            env.extend_from_slice(d.environment(r));
            lag_features(&history, &mut env);
            data.push(d.step(r), d.sim_time_s(r), d.state(r), d.action(r), &env, d.next_state(r)).expect("same widths");
        }
    }
    Transitions { data, segments: t.segments.clone() }
}

/// 20-step open-loop rollouts with uniform weights, the lag features (if any) computed from the
/// true history before the start and the rollout's own predictions after it. Returns the RMSE of
/// temperature at step 20 and over steps 1–20.
fn lagged_rollouts(ensemble: &mut mb2c_model::Ensemble, base: &Transitions, lags: bool) -> AnyResult<(f64, f64)> {
    let m = ensemble.member_count();
    ensemble.set_member_weights(&vec![1.0; m])?;
    let d = &base.data;
    let s = d.names().state_dim();
    let zones = s / ZONE_VARS;
    let (mut final_sse, mut all_sse, mut n_final, mut n_all) = (0.0f64, 0.0f64, 0usize, 0usize);
    let mut env = Vec::new();
    let mut next = vec![0.0f32; s];
    for seg in &base.segments {
        for i in seg.clone() {
            if i + 20 > seg.end {
                continue;
            }
            let first = i.saturating_sub(4).max(seg.start);
            let mut history: Vec<Vec<f32>> = (first..=i).map(|q| d.state(q).to_vec()).collect();
            for h in 0..20 {
                env.clear();
                env.extend_from_slice(d.environment(i + h));
                if lags {
                    let refs: Vec<&[f32]> = history.iter().map(|v| v.as_slice()).collect();
                    lag_features(&refs, &mut env);
                }
                let state = history.last().expect("non-empty").clone();
                ensemble.predict_into(&state, d.action(i + h), &env, &mut next)?;
                let truth = d.next_state(i + h);
                for z in 0..zones {
                    let e = (next[z * ZONE_VARS] - truth[z * ZONE_VARS]) as f64;
                    all_sse += e * e;
                    n_all += 1;
                    if h == 19 {
                        final_sse += e * e;
                        n_final += 1;
                    }
                }
                history.push(next.clone());
            }
        }
    }
    Ok(((final_sse / n_final.max(1) as f64).sqrt(), (all_sse / n_all.max(1) as f64).sqrt()))
}

fn main() -> AnyResult<()> {
    let args = parse()?;
    let recorded = from_recordings(&args.from)?;
    let (mut training, mut held_out) = hold_out_days(&recorded, args.validation_days);
    if args.time_of_day {
        (training, held_out) = (with_time_of_day(&training), with_time_of_day(&held_out));
    }
    let plain_held_out = held_out.clone();
    if args.lags {
        (training, held_out) = (with_lags(&training), with_lags(&held_out));
    }
    let c = &args.config;
    println!(
        "rollout_steps {} bootstrap {} time_of_day {} epochs {}: {} training rows, {} held out",
        c.rollout_steps,
        c.bootstrap,
        args.time_of_day,
        c.epochs,
        training.len(),
        held_out.len()
    );
    println!(
        "| seed | train s | 1-step T °C | 1-step PMV | 1-step E kWh | 20-step T °C | 20-step PMV | 20-step E kWh | mean 1–20 T °C |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut finals = Vec::new();
    for &seed in &args.seeds {
        let config = TrainConfig { seed, ..args.config.clone() };
        let started = Instant::now();
        let mut ensemble = train(&training.data, &config, &|_| {})?;
        let seconds = started.elapsed().as_secs_f64();
        let (lag_final, lag_mean) = lagged_rollouts(&mut ensemble, &plain_held_out, args.lags)?;
        println!("  uniform rollouts with own history: 20-step T {lag_final:.3} °C, mean 1–20 {lag_mean:.3} °C");
        if args.lags {
            // The library's rollout would read the true lags from the data: not a valid measure.
            finals.push((lag_final, f64::NAN, f64::NAN));
            continue;
        }
        let e = evaluate(&mut ensemble, &held_out, 20, Combination::Weighted(WeightingConfig::default()))?;
        let (o, f, m) = (e.one_step, e.rollout_final, e.rollout_mean);
        println!(
            "| {seed} | {seconds:.1} | {:.3} | {:.3} | {:.4} | {:.3} | {:.3} | {:.4} | {:.3} |",
            o.temperature_c, o.pmv, o.energy_kwh, f.temperature_c, f.pmv, f.energy_kwh, m.temperature_c
        );
        finals.push((f.temperature_c, f.pmv, f.energy_kwh));
    }
    let n = finals.len() as f64;
    let mean = |g: &dyn Fn(&(f64, f64, f64)) -> f64| finals.iter().map(g).sum::<f64>() / n;
    println!(
        "mean over {} seeds: 20-step T {:.3} °C, PMV {:.3}, energy {:.4} kWh",
        finals.len(),
        mean(&|x| x.0),
        mean(&|x| x.1),
        mean(&|x| x.2)
    );
    Ok(())
}
