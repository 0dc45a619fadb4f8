//! Cost of the per-step weather work of a simulator: one `Epw::sample` (which includes the sun
//! position) and the Perez irradiance of the four facades and the roof.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_weather::Epw;
use mb2c_weather::solar::{PerezSky, surface_irradiance_with_sky};

fn bench(c: &mut Criterion) {
    let epw = Epw::builtin("chicago").expect("built-in weather");
    c.bench_function("epw_parse_chicago", |b| b.iter(|| Epw::builtin(black_box("chicago")).unwrap()));
    let mut t = 0.0;
    c.bench_function("epw_sample", |b| {
        b.iter(|| {
            t = (t + 0.25) % 8760.0;
            epw.sample(black_box(t))
        })
    });
    let s = epw.sample(4000.25);
    let elevation = epw.location().elevation_m;
    c.bench_function("perez_five_surfaces", |b| {
        b.iter(|| {
            let sky = PerezSky::new(&s.sun, s.direct_normal_w_m2, s.diffuse_horizontal_w_m2, elevation);
            let mut total = 0.0;
            for (tilt, azimuth) in [(90.0, 0.0), (90.0, 90.0), (90.0, 180.0), (90.0, 270.0), (0.0, 180.0)] {
                total += surface_irradiance_with_sky(
                    &s.sun,
                    &sky,
                    s.direct_normal_w_m2,
                    s.global_horizontal_w_m2,
                    tilt,
                    azimuth,
                    0.2,
                )
                .total;
            }
            black_box(total)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
