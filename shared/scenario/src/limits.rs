//! Upper bounds of every size and count a scenario sets, checked when it is loaded.
//!
//! Without them a typo (`days = 4000000000`) became a 40 GB allocation that aborts a service, a
//! `samples` of 10⁸ a shared-memory segment of terabytes, an `iterations` of 10⁶ a planner that
//! never answers. Each bound is derived from what one of these machines holds (23 GiB of RAM,
//! /dev/shm a tmpfs of the same size, 2 cores; `docs/limits.md` gives the arithmetic): the
//! largest allocation a bound allows stays well under a GiB, the work per decision within the
//! default action deadline. They are constants, not read from the machine, so that a scenario
//! valid on one machine is valid on every other (the same scenario, the same recording).

use crate::Scenario;

/// 15-minute control steps per day (the simulator's fixed step).
pub const STEPS_PER_DAY: u64 = 96;
/// Days of any period: `simulator.days`, `model.collect_days`, `trainer.window_days`,
/// `trainer.retrain_every_days`. Ten years: 351 360 steps, whose sliding window of transitions
/// (≈ 0.3 KB each for the 5-zone building) is ≈ 100 MB and whose recording is ≈ 4 GB.
pub const MAX_DAYS: u32 = 3660;
/// Steps of a year (leap), the bound of step counts that are "some time" (history, holds, delays).
pub const STEPS_PER_YEAR: u64 = 366 * STEPS_PER_DAY;
/// `model.weight_history` (C): a year of steps; its ring is C × members values.
pub const MAX_WEIGHT_HISTORY: usize = STEPS_PER_YEAR as usize;
/// `controller.samples` (K).
pub const MAX_SAMPLES: usize = 100_000;
/// `controller.horizon` (H) and `simulator.forecast_steps`: a week of steps.
pub const MAX_HORIZON: usize = 7 * STEPS_PER_DAY as usize;
/// K × H of one rollout batch, 10× the default's 2·10⁴. The predictor's response segment holds
/// K × H × state values (5 per zone): 2·10⁵ × 25 × 4 B = 20 MB per slot for the 5-zone
/// building; the bus refuses segments past `mb2c_bus::qos::BATCH_MAX_SEGMENT_BYTES`.
pub const MAX_SAMPLE_STEPS: usize = 200_000;
/// `controller.mppi.iterations` and `controller.cem.iterations`.
pub const MAX_ITERATIONS: u32 = 100;
/// K × H × iterations of one decision: 2·10⁶ sample-steps, 100× the default MPPI decision
/// (measured at 55–69 ms for 2·10⁴ on the Zen 2 VM), so ≈ 6 s: about the default 5 s deadline.
pub const MAX_DECISION_WORK: u64 = 2_000_000;
/// `model.members`.
pub const MAX_MEMBERS: usize = 64;
/// `model.hidden`: layers and units per layer.
pub const MAX_LAYERS: usize = 16;
pub const MAX_UNITS: usize = 4096;
/// members × the widest layer's weights (units²): 2.5·10⁸ f32 = 1 GB, times three with Adam.
pub const MAX_WEIGHTS: u64 = 250_000_000;
/// `model.epochs`.
pub const MAX_EPOCHS: usize = 100_000;
/// `model.min_steps` (the model library's own bound).
pub const MAX_MIN_STEPS: usize = 1_000_000;
/// `model.batch_size`; members × batch × widest layer activations ≤ [`MAX_WEIGHTS`] as well.
pub const MAX_BATCH_SIZE: usize = 65_536;
/// Every `*_ms` duration: a day. Larger values overflow `Instant + Duration` on some platforms
/// and mean "wait forever", which a service must never do.
pub const MAX_DURATION_MS: u64 = 86_400_000;
/// `trainer.apply_after_steps`, `controller.exploration.max_hold_steps`: a year of steps.
pub const MAX_STEP_COUNT: u32 = STEPS_PER_YEAR as u32;
/// Files listed in `model.training_data` and `trainer.history`.
pub const MAX_FILES: usize = 10_000;
/// Characters of `name` (it becomes part of the run id and the recording's file name).
pub const MAX_NAME_LEN: usize = 100;
/// `simulator.year`: the calendar the weekdays are computed on.
pub const YEARS: std::ops::RangeInclusive<i32> = 1..=9999;

