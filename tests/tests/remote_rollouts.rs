//! The planner's `RemoteRollouts` against the predictor's serving code over a real iceoryx2
//! batch service (server on its own thread and node): the predictions are the in-process
//! ones (with the members' disagreement when the planner asks for it), bad requests come back
//! as errors naming the status, and the bus time is measured.

use mb2c_bus::{BatchConfig, Bus, BusError, qos};
use mb2c_model::Ensemble;
use mb2c_msgs::{BuildingInfo, Layout, RolloutLayout};
use mb2c_planner::remote::RemoteRollouts;
use mb2c_planner::{EnsembleRollout, RolloutDims, RolloutError, RolloutIo, RolloutModel, RolloutRequest};
use mb2c_predictor::{PredictorCore, PredictorSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

static COUNTER: AtomicU32 = AtomicU32::new(0);

fn domain() -> String {
    format!("pred_remote_{}_{}_", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed))
}

fn building(zones: usize) -> BuildingInfo {
    mb2c_testkit::building("embedded", zones)
}

fn ensemble(zones: usize, members: usize) -> Ensemble {
    mb2c_testkit::random_ensemble(zones, &[32, 32], members, 5)
}

/// Serves rollouts of `model` on `domain` until `stop` is set; reports readiness on `ready`.
fn spawn_server(domain: String, model: Ensemble, zones: usize, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    let (ready_tx, ready_rx) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let bus = Bus::new(&domain, "predictor").unwrap();
        let dims = RolloutDims::for_layout(Layout::new(zones));
        // Room for the members' disagreement too (one test asks for it).
        let layout = RolloutLayout {
            samples: 64,
            horizon: 8,
            state_dim: dims.state,
            action_dim: dims.action,
            env_dim: dims.environment,
            disagreement: true,
        };
        let server = bus.batch_server(qos::ROLLOUT_SERVICE, BatchConfig::for_layout(&layout)).unwrap();
        let mut core = PredictorCore::new(&building(zones), PredictorSettings::default(), model, 9, 64).unwrap();
        ready_tx.send(()).unwrap();
        while !stop.load(Ordering::Relaxed) {
            match server.receive_timeout(Duration::from_millis(50)) {
                Ok(Some(request)) => mb2c_predictor::shell::serve_one(&mut core, &server, &request).unwrap(),
                Ok(None) => {}
                Err(BusError::TerminationRequested) => return,
                Err(e) => panic!("{e}"),
            }
        }
    });
    ready_rx.recv_timeout(Duration::from_secs(20)).expect("server up");
    handle
}

/// A random initial state, forecast and action samples (seed 8) for `samples × horizon` rollouts.
fn random_inputs(dims: RolloutDims, samples: usize, horizon: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let state: Vec<f32> = (0..dims.state).map(|_| rng.random_range(0.0..30.0)).collect();
    let env: Vec<f32> = (0..horizon * dims.environment).map(|_| rng.random_range(0.0..30.0)).collect();
    let actions: Vec<f32> = (0..samples * horizon * dims.action).map(|_| rng.random_range(18.0..27.0)).collect();
    (state, env, actions)
}

#[test]
fn remote_rollouts_equal_the_in_process_ensemble() {
    let zones = 2;
    let d = domain();
    let model = ensemble(zones, 3);
    let mut reference = model.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let server = spawn_server(d.clone(), model, zones, stop.clone());

    let bus = Bus::new(&d, "planner").unwrap();
    let dims = RolloutDims::for_layout(Layout::new(zones));
    let mut remote = RemoteRollouts::connect(&bus, dims, 64, 8, Duration::from_secs(10)).unwrap();
    assert!(remote.wait_for_server(Duration::from_secs(10)).unwrap());

    let (samples, horizon) = (40, 6);
    let (state, env, actions) = random_inputs(dims, samples, horizon);
    let mut expected = vec![0.0f32; samples * horizon * dims.state];
    reference.rollout_into(&state, &env, &actions, samples, horizon, &mut expected).unwrap();

    for iteration in 0..3 {
        let request = RolloutRequest { initial_state: &state, environment: &env, samples, horizon, step: 4, iteration };
        let mut predicted = vec![f32::NAN; expected.len()];
        let stats = remote.rollout_copy(&request, &actions, &mut predicted).unwrap();
        assert_eq!(predicted, expected, "iteration {iteration}");
        assert_eq!(stats.model_version, 9);
        let bus_ns = stats.bus_ns.expect("the bus time is measured");
        assert!(bus_ns < 5_000_000_000, "{bus_ns} ns");
    }

    // Beyond the client's capacity: refused before anything is sent.
    let big = RolloutRequest { initial_state: &state, environment: &env, samples: 65, horizon, step: 4, iteration: 0 };
    let err = remote
        .rollout_copy(&big, &vec![20.0; 65 * horizon * dims.action], &mut vec![0.0; 65 * horizon * dims.state])
        .unwrap_err();
    assert!(matches!(err, RolloutError::Capacity { samples: 65, .. }), "{err}");

    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
    // No server any more: an error naming it, not a hang.
    let request = RolloutRequest { initial_state: &state, environment: &env, samples, horizon, step: 5, iteration: 0 };
    let err = remote.rollout_copy(&request, &actions, &mut expected).unwrap_err();
    assert!(matches!(err, RolloutError::Model(_)), "{err}");
    drop(remote);
    drop(bus);
    let _ = mb2c_bus::cleanup_domain(&d);
}

