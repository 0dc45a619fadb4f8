//! Test support shared by the workspace's crates.
//!
//! [`building`] is a `BuildingInfo` of `zones` identical zones named like the 5-zone office's
//! (`SPACE1-1`, …), for tests and benchmarks that need a building but no simulator;
//! [`random_members`] and [`random_ensemble`] are Xavier-initialised networks with statistics
//! from plausible random rows, for code whose results do not depend on a model's accuracy;
//! [`disagreeing_pair`] is a two-member ensemble set by hand whose members disagree by a known
//! amount above a heating setpoint and agree below it.
//!
//! [`CountingAllocator`] counts every allocation and reallocation of the process, so a test can
//! show that a hot path allocates nothing. Install it in its own test binary (it is global):
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;
//! let before = mb2c_testkit::allocations();
//! ```
//!
//! Measure inside [`started_pool`], so that no worker thread is still starting.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, counting allocations and reallocations.
pub struct CountingAllocator;

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations and reallocations so far in this process (meaningful only with the allocator installed).
pub fn allocations() -> usize {
    ALLOCATIONS.load(Ordering::SeqCst)
}

/// The allocations of `round()` run again and again until one allocates nothing, at most `max`
/// times: rayon's work-stealing deques grow their buffers when a loaded machine deschedules one
/// worker while the other pushes jobs, in some rounds and not others, while code that allocates
/// does so in every round. A test asserts that the last count is 0.
pub fn allocation_rounds(max: usize, mut round: impl FnMut()) -> Vec<usize> {
    let mut rounds = Vec::new();
    while rounds.len() < max && rounds.last() != Some(&0) {
        let before = allocations();
        round();
        rounds.push(allocations() - before);
    }
    rounds
}

/// A rayon pool of `threads` workers that have all started: the counter is process-wide, and a
/// worker that a loaded machine schedules late would otherwise make its start-up allocations
/// (its deque, its thread-locals) inside a measured window. (CI once counted six such in a test
/// of a path that runs on the calling thread alone.) Run the measured code in `pool.install`.
pub fn started_pool(threads: usize) -> rayon::ThreadPool {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a rayon pool");
    // Returns once every worker has run it.
    pool.broadcast(|_| ());
    pool
}

/// `SPACE1-1` … `SPACE<zones>-1`, the 5-zone office's zone names.
pub fn zone_names(zones: usize) -> Vec<String> {
    (1..=zones).map(|i| format!("SPACE{i}-1")).collect()
}

/// A building of `zones` identical zones (100 m², 250 m³, 10 people), the default setpoint
/// bounds, 15-minute steps, a one-day episode from 1 January 1991; `backend` names its origin.
pub fn building(backend: &str, zones: usize) -> mb2c_msgs::BuildingInfo {
    mb2c_msgs::BuildingInfo {
        stamp: mb2c_msgs::Stamp::default(),
        backend: backend.into(),
        building: "test".into(),
        weather: "test".into(),
        zones: zone_names(zones)
            .into_iter()
            .map(|name| mb2c_msgs::ZoneInfo { name, floor_area_m2: 100.0, volume_m3: 250.0, design_occupants: 10.0 })
            .collect(),
        bounds: mb2c_msgs::SetpointBounds::default(),
        step_seconds: 900,
        episode_steps: 96,
        start_year: 1991,
        start_month: 1,
        start_day: 1,
    }
}

/// `count` Xavier-initialised members with `hidden` layers for `names`, and normalisation
/// statistics from 64 random rows (values in 0–30), all from `seed`.
pub fn random_members(
    names: &mb2c_model::VariableNames,
    hidden: &[usize],
    count: usize,
    seed: u64,
) -> (mb2c_model::MlpShape, mb2c_model::Normalisation, Vec<mb2c_model::Mlp>) {
    use rand::{Rng, SeedableRng};
    let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut data = mb2c_model::Dataset::new(names.clone());
    for i in 0..64u64 {
        let mut row = |n: usize| (0..n).map(|_| rng.random_range(0.0..30.0)).collect::<Vec<f32>>();
        let (st, ac, en, nx) = (row(s), row(a), row(e), row(s));
        data.push(i, i * 900, &st, &ac, &en, &nx).expect("rows of the names' widths");
    }
    let norm = mb2c_model::Normalisation::from_rows(&data, &(0..64).collect::<Vec<_>>());
    let shape = mb2c_model::MlpShape::new(s + a + e, hidden.to_vec(), s);
    let members = (0..count).map(|_| mb2c_model::Mlp::xavier(shape.clone(), &mut rng)).collect();
    (shape, norm, members)
}

/// [`random_members`] as a weighted ensemble for `zones` zones named by [`zone_names`].
pub fn random_ensemble(zones: usize, hidden: &[usize], count: usize, seed: u64) -> mb2c_model::Ensemble {
    let names = mb2c_model::VariableNames::for_zones(&zone_names(zones));
    let (shape, norm, members) = random_members(&names, hidden, count, seed);
    let info = mb2c_model::TrainingInfo {
        config: mb2c_model::TrainConfig::default(),
        data_range: None,
        train_rows: 0,
        validation_rows: 0,
        metrics: None,
    };
    mb2c_model::Ensemble::new(names, shape, norm, members, mb2c_model::EnsembleMode::Weighted, info)
        .expect("consistent shapes")
}

