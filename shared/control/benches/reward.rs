//! The reward is evaluated for every sample and horizon step of a planner (1000 × 20 per decision
//! with the paper's MPPI): its cost per 5-zone state, and of a whole decision's worth.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_control::{Reward, RewardF32};

fn bench(c: &mut Criterion) {
    let reward = RewardF32::new(&Reward::PAPER);
    let state: Vec<f32> = (0..25).map(|i| (i as f32 * 0.37).sin()).collect();
    let occupied = [true, false, true, true, false];
    c.bench_function("reward_f32_5_zones", |b| b.iter(|| reward.step(black_box(&state), black_box(&occupied))));
    let states: Vec<f32> = (0..25 * 1000 * 20).map(|i| (i as f32 * 0.013).sin()).collect();
    c.bench_function("reward_f32_1000_samples_x_20_steps", |b| {
        b.iter(|| {
            let mut total = 0.0f32;
            for s in states.chunks_exact(25) {
                total += reward.step(s, &occupied);
            }
            black_box(total)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