/// A planner's side that asks for the disagreement and keeps what it is lent.
struct Wanting {
    actions: Vec<f32>,
    predicted: Vec<f32>,
    disagreement: Option<Vec<f32>>,
}

impl RolloutIo for Wanting {
    fn write_actions(&mut self, actions: &mut [f32]) {
        actions.copy_from_slice(&self.actions);
    }
    fn read_predictions(&mut self, predicted: &[f32]) {
        self.read_rollout(predicted, None);
    }
    fn wants_disagreement(&self) -> bool {
        true
    }
    fn read_rollout(&mut self, predicted: &[f32], disagreement: Option<&[f32]>) {
        self.predicted = predicted.to_vec();
        self.disagreement = disagreement.map(<[f32]>::to_vec);
    }
}

/// The disagreement the predictor appends to its response over the bus is the in-process
/// computation's, bit for bit (the ensemble's own and `EnsembleRollout`'s).
#[test]
fn remote_disagreement_equals_the_in_process_one() {
    let zones = 2;
    let d = domain();
    let model = ensemble(zones, 3);
    let mut reference = model.clone();
    let mut in_process = EnsembleRollout::new(model.clone(), 9, 64, 8);
    let stop = Arc::new(AtomicBool::new(false));
    let server = spawn_server(d.clone(), model, zones, stop.clone());
    let bus = Bus::new(&d, "planner").unwrap();
    let dims = RolloutDims::for_layout(Layout::new(zones));
    let mut remote = RemoteRollouts::connect(&bus, dims, 64, 8, Duration::from_secs(10)).unwrap();
    assert!(remote.wait_for_server(Duration::from_secs(10)).unwrap());

    let (samples, horizon) = (40, 6);
    let (state, env, actions) = random_inputs(dims, samples, horizon);
    let mut expected = vec![0.0f32; samples * horizon * dims.state];
    let mut spread = vec![0.0f32; samples * horizon];
    reference
        .rollout_with_disagreement_into(&state, &env, &actions, samples, horizon, &mut expected, &mut spread)
        .unwrap();
    assert!(spread.iter().all(|&v| v > 0.0), "random members disagree");

    let request = RolloutRequest { initial_state: &state, environment: &env, samples, horizon, step: 4, iteration: 0 };
    for model in [&mut remote as &mut dyn RolloutModel, &mut in_process] {
        let mut io = Wanting { actions: actions.clone(), predicted: Vec::new(), disagreement: None };
        model.rollout(&request, &mut io).unwrap();
        assert_eq!(io.predicted, expected);
        assert_eq!(io.disagreement.as_deref(), Some(&spread[..]));
    }
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
    drop(remote);
    drop(bus);
    let _ = mb2c_bus::cleanup_domain(&d);
}

#[test]
fn a_request_the_predictor_cannot_serve_comes_back_as_an_error_status() {
    // The planner thinks the building has 2 zones, the predictor's model has 3.
    let d = domain();
    let stop = Arc::new(AtomicBool::new(false));
    let server = spawn_server(d.clone(), ensemble(3, 2), 3, stop.clone());
    let bus = Bus::new(&d, "planner").unwrap();
    let dims = RolloutDims::for_layout(Layout::new(2));
    let mut remote = RemoteRollouts::connect(&bus, dims, 64, 8, Duration::from_secs(10)).unwrap();
    assert!(remote.wait_for_server(Duration::from_secs(10)).unwrap());
    let (samples, horizon) = (4, 2);
    let state = vec![20.0f32; dims.state];
    let env = vec![1.0f32; horizon * dims.environment];
    let request = RolloutRequest { initial_state: &state, environment: &env, samples, horizon, step: 0, iteration: 0 };
    let err = remote
        .rollout_copy(
            &request,
            &vec![21.0; samples * horizon * dims.action],
            &mut vec![0.0; samples * horizon * dims.state],
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("status 1") && err.contains("dimensions"), "{err}");
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
    drop(remote);
    drop(bus);
    let _ = mb2c_bus::cleanup_domain(&d);
}
