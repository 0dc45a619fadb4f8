//! MCAP write throughput for realistic observation messages (5 zones, the exact bincode bytes
//! the bus carries), with the writer's 2 s time-based flush active.
//!
//! `cargo bench -p mb2c-recording --bench write_throughput` — prints messages/s and MB/s
//! (payload bytes) as median and min–max over 5 runs, for the synchronous writer and for the
//! background writer (queue of 256).

use mb2c_msgs::*;
use mb2c_recording::*;
use std::time::Instant;

fn observation(step: u64) -> Observation {
    Observation {
        stamp: Stamp { run_id: "bench-run".into(), step, sim_time_s: step * 900 },
        zones: (0..5)
            .map(|z| ZoneState {
                air_temperature_c: 20.0 + (step % 97) as f64 * 0.05 + z as f64 * 0.3,
                relative_humidity_pct: 35.0 + (step % 13) as f64,
                pmv: -0.4 + (step % 11) as f64 * 0.07,
                heating_kwh: (step % 7) as f64 * 0.11,
                cooling_kwh: (step % 5) as f64 * 0.07,
            })
            .collect(),
        environment: EnvironmentStep {
            environment: Environment {
                outdoor_temperature_c: -5.0 + (step % 200) as f64 * 0.1,
                outdoor_relative_humidity_pct: 70.0,
                diffuse_solar_w_m2: (step % 50) as f64,
                direct_solar_w_m2: (step % 300) as f64,
                solar_altitude_deg: (step % 90) as f64 - 20.0,
                wind_speed_m_s: 3.2,
                wind_direction_deg: 180.0,
            },
            occupied: (0..5).map(|z| !(step + z).is_multiple_of(3)).collect(),
        },
        occupants: vec![4.0; 5],
        hvac_electricity_kwh: 1.3,
        applied: Setpoints::uniform(5, 21.1, 23.3),
        fallback: false,
    }
}

fn run(messages: u64, background: bool, payloads: &[Vec<u8>], dir: &std::path::Path) -> (f64, f64) {
    let path = dir.join(if background { "bench-bg.mcap" } else { "bench.mcap" });
    let writer = RecordingWriter::create(&path, &RunMetadata::default()).unwrap();
    let start = Instant::now();
    let mut bytes = 0u64;
    if background {
        let mut w = BackgroundWriter::spawn(writer, 256).unwrap();
        for i in 0..messages {
            let p = &payloads[(i % payloads.len() as u64) as usize];
            w.write_raw("obs", i, i, i, p).unwrap();
            bytes += p.len() as u64;
        }
        w.finish().unwrap();
    } else {
        let mut w = writer;
        for i in 0..messages {
            let p = &payloads[(i % payloads.len() as u64) as usize];
            w.write_raw("obs", i, i, i, p).unwrap();
            bytes += p.len() as u64;
        }
        w.finish().unwrap();
    }
    let seconds = start.elapsed().as_secs_f64();
    let file = std::fs::metadata(&path).unwrap().len();
    let _ = std::fs::remove_file(&path);
    eprintln!("    {messages} messages, {bytes} payload bytes -> {file} bytes on disk in {seconds:.3} s");
    (messages as f64 / seconds, bytes as f64 / seconds / 1e6)
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let (messages, runs) = if full { (500_000, 5) } else { (2_000, 1) };
    let payloads: Vec<Vec<u8>> = (0..1024).map(|s| mb2c_codec::encode(&observation(s)).unwrap()).collect();
    let dir = std::env::temp_dir().join(format!("mb2c-recording-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    println!(
        "MCAP write throughput, {}-byte observations, zstd chunks, flush every 2 s (shared 2-core machine: numbers are noisy)",
        payloads[0].len()
    );
    for background in [false, true] {
        let mut results: Vec<(f64, f64)> = (0..runs).map(|_| run(messages, background, &payloads, &dir)).collect();
        results.sort_by(|a, b| a.0.total_cmp(&b.0));
        let median = results[results.len() / 2];
        println!(
            "{:<11} median {:>9.0} msg/s {:>7.1} MB/s   (min {:.0} / max {:.0} msg/s over {runs} runs)",
            if background { "background" } else { "sync" },
            median.0,
            median.1,
            results[0].0,
            results[results.len() - 1].0
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
