//! Finite-difference checks of SAC's losses with respect to the networks: the critic
//! regression for a critic weight, the actor loss (through the critics' action input and
//! the squashed Gaussian) for actor weights. Same noise in every evaluation (a re-seeded
//! generator); f32 losses, central differences with h = 1e-3: tolerance 2e-3 relative
//! plus 2e-4 absolute. Each check runs for SAC (one head, one frame per row), SAC-Nrep
//! (rows of 1-3 frames) and SAC-Krep (three heads, the count policy in every loss); a
//! hand-computed case pins the macro-transition target.

mod common;

use common::{check_critic_gradient, close, rng};
use rand::RngExt as _;
use taac_train::config::HoldRewards;
use taac_train::learner::repeat::Repeat;
use taac_train::learner::sac::{Sac, SacConfig};
use taac_train::normalizer::RewardNormalizer;
use taac_train::replay::{Replay, SegmentBatch, Transition};

const MODES: [Repeat; 3] = [Repeat::Never, Repeat::Fixed(3), Repeat::Learned(3)];

fn setup(repeat: Repeat) -> (Sac, SegmentBatch) {
    let config = SacConfig {
        common: common::small(),
        batch: 6,
        repeat,
        target_repeat_entropy: 0.5,
        hold_rewards: HoldRewards::Whole,
    };
    let mut g = rng(1);
    let mut sac = Sac::new(config, &mut g);
    // make the two replicas and targets differ, so that the min picks both
    sac.core.critics.targets[1].layers[0]
        .b
        .iter_mut()
        .for_each(|b| *b += 0.3);
    // output layers of order 1 (initialised at +-0.003, their action gradients would
    // vanish beside the entropy term's)
    for net in sac
        .core
        .critics
        .online
        .iter_mut()
        .chain(sac.core.critics.targets.iter_mut())
    {
        let out = net.layers.last_mut().expect("layers");
        for j in 0..out.w.ncols() {
            for i in 0..out.w.nrows() {
                out.w[(i, j)] *= 300.0;
            }
        }
    }
    // and the online replicas too, head by head (no near-ties for the min to flip at in
    // a finite difference): replica 1 is the lower for the first head only
    let out = sac.core.critics.online[1]
        .layers
        .last_mut()
        .expect("layers");
    for (k, b) in out.b.iter_mut().enumerate() {
        *b += if k == 0 { -0.3 } else { 0.3 };
    }
    sac.core.alpha.log[0] = -0.7;
    sac.repeat_alpha.log[0] = -1.2;
    // the rows come from their own generator: the same batch for every mode
    let mut g = rng(2);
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
                frames: if repeat == Repeat::Never {
                    1
                } else {
                    1 + t % 3
                },
            },
        );
    }
    let mut batch = replay.batch(6, 1);
    replay.sample(&mut batch, &mut g);
    (sac, batch)
}

#[test]
fn actor_loss_gradient_matches_finite_differences() {
    for repeat in MODES {
        actor_gradient(repeat);
    }
}

fn actor_gradient(repeat: Repeat) {
    let (sac, batch) = setup(repeat);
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
                &format!("{repeat:?}: actor layer {l} w[{i}][{j}]"),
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
                &format!("{repeat:?}: actor layer {l} b[{j}]"),
            );
        }
    }
}

#[test]
fn critic_loss_gradient_matches_finite_differences() {
    for repeat in MODES {
        critic_gradient(repeat);
    }
}

fn critic_gradient(repeat: Repeat) {
    let (sac, batch) = setup(repeat);
    let loss = |s: &mut Sac| s.gradients(&batch, &mut rng(9)).critic_loss;
    // the first weight, and the last (the last head's, in the output layer)
    check_critic_gradient(
        &sac,
        |s| &mut s.core.critics.online,
        loss,
        &format!("{repeat:?}: "),
    );
}

