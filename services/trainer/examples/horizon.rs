//! The 20-step held-out accuracy of one training configuration on a recording, over several
//! seeds: the measurement behind every model change of issue 12.
//!
//! `cargo run --release -p mb2c-trainer --example horizon -- --from REC.mcap [--rollout-steps N]
//! [--bootstrap] [--epochs N] [--layers 200,200] [--seeds 0,1,2] [--validation-days 2]
//! [--hidden radiant|full --weather NAME]`
//!
//! As `mb2c train`: the newest `--validation-days` days are held out (never trained on), the rest
//! is trained on with the paper's settings plus the options given, and the held-out days are
//! rolled out open-loop (recorded actions and environment) with the paper's online weights.
//!
//! `--hidden radiant|full` (with `--weather NAME`, the collection's site) re-simulates the
//! recording with the embedded building (checked to reproduce every recorded zone temperature)
//! and appends temperatures the observation does not carry to the state, predicted and fed back
//! like the rest: `radiant`, each zone's mean radiant temperature (what a globe thermometer per
//! zone would read); `full`, also each zone's heat-capacity-weighted construction temperature
//! and the return plenum's air. An oracle, not a deployable model: it measures how much of the
//! 20-step error is the state the building's sensors do not show. `--hidden-as-input` gives them
//! as environment columns instead, true at every step of a rollout: a perfect observer of them.

use mb2c_building::EmbeddedSimulator;
use mb2c_building::building::ZoneKind;
use mb2c_model::{Dataset, TrainConfig, VariableNames, WeightingConfig, train};
use mb2c_msgs::Observation;
use mb2c_trainer::dataset::{Transitions, from_recordings, read_observations};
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
    /// Lagged temperature changes as inputs (T_t − T_{t−1}, T_t − T_{t−4} per zone).
    lags: bool,
    hidden: Hidden,
    /// The collection's weather (built-in name or EPW path), for `--hidden`.
    weather: String,
    /// The collection's scenario seed, for `--hidden`.
    scenario_seed: u64,
    /// `--hidden-as-input`: the hidden temperatures as environment columns, true at every step.
    hidden_as_input: bool,
}

/// Which of the simulator's hidden temperatures join the state (`--hidden`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hidden {
    None,
    Radiant,
    Full,
}

