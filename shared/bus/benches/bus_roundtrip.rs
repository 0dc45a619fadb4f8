//! Cross-process round trips over the bus, event-driven on both sides (no spinning).
//!
//! `cargo bench -p mb2c-bus --bench bus_roundtrip` — the binary re-runs itself as the echo peer
//! (`MB2C_BUS_BENCH_PEER=<domain>:<case>`). Cases:
//! - `obs_action`: typed `Observation` (5 zones) → peer → typed `Action` back;
//! - `batch_2mb_rr`: 2 MiB `[f32]` request (written in place) → peer copies it into a 2 MiB
//!   response (in place) → read in place (request-response, the planner↔predictor path);
//! - `batch_2mb_pubsub`: the same bytes as a pair of raw pub/sub topics with events (the
//!   alternative design), for comparison.
//!
//! Prints median (= p50), p90, p99, min, max and the p10–p90 spread of the round-trip time.

use mb2c_bus::*;
use mb2c_msgs::*;
use std::time::{Duration, Instant};

const PEER_ENV: &str = "MB2C_BUS_BENCH_PEER";
const TIMEOUT: Duration = Duration::from_secs(10);
const BATCH_FLOATS: usize = 2 * 1024 * 1024 / 4;

fn observation(step: u64) -> Observation {
    Observation {
        stamp: Stamp { run_id: "bench".into(), step, sim_time_s: step * 900 },
        zones: vec![ZoneState { air_temperature_c: 21.0, relative_humidity_pct: 40.0, ..Default::default() }; 5],
        environment: EnvironmentStep { environment: Environment::default(), occupied: vec![true; 5] },
        occupants: vec![3.0; 5],
        hvac_electricity_kwh: 1.0,
        applied: Setpoints::uniform(5, 21.1, 23.3),
        fallback: false,
    }
}

const REQ: RawTopic = RawTopic { topic: "bench/request", type_name: "bench::Bytes", schema_version: 1 };
const RESP: RawTopic = RawTopic { topic: "bench/response", type_name: "bench::Bytes", schema_version: 1 };

fn peer(domain: &str, case: &str) {
    let bus = Bus::new(domain, "echo").expect("peer bus");
    let mut ready = bus.publisher::<EpisodeEvent>().unwrap();
    let announce = |ready: &mut Publisher<EpisodeEvent>| {
        ready
            .publish(&EpisodeEvent { stamp: Stamp::default(), kind: EpisodeEventKind::Start, kpis: None, reason: None })
            .unwrap();
    };
    match case {
        "obs_action" => {
            let obs = bus.subscriber::<Observation>().unwrap();
            let mut action = bus.publisher::<Action>().unwrap();
            announce(&mut ready);
            while let Ok(Some(o)) = obs.receive_timeout(TIMEOUT) {
                let a = Action { stamp: o.stamp, setpoints: o.applied, controller: "echo".into() };
                action.publish(&a).unwrap();
            }
        }
        "batch_2mb_rr" | "batch_2mb_rr_uninit" => {
            let zeroed = case == "batch_2mb_rr";
            let server = bus
                .batch_server(
                    "bench/rollout",
                    BatchConfig { max_request_floats: BATCH_FLOATS, max_response_floats: BATCH_FLOATS },
                )
                .unwrap();
            announce(&mut ready);
            while let Ok(Some(request)) = server.receive_timeout(TIMEOUT) {
                if zeroed {
                    let mut response = request.loan_response(request.data().len()).unwrap();
                    response.payload_mut().copy_from_slice(request.data());
                    response.send().unwrap();
                } else {
                    let response = request.loan_response_uninit(request.data().len()).unwrap();
                    response.write_from_slice(request.data()).unwrap().send().unwrap();
                }
            }
        }
        "batch_2mb_pubsub" => {
            let requests = bus.raw_subscriber(REQ).unwrap();
            let mut responses = bus.raw_publisher(RESP).unwrap();
            announce(&mut ready);
            while let Ok(Some(sample)) = requests.receive_timeout(TIMEOUT) {
                responses.publish_bytes(sample.bytes(), sample.header()).unwrap();
            }
        }
        other => panic!("unknown case {other}"),
    }
}

struct Stats {
    samples: Vec<Duration>,
}

impl Stats {
    fn pct(&self, p: f64) -> Duration {
        let i = ((self.samples.len() - 1) as f64 * p).round() as usize;
        self.samples[i]
    }
    fn print(&mut self, name: &str, extra: &str) {
        self.samples.sort_unstable();
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        println!(
            "{name:<18} n={:<5} median(p50)={:>8.1} µs  p90={:>8.1} µs  p99={:>8.1} µs  min={:>8.1} µs  max={:>9.1} µs  spread(p90-p10)={:>7.1} µs{extra}",
            self.samples.len(),
            us(self.pct(0.5)),
            us(self.pct(0.9)),
            us(self.pct(0.99)),
            us(self.samples[0]),
            us(*self.samples.last().unwrap()),
            us(self.pct(0.9)) - us(self.pct(0.1)),
        );
    }
}

