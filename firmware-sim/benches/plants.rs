//! Raw steps per second of every built-in plant through the `Env` interface (action
//! checks, scaling and time limit included), with a fixed pseudo-random action stream and
//! resets when an episode ends.
//!
//! `cargo bench -p firmware-sim --bench plants`

#![allow(missing_docs)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    g.throughput(Throughput::Elements(1));
    for (name, _) in firmware_sim::list() {
        let mut env = firmware_sim::make(name).unwrap();
        let spec = env.spec().clone();
        let mut obs = vec![0.0f32; spec.obs_dim];
        let mut action = vec![0.0f32; spec.act_dim()];
        let mut seed = 0u64;
        env.reset(seed, &mut obs).unwrap();
        let mut x = 0x1234_5678u32;
        g.bench_function(name, |b| {
            b.iter(|| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                action[0] = (x as f32 / u32::MAX as f32) * 2.0 - 1.0;
                let step = env.step(black_box(&action), &mut obs).unwrap();
                if step.terminated || step.truncated {
                    seed += 1;
                    env.reset(seed, &mut obs).unwrap();
                }
                step.reward
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
