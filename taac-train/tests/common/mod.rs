//! What the loss tests share: a seeded generator, the small networks they differentiate,
//! the finite-difference tolerance and the critic-gradient check.

use rand::SeedableRng;
use taac_train::learner::Common;
use taac_train::nn::Mlp;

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

/// The critic loss's gradient in the first and the last weight of every layer of both
/// replicas against central differences. `critics` picks the replicas out of a learner;
/// `loss` computes its gradients on a fixed batch (and seed) and returns the critic loss.
pub fn check_critic_gradient<L: Clone>(
    learner: &L,
    critics: fn(&mut L) -> &mut [Mlp; 2],
    loss: impl Fn(&mut L) -> f32,
    label: &str,
) {
    let mut base = learner.clone();
    loss(&mut base);
    let h = 1e-3;
    for k in 0..2 {
        for l in 0..critics(&mut base)[k].layers.len() {
            let (rows, cols) = critics(&mut base)[k].layers[l].w.shape();
            for (i, j) in [(0, 0), (rows - 1, cols - 1)] {
                let at = |delta: f32| {
                    let mut s = learner.clone();
                    critics(&mut s)[k].layers[l].w[(i, j)] += delta;
                    loss(&mut s)
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                close(
                    critics(&mut base)[k].layers[l].grad_w[(i, j)],
                    fd,
                    &format!("{label}critic {k} layer {l} w[{i}][{j}]"),
                );
            }
        }
    }
}
