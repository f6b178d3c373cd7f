//! SAC-Hybrid's losses: finite differences for the actor (its action head through the
//! critics and the squashed Gaussian, and its switch logits through the exact
//! expectation over b) and for the critics (the head of the stored switch), and a
//! hand-computed case of the target and of every reported quantity. Tolerances as in
//! `sac_losses.rs`. A weight whose one-sided differences disagree sits on a ReLU kink for
//! this batch (there the central difference is no derivative): it is skipped, at most
//! one per layer.

mod common;

use common::{check_critic_gradient, close, rng};
use rand::RngExt as _;
use taac_train::learner::hybrid::{Hybrid, HybridConfig, switch_distribution};
use taac_train::nn::Mlp;
use taac_train::replay::{Replay, SegmentBatch, Transition};

fn setup() -> (Hybrid, SegmentBatch) {
    let config = HybridConfig {
        common: common::small(),
        batch: 6,
        target_switch_entropy: 0.2,
    };
    let mut hybrid = Hybrid::new(config, &mut rng(1));
    // output layers of order 1, the replicas apart head by head (no near-ties for a min
    // to flip at), the switch logits away from a coin toss
    for net in hybrid
        .core
        .critics
        .online
        .iter_mut()
        .chain(hybrid.core.critics.targets.iter_mut())
    {
        scale_output(net, 300.0);
    }
    let out = hybrid.core.critics.online[1]
        .layers
        .last_mut()
        .expect("layers");
    out.b[0] -= 0.3;
    out.b[1] += 0.3;
    let head = hybrid.actor.layers.last_mut().expect("layers");
    head.b[4] = 0.4;
    hybrid.core.alpha.log = [-0.7, -1.1];
    let mut g = rng(2);
    let mut replay = Replay::new(1, 64, 3, 2);
    for t in 0..20 {
        let v = |g: &mut rand_xoshiro::Xoshiro256PlusPlus, n: usize| -> Vec<f32> {
            (0..n).map(|_| g.random_range(-1.0..1.0)).collect()
        };
        let (obs, next, prev, act) = (v(&mut g, 3), v(&mut g, 3), v(&mut g, 2), v(&mut g, 2));
        replay.push(
            0,
            &Transition {
                obs: &obs,
                prev_action: &prev,
                action: &act,
                switched: t % 3 != 0,
                reward: g.random_range(-1.0..1.0),
                terminated: t % 7 == 6,
                truncated: false,
                next_obs: &next,
                frames: 1,
            },
        );
    }
    let mut batch = replay.batch(6, 1);
    replay.sample(&mut batch, &mut g);
    (hybrid, batch)
}

fn scale_output(net: &mut Mlp, by: f32) {
    let out = net.layers.last_mut().expect("layers");
    for j in 0..out.w.ncols() {
        for i in 0..out.w.nrows() {
            out.w[(i, j)] *= by;
        }
    }
}

/// Checks `analytic` against the central difference of `loss` at 0, unless the two
/// one-sided differences disagree by more than 1e-3 (a kink): then returns false.
fn check(analytic: f32, loss: impl Fn(f32) -> f32, what: &str) -> bool {
    let h = 1e-3;
    let (up, mid, down) = (loss(h), loss(0.0), loss(-h));
    if ((up - mid) / h - (mid - down) / h).abs() > 1e-3 {
        return false;
    }
    close(analytic, (up - down) / (2.0 * h), what);
    true
}

#[test]
fn actor_gradient_matches_finite_differences_in_both_heads() {
    let (hybrid, batch) = setup();
    let mut base = hybrid.clone();
    base.gradients(&batch, &mut rng(9));
    let last = hybrid.actor.layers.len() - 1;
    for (l, layer) in hybrid.actor.layers.iter().enumerate() {
        let (rows, cols) = (layer.w.nrows(), layer.w.ncols());
        // in the output layer: a mean column, a log-std column and both logit columns
        let picks = if l == last {
            vec![(0, 0), (1, 3), (2, 4), (rows - 1, cols - 1)]
        } else {
            vec![(0, 0), (1, 3), (2, 5), (rows - 1, cols - 1)]
        };
        let mut checked = 0;
        for &(i, j) in &picks {
            let loss = |delta: f32| {
                let mut s = hybrid.clone();
                s.actor.layers[l].w[(i, j)] += delta;
                s.gradients(&batch, &mut rng(9)).actor_loss
            };
            let what = format!("actor layer {l} w[{i}][{j}]");
            checked += usize::from(check(base.actor.layers[l].grad_w[(i, j)], loss, &what));
        }
        assert!(
            checked + 1 >= picks.len(),
            "layer {l}: {checked} of {} smooth",
            picks.len()
        );
    }
}

