//! Bus tests: every test uses its own domain and every wait has a deadline.

use mb2c_bus::*;
use mb2c_msgs::*;
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A unique domain that is cleaned up (nothing left in /dev/shm) when the test ends.
struct TestDomain(String);

impl std::ops::Deref for TestDomain {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

impl Drop for TestDomain {
    fn drop(&mut self) {
        let _ = cleanup_domain(&self.0);
    }
}

fn domain() -> TestDomain {
    TestDomain(format!("t{}_{}_", std::process::id(), COUNTER.fetch_add(1, Ordering::SeqCst)))
}

fn stamp(step: u64) -> Stamp {
    Stamp { run_id: "test".into(), step, sim_time_s: step * 900 }
}

fn observation(step: u64) -> Observation {
    Observation {
        stamp: stamp(step),
        zones: vec![ZoneState { air_temperature_c: 20.0 + step as f64, ..Default::default() }; 5],
        environment: EnvironmentStep { environment: Environment::default(), occupied: vec![true; 5] },
        occupants: vec![1.0; 5],
        hvac_electricity_kwh: 0.5,
        applied: Setpoints::uniform(5, 21.1, 23.3),
        fallback: false,
    }
}

const SHORT: Duration = Duration::from_secs(5);

#[test]
fn typed_round_trip_in_order_with_headers() {
    let d = domain();
    let a = Bus::new(&d, "pub").unwrap();
    let b = Bus::new(&d, "sub").unwrap();
    let sub = b.subscriber::<Observation>().unwrap();
    let mut publisher = a.publisher::<Observation>().unwrap();
    for step in 0..5 {
        let header = publisher.publish(&observation(step)).unwrap();
        assert_eq!(header.seq, step);
    }
    for step in 0..5 {
        let (header, obs) = sub.receive_timeout_with_header(SHORT).unwrap().expect("message before deadline");
        assert_eq!(header.seq, step);
        assert!(header.publish_time_ns > 0);
        assert_eq!(obs, observation(step));
    }
    assert!(sub.try_receive().unwrap().is_none());
}

#[test]
fn blocking_receive_wakes_on_publish_from_another_thread() {
    let d = domain();
    let b = Bus::new(&d, "sub").unwrap();
    let sub = b.subscriber::<Action>().unwrap();
    let d2 = d.to_string();
    let sender = std::thread::spawn(move || {
        let a = Bus::new(&d2, "pub").unwrap();
        let mut p = a.publisher::<Action>().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        p.publish(&Action { stamp: stamp(3), setpoints: Setpoints::uniform(2, 20.0, 24.0), controller: "x".into() })
            .unwrap();
        // Keep the publisher alive until the receiver is done.
        std::thread::sleep(Duration::from_millis(300));
    });
    let start = Instant::now();
    let action = sub.receive_timeout(SHORT).unwrap().expect("action");
    assert_eq!(action.stamp.step, 3);
    assert!(start.elapsed() < Duration::from_secs(2));
    sender.join().unwrap();
}

#[test]
fn raw_round_trip_keeps_bytes_and_header() {
    let d = domain();
    let a = Bus::new(&d, "replay").unwrap();
    let b = Bus::new(&d, "recorder").unwrap();
    let raw_sub = b.raw_subscriber(RawTopic::of::<Observation>()).unwrap();
    let typed_sub = b.subscriber::<Observation>().unwrap();
    let mut raw_pub = a.raw_publisher(RawTopic::of::<Observation>()).unwrap();
    let bytes = mb2c_codec::encode(&observation(9)).unwrap();
    let header = MsgHeader { seq: 41, publish_time_ns: 1_700_000_000_000_000_000 };
    raw_pub.publish_bytes(&bytes, header).unwrap();
    let sample = raw_sub.receive_timeout(SHORT).unwrap().expect("raw sample");
    assert_eq!(sample.header(), header);
    assert_eq!(sample.bytes(), &bytes[..]);
    let (h, obs) = typed_sub.receive_timeout_with_header(SHORT).unwrap().expect("typed");
    assert_eq!((h, obs), (header, observation(9)));
}

#[test]
fn a_raw_publisher_counts_the_subscribers_of_its_topic() {
    // Replay waits on this count before its publishers (and their memory) go.
    let d = domain();
    let a = Bus::new(&d, "replay").unwrap();
    let b = Bus::new(&d, "recorder").unwrap();
    let raw_pub = a.raw_publisher(RawTopic::of::<Observation>()).unwrap();
    assert_eq!(raw_pub.subscribers(), 0);
    let first = b.subscriber::<Observation>().unwrap();
    let second = b.raw_subscriber(RawTopic::of::<Observation>()).unwrap();
    let _other_topic = b.subscriber::<Action>().unwrap();
    assert_eq!(raw_pub.subscribers(), 2);
    drop(first);
    assert_eq!(raw_pub.subscribers(), 1);
    drop(second);
    assert_eq!(raw_pub.subscribers(), 0);
}

#[test]
fn garbage_payload_is_a_decode_error_naming_topic_and_seq() {
    let d = domain();
    let a = Bus::new(&d, "a").unwrap();
    let sub = a.subscriber::<Observation>().unwrap();
    let mut raw_pub = a.raw_publisher(RawTopic::of::<Observation>()).unwrap();
    raw_pub.publish_bytes(&[1, 2, 3], MsgHeader { seq: 7, publish_time_ns: 1 }).unwrap();
    let err = sub.receive_timeout(SHORT).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("obs") && text.contains("seq 7") && text.contains("Observation"), "{text}");
}