type Check = Result<(), (&'static str, String)>;

fn at_most<T: PartialOrd + std::fmt::Display>(key: &'static str, value: T, max: T, what: &str) -> Check {
    if value > max {
        return Err((key, format!("is {value}, at most {max} ({what}; docs/limits.md)")));
    }
    Ok(())
}

/// Checks every size and count of `scenario` against its bound; the first offender, as (key,
/// message).
pub fn check_sizes(s: &Scenario) -> Check {
    check_name(&s.name)?;
    let sim = &s.simulator;
    if !YEARS.contains(&sim.year) {
        return Err(("simulator.year", format!("is {}, must be within {}..={}", sim.year, YEARS.start(), YEARS.end())));
    }
    at_most("simulator.days", sim.days, MAX_DAYS, "ten years")?;
    at_most("simulator.forecast_steps", sim.forecast_steps, MAX_HORIZON, "a week of steps")?;
    at_most("simulator.action_deadline_ms", sim.action_deadline_ms, MAX_DURATION_MS, "a day")?;
    let c = &s.controller;
    at_most("controller.samples", c.samples, MAX_SAMPLES, "samples per step")?;
    at_most("controller.horizon", c.horizon, MAX_HORIZON, "a week of steps")?;
    let sample_steps = c.samples.saturating_mul(c.horizon);
    if sample_steps > MAX_SAMPLE_STEPS {
        return Err((
            "controller.samples",
            format!(
                "× controller.horizon is {} × {} = {sample_steps}, at most {MAX_SAMPLE_STEPS} per rollout batch \
                 (its shared-memory segments; docs/limits.md)",
                c.samples, c.horizon
            ),
        ));
    }
    for (key, iterations) in
        [("controller.mppi.iterations", c.mppi.iterations), ("controller.cem.iterations", c.cem.iterations)]
    {
        if iterations == 0 {
            return Err((key, "must be at least 1".into()));
        }
        at_most(key, iterations, MAX_ITERATIONS, "iterations per decision")?;
    }
    let iterations = match c.kind {
        crate::ControllerKind::Cem => c.cem.iterations,
        crate::ControllerKind::Mppi => c.mppi.iterations,
        _ => 1,
    };
    let work = sample_steps as u64 * u64::from(iterations);
    if c.kind.needs_model() && work > MAX_DECISION_WORK {
        return Err((
            if c.kind == crate::ControllerKind::Cem {
                "controller.cem.iterations"
            } else {
                "controller.mppi.iterations"
            },
            format!(
                "× samples × horizon is {iterations} × {} × {} = {work} sample-steps per decision, at most \
                 {MAX_DECISION_WORK} (≈ the default action deadline's worth; docs/limits.md)",
                c.samples, c.horizon
            ),
        ));
    }
    let e = &c.exploration;
    at_most("controller.exploration.max_hold_steps", e.max_hold_steps, MAX_STEP_COUNT, "a year of steps")?;
    check_model(&s.model)?;
    let t = &s.trainer;
    at_most("trainer.retrain_every_days", t.retrain_every_days, MAX_DAYS, "ten years")?;
    at_most("trainer.window_days", t.window_days, MAX_DAYS, "ten years")?;
    at_most("trainer.apply_after_steps", t.apply_after_steps, MAX_STEP_COUNT, "a year of steps")?;
    at_most("trainer.verdict_deadline_ms", t.verdict_deadline_ms, MAX_DURATION_MS, "a day")?;
    at_most("trainer.history", t.history.len(), MAX_FILES, "files")?;
    at_most("run.startup_timeout_ms", s.run.startup_timeout_ms, MAX_DURATION_MS, "a day")?;
    Ok(())
}

fn check_model(m: &crate::ModelSection) -> Check {
    at_most("model.collect_days", m.collect_days, MAX_DAYS, "ten years")?;
    at_most("model.training_data", m.training_data.len(), MAX_FILES, "files")?;
    at_most("model.members", m.members, MAX_MEMBERS, "ensemble members")?;
    at_most("model.hidden", m.hidden.len(), MAX_LAYERS, "hidden layers")?;
    let widest = m.hidden.iter().copied().max().unwrap_or(0);
    at_most("model.hidden", widest, MAX_UNITS, "units per layer")?;
    let weights = (m.members * widest * widest) as u64;
    at_most("model.hidden", weights, MAX_WEIGHTS, "members × widest layer², the largest weight block")?;
    at_most("model.epochs", m.epochs, MAX_EPOCHS, "epochs")?;
    at_most("model.min_steps", m.min_steps, MAX_MIN_STEPS, "Adam steps per member")?;
    if m.batch_size == 0 {
        return Err(("model.batch_size", "must be at least 1".into()));
    }
    at_most("model.batch_size", m.batch_size, MAX_BATCH_SIZE, "rows per minibatch")?;
    let activations = (m.members * m.batch_size * widest) as u64;
    at_most("model.batch_size", activations, MAX_WEIGHTS, "members × batch × widest layer, the activations")?;
    if !(m.learning_rate.is_finite() && m.learning_rate > 0.0) {
        return Err(("model.learning_rate", "must be a finite number > 0".into()));
    }
    if m.weight_history == 0 {
        return Err(("model.weight_history", "must be at least 1".into()));
    }
    at_most("model.weight_history", m.weight_history, MAX_WEIGHT_HISTORY, "a year of 15-minute steps")?;
    Ok(())
}

/// The name becomes part of the run id, which services take as a command-line argument, and of
/// the recording's file name: it must be neither empty nor look like an option or a path.
fn check_name(name: &str) -> Check {
    let bad = |why: &str| Err(("name", format!("\"{name}\" {why}")));
    if name.is_empty() {
        return bad("is empty");
    }
    if name.chars().count() > MAX_NAME_LEN {
        return bad(&format!("is longer than {MAX_NAME_LEN} characters"));
    }
    if name.starts_with('-') || name.starts_with('.') {
        return bad("must not start with '-' or '.'");
    }
    if !name.chars().all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '-' | '_' | '.')) {
        return bad("may only hold ASCII letters, digits, '-', '_' and '.'");
    }
    Ok(())
}