#[test]
fn critic_gradient_matches_finite_differences_in_both_heads() {
    let (hybrid, batch) = setup();
    let loss = |s: &mut Hybrid| s.gradients(&batch, &mut rng(9)).critic_loss;
    check_critic_gradient(&hybrid, |s| &mut s.core.critics.online, loss, "");
}

/// Sets a network's outputs `cols` to the constants `values` for every input.
fn constant(net: &mut Mlp, cols: std::ops::Range<usize>, values: &[f32]) {
    let out = net.layers.last_mut().expect("layers");
    for (j, v) in cols.zip(values) {
        for i in 0..out.w.nrows() {
            out.w[(i, j)] = 0.0;
        }
        out.b[j] = *v;
    }
}

#[test]
fn targets_and_losses_by_hand() {
    // logits (0, ln 3): p = (1/4, 3/4) everywhere; online critics (1, -1), targets
    // (2, 0) for (b = 0, b = 1); alpha'' ~ 0 and alpha' = 1. Then
    // V = 1/4 (2 - ln 1/4) + 3/4 (0 - ln 3/4) and y = r + gamma (1 - term) V.
    let (mut hybrid, batch) = setup();
    constant(&mut hybrid.actor, 4..6, &[0.0, 3f32.ln()]);
    for r in 0..2 {
        constant(&mut hybrid.core.critics.online[r], 0..2, &[1.0, -1.0]);
        constant(&mut hybrid.core.critics.targets[r], 0..2, &[2.0, 0.0]);
    }
    hybrid.core.alpha.log = [-40.0, 0.0];
    let stats = hybrid.gradients(&batch, &mut rng(9));
    let (p, log_p) = switch_distribution(0.0, 3f32.ln());
    assert!((p[0] - 0.25).abs() < 1e-6 && (p[1] - 0.75).abs() < 1e-6);
    let v = 0.25 * (2.0 - 0.25f32.ln()) + 0.75 * (0.0 - 0.75f32.ln());
    let n = batch.reward.len() as f32;
    let mut want = 0.0;
    for i in 0..batch.reward.len() {
        let live = if batch.terminated[i] { 0.0 } else { 1.0 };
        let y = batch.reward[i] + 0.9 * live * v;
        let q = if batch.switched[i] { -1.0 } else { 1.0 };
        want += 2.0 * (q - y) * (q - y) / n;
    }
    assert!(batch.switched.contains(&false) && batch.switched.contains(&true));
    assert!(
        (stats.critic_loss - want).abs() < 1e-5,
        "{} vs {want}",
        stats.critic_loss
    );
    let h = -(p[0] * log_p[0] + p[1] * log_p[1]);
    assert!((stats.switch_entropy - h).abs() < 1e-6);
    assert!((stats.alpha_grads[1] - (h - 0.2)).abs() < 1e-6);
    // actor: sum_b p_b (ln p_b - Q_b) = -H - (1/4 - 3/4)
    assert!(
        (stats.actor_loss - (-h + 0.5)).abs() < 1e-4,
        "{}",
        stats.actor_loss
    );
    assert!((stats.alpha_grads[0] - (stats.entropy + 2.0)).abs() < 1e-6);
}

#[test]
fn temperatures_move_against_their_entropy_excess() {
    let (mut hybrid, batch) = setup();
    let before = hybrid.core.alpha.log;
    let stats = hybrid.update(&batch, &mut rng(3));
    for ((after, before), grad) in hybrid
        .core
        .alpha
        .log
        .iter()
        .zip(before)
        .zip(stats.alpha_grads)
    {
        assert_eq!(*after < before, grad > 0.0);
    }
}