#[test]
fn attribute_mismatch_fails_loudly() {
    let d = domain();
    let a = Bus::new(&d, "old").unwrap();
    let wrong = RawTopic { topic: Observation::TOPIC, type_name: "mb2c_msgs::Observation", schema_version: 99 };
    let _old = a.raw_publisher(wrong).unwrap();
    let b = Bus::new(&d, "new").unwrap();
    let err = b.subscriber::<Observation>().unwrap_err();
    match &err {
        BusError::AttributeMismatch { topic, expected, found } => {
            assert_eq!(topic, "obs");
            assert!(expected.contains("schema_version=1"), "{expected}");
            assert!(found.contains("schema_version=99"), "{found}");
        }
        other => panic!("expected AttributeMismatch, got {other}"),
    }
    assert!(err.to_string().contains("different attributes"));
}

#[test]
fn deadline_expiry_returns_none_in_time() {
    let d = domain();
    let a = Bus::new(&d, "a").unwrap();
    let sub = a.subscriber::<Forecast>().unwrap();
    let start = Instant::now();
    assert!(sub.receive_timeout(Duration::from_millis(150)).unwrap().is_none());
    let waited = start.elapsed();
    assert!(waited >= Duration::from_millis(150), "{waited:?}");
    assert!(waited < Duration::from_millis(600), "{waited:?}");
    // Zero timeout = a single non-blocking look.
    assert!(sub.receive_timeout(Duration::ZERO).unwrap().is_none());
}

#[test]
fn domains_do_not_cross_talk() {
    let (d1, d2) = (domain(), domain());
    let a = Bus::new(&d1, "a").unwrap();
    let b = Bus::new(&d2, "b").unwrap();
    let same_domain = a.subscriber::<Observation>().unwrap();
    let other_domain = b.subscriber::<Observation>().unwrap();
    let mut p = a.publisher::<Observation>().unwrap();
    p.publish(&observation(1)).unwrap();
    assert!(same_domain.receive_timeout(SHORT).unwrap().is_some());
    assert!(other_domain.receive_timeout(Duration::from_millis(100)).unwrap().is_none());
}

#[test]
fn late_subscriber_gets_building_from_history() {
    let d = domain();
    let a = Bus::new(&d, "sim").unwrap();
    let mut p = a.publisher::<BuildingInfo>().unwrap();
    let info = BuildingInfo {
        stamp: stamp(0),
        backend: "embedded".into(),
        building: "5Zone".into(),
        weather: "Pittsburgh".into(),
        zones: vec![],
        bounds: SetpointBounds::default(),
        step_seconds: 900,
        episode_steps: 96,
        start_year: 2024,
        start_month: 1,
        start_day: 1,
    };
    p.publish(&info).unwrap();
    let b = Bus::new(&d, "recorder").unwrap();
    let late = b.subscriber::<BuildingInfo>().unwrap();
    // History is handed over when the publisher next updates its connections (on send or here).
    let mut got = late.receive_timeout(Duration::from_millis(50)).unwrap();
    if got.is_none() {
        p.update_connections().unwrap();
        got = late.receive_timeout(SHORT).unwrap();
    }
    assert_eq!(got.expect("building from history"), info);
}

