//! Finite-difference checks of TAAC's losses. With `alpha'` huge, `beta_1* = 0.5` up to
//! 1e-9 whatever the networks do, so the detached `beta*` of the analytic gradients is
//! also constant under the perturbations (and the train-time switches do not flip):
//! the finite differences then measure exactly what the backward passes compute.
//! f32 losses, central differences with h = 1e-3: tolerance 2e-3 relative plus 2e-4.

mod common;

use common::{check_critic_gradient, close, rng};
use rand::RngExt as _;
use taac_train::replay::{Replay, SegmentBatch, Transition};
use taac_train::taac::{Taac, TaacConfig, Target};

fn setup() -> (Taac, SegmentBatch) {
    let config = TaacConfig {
        common: common::small(),
        segments: 3,
        length: 4,
        target_beta_entropy: 0.19852,
        advantage_clip: false,
        target: Target::CompareThrough,
    };
    let mut g = rng(1);
    let mut taac = Taac::new(config, &mut g);
    taac.targets[1].layers[0]
        .b
        .iter_mut()
        .for_each(|b| *b += 0.3);
    taac.log_alpha = [-0.7, 20.0];
    let mut replay = Replay::new(1, 64, 3, 2);
    let mut prev = vec![0.0f32, 0.0];
    for t in 0..30 {
        let obs: Vec<f32> = (0..3).map(|_| g.random_range(-1.0..1.0)).collect();
        let next: Vec<f32> = (0..3).map(|_| g.random_range(-1.0..1.0)).collect();
        let switched = g.random::<bool>();
        let act: Vec<f32> = if switched {
            (0..2).map(|_| g.random_range(-1.0..1.0)).collect()
        } else {
            prev.clone()
        };
        let end = t % 6 == 5;
        replay.push(
            0,
            &Transition {
                obs: &obs,
                prev_action: &prev,
                action: &act,
                switched,
                reward: g.random_range(-1.0..1.0),
                terminated: end && t % 12 == 11,
                truncated: end && t % 12 == 5,
                next_obs: &next,
                frames: 1,
            },
        );
        prev = if end { vec![0.0, 0.0] } else { act };
    }
    let mut batch = replay.batch(3, 4);
    replay.sample(&mut batch, &mut g);
    (taac, batch)
}

#[test]
fn actor_loss_gradient_reaches_trunk_heads_and_projection() {
    let (taac, batch) = setup();
    let mut base = taac.clone();
    let stats = base.gradients(&batch, &mut rng(9));
    assert!((stats.repeat - 0.5).abs() < 1e-6, "beta pinned at 0.5");
    let h = 1e-3;
    type Pick = fn(&mut Taac) -> &mut taac_train::nn::Mlp;
    let nets: [(&str, Pick); 2] = [
        ("trunk", |t| &mut t.trunk),
        ("projection", |t| &mut t.projection),
    ];
    for (name, net) in nets {
        let layers = net(&mut base.clone()).layers.len();
        for l in 0..layers {
            let (rows, cols) = {
                let w = &net(&mut base).layers[l].w;
                (w.nrows(), w.ncols())
            };
            for (i, j) in [(0, 0), (rows - 1, cols - 1), (rows / 2, cols / 2)] {
                let loss = |delta: f32| {
                    let mut t = taac.clone();
                    net(&mut t).layers[l].w[(i, j)] += delta;
                    t.gradients(&batch, &mut rng(9)).actor_loss
                };
                let fd = (loss(h) - loss(-h)) / (2.0 * h);
                close(
                    net(&mut base).layers[l].grad_w[(i, j)],
                    fd,
                    &format!("{name} layer {l} w[{i}][{j}]"),
                );
            }
        }
    }
}

#[test]
fn critic_loss_gradient_matches_finite_differences() {
    let (taac, batch) = setup();
    let loss = |t: &mut Taac| t.gradients(&batch, &mut rng(9)).critic_loss;
    check_critic_gradient(&taac, |t| &mut t.critics, loss, "");
}

#[test]
fn temperatures_follow_their_entropies() {
    let (mut taac, batch) = setup();
    taac.log_alpha = [0.0, 0.0];
    let stats = taac.gradients(&batch, &mut rng(3));
    assert!((stats.alpha_grads[0] - (stats.entropy + 2.0)).abs() < 1e-6);
    assert!((stats.alpha_grads[1] - (stats.beta_entropy - 0.19852)).abs() < 1e-6);
    assert!(stats.beta_entropy > 0.0 && stats.beta_entropy <= std::f32::consts::LN_2 + 1e-6);
    let before = taac.log_alpha;
    let stats = taac.update(&batch, &mut rng(3));
    assert_eq!(taac.log_alpha[1] < before[1], stats.alpha_grads[1] > 0.0);
}

#[test]
fn a_segments_last_row_is_no_regression_root() {
    // The last row's executed action enters no target and no root's prediction, so
    // changing it must leave the critic loss exactly as it was.
    let (taac, batch) = setup();
    let loss = |b: &SegmentBatch| taac.clone().gradients(b, &mut rng(5)).critic_loss;
    let before = loss(&batch);
    let mut changed = batch.clone();
    for seg in 0..changed.segments {
        let last = seg * changed.length + changed.length - 1;
        changed.action[(last, 0)] += 0.5;
    }
    assert_eq!(loss(&changed), before);
    let mut root = batch.clone();
    root.action[(0, 0)] += 0.5;
    assert_ne!(loss(&root), before, "a root's action does count");
}
