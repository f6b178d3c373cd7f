//! What the loss tests share: a seeded generator, the small networks they differentiate,
//! and the finite-difference tolerance.

use rand::SeedableRng;
use taac_train::learner::Common;

/// The generator every loss test seeds.
pub fn rng(seed: u64) -> rand_xoshiro::Xoshiro256PlusPlus {
    rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// Observation 3, action 2, hidden (8, 8), gamma 0.9, raw rewards: small enough for
/// finite differences in f32, large enough that every code path runs.
pub fn small() -> Common {
    Common {
        obs_dim: 3,
        act_dim: 2,
        hidden: vec![8, 8],
        lr: 1e-3,
        gamma: 0.9,
        tau: 0.005,
        log_std_range: (-5.0, 2.0),
        target_entropy: -2.0,
        reward_clip: None,
    }
}

/// An analytic derivative against its central difference (f32, step 1e-3).
pub fn close(analytic: f32, numeric: f32, what: &str) {
    assert!(
        (analytic - numeric).abs() < 2e-4 + 2e-3 * numeric.abs(),
        "{what}: analytic {analytic} vs numeric {numeric}"
    );
}