/// Sets a critic's output to the constants `q` (one per head) for every input.
fn constant(net: &mut taac_train::nn::Mlp, q: &[f32]) {
    let out = net.layers.last_mut().expect("layers");
    for j in 0..out.w.ncols() {
        for i in 0..out.w.nrows() {
            out.w[(i, j)] = 0.0;
        }
    }
    out.b.copy_from_slice(q);
}

/// SAC-Krep whose critics say (1, 2, 0) for counts (1, 2, 3) and whose targets say
/// (0, ln 2, 0), both replicas; the continuous policy's temperature ~0, the count's 1.
fn counts_by_hand() -> (Sac, SegmentBatch) {
    let (mut sac, batch) = setup(Repeat::Learned(3));
    for r in 0..2 {
        constant(&mut sac.core.critics.online[r], &[1.0, 2.0, 0.0]);
        constant(&mut sac.core.critics.targets[r], &[0.0, 2f32.ln(), 0.0]);
    }
    sac.core.alpha.log[0] = -40.0;
    sac.repeat_alpha.log[0] = 0.0;
    (sac, batch)
}

#[test]
fn macro_transition_targets_by_hand() {
    // Online critics say (1, 2, 0) for counts (1, 2, 3), the targets (0, ln 2, 0) (both
    // replicas), and the temperature of the continuous policy is ~0, so each row's target
    // is y = r + gamma^f (1 - term) V with V = alpha' ln sum_k exp(Qbar_k / alpha'),
    // alpha' = 1: ln(1 + 2 + 1) = ln 4. The regression fits head f.
    let (mut sac, batch) = counts_by_hand();
    let stats = sac.gradients(&batch, &mut rng(9));
    let mut want = 0.0;
    for i in 0..batch.reward.len() {
        let f = batch.frames[i];
        let live = if batch.terminated[i] { 0.0 } else { 1.0 };
        let y = batch.reward[i] + 0.9f32.powi(i32::from(f)) * live * 4f32.ln();
        let q = [1.0, 2.0, 0.0][usize::from(f) - 1];
        want += 2.0 * (q - y) * (q - y) / batch.reward.len() as f32;
    }
    assert!(
        (stats.critic_loss - want).abs() < 1e-5,
        "{} vs {want}",
        stats.critic_loss
    );
    assert!(batch.frames.iter().any(|&f| f > 1) && batch.terminated.iter().any(|&t| !t));
    // the count policy at (s, a~) is softmax(1, 2, 0): its entropy, and the actor's loss
    // -ln(e + e^2 + 1) (the continuous policy's term is ~0)
    let z = 1f32.exp() + 2f32.exp() + 1.0;
    let p = [1f32.exp() / z, 2f32.exp() / z, 1.0 / z];
    let h: f32 = p.iter().map(|p| -p * p.ln()).sum();
    assert!((stats.repeat_entropy - h).abs() < 1e-5);
    assert!((stats.repeat_alpha_grad - (h - 0.5)).abs() < 1e-5);
    assert!(
        (stats.actor_loss + z.ln()).abs() < 1e-4,
        "the soft value over counts"
    );
    // SAC (one head) on the same rows: V = Qbar, one frame, the regression on head 0
    let (mut sac, batch) = setup(Repeat::Never);
    for r in 0..2 {
        constant(&mut sac.core.critics.online[r], &[1.5]);
        constant(&mut sac.core.critics.targets[r], &[-0.5]);
    }
    sac.core.alpha.log[0] = -40.0;
    let stats = sac.gradients(&batch, &mut rng(9));
    let want: f32 = (0..batch.reward.len())
        .map(|i| {
            let live = if batch.terminated[i] { 0.0 } else { 1.0 };
            let err = 1.5 - (batch.reward[i] - 0.9 * live * 0.5);
            2.0 * err * err / batch.reward.len() as f32
        })
        .sum();
    assert!((stats.critic_loss - want).abs() < 1e-5);
    assert_eq!((stats.repeat_entropy, stats.repeat_alpha_grad), (0.0, 0.0));
}