#[test]
fn waiter_reports_which_source_is_ready() {
    let d = domain();
    let a = Bus::new(&d, "a").unwrap();
    let obs = a.subscriber::<Observation>().unwrap();
    let actions = a.subscriber::<Action>().unwrap();
    let waiter = a.waiter().unwrap();
    let mut set = waiter.attach(&[&obs, &actions]).unwrap();
    let start = Instant::now();
    assert_eq!(set.wait(Duration::from_millis(100)).unwrap(), Wake::Timeout);
    assert!(start.elapsed() >= Duration::from_millis(100));

    let mut p = a.publisher::<Action>().unwrap();
    p.publish(&Action { stamp: stamp(1), setpoints: Setpoints::uniform(1, 20.0, 24.0), controller: "c".into() })
        .unwrap();
    p.publish(&Action { stamp: stamp(2), setpoints: Setpoints::uniform(1, 20.0, 24.0), controller: "c".into() })
        .unwrap();
    match set.wait(SHORT).unwrap() {
        Wake::Ready(ready) => {
            assert!(ready.contains(1) && !ready.contains(0) && ready.len() == 1, "{ready:?}");
        }
        other => panic!("expected Ready, got {other:?}"),
    }
    assert_eq!(actions.try_receive().unwrap().unwrap().stamp.step, 1);
    // The second action is still buffered although its notification was consumed: still ready.
    assert!(matches!(set.wait(Duration::from_millis(100)).unwrap(), Wake::Ready(r) if r.contains(1)));
    assert_eq!(actions.try_receive().unwrap().unwrap().stamp.step, 2);
    assert_eq!(set.wait(Duration::from_millis(50)).unwrap(), Wake::Timeout);
}

#[test]
fn waiter_wakes_across_threads() {
    let d = domain();
    let a = Bus::new(&d, "planner").unwrap();
    let obs = a.subscriber::<Observation>().unwrap();
    let forecast = a.subscriber::<Forecast>().unwrap();
    let d2 = d.to_string();
    let t = std::thread::spawn(move || {
        let b = Bus::new(&d2, "sim").unwrap();
        let mut p = b.publisher::<Observation>().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        p.publish(&observation(4)).unwrap();
        std::thread::sleep(Duration::from_millis(300));
    });
    let waiter = a.waiter().unwrap();
    let mut set = waiter.attach(&[&forecast, &obs]).unwrap();
    match set.wait(SHORT).unwrap() {
        Wake::Ready(r) => assert!(r.contains(1) && !r.contains(0)),
        other => panic!("{other:?}"),
    }
    assert_eq!(obs.try_receive().unwrap().unwrap().stamp.step, 4);
    t.join().unwrap();
}

fn rollout_layout() -> RolloutLayout {
    RolloutLayout { samples: 64, horizon: 8, state_dim: 25, action_dim: 10, env_dim: 12, disagreement: false }
}