fn run_case(case: &str, iterations: usize, warmup: usize) {
    let domain = format!("bench{}_{case}_", std::process::id());
    let _ = cleanup_domain(&domain);
    let mut stats = Stats { samples: Vec::with_capacity(iterations) };
    let mut child;
    let extra;
    // Every port of the driver lives in this block, so that the domain can be cleaned after it.
    {
        let bus = Bus::new(&domain, "driver").unwrap();
        let ready = bus.subscriber::<EpisodeEvent>().unwrap();
        child = std::process::Command::new(std::env::current_exe().unwrap())
            .env(PEER_ENV, format!("{domain}:{case}"))
            .spawn()
            .unwrap();
        match case {
            "obs_action" => {
                let mut obs = bus.publisher::<Observation>().unwrap();
                let action = bus.subscriber::<Action>().unwrap();
                ready.receive_timeout(TIMEOUT).unwrap().expect("peer ready");
                let message = observation(1);
                extra = format!("  ({} B obs)", mb2c_codec::encoded_size(&message).unwrap());
                for i in 0..warmup + iterations {
                    let start = Instant::now();
                    obs.publish(&message).unwrap();
                    let reply = action.receive_timeout(TIMEOUT).unwrap().expect("action");
                    let rtt = start.elapsed();
                    assert_eq!(reply.setpoints, message.applied);
                    if i >= warmup {
                        stats.samples.push(rtt);
                    }
                }
            }
            "batch_2mb_rr" | "batch_2mb_rr_uninit" => {
                let zeroed = case == "batch_2mb_rr";
                let config = BatchConfig { max_request_floats: BATCH_FLOATS, max_response_floats: BATCH_FLOATS };
                let mut client = bus.batch_client("bench/rollout", config).unwrap();
                ready.receive_timeout(TIMEOUT).unwrap().expect("peer ready");
                assert!(client.wait_for_server(TIMEOUT).unwrap());
                let source: Vec<f32> = (0..BATCH_FLOATS).map(|i| i as f32).collect();
                let mut loan_ns = Vec::new();
                for i in 0..warmup + iterations {
                    let start = Instant::now();
                    let loaned;
                    if zeroed {
                        let mut loan = client.loan_request(RolloutHeader::default(), BATCH_FLOATS).unwrap();
                        loaned = start.elapsed();
                        loan.payload_mut().copy_from_slice(&source);
                        loan.send().unwrap();
                    } else {
                        let loan = client.loan_request_uninit(RolloutHeader::default(), BATCH_FLOATS).unwrap();
                        loaned = start.elapsed();
                        loan.write_from_slice(&source).unwrap().send().unwrap();
                    }
                    let response = client.receive_response_timeout(TIMEOUT).unwrap().expect("response");
                    let checksum = response.data()[BATCH_FLOATS - 1];
                    drop(response);
                    let rtt = start.elapsed();
                    assert_eq!(checksum, (BATCH_FLOATS - 1) as f32);
                    if i >= warmup {
                        stats.samples.push(rtt);
                        loan_ns.push(loaned);
                    }
                }
                loan_ns.sort_unstable();
                let kind = if zeroed { "zeroed" } else { "uninit" };
                extra = format!(
                    "  (2 MiB each way; {kind} loan p50 {:.1} µs)",
                    loan_ns[loan_ns.len() / 2].as_secs_f64() * 1e6
                );
            }
            "batch_2mb_pubsub" => {
                let mut requests = bus.raw_publisher(REQ).unwrap();
                let responses = bus.raw_subscriber(RESP).unwrap();
                ready.receive_timeout(TIMEOUT).unwrap().expect("peer ready");
                let source: Vec<u8> = (0..BATCH_FLOATS * 4).map(|i| i as u8).collect();
                for i in 0..warmup + iterations {
                    let start = Instant::now();
                    requests.publish_bytes(&source, MsgHeader { seq: i as u64, publish_time_ns: 0 }).unwrap();
                    let sample = responses.receive_timeout(TIMEOUT).unwrap().expect("response");
                    let last = sample.bytes()[source.len() - 1];
                    drop(sample);
                    let rtt = start.elapsed();
                    assert_eq!(last, source[source.len() - 1]);
                    if i >= warmup {
                        stats.samples.push(rtt);
                    }
                }
                extra = "  (2 MiB each way)".into();
            }
            _ => unreachable!(),
        }
    }
    // The peer exits when its receive times out; do not wait for that.
    let _ = child.kill();
    let _ = child.wait();
    let _ = cleanup_domain(&domain);
    stats.print(case, &extra);
}

fn main() {
    if let Ok(spec) = std::env::var(PEER_ENV) {
        let (domain, case) = spec.rsplit_once(':').expect("domain:case");
        peer(domain, case);
        return;
    }
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing: run a short smoke pass.
    let full = std::env::args().any(|a| a == "--bench");
    let (n, warmup, n_big) = if full { (5000, 500, 500) } else { (50, 5, 10) };
    println!("bus round trips, two processes, event-driven waits (shared 2-core machine: numbers are noisy)");
    run_case("obs_action", n, warmup);
    run_case("batch_2mb_rr", n_big, warmup.min(50));
    run_case("batch_2mb_rr_uninit", n_big, warmup.min(50));
    run_case("batch_2mb_pubsub", n_big, warmup.min(50));
}