#[test]
fn held_rewards_normalised_whole_and_per_frame_by_hand() {
    // The critics as in macro_transition_targets_by_hand, now with the normaliser on:
    // the first batch sets its moments (rate 1) to those of the rows' values v_i, and
    // a row's target is y = w_i clip((v_i - m1) / sd, -5, 5) + gamma^f (1 - term) ln 4.
    // whole: v_i = r_i and w_i = 1; per-frame: v_i = r_i / w_i, w_i = sum_{j<f} 0.9^j.
    for hold in [HoldRewards::Whole, HoldRewards::PerFrame] {
        let (mut sac, batch) = counts_by_hand();
        sac.config.hold_rewards = hold;
        sac.core.normalizer = Some(RewardNormalizer::new(5.0));
        let stats = sac.gradients(&batch, &mut rng(9));
        let n = batch.reward.len();
        let weight = |f: u16| match hold {
            HoldRewards::Whole => 1.0,
            HoldRewards::PerFrame => (0..f).map(|j| 0.9f64.powi(i32::from(j))).sum(),
        };
        let values: Vec<f64> = (0..n)
            .map(|i| f64::from(batch.reward[i]) / weight(batch.frames[i]))
            .collect();
        let m1 = values.iter().sum::<f64>() / n as f64;
        let m2 = values.iter().map(|v| v * v).sum::<f64>() / n as f64;
        let sd = (m2 - m1 * m1 + 1e-10).sqrt();
        let mut want = 0.0;
        for (i, v) in values.iter().enumerate() {
            let f = batch.frames[i];
            let live = if batch.terminated[i] { 0.0 } else { 1.0 };
            let r = weight(f) * ((v - m1) / sd).clamp(-5.0, 5.0);
            let y = r + 0.9f64.powi(i32::from(f)) * live * 4f64.ln();
            let q = [1.0, 2.0, 0.0][usize::from(f) - 1];
            want += 2.0 * (q - y) * (q - y) / n as f64;
        }
        assert!(
            (f64::from(stats.critic_loss) - want).abs() < 1e-4,
            "{hold:?}: {} vs {want}",
            stats.critic_loss
        );
    }
}

/// Rows of one frame (SAC's) are normalised alike either way, to the bit.
#[test]
fn per_frame_hold_rewards_leave_one_frame_rows_alone() {
    let mut losses = Vec::new();
    for hold in [HoldRewards::Whole, HoldRewards::PerFrame] {
        let (mut sac, batch) = setup(Repeat::Never);
        sac.config.hold_rewards = hold;
        sac.core.normalizer = Some(RewardNormalizer::new(5.0));
        let stats = sac.gradients(&batch, &mut rng(9));
        losses.push((stats.critic_loss.to_bits(), stats.actor_loss.to_bits()));
    }
    assert_eq!(losses[0], losses[1]);
}

#[test]
fn temperature_gradient_is_entropy_minus_target_and_an_update_moves_alpha_toward_it() {
    let (mut sac, batch) = setup(Repeat::Never);
    let stats = sac.gradients(&batch, &mut rng(3));
    assert!((stats.alpha_grad - (stats.entropy + 2.0)).abs() < 1e-6);
    let before = sac.core.alpha.log[0];
    let stats = sac.update(&batch, &mut rng(3));
    // entropy above target: alpha goes down, and vice versa
    assert_eq!(sac.core.alpha.log[0] < before, stats.alpha_grad > 0.0);
}

#[test]
fn the_count_temperature_follows_its_entropy_and_sac_leaves_it_alone() {
    let (mut sac, batch) = setup(Repeat::Learned(3));
    let before = sac.repeat_alpha.log[0];
    let stats = sac.update(&batch, &mut rng(3));
    assert!((stats.repeat_alpha_grad - (stats.repeat_entropy - 0.5)).abs() < 1e-6);
    assert_eq!(
        sac.repeat_alpha.log[0] < before,
        stats.repeat_alpha_grad > 0.0
    );
    let (mut sac, batch) = setup(Repeat::Fixed(3));
    let before = sac.repeat_alpha.log[0];
    sac.update(&batch, &mut rng(3));
    assert_eq!(sac.repeat_alpha.log[0], before);
}