#[test]
fn batch_request_response_round_trip_in_place() {
    let d = domain();
    let layout = rollout_layout();
    let config = BatchConfig::for_layout(&layout);
    let d2 = d.to_string();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let server_thread = std::thread::spawn(move || {
        let bus = Bus::new(&d2, "predictor").unwrap();
        let server = bus.batch_server("rollout", config).unwrap();
        ready_tx.send(()).unwrap();
        for _ in 0..3 {
            let request = server.receive_timeout(SHORT).unwrap().expect("request");
            let header = *request.header();
            let l = header.layout();
            let (state, _env, actions) = l.split_request(request.data()).expect("request length");
            let mut response = request.loan_response(l.response_len()).unwrap();
            response.header_mut().model_version = 7;
            // Predicted state = initial state[s] + sum of the sample's actions up to step h.
            let out = response.payload_mut();
            for k in 0..l.samples {
                let mut acc = 0.0f32;
                for h in 0..l.horizon {
                    acc += actions[(k * l.horizon + h) * l.action_dim];
                    for s in 0..l.state_dim {
                        out[(k * l.horizon + h) * l.state_dim + s] = state[s] + acc;
                    }
                }
            }
            response.send().unwrap();
        }
    });
    ready_rx.recv_timeout(SHORT).unwrap();
    let bus = Bus::new(&d, "planner").unwrap();
    let mut client = bus.batch_client("rollout", config).unwrap();
    assert!(client.wait_for_server(SHORT).unwrap());
    for iteration in 0..3u32 {
        let header = RolloutHeader {
            step: 11,
            iteration,
            samples: layout.samples as u32,
            horizon: layout.horizon as u32,
            state_dim: layout.state_dim as u32,
            action_dim: layout.action_dim as u32,
            env_dim: layout.env_dim as u32,
            ..Default::default()
        };
        let id = client
            .send_request_with(header, layout.request_len(), |payload| {
                let (state, env, actions) = layout.split_request_mut(payload).unwrap();
                state.iter_mut().enumerate().for_each(|(i, v)| *v = i as f32);
                env.fill(-1.0);
                actions.iter_mut().enumerate().for_each(|(i, v)| *v = (i % 7) as f32 + iteration as f32);
            })
            .unwrap();
        assert!(client.in_flight());
        assert!(client.loan_request(header, 1).is_err(), "only one request in flight");
        let response = client.receive_response_timeout(SHORT).unwrap().expect("response");
        let rh = *response.header();
        assert_eq!((rh.request_id, rh.step, rh.iteration, rh.model_version, rh.status), (id, 11, iteration, 7, 0));
        assert_eq!(response.data().len(), layout.response_len());
        // Check one sample against the same formula.
        let k = 5;
        let mut acc = 0.0f32;
        for h in 0..layout.horizon {
            let flat =
                layout.state_dim + layout.horizon * layout.env_dim + (k * layout.horizon + h) * layout.action_dim;
            acc += ((flat - layout.state_dim - layout.horizon * layout.env_dim) % 7) as f32 + iteration as f32;
            for s in 0..layout.state_dim {
                assert_eq!(response.data()[(k * layout.horizon + h) * layout.state_dim + s], s as f32 + acc);
            }
        }
    }
    server_thread.join().unwrap();
}

#[test]
fn batch_without_server_is_an_error_not_a_hang() {
    let d = domain();
    let bus = Bus::new(&d, "planner").unwrap();
    let config = BatchConfig { max_request_floats: 16, max_response_floats: 16 };
    let mut client = bus.batch_client("rollout", config).unwrap();
    assert!(!client.wait_for_server(Duration::from_millis(50)).unwrap());
    let err = client.send_request_with(RolloutHeader::default(), 4, |p| p.fill(1.0)).unwrap_err();
    assert!(matches!(err, BusError::NoServer { .. }), "{err}");
    assert!(matches!(client.loan_request(RolloutHeader::default(), 17), Err(BusError::TooLarge { .. })));
}

#[test]
fn batch_server_can_be_waited_on_with_subscribers() {
    let d = domain();
    let bus = Bus::new(&d, "predictor").unwrap();
    let config = BatchConfig { max_request_floats: 8, max_response_floats: 8 };
    let server = bus.batch_server("rollout", config).unwrap();
    let obs = bus.subscriber::<Observation>().unwrap();
    let planner = Bus::new(&d, "planner").unwrap();
    let mut client = planner.batch_client("rollout", config).unwrap();
    let waiter = bus.waiter().unwrap();
    let mut set = waiter.attach(&[&obs, &server]).unwrap();
    client.send_request_with(RolloutHeader::default(), 8, |p| p.fill(2.0)).unwrap();
    assert!(matches!(set.wait(SHORT).unwrap(), Wake::Ready(r) if r.contains(1) && !r.contains(0)));
    let request = server.try_receive().unwrap().unwrap();
    assert_eq!(request.data(), &[2.0; 8]);
    request.respond_error(3).unwrap();
    drop(request);
    let response = client.receive_response_timeout(SHORT).unwrap().unwrap();
    assert_eq!(response.header().status, 3);
    assert!(response.data().is_empty());
}