/// A single network for `zones` zones (named by [`zone_names`]) that predicts s' = s + `delta`
/// (per state variable, the same in every zone) whatever the input: every network parameter 0, so
/// the normalised output is 0, and the Δ mean set to `delta`.
pub fn constant_delta_model(zones: usize, delta: [f32; 5]) -> mb2c_model::Ensemble {
    let names = mb2c_model::VariableNames::for_zones(&zone_names(zones));
    let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
    let shape = mb2c_model::MlpShape::new(s + a + e, vec![4], s);
    let parameters = vec![0.0; shape.parameter_count()];
    let member = mb2c_model::Mlp::from_parameters(shape.clone(), parameters).expect("the parameter count of the shape");
    let normalisation = mb2c_model::Normalisation {
        input_mean: vec![0.0; s + a + e],
        input_std: vec![1.0; s + a + e],
        delta_mean: delta.iter().copied().cycle().take(s).collect(),
        delta_std: vec![1.0; s],
    };
    let info = mb2c_model::TrainingInfo::untrained();
    mb2c_model::Ensemble::new(names, shape, normalisation, vec![member], mb2c_model::EnsembleMode::SingleNetwork, info)
        .expect("consistent shapes")
}

/// The heating setpoint above which the members of [`disagreeing_pair`] disagree (°C).
pub const DISAGREEMENT_THRESHOLD_C: f32 = 20.0;

/// Two members for one zone (`SPACE1-1`), set by hand, under identity statistics (input mean 0
/// and std 1, Δ mean 0 and std 1, so the normalised Δ are the Δ themselves): member 0 predicts
/// Δ = 0 for every variable; member 1 predicts Δ = `spread` · max(0, heating − 20 °C) for every
/// variable (one ReLU unit reading the heating setpoint). Below 20 °C they agree; above it, with
/// weights (w₀, w₁) summing to 1, their weighted variance of every variable is
/// w₀ w₁ (`spread` · (heating − 20))². Uniform weights to start with.
pub fn disagreeing_pair(spread: f32) -> mb2c_model::Ensemble {
    let names = mb2c_model::VariableNames::for_zones(&zone_names(1));
    let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
    let shape = mb2c_model::MlpShape::new(s + a + e, vec![1], s);
    let member = |out_weight: f32| {
        // Layer 0 (in × 1 weights, then 1 bias): the unit reads the heating setpoint (input s).
        let mut params = vec![0.0f32; s + a + e];
        params[s] = 1.0;
        params.push(-DISAGREEMENT_THRESHOLD_C);
        // Layer 1 (1 × S weights, then S biases).
        params.extend(std::iter::repeat_n(out_weight, s));
        params.extend(std::iter::repeat_n(0.0, s));
        mb2c_model::Mlp::from_parameters(shape.clone(), params).expect("the parameter count of the shape")
    };
    let normalisation = mb2c_model::Normalisation {
        input_mean: vec![0.0; s + a + e],
        input_std: vec![1.0; s + a + e],
        delta_mean: vec![0.0; s],
        delta_std: vec![1.0; s],
    };
    let members = vec![member(0.0), member(spread)];
    let info = mb2c_model::TrainingInfo::untrained();
    mb2c_model::Ensemble::new(names, shape, normalisation, members, mb2c_model::EnsembleMode::Weighted, info)
        .expect("consistent shapes")
}

/// An observation of `zones` zones at `step` whose occupied PMV follows the comfort law
/// −5 + 0.2·T + 0.01·RH exactly, T and RH varied by step and zone (0 while unoccupied, as the
/// building reports it): what the predictor's comfort map is fitted on in its tests and bench.
pub fn comfort_law_observation(step: u64, zones: usize, occupied: bool) -> mb2c_msgs::Observation {
    use mb2c_msgs::{EnvironmentStep, Observation, Setpoints, Stamp, ZoneState};
    let zone = |z: u64| {
        let (t, rh) = (19.0 + ((step + z) % 7) as f64 * 0.5, 30.0 + (step % 5) as f64 * 4.0);
        let pmv = if occupied { -5.0 + 0.2 * t + 0.01 * rh } else { 0.0 };
        ZoneState { air_temperature_c: t, relative_humidity_pct: rh, pmv, heating_kwh: 0.1, cooling_kwh: 0.0 }
    };
    Observation {
        stamp: Stamp { run_id: "t".into(), step, sim_time_s: step * 900 },
        zones: (0..zones as u64).map(zone).collect(),
        environment: EnvironmentStep { occupied: vec![occupied; zones], ..Default::default() },
        occupants: vec![0.0; zones],
        hvac_electricity_kwh: 0.5,
        applied: Setpoints::uniform(zones, 21.0, 24.0),
        fallback: false,
    }
}
