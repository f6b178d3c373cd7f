//! Finite-difference checks of SAC's losses with respect to the networks: the critic
//! regression for a critic weight, the actor loss (through the critics' action input and
//! the squashed Gaussian) for actor weights. Same noise in every evaluation (a re-seeded
//! generator); f32 losses, central differences with h = 1e-3: tolerance 2e-3 relative
//! plus 2e-4 absolute.

use rand::{RngExt as _, SeedableRng};
use taac_train::replay::{Replay, SegmentBatch, Transition};
use taac_train::sac::{Sac, SacConfig};

fn rng(seed: u64) -> rand_xoshiro::Xoshiro256PlusPlus {
    rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed)
}

fn setup() -> (Sac, SegmentBatch) {
    let config = SacConfig {
        obs_dim: 3,
        act_dim: 2,
        hidden: vec![8, 8],
        batch: 6,
        lr: 1e-3,
        gamma: 0.9,
        tau: 0.005,
        log_std_range: (-5.0, 2.0),
        target_entropy: -2.0,
        reward_clip: None,
    };
    let mut g = rng(1);
    let mut sac = Sac::new(config, &mut g);
    // make the two replicas and targets differ, so that the min picks both
    sac.targets[1].layers[0]
        .b
        .iter_mut()
        .for_each(|b| *b += 0.3);
    sac.log_alpha = -0.7;
    let mut replay = Replay::new(1, 64, 3, 2);
    for t in 0..20 {
        let obs: Vec<f32> = (0..3).map(|_| g.random_range(-1.0..1.0)).collect();
        let next: Vec<f32> = (0..3).map(|_| g.random_range(-1.0..1.0)).collect();
        let act: Vec<f32> = (0..2).map(|_| g.random_range(-1.0..1.0)).collect();
        replay.push(
            0,
            &Transition {
                obs: &obs,
                prev_action: &[0.0, 0.0],
                action: &act,
                switched: true,
                reward: g.random_range(-1.0..1.0),
                terminated: t % 7 == 6,
                truncated: false,
                next_obs: &next,
            },
        );
    }
    let mut batch = replay.batch(6, 1);
    replay.sample(&mut batch, &mut g);
    (sac, batch)
}

fn close(analytic: f32, numeric: f32, what: &str) {
    assert!(
        (analytic - numeric).abs() < 2e-4 + 2e-3 * numeric.abs(),
        "{what}: analytic {analytic} vs numeric {numeric}"
    );
}

#[test]
fn actor_loss_gradient_matches_finite_differences() {
    let (sac, batch) = setup();
    let mut base = sac.clone();
    base.gradients(&batch, &mut rng(9));
    let h = 1e-3;
    for (l, layer) in sac.actor.layers.iter().enumerate() {
        for (i, j) in [(0, 0), (1, 3), (layer.w.nrows() - 1, layer.w.ncols() - 1)] {
            let loss = |delta: f32| {
                let mut s = sac.clone();
                s.actor.layers[l].w[(i, j)] += delta;
                s.gradients(&batch, &mut rng(9)).actor_loss
            };
            let fd = (loss(h) - loss(-h)) / (2.0 * h);
            close(
                base.actor.layers[l].grad_w[(i, j)],
                fd,
                &format!("actor layer {l} w[{i}][{j}]"),
            );
        }
        for j in 0..layer.b.len().min(4) {
            let loss = |delta: f32| {
                let mut s = sac.clone();
                s.actor.layers[l].b[j] += delta;
                s.gradients(&batch, &mut rng(9)).actor_loss
            };
            let fd = (loss(h) - loss(-h)) / (2.0 * h);
            close(
                base.actor.layers[l].grad_b[j],
                fd,
                &format!("actor layer {l} b[{j}]"),
            );
        }
    }
}

#[test]
fn critic_loss_gradient_matches_finite_differences() {
    let (sac, batch) = setup();
    let mut base = sac.clone();
    base.gradients(&batch, &mut rng(9));
    let h = 1e-3;
    for k in 0..2 {
        for l in 0..3 {
            let loss = |delta: f32| {
                let mut s = sac.clone();
                s.critics[k].layers[l].w[(0, 0)] += delta;
                s.gradients(&batch, &mut rng(9)).critic_loss
            };
            let fd = (loss(h) - loss(-h)) / (2.0 * h);
            close(
                base.critics[k].layers[l].grad_w[(0, 0)],
                fd,
                &format!("critic {k} layer {l}"),
            );
        }
    }
}

#[test]
fn temperature_gradient_is_entropy_minus_target_and_an_update_moves_alpha_toward_it() {
    let (mut sac, batch) = setup();
    let stats = sac.gradients(&batch, &mut rng(3));
    assert!((stats.alpha_grad - (stats.entropy + 2.0)).abs() < 1e-6);
    let before = sac.log_alpha;
    let stats = sac.update(&batch, &mut rng(3));
    // entropy above target: alpha goes down, and vice versa
    assert_eq!(sac.log_alpha < before, stats.alpha_grad > 0.0);
}