#[test]
fn batch_uninit_loans_round_trip() {
    let d = domain();
    let config = BatchConfig { max_request_floats: 6, max_response_floats: 6 };
    let bus = Bus::new(&d, "both").unwrap();
    let server = bus.batch_server("rollout", config).unwrap();
    let mut client = bus.batch_client("rollout", config).unwrap();
    let loan = client.loan_request_uninit(RolloutHeader { step: 9, ..Default::default() }, 6).unwrap();
    assert!(matches!(loan.write_from_slice(&[1.0; 5]), Err(BusError::Protocol { .. })), "length is checked");
    let loan = client.loan_request_uninit(RolloutHeader { step: 9, ..Default::default() }, 6).unwrap();
    loan.write_from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap().send().unwrap();
    let request = server.receive_timeout(SHORT).unwrap().unwrap();
    assert_eq!(request.header().step, 9);
    let mut response = request.loan_response_uninit(3).unwrap();
    for (i, v) in response.payload_mut().iter_mut().enumerate() {
        v.write(request.data()[i] * 10.0);
    }
    // SAFETY: all three elements were written above.
    unsafe { response.assume_init() }.send().unwrap();
    drop(request);
    let response = client.receive_response_timeout(SHORT).unwrap().unwrap();
    assert_eq!(response.data(), &[10.0, 20.0, 30.0]);
    assert_eq!(response.header().step, 9);
    assert!(!client.in_flight());
}

#[test]
fn full_subscriber_buffer_back_pressures_instead_of_dropping() {
    let d = domain();
    let b = Bus::new(&d, "slow-recorder").unwrap();
    let sub = b.subscriber::<Action>().unwrap();
    let d2 = d.to_string();
    // More messages than the subscriber buffer holds (256): the publisher must wait, not drop.
    let total = qos::for_topic("action").subscriber_buffer as u64 + 100;
    let (attached_tx, attached_rx) = std::sync::mpsc::channel::<()>();
    let action =
        |step| Action { stamp: stamp(step), setpoints: Setpoints::uniform(1, 20.0, 24.0), controller: "c".into() };
    let sender = std::thread::spawn(move || {
        let a = Bus::new(&d2, "fast-planner").unwrap();
        let mut p = a.publisher::<Action>().unwrap();
        p.publish(&action(0)).unwrap();
        // Burst only once the reader is attached (see "Connections" in the crate docs).
        attached_rx.recv_timeout(SHORT).unwrap();
        let start = Instant::now();
        for step in 1..total {
            p.publish(&action(step)).unwrap();
        }
        let blocked = start.elapsed();
        std::thread::sleep(Duration::from_millis(200));
        (blocked, p.raw_undelivered())
    });
    assert_eq!(sub.receive_timeout(SHORT).unwrap().unwrap().stamp.step, 0);
    attached_tx.send(()).unwrap();
    // Let the publisher fill the buffer and block, then read everything.
    std::thread::sleep(Duration::from_millis(300));
    for step in 1..total {
        let action = sub.receive_timeout(SHORT).unwrap().unwrap_or_else(|| panic!("lost step {step}"));
        assert_eq!(action.stamp.step, step);
    }
    let (blocked, undelivered) = sender.join().unwrap();
    assert!(blocked >= Duration::from_millis(250), "publisher should have waited for the reader, took {blocked:?}");
    assert_eq!(undelivered, 0);
}

#[test]
fn a_waiting_subscriber_attaches_when_a_publisher_appears() {
    let d = domain();
    let b = Bus::new(&d, "recorder").unwrap();
    let sub = b.subscriber::<Action>().unwrap();
    let d2 = d.to_string();
    let sender = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(20));
        let a = Bus::new(&d2, "planner").unwrap();
        let mut p = a.publisher::<Action>().unwrap();
        // The subscriber is blocked in a wait; it attaches on the publisher's announcement (or,
        // on an idle machine, on the first sample's notification). A burst larger than its buffer
        // is then lossless. (The burst starts well before the wait's 200 ms signal-check slice.)
        std::thread::sleep(Duration::from_millis(100));
        for step in 0..300 {
            p.publish(&Action {
                stamp: stamp(step),
                setpoints: Setpoints::uniform(1, 20.0, 24.0),
                controller: "c".into(),
            })
            .unwrap();
        }
        std::thread::sleep(Duration::from_millis(300));
        p.raw_undelivered()
    });
    for step in 0..300 {
        assert_eq!(sub.receive_timeout(SHORT).unwrap().expect("no loss").stamp.step, step);
    }
    assert_eq!(sender.join().unwrap(), 0);
}

