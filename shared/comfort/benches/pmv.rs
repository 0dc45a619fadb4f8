//! PMV runs for every zone at every step (and in model-based rollouts): its cost per call.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_comfort::{PmvInputs, dynamic_clothing_ashrae55, pmv_ppd, psychrometrics};

fn bench(c: &mut Criterion) {
    let mut inputs = PmvInputs {
        air_temperature_c: 22.0,
        mean_radiant_temperature_c: 21.0,
        air_speed_m_s: 0.137,
        relative_humidity_pct: 40.0,
        metabolic_rate_met: 1.2,
        clothing_clo: dynamic_clothing_ashrae55(-3.0),
        external_work_met: 0.0,
    };
    let mut k = 0u32;
    c.bench_function("pmv_ppd", |b| {
        b.iter(|| {
            // Vary the temperature so that the iteration count is typical, not a cached best case.
            k = (k + 1) % 64;
            inputs.air_temperature_c = 18.0 + f64::from(k) * 0.15;
            pmv_ppd(black_box(&inputs)).unwrap()
        })
    });
    c.bench_function("saturation_vapour_pressure", |b| {
        b.iter(|| psychrometrics::saturation_vapour_pressure_pa(black_box(21.3)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
