//! `taac-train bench`: the time of one gradient update beside the bound set by its
//! floating-point work at the GEMM speed measured in the same run.

use crate::learner::Common;
use crate::repeat::Repeat;
use crate::replay::{Replay, Transition};
use crate::sac::{Sac, SacConfig};
use crate::taac::{Taac, TaacConfig, Target};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use rand::{RngExt as _, SeedableRng};
use std::time::Instant;

/// One row of the bench's table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// What was measured.
    pub name: String,
    /// Median seconds per update.
    pub seconds: f64,
    /// Floating-point operations of its matrix products.
    pub flops: f64,
    /// `flops` at the measured GEMM speed, in seconds.
    pub bound_seconds: f64,
}

impl Row {
    /// Updates per second.
    pub fn per_second(&self) -> f64 {
        1.0 / self.seconds
    }

    /// Share of the bound reached.
    pub fn efficiency(&self) -> f64 {
        self.bound_seconds / self.seconds
    }
}

/// Median of the per-call times of `reps` calls of `f`, after `warmup` calls.
fn median_time(warmup: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..warmup {
        f();
    }
    let mut times: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[reps / 2]
}

/// Single-threaded f32 GEMM speed at 256 x 256 x 256, in FLOP/s.
pub fn gemm_flops_per_second() -> f64 {
    let a = Mat::<f32>::from_fn(256, 256, |i, j| ((i * 7 + j) % 13) as f32 * 0.01);
    let b = Mat::<f32>::from_fn(256, 256, |i, j| ((i + 3 * j) % 11) as f32 * 0.01);
    let mut c = Mat::<f32>::zeros(256, 256);
    let t = median_time(20, 200, || {
        matmul(
            c.as_mut(),
            Accum::Replace,
            a.as_ref(),
            b.as_ref(),
            1.0,
            Par::Seq,
        );
        std::hint::black_box(&c);
    });
    2.0 * 256f64.powi(3) / t
}

/// SAC-shaped work: obs 3, act 1, hidden (256, 256), batch 256, twin critics and targets.
pub fn sac_update(gemm: f64, updates: usize) -> Row {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
    let config = SacConfig {
        common: Common {
            obs_dim: 3,
            act_dim: 1,
            hidden: vec![256, 256],
            lr: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            log_std_range: (-20.0, 2.0),
            target_entropy: -1.0,
            reward_clip: Some(5.0),
        },
        batch: 256,
        repeat: Repeat::Never,
        target_repeat_entropy: 0.0,
    };
    let mut sac = Sac::new(config, &mut rng);
    let replay = pendulum_like_replay(&mut rng);
    let mut batch = replay.batch(256, 1);
    let seconds = median_time(10, updates, || {
        replay.sample(&mut batch, &mut rng);
        std::hint::black_box(sac.update(&batch, &mut rng));
    });
    let flops = sac.update_flops();
    Row {
        name: "SAC update (obs 3, act 1, (256, 256), batch 256, twin critics + targets)".into(),
        seconds,
        flops,
        bound_seconds: flops / gemm,
    }
}

/// TAAC-shaped work: the same networks on 256 segments of T = 4 (1024 rows), with the
/// projection of `a_prev`, both switch options valued by critics and targets.
pub fn taac_update(gemm: f64, updates: usize) -> Row {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    let config = TaacConfig {
        common: Common {
            obs_dim: 3,
            act_dim: 1,
            hidden: vec![256, 256],
            lr: 1e-4,
            gamma: 0.99,
            tau: 0.005,
            log_std_range: (-20.0, 2.0),
            target_entropy: crate::entropy::continuous(1, 0.1) as f32,
            reward_clip: Some(5.0),
        },
        segments: 256,
        length: 4,
        target_beta_entropy: crate::entropy::discrete(2, 0.05) as f32,
        advantage_clip: false,
        target: Target::CompareThrough,
    };
    let mut taac = Taac::new(config, &mut rng);
    let replay = pendulum_like_replay(&mut rng);
    let mut batch = replay.batch(256, 4);
    let seconds = median_time(3, updates.div_ceil(4).max(1), || {
        replay.sample(&mut batch, &mut rng);
        std::hint::black_box(taac.update(&batch, &mut rng));
    });
    let flops = taac.update_flops();
    Row {
        name: "TAAC update (same, 256 segments of T = 4)".into(),
        seconds,
        flops,
        bound_seconds: flops / gemm,
    }
}

/// 5000 steps of random Pendulum-shaped transitions with episode ends.
fn pendulum_like_replay(rng: &mut impl rand::Rng) -> Replay {
    let mut replay = Replay::new(1, 10_000, 3, 1);
    let mut prev = [0.0f32];
    for t in 0..5_000 {
        let obs = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-8.0..8.0),
        ];
        let next = [obs[0] * 0.9, obs[1] * 0.9, obs[2] * 0.9];
        let switched = rng.random::<bool>();
        let action = if switched {
            [rng.random_range(-1.0..1.0)]
        } else {
            prev
        };
        let truncated = t % 200 == 199;
        replay.push(
            0,
            &Transition {
                obs: &obs,
                prev_action: &prev,
                action: &action,
                switched,
                reward: -(obs[2] * obs[2]) * 0.1,
                terminated: false,
                truncated,
                next_obs: &next,
                frames: 1,
            },
        );
        prev = if truncated { [0.0] } else { action };
    }
    replay
}