#[test]
fn client_waiting_for_a_server_wakes_when_it_appears() {
    let d = domain();
    let bus = Bus::new(&d, "planner").unwrap();
    let config = BatchConfig { max_request_floats: 4, max_response_floats: 4 };
    let client = bus.batch_client("rollout", config).unwrap();
    let d2 = d.to_string();
    let server_thread = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(100));
        let b = Bus::new(&d2, "predictor").unwrap();
        let _server = b.batch_server("rollout", config).unwrap();
        std::thread::sleep(Duration::from_millis(500));
    });
    let start = Instant::now();
    assert!(client.wait_for_server(SHORT).unwrap());
    assert!(start.elapsed() < Duration::from_millis(450), "woken by the server's announcement: {:?}", start.elapsed());
    assert_eq!(client.servers(), 1);
    server_thread.join().unwrap();
}

#[test]
fn unbounded_timeouts_do_not_overflow() {
    let d = domain();
    let a = Bus::new(&d, "a").unwrap();
    let sub = a.subscriber::<Observation>().unwrap();
    let mut p = a.publisher::<Observation>().unwrap();
    p.publish(&observation(1)).unwrap();
    assert!(sub.receive_timeout(Duration::MAX).unwrap().is_some());
}

#[test]
fn invalid_names_are_errors() {
    assert!(matches!(Bus::new("", "x"), Err(BusError::InvalidDomain { .. })));
    assert!(matches!(Bus::new("bad/domain", "x"), Err(BusError::InvalidDomain { .. })));
    let d = domain();
    assert!(matches!(Bus::new(&d, &"n".repeat(200)), Err(BusError::InvalidName { .. })));
}

// ---- cross-process tests: the test binary re-runs itself as the child ----

const CHILD_ENV: &str = "MB2C_BUS_TEST_CHILD";

