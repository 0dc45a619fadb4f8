//! Accuracy of the weighted ensemble, the uniform ensemble and the single network (M = 1),
//! trained on one month (January 1991) and on three months (November 1990 – January 1991) of
//! embedded-simulator data (Chicago, rule-based control), evaluated on other days (1–14 February
//! 1991); and whether exploration data helps (January rule-based vs January exploration,
//! evaluated on February rule-based and February exploration days).
//!
//! `cargo run --release -p mb2c-trainer --example accuracy [-- --timing]`
//!
//! `--timing` also times the paper's training (M = 5, 2 × 200, 40 epochs) on two months and on a
//! year of simulated data.

use mb2c_building::Period;
use mb2c_building::{EmbeddedConfig, EmbeddedSimulator};
use mb2c_control::{Exploration, ExplorationConfig, RuleBased};
use mb2c_model::{EnsembleMode, TrainConfig, WeightingConfig, train};
use mb2c_msgs::{BuildingInfo, Forecast, Observation, Setpoints, Stamp};
use mb2c_trainer::dataset::{Transitions, assemble};
use mb2c_trainer::evaluate::{Combination, Evaluation, evaluate};
use mb2c_weather::Epw;
use std::time::Instant;

type AnyResult<T> = Result<T, Box<dyn std::error::Error>>;

#[derive(Clone, Copy)]
enum Policy {
    Rule,
    Explore(u64),
}

fn simulate(
    weather: &Epw,
    period: Period,
    policy: Policy,
    run_id: &str,
) -> AnyResult<(BuildingInfo, Vec<Observation>)> {
    let mut config = EmbeddedConfig::new(weather.clone(), period);
    config.run_id = run_id.into();
    let mut sim = EmbeddedSimulator::new(config)?;
    let info = sim.info().clone();
    let zones = info.zones.len();
    let rule = RuleBased::default();
    let explore = match policy {
        Policy::Explore(seed) => {
            Some(Exploration::new(ExplorationConfig { seed, ..ExplorationConfig::default() }, rule, info.bounds)?)
        }
        Policy::Rule => None,
    };
    let mut forecast = Forecast { stamp: Stamp::default(), steps: Vec::new() };
    let mut setpoints = Setpoints::uniform(zones, 21.1, 23.3);
    let mut observations = vec![sim.observation().clone()];
    while !sim.is_done() {
        sim.forecast_into(1, &mut forecast);
        match &explore {
            Some(e) => e.decide(sim.steps_taken(), &forecast.steps[0].occupied, &mut setpoints),
            None => rule.decide_from_forecast(&forecast, &mut setpoints)?,
        }
        observations.push(sim.step(&setpoints, false)?.clone());
    }
    Ok((info, observations))
}

fn transitions(weather: &Epw, period: Period, policy: Policy, run_id: &str) -> AnyResult<(BuildingInfo, Transitions)> {
    let started = Instant::now();
    let (info, obs) = simulate(weather, period, policy, run_id)?;
    let (t, skipped) = assemble(&info, &obs);
    assert!(skipped.is_empty(), "a simulated run has no gaps: {skipped}");
    eprintln!("simulated {run_id}: {} transitions in {:.1} s", t.len(), started.elapsed().as_secs_f64());
    Ok((info, t))
}

fn period(year: i32, month: u32, day: u32, days: u32) -> Period {
    Period { start_year: year, start_month: month, start_day: day, days }
}

struct Row {
    training: &'static str,
    model: &'static str,
    evaluation: Evaluation,
}

fn table(title: &str, rows: &[Row]) {
    println!("\n### {title}\n");
    println!(
        "| trained on | model | 1-step T °C | 1-step PMV | 1-step energy kWh | 20-step T °C | 20-step PMV | 20-step energy kWh |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let (o, f) = (r.evaluation.one_step, r.evaluation.rollout_final);
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            r.training, r.model, o.temperature_c, o.pmv, o.energy_kwh, f.temperature_c, f.pmv, f.energy_kwh
        );
    }
}

/// Prints a row as soon as it is measured (the run is long on a busy machine).
fn early(row: &Row) {
    let (o, f) = (row.evaluation.one_step, row.evaluation.rollout_final);
    eprintln!(
        "  {} / {}: 1-step T {:.3} PMV {:.3} E {:.3}; 20-step T {:.3} PMV {:.3} E {:.3}",
        row.training, row.model, o.temperature_c, o.pmv, o.energy_kwh, f.temperature_c, f.pmv, f.energy_kwh
    );
}