fn parse() -> AnyResult<Args> {
    let mut args = Args {
        from: Vec::new(),
        config: TrainConfig::default(),
        seeds: vec![0],
        validation_days: 2,
        lags: false,
        hidden: Hidden::None,
        weather: "chicago".into(),
        scenario_seed: 1,
        hidden_as_input: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--from" => args.from.push(value()?.into()),
            "--rollout-steps" => args.config.rollout_steps = value()?.parse()?,
            "--epochs" => args.config.epochs = value()?.parse()?,
            "--layers" => args.config.hidden = value()?.split(',').map(str::parse).collect::<Result<_, _>>()?,
            "--lr" => args.config.adam.learning_rate = value()?.parse()?,
            "--bootstrap" => args.config.bootstrap = true,
            "--lags" => args.lags = true,
            "--hidden" => {
                args.hidden = match value()?.as_str() {
                    "radiant" => Hidden::Radiant,
                    "full" => Hidden::Full,
                    other => return Err(format!("--hidden {other}: expected radiant or full").into()),
                }
            }
            "--weather" => args.weather = value()?,
            "--scenario-seed" => args.scenario_seed = value()?.parse()?,
            "--hidden-as-input" => args.hidden_as_input = true,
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

/// The hidden temperatures of the simulator after its last step, in the order of [`hidden_names`].
fn hidden_features(sim: &EmbeddedSimulator, which: Hidden, out: &mut Vec<f32>) {
    out.extend(sim.comfort().iter().map(|c| c.mean_radiant_c as f32));
    if which != Hidden::Full {
        return;
    }
    let (net, th) = (sim.network(), sim.thermal_state());
    for &z in &sim.building().conditioned {
        let (mut heat, mut capacity) = (0.0, 0.0);
        for chain in net.chains.iter().filter(|c| net.faces[c.inner_face].zone == z) {
            for n in chain.first..chain.first + chain.len {
                heat += net.node_capacity[n] * th.node[n];
                capacity += net.node_capacity[n];
            }
        }
        out.push(if capacity > 0.0 { (heat / capacity) as f32 } else { f32::NAN });
    }
    out.extend(
        net.zones.iter().zip(&th.air).filter(|(zone, _)| zone.kind == ZoneKind::ReturnPlenum).map(|(_, &t)| t as f32),
    );
}

fn hidden_names(sim: &EmbeddedSimulator, which: Hidden) -> Vec<String> {
    let b = sim.building();
    let zones: Vec<String> = b.conditioned_names();
    let mut names: Vec<String> = zones.iter().map(|z| format!("{z}/mean_radiant_c")).collect();
    if which == Hidden::Full {
        names.extend(zones.iter().map(|z| format!("{z}/construction_c")));
        names.extend(
            sim.network()
                .zones
                .iter()
                .filter(|z| z.kind == ZoneKind::ReturnPlenum)
                .map(|z| format!("{}/air_c", z.name)),
        );
    }
    names
}

/// Re-simulates the recorded run (its start, length and applied setpoints; the weather and seed
/// given) and returns the hidden temperatures of every recorded step, after checking that the
/// simulation reproduces every recorded zone temperature exactly.
fn resimulate(
    observations: &[Observation],
    args: &Args,
    info: &mb2c_msgs::BuildingInfo,
) -> AnyResult<(Vec<String>, Vec<Vec<f32>>)> {
    let mut scenario = mb2c_scenario::Scenario { seed: args.scenario_seed, ..Default::default() };
    scenario.simulator.weather = args.weather.clone();
    scenario.simulator.year = info.start_year;
    scenario.simulator.start = format!("{:02}-{:02}", info.start_month, info.start_day);
    scenario.simulator.days = u32::try_from(info.episode_steps / info.steps_per_day())?;
    let mut sim = mb2c_building::from_scenario(&scenario, "hidden-state")?;
    let names = hidden_names(&sim, args.hidden);
    let mut per_step = Vec::with_capacity(observations.len());
    for (k, recorded) in observations.iter().enumerate() {
        if recorded.stamp.step != k as u64 {
            return Err(format!(
                "observation {k} has step {}: the recording is not one whole run",
                recorded.stamp.step
            )
            .into());
        }
        if k > 0 {
            sim.step(&recorded.applied, recorded.fallback)?;
        }
        let simulated = sim.observation();
        for (z, (a, b)) in simulated.zones.iter().zip(&recorded.zones).enumerate() {
            if a.air_temperature_c != b.air_temperature_c {
                return Err(format!(
                    "step {k}, zone {z}: simulated {} °C, recorded {} °C — not the run's weather or seed (--weather, --scenario-seed)",
                    a.air_temperature_c, b.air_temperature_c
                )
                .into());
            }
        }
        let mut features = Vec::with_capacity(names.len());
        hidden_features(&sim, args.hidden, &mut features);
        // The names and the values are written by two functions: they must agree column for column.
        if features.len() != names.len() {
            return Err(format!("{} hidden values for {} names", features.len(), names.len()).into());
        }
        per_step.push(features);
    }
    Ok((names, per_step))
}

/// The transitions with the hidden temperatures of each row's step appended: to the state (and
/// the next step's to the next state), so that rollouts predict them, or, `as_environment`, to the
/// environment, so that rollouts read the true values at every step (a perfect observer).
fn with_hidden(t: &Transitions, names: &[String], per_step: &[Vec<f32>], as_environment: bool) -> Transitions {
    let old = t.data.names();
    let (mut state_names, mut environment_names) = (old.state.clone(), old.environment.clone());
    if as_environment { &mut environment_names } else { &mut state_names }.extend(names.iter().cloned());
    let names = VariableNames { state: state_names, action: old.action.clone(), environment: environment_names };
    let mut data = Dataset::new(names);
    let (mut state, mut next, mut env) = (Vec::new(), Vec::new(), Vec::new());
    let d = &t.data;
    for r in 0..t.len() {
        let k = d.step(r) as usize;
        state.clear();
        next.clear();
        env.clear();
        state.extend_from_slice(d.state(r));
        next.extend_from_slice(d.next_state(r));
        env.extend_from_slice(d.environment(r));
        if as_environment {
            env.extend_from_slice(&per_step[k]);
        } else {
            state.extend_from_slice(&per_step[k]);
            next.extend_from_slice(&per_step[k + 1]);
        }
        data.push(d.step(r), d.sim_time_s(r), &state, d.action(r), &env, &next).expect("same widths");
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
fn lagged_rollouts(
    ensemble: &mut mb2c_model::Ensemble,
    base: &Transitions,
    zones: usize,
    lags: bool,
) -> AnyResult<(f64, f64)> {
    let m = ensemble.member_count();
    ensemble.set_member_weights(&vec![1.0; m])?;
    let d = &base.data;
    let s = d.names().state_dim();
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
    let zones = recorded.building.zones.len();
    let (mut training, mut held_out) = hold_out_days(&recorded, args.validation_days);
    if args.hidden != Hidden::None {
        if args.lags || args.from.len() != 1 {
            return Err("--hidden takes one recording and not --lags".into());
        }
        let (_, observations, _) = read_observations(&args.from)?;
        let (names, per_step) = resimulate(&observations, &args, &recorded.building)?;
        for t in [&training, &held_out] {
            let d = &t.data;
            if let Some(r) = (0..t.len())
                .find(|&r| d.state(r)[0] != observations[d.step(r) as usize].zones[0].air_temperature_c as f32)
            {
                return Err(format!("row {r}: its state is not the observation of its step {}", d.step(r)).into());
            }
        }
        println!("hidden state columns ({}): {}", names.len(), names.join(", "));
        let observed = args.hidden_as_input;
        (training, held_out) =
            (with_hidden(&training, &names, &per_step, observed), with_hidden(&held_out, &names, &per_step, observed));
    }
    let plain_held_out = held_out.clone();
    if args.lags {
        (training, held_out) = (with_lags(&training), with_lags(&held_out));
    }
    let c = &args.config;
    println!(
        "rollout_steps {} bootstrap {} epochs {}: {} training rows, {} held out",
        c.rollout_steps,
        c.bootstrap,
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
        let (lag_final, lag_mean) = lagged_rollouts(&mut ensemble, &plain_held_out, zones, args.lags)?;
        println!(
            "  seed {seed}, {seconds:.1} s: uniform rollouts with own history: 20-step T {lag_final:.3} °C, mean 1–20 {lag_mean:.3} °C"
        );
        if args.lags || args.hidden != Hidden::None {
            // The library's rollout would read the true lags from the data, and its error groups
            // take every state column for a zone's: not a valid measure for either.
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