fn spawn_child(test: &str, domain: &str) -> std::process::Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--exact", test, "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, domain)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_child(child: &mut std::process::Child, limit: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > limit {
            child.kill().ok();
            panic!("child did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Child: creates a node with a publisher, sends one message, then dies without cleanup.
#[test]
fn child_crashing_publisher() {
    let Ok(domain) = std::env::var(CHILD_ENV) else {
        return;
    };
    let bus = Bus::new(&domain, "crashy").unwrap();
    let mut p = bus.publisher::<Observation>().unwrap();
    p.publish(&observation(1)).unwrap();
    std::process::abort();
}

#[test]
fn dead_nodes_of_a_crashed_process_are_cleaned_up() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let d = domain();
    let mut child = spawn_child("child_crashing_publisher", &d);
    let status = wait_child(&mut child, Duration::from_secs(20));
    assert!(!status.success(), "the child aborts");
    let report = cleanup_domain(&d).unwrap();
    assert_eq!(report.alive_nodes, 0, "{report:?}");
    assert!(report.dead_nodes_removed >= 1, "{report:?}");
    // After cleanup the topic works again in the same domain.
    let bus = Bus::new(&d, "fresh").unwrap();
    let sub = bus.subscriber::<Observation>().unwrap();
    let mut p = bus.publisher::<Observation>().unwrap();
    p.publish(&observation(2)).unwrap();
    assert_eq!(sub.receive_timeout(SHORT).unwrap().unwrap().stamp.step, 2);
    drop((sub, p, bus));
    let again = cleanup_domain(&d).unwrap();
    assert_eq!((again.alive_nodes, again.dead_nodes_removed), (0, 0), "{again:?}");
    assert!(again.management_segment_removed, "{again:?}");
    let leftovers: Vec<_> = std::fs::read_dir("/dev/shm")
        .map(|dir| dir.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    assert!(!leftovers.iter().any(|f| f.starts_with(&*d)), "left in /dev/shm: {leftovers:?}");
}

/// Child: sends one episode end, says so on stdout, and lives on for `MB2C_BUS_TEST_LINGER_MS`.
#[test]
fn child_sending_one_end() {
    let Ok(domain) = std::env::var(CHILD_ENV) else {
        return;
    };
    let linger: u64 = std::env::var("MB2C_BUS_TEST_LINGER_MS").unwrap().parse().unwrap();
    let bus = Bus::new(&domain, "sender").unwrap();
    let mut p = bus.publisher::<EpisodeEvent>().unwrap();
    p.publish(&EpisodeEvent { stamp: stamp(191), kind: EpisodeEventKind::End, kpis: None, reason: None }).unwrap();
    use std::io::Write;
    println!("SENT");
    std::io::stdout().flush().unwrap();
    std::thread::sleep(Duration::from_millis(linger));
}

/// What a subscriber that was not reading when a new publisher sent gets later: the sample while
/// the publisher lives; nothing once the publisher's process has exited, because the subscriber
/// maps its segment only when it first reads (the crate docs' "Connections"; the launcher reads
/// the episode's end back from the recording for that case: `services/mb2c/src/launch.rs`).
#[test]
fn an_unattached_subscriber_gets_a_sample_while_its_publisher_lives_and_not_after() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    use std::io::BufRead;
    for (linger_ms, alive) in [(2000, true), (0, false)] {
        let d = domain();
        let bus = Bus::new(&d, "reader").unwrap();
        let sub = bus.subscriber::<EpisodeEvent>().unwrap();
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "child_sending_one_end", "--nocapture", "--test-threads=1"])
            .env(CHILD_ENV, &*d)
            .env("MB2C_BUS_TEST_LINGER_MS", linger_ms.to_string())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // libtest prints the child's line after its own "test … ", so the line ends with it.
        let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
        let said: Vec<String> = lines.by_ref().map_while(Result::ok).take_while(|l| !l.ends_with("SENT")).collect();
        if !alive {
            let rest: Vec<String> = lines.by_ref().map_while(Result::ok).collect();
            assert!(wait_child(&mut child, Duration::from_secs(20)).success(), "child: {said:?} {rest:?}");
        } else {
            std::thread::sleep(Duration::from_millis(100));
        }
        let got = sub.receive_timeout(Duration::from_millis(500)).unwrap();
        if alive {
            assert!(child.try_wait().unwrap().is_none(), "the publisher was to be alive when the subscriber read");
        }
        let rest: Vec<String> = lines.map_while(Result::ok).collect();
        assert!(wait_child(&mut child, Duration::from_secs(20)).success(), "child: {said:?} {rest:?}");
        assert!(child.wait().unwrap().success());
        assert_eq!(got.is_some(), alive, "publisher alive: {alive}; received: {got:?}");
    }
}

/// Child: blocks in a long receive and must come back with TerminationRequested on SIGTERM.
#[test]
fn child_waiting_for_sigterm() {
    let Ok(domain) = std::env::var(CHILD_ENV) else {
        return;
    };
    let bus = Bus::new(&domain, "waiter").unwrap();
    let sub = bus.subscriber::<Action>().unwrap();
    let mut ready = bus.publisher::<EpisodeEvent>().unwrap();
    ready.publish(&EpisodeEvent { stamp: stamp(0), kind: EpisodeEventKind::Start, kpis: None, reason: None }).unwrap();
    let start = Instant::now();
    let err = sub.receive_timeout(Duration::from_secs(30)).unwrap_err();
    assert!(err.is_termination(), "{err}");
    assert!(bus.termination_requested());
    assert!(start.elapsed() < Duration::from_secs(10));
    // Non-blocking calls still work after the signal: a service can publish its last words.
    assert!(sub.try_receive().unwrap().is_none());
}

