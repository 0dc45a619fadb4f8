//! Encode/decode cost of a 5-zone `Observation`, the most frequent bus message.
use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_msgs::*;
use std::hint::black_box;

fn observation() -> Observation {
    let zones = 5;
    Observation {
        stamp: Stamp { run_id: "bench-run".into(), step: 1234, sim_time_s: 1234 * 900 },
        zones: vec![
            ZoneState {
                air_temperature_c: 21.3,
                relative_humidity_pct: 41.0,
                pmv: -0.2,
                heating_kwh: 0.4,
                cooling_kwh: 0.0
            };
            zones
        ],
        environment: EnvironmentStep {
            environment: Environment { outdoor_temperature_c: 2.0, ..Default::default() },
            occupied: vec![true; zones],
        },
        occupants: vec![4.0; zones],
        hvac_electricity_kwh: 1.2,
        applied: Setpoints::uniform(zones, 21.1, 23.3),
        fallback: false,
    }
}

fn bench(c: &mut Criterion) {
    let obs = observation();
    let bytes = mb2c_codec::encode(&obs).unwrap();
    let mut buf = vec![0u8; bytes.len()];
    let mut group = c.benchmark_group(format!("observation_5_zones_{}B", bytes.len()));
    group.bench_function("encoded_size", |b| b.iter(|| mb2c_codec::encoded_size(black_box(&obs)).unwrap()));
    group.bench_function("encode_into_slice", |b| {
        b.iter(|| mb2c_codec::encode_into_slice(black_box(&obs), black_box(&mut buf)).unwrap())
    });
    group.bench_function("encode_vec", |b| b.iter(|| mb2c_codec::encode(black_box(&obs)).unwrap()));
    group.bench_function("decode", |b| b.iter(|| mb2c_codec::decode::<Observation>(black_box(&bytes)).unwrap()));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