fn timed_train(data: &Transitions, config: &TrainConfig, what: &str) -> AnyResult<mb2c_model::Ensemble> {
    let started = Instant::now();
    let e = train(&data.data, config, &|_| {})?;
    eprintln!("trained {what} on {} rows in {:.2} s", data.len(), started.elapsed().as_secs_f64());
    Ok(e)
}

fn main() -> AnyResult<()> {
    let timing = std::env::args().any(|a| a == "--timing");
    let weather = Epw::builtin("chicago")?;
    let weighting = WeightingConfig::default();
    let horizon = 20;

    if timing {
        for (label, p) in [("two months", period(1991, 1, 1, 59)), ("a year", period(1991, 1, 1, 365))] {
            let (_, data) = transitions(&weather, p, Policy::Rule, "timing")?;
            let started = Instant::now();
            train(&data.data, &TrainConfig::default(), &|_| {})?;
            println!(
                "training time, {label} ({} rows), M = 5, 2 × 200, 40 epochs: {:.2} s on {} threads",
                data.len(),
                started.elapsed().as_secs_f64(),
                threads()
            );
        }
        return Ok(());
    }

    let (_, jan) = transitions(&weather, period(1991, 1, 1, 31), Policy::Rule, "jan-rule")?;
    let (_, nov_jan) = transitions(&weather, period(1990, 11, 1, 92), Policy::Rule, "novjan-rule")?;
    let (_, jan_explore) = transitions(&weather, period(1991, 1, 1, 31), Policy::Explore(11), "jan-explore")?;
    let (_, feb_rule) = transitions(&weather, period(1991, 2, 1, 14), Policy::Rule, "feb-rule")?;
    let (_, feb_explore) = transitions(&weather, period(1991, 2, 1, 14), Policy::Explore(99), "feb-explore")?;

    let ensemble = TrainConfig::default();
    let single = TrainConfig::single_network();
    let mut rows = Vec::new();
    let mut explore_rows = Vec::new();
    for (label, data) in [("Jan 1991 (1 month)", &jan), ("Nov 1990 – Jan 1991 (3 months)", &nov_jan)] {
        let mut e = timed_train(data, &ensemble, &format!("M = 5 on {label}"))?;
        assert_eq!(e.mode(), EnsembleMode::Weighted);
        rows.push(Row {
            training: label,
            model: "weighted ensemble (M = 5)",
            evaluation: evaluate(&mut e, &feb_rule, horizon, Combination::Weighted(weighting))?,
        });
        early(rows.last().expect("just pushed"));
        rows.push(Row {
            training: label,
            model: "uniform ensemble (M = 5)",
            evaluation: evaluate(&mut e, &feb_rule, horizon, Combination::Uniform)?,
        });
        early(rows.last().expect("just pushed"));
        if label.starts_with("Jan") {
            explore_rows.push(Row {
                training: "Jan rule-based",
                model: "Feb rule-based days",
                evaluation: evaluate(&mut e, &feb_rule, horizon, Combination::Weighted(weighting))?,
            });
            early(explore_rows.last().expect("just pushed"));
            explore_rows.push(Row {
                training: "Jan rule-based",
                model: "Feb exploration days",
                evaluation: evaluate(&mut e, &feb_explore, horizon, Combination::Weighted(weighting))?,
            });
            early(explore_rows.last().expect("just pushed"));
        }
        let mut s = timed_train(data, &single, &format!("M = 1 on {label}"))?;
        rows.push(Row {
            training: label,
            model: "single network (M = 1)",
            evaluation: evaluate(&mut s, &feb_rule, horizon, Combination::Uniform)?,
        });
        early(rows.last().expect("just pushed"));
    }
    let mut x = timed_train(&jan_explore, &ensemble, "M = 5 on Jan exploration")?;
    explore_rows.push(Row {
        training: "Jan exploration",
        model: "Feb rule-based days",
        evaluation: evaluate(&mut x, &feb_rule, horizon, Combination::Weighted(weighting))?,
    });
    early(explore_rows.last().expect("just pushed"));
    explore_rows.push(Row {
        training: "Jan exploration",
        model: "Feb exploration days",
        evaluation: evaluate(&mut x, &feb_explore, horizon, Combination::Weighted(weighting))?,
    });
    early(explore_rows.last().expect("just pushed"));

    table("Held-out 1–14 Feb 1991 (rule-based), Chicago, embedded simulator: RMSE", &rows);
    table("Exploration: weighted ensemble (M = 5), trained on one month, RMSE on 1–14 Feb 1991", &explore_rows);
    println!(
        "\n({} one-step rows and {} {horizon}-step rollouts per evaluation)",
        rows[0].evaluation.rows, rows[0].evaluation.rollouts
    );
    Ok(())
}

fn threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}