#[test]
fn sigterm_ends_a_blocking_wait_cleanly() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let d = domain();
    // The child announces on `episode` that it is about to block.
    let bus = Bus::new(&d, "parent").unwrap();
    let ready = bus.subscriber::<EpisodeEvent>().unwrap();
    let mut child = spawn_child("child_waiting_for_sigterm", &d);
    let announced = ready.receive_timeout(Duration::from_secs(20)).unwrap();
    assert!(announced.is_some(), "child never announced itself");
    std::thread::sleep(Duration::from_millis(100));
    let sent = Instant::now();
    let kill = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let status = wait_child(&mut child, Duration::from_secs(10));
    let output = child.wait_with_output().unwrap();
    assert!(
        status.success(),
        "child failed: {}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(sent.elapsed() < Duration::from_secs(3), "took {:?}", sent.elapsed());
}

/// iceoryx2 0.10 creates a domain's management segment world-writable (0666, hard-coded); the
/// bus takes it back to owner-only, and cleaning the domain up removes every file of it.
#[test]
fn no_file_of_a_domain_is_world_writable_and_cleanup_removes_them_all() {
    use std::os::unix::fs::PermissionsExt;
    let domain = domain();
    let bus = Bus::new(&domain, "perm").unwrap();
    let _publisher = bus.publisher::<Observation>().unwrap();
    let files = domain_files(&domain);
    assert!(files.iter().any(|f| f.to_string_lossy().ends_with("global_mgmt")), "{files:?}");
    for file in &files {
        let mode = std::fs::metadata(file).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode & 0o002, 0, "{} is world-writable ({mode:o})", file.display());
    }
    drop(_publisher);
    drop(bus);
    cleanup_domain(&domain).unwrap();
    assert_eq!(domain_files(&domain), Vec::<std::path::PathBuf>::new());
}

/// Bytes of the files in /dev/shm whose names start with `prefix` (apparent sizes: iceoryx2's
/// segments are sparse files).
fn shm_bytes(prefix: &str) -> u64 {
    std::fs::read_dir("/dev/shm")
        .map(|dir| {
            dir.flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.len())
                .sum()
        })
        .unwrap_or(0)
}

/// Issue 15: samples or horizons of 10⁶–10⁸ made the predictor leave sparse segment files of
/// 19 GB–48 TB apparent size in /dev/shm. An oversized batch is refused before anything exists.
#[test]
fn an_oversized_batch_is_refused_before_any_shared_memory_exists() {
    let d = domain();
    let bus = Bus::new(&d, "predictor").unwrap();
    let before = shm_bytes(&d);
    // 10⁸ samples × 20 steps × 25 values: the response of the issue's `samples = 100000000`.
    let huge = BatchConfig { max_request_floats: 16, max_response_floats: 100_000_000 * 20 * 25 };
    let err = bus.batch_server("rollout", huge).unwrap_err();
    assert!(matches!(err, BusError::SegmentTooLarge { port: "server", .. }), "{err}");
    assert!(err.to_string().contains("rollout") && err.to_string().contains("limited to"), "{err}");
    let err = bus
        .batch_client("rollout", BatchConfig { max_request_floats: usize::MAX, max_response_floats: 16 })
        .unwrap_err();
    assert!(matches!(err, BusError::SegmentTooLarge { port: "client", .. }), "{err}");
    assert_eq!(shm_bytes(&d), before, "nothing was created for the refused ports");
}

/// The segment estimate of the bus's size check (`qos::BATCH_SEGMENT_SLOTS` payloads per port)
/// covers what iceoryx2 really creates for a batch server's and a client's payloads.
#[test]
fn batch_segment_size_matches_the_estimate() {
    let d = domain();
    let bus = Bus::new(&d, "predictor").unwrap();
    let floats = 1 << 20;
    let before = shm_bytes(&d);
    let server =
        bus.batch_server("rollout", BatchConfig { max_request_floats: 16, max_response_floats: floats }).unwrap();
    let with_server = shm_bytes(&d) - before;
    let client =
        bus.batch_client("rollout", BatchConfig { max_request_floats: floats, max_response_floats: 16 }).unwrap();
    let with_client = shm_bytes(&d) - before - with_server;
    let payload = 4 * floats as u64;
    for (port, bytes) in [("server", with_server), ("client", with_client)] {
        assert!(bytes >= payload, "{port}: {bytes} bytes for a payload of {payload}");
        assert!(
            bytes <= payload * qos::BATCH_SEGMENT_SLOTS + (1 << 20),
            "{port}: {bytes} bytes, more than the estimate"
        );
    }
    drop((server, client));
}
