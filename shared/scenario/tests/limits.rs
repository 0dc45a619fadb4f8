//! Every size of a scenario is bounded at load time, the error naming file, line, key and bound
//! (docs/limits.md). The reproductions of issue 15 loaded fine before and then panicked, aborted
//! on allocations of 40 GB–96 TB, left terabyte sparse files in /dev/shm or never answered.

use mb2c_scenario::{Scenario, limits};

/// The error for `text` loaded as `issue15.toml`.
fn error(text: &str) -> String {
    Scenario::from_toml(text, "issue15.toml").expect_err(text).to_string()
}

fn assert_names(text: &str, line: usize, key: &str, bound: &str) {
    let msg = error(text);
    for part in ["issue15.toml", &format!("line {line}"), &format!("`{key}`"), bound] {
        assert!(msg.contains(part), "{text:?}: {msg:?} lacks {part:?}");
    }
}

#[test]
fn issue15_weight_history_of_u64_max_is_refused_not_a_capacity_overflow() {
    assert_names("[model]\nweight_history = 18446744073709551615\n", 2, "model.weight_history", "at most 35136");
    assert_names(
        "seed = 2\n\n[model]\nmembers = 3\nweight_history = 1000000000\n",
        5,
        "model.weight_history",
        "at most 35136",
    );
}

#[test]
fn issue15_four_billion_days_are_refused_in_the_file_and_on_the_command_line() {
    assert_names("[simulator]\ndays = 4000000000\n", 2, "simulator.days", "at most 3660");
    assert_names("[model]\ncollect_days = 4000000000\n", 2, "model.collect_days", "at most 3660");
    assert_names("[trainer]\nwindow_days = 4294967295\n", 2, "trainer.window_days", "at most 3660");
    // `mb2c run --days 4000000000` changes a loaded scenario and validates it again.
    let mut s = Scenario::default();
    s.simulator.days = 4_000_000_000;
    let msg = s.validated("the command line (--days)").unwrap_err().to_string();
    assert!(msg.contains("--days") && msg.contains("simulator.days") && msg.contains("at most 3660"), "{msg}");
}

#[test]
fn issue15_samples_and_horizons_that_made_terabyte_segments_are_refused() {
    assert_names("[controller]\nsamples = 1000000\n", 2, "controller.samples", "at most 100000");
    assert_names("[controller]\nsamples = 100000000\n", 2, "controller.samples", "at most 100000");
    assert_names(
        "[simulator]\nforecast_steps = 1000000\n[controller]\nhorizon = 1000000\n",
        2,
        "simulator.forecast_steps",
        "at most 672",
    );
    assert_names(
        "[simulator]\nforecast_steps = 600\n[controller]\nsamples = 1000\nhorizon = 600\n",
        4,
        "controller.samples",
        "at most 200000",
    );
}

#[test]
fn issue15_a_million_planner_iterations_are_refused() {
    // As a float (`1e6`) the key has the wrong type; as an integer it is beyond the bound.
    let msg = error("[controller.mppi]\niterations = 1e6\n");
    assert!(msg.contains("line 2") && msg.contains("iterations"), "{msg}");
    assert_names("[controller.mppi]\niterations = 1000000\n", 2, "controller.mppi.iterations", "at most 100");
    assert_names("[controller.cem]\niterations = 1000000\n", 2, "controller.cem.iterations", "at most 100");
    // Within each bound but 100× too much work per decision together.
    assert_names(
        "[controller]\nsamples = 10000\nhorizon = 20\n[controller.mppi]\niterations = 50\n",
        5,
        "controller.mppi.iterations",
        "at most 2000000",
    );
}

#[test]
fn issue15_names_that_make_run_ids_the_services_reject_are_refused() {
    assert_names("name = \"\"\n", 1, "name", "is empty");
    assert_names("name = \"--domain\"\n", 1, "name", "must not start with '-'");
    assert_names("name = \"a/b\"\n", 1, "name", "may only hold");
}

#[test]
fn every_other_size_is_bounded_too() {
    for (text, key) in [
        ("[simulator]\naction_deadline_ms = 18446744073709551615\n", "simulator.action_deadline_ms"),
        ("[simulator]\nyear = -5\n", "simulator.year"),
        ("[model]\nmembers = 100000\n", "model.members"),
        ("[model]\nhidden = [100000]\n", "model.hidden"),
        ("[model]\nhidden = [4096, 4096]\nmembers = 20\n", "model.hidden"),
        ("[model]\nepochs = 18446744073709551615\n", "model.epochs"),
        ("[model]\nmin_steps = 1000001\n", "model.min_steps"),
        ("[model]\nbatch_size = 0\n", "model.batch_size"),
        ("[model]\nbatch_size = 10000000\n", "model.batch_size"),
        ("[model]\nlearning_rate = inf\n", "model.learning_rate"),
        ("[model]\nweight_history = 0\n", "model.weight_history"),
        ("[trainer]\nretrain_every_days = 4294967295\n", "trainer.retrain_every_days"),
        ("[trainer]\napply_after_steps = 4294967295\n", "trainer.apply_after_steps"),
        ("[trainer]\nverdict_deadline_ms = 18446744073709551615\n", "trainer.verdict_deadline_ms"),
        ("[run]\nstartup_timeout_ms = 18446744073709551615\n", "run.startup_timeout_ms"),
        ("[controller.exploration]\nmax_hold_steps = 4294967295\n", "controller.exploration.max_hold_steps"),
        ("[controller.mppi]\niterations = 0\n", "controller.mppi.iterations"),
    ] {
        let msg = error(text);
        assert!(msg.contains(&format!("`{key}`")) && msg.contains("line "), "{text:?}: {msg}");
    }
}

#[test]
fn a_bad_value_left_at_its_default_names_the_line_of_the_key_that_made_it_bad() {
    // `forecast_steps` defaults to 40, which a horizon of 50 makes too short: the file does not
    // set it, so the error points at the horizon's line.
    let msg = error("seed = 1\n[controller]\nhorizon = 50\n");
    assert!(msg.contains("`simulator.forecast_steps`") && msg.contains("line 3"), "{msg}");
    // CEM's elites at their default of 100, 50 samples: the elites' key, on the samples' line.
    let msg = error("seed = 1\n[controller]\nsamples = 50\n");
    assert!(msg.contains("`controller.cem.elites`") && msg.contains("line 3"), "{msg}");
}

#[test]
fn the_bounds_admit_the_defaults_and_the_largest_values_themselves() {
    Scenario::from_toml("", "x.toml").unwrap();
    let at_bounds = format!(
        "[simulator]\ndays = {}\nforecast_steps = {h}\n[controller]\nsamples = {}\nhorizon = {h}\n\
         [model]\ncollect_days = {d}\nweight_history = {}\n[trainer]\nwindow_days = {d}\n",
        limits::MAX_DAYS,
        limits::MAX_SAMPLE_STEPS / limits::MAX_HORIZON,
        limits::MAX_WEIGHT_HISTORY,
        h = limits::MAX_HORIZON,
        d = limits::MAX_DAYS,
    );
    Scenario::from_toml(&at_bounds, "x.toml").unwrap();
}
