//! TAAC's losses: their values against closed forms at `beta*` anywhere in (0, 1), and
//! their gradients against finite differences where `beta*` is pinned. With `alpha'`
//! huge, `beta_1* = 0.5` up to 1e-9; with `alpha'` tiny, `beta_1*` is exactly 0 or 1;
//! either way the detached `beta*` of the analytic gradients is also constant under the
//! perturbations (and the train-time switches do not flip), so the finite differences
//! measure exactly what the backward passes compute. The closed-form tests, on networks
//! made by hand, catch what the pinned ones cannot: `beta` and `1 - beta` swapped in the
//! actor's weight or in `V-bar` (both planted once; each failed its test).
//! f32 losses, central differences with h = 1e-3: tolerance 2e-3 relative plus 2e-4.

mod common;

use common::{check_critic_gradient, close, rng};
use rand::RngExt as _;
use taac_train::learner::taac::{SegmentRow, Taac, TaacConfig, Target, segment_targets};
use taac_train::replay::{Replay, SegmentBatch, Transition};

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
    taac.core.critics.targets[1].layers[0]
        .b
        .iter_mut()
        .for_each(|b| *b += 0.3);
    taac.core.alpha.log = [-0.7, 20.0];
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

/// The two switch temperatures at which `beta*` does not move under the finite
/// differences' perturbations, so that they measure the analytic gradients (which hold
/// `beta*` fixed): `alpha'` huge (`beta_1* = 0.5` everywhere) and `alpha'` tiny
/// (`beta_1*` exactly 0 or 1, the sigmoid saturated in f32).
const PINNED: [(f32, &str); 2] = [(20.0, "beta* = 0.5"), (-16.1, "beta* in {0, 1}")];

#[test]
fn actor_loss_gradient_reaches_trunk_heads_and_projection() {
    for (log_alpha_beta, label) in PINNED {
        let (mut taac, batch) = setup();
        taac.core.alpha.log[1] = log_alpha_beta;
        actor_gradient_matches(&taac, &batch, label);
    }
}

fn actor_gradient_matches(taac: &Taac, batch: &SegmentBatch, label: &str) {
    let mut base = taac.clone();
    let stats = base.gradients(batch, &mut rng(9));
    if label == "beta* = 0.5" {
        assert!((stats.repeat - 0.5).abs() < 1e-6, "beta pinned at 0.5");
    } else {
        assert!(
            stats.repeat > 0.05 && stats.repeat < 0.95,
            "both 0 and 1 occur: {}",
            stats.repeat
        );
    }
    let h = 1e-3;
    type Pick = fn(&mut Taac) -> &mut taac_train::nn::Mlp;
    let nets: [(&str, Pick); 2] = [
        ("actor", |t| &mut t.actor),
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
                    t.gradients(batch, &mut rng(9)).actor_loss
                };
                let fd = (loss(h) - loss(-h)) / (2.0 * h);
                close(
                    net(&mut base).layers[l].grad_w[(i, j)],
                    fd,
                    &format!("{label}: {name} layer {l} w[{i}][{j}]"),
                );
            }
        }
    }
}

#[test]
fn critic_loss_gradient_matches_finite_differences() {
    for (log_alpha_beta, label) in PINNED {
        let (mut taac, batch) = setup();
        taac.core.alpha.log[1] = log_alpha_beta;
        // the critics also decide beta*: with their initial +-0.003 outputs, advantages
        // of 1e-3 would flip under the perturbations; values of order 1 do not
        for net in taac
            .core
            .critics
            .online
            .iter_mut()
            .chain(taac.core.critics.targets.iter_mut())
        {
            let out = net.layers.last_mut().unwrap();
            for j in 0..out.w.ncols() {
                for i in 0..out.w.nrows() {
                    out.w[(i, j)] *= 300.0;
                }
            }
        }
        let loss = |t: &mut Taac| t.gradients(&batch, &mut rng(9)).critic_loss;
        check_critic_gradient(
            &taac,
            |t| &mut t.core.critics.online,
            loss,
            &format!("{label}: "),
        );
    }
}

#[test]
fn temperatures_follow_their_entropies() {
    let (mut taac, batch) = setup();
    taac.core.alpha.log = [0.0, 0.0];
    let stats = taac.gradients(&batch, &mut rng(3));
    assert!((stats.alpha_grads[0] - (stats.entropy + 2.0)).abs() < 1e-6);
    assert!((stats.alpha_grads[1] - (stats.beta_entropy - 0.19852)).abs() < 1e-6);
    assert!(stats.beta_entropy > 0.0 && stats.beta_entropy <= std::f32::consts::LN_2 + 1e-6);
    let before = taac.core.alpha.log;
    let stats = taac.update(&batch, &mut rng(3));
    assert_eq!(
        taac.core.alpha.log[1] < before[1],
        stats.alpha_grads[1] > 0.0
    );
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

/// A critic that ignores the observation: `Q(s, a) = k a_0 + c` for `a_0` in `[-1, 1]`
/// (a ReLU of `a_0 + 1` passed through the hidden layers).
fn linear_in_a0(net: &mut taac_train::nn::Mlp, k: f32, c: f32, obs_dim: usize) {
    for layer in &mut net.layers {
        layer.w.fill(0.0);
        layer.b.iter_mut().for_each(|b| *b = 0.0);
    }
    let last = net.layers.len() - 1;
    net.layers[0].w[(obs_dim, 0)] = 1.0;
    net.layers[0].b[0] = 1.0;
    for l in 1..last {
        net.layers[l].w[(0, 0)] = 1.0;
    }
    net.layers[last].w[(0, 0)] = k;
    net.layers[last].b[0] = c - k;
}

/// The setup's learner with hand-made networks whose values are known in closed form:
/// both critics and both targets `Q(s, a) = 2 a_0 - 0.5`, an actor whose proposal is
/// `tanh(mu0)` in every dimension with a standard deviation of `e^-20` (whatever it
/// reads), and a policy temperature so small that `alpha'' log pi` vanishes in f32.
fn known(mu0: f32, log_alpha_beta: f32) -> (Taac, SegmentBatch) {
    let (mut taac, batch) = setup();
    taac.config.common.log_std_range = (-20.0, 2.0);
    let o = taac.config.common.obs_dim;
    for net in taac
        .core
        .critics
        .online
        .iter_mut()
        .chain(taac.core.critics.targets.iter_mut())
    {
        linear_in_a0(net, 2.0, -0.5, o);
    }
    for layer in taac
        .actor
        .layers
        .iter_mut()
        .chain(&mut taac.projection.layers)
    {
        layer.w.fill(0.0);
        layer.b.iter_mut().for_each(|b| *b = 0.0);
    }
    let heads = taac.actor.layers.last_mut().unwrap();
    let a = taac.config.common.act_dim;
    for d in 0..a {
        heads.b[d] = mu0;
        heads.b[a + d] = -100.0;
    }
    taac.core.alpha.log = [-40.0, log_alpha_beta];
    (taac, batch)
}

fn q(a0: f32) -> f32 {
    2.0 * a0 - 0.5
}

#[test]
fn the_actor_loss_weights_the_proposal_by_beta_1_at_every_beta() {
    // the proposal a_hat_0 = -0.3; the previous actions of the batch (0 after a reset
    // or a repeat of one, else between -0.7 and 0.05) put the advantage
    // Q(a_hat) - Q(a_prev) = 2 (-0.3 - a_prev_0) on both sides of 0, so beta_1 runs
    // from near 0 to near 1 as alpha' shrinks
    let mu0 = (-0.3f32).atanh();
    for log_alpha_beta in [(0.5f32).ln(), (0.25f32).ln(), (0.1f32).ln()] {
        let (mut taac, batch) = known(mu0, log_alpha_beta);
        let alpha_beta = log_alpha_beta.exp();
        let stats = taac.gradients(&batch, &mut rng(9));
        let rows = batch.segments * batch.length;
        let q_hat = q(-0.3);
        let (mut loss, mut repeat, mut spread) = (0.0f64, 0.0f64, (1.0f32, 0.0f32));
        for i in 0..rows {
            let q_prev = q(batch.prev_action[(i, 0)]);
            let beta1 =
                taac_train::learner::taac::switch_probability(q_prev, q_hat, alpha_beta, false);
            loss += f64::from(-beta1 * q_hat) / rows as f64;
            repeat += f64::from(1.0 - beta1) / rows as f64;
            spread = (spread.0.min(beta1), spread.1.max(beta1));
        }
        assert!(
            spread.0 < 0.4 && spread.1 > 0.6,
            "betas {spread:?} away from 0.5: {:?}",
            (0..rows)
                .map(|i| batch.prev_action[(i, 0)])
                .collect::<Vec<_>>()
        );
        close(
            stats.actor_loss,
            loss as f32,
            &format!("actor loss at alpha' {alpha_beta}"),
        );
        close(
            stats.repeat,
            repeat as f32,
            &format!("mean beta_0 at alpha' {alpha_beta}"),
        );
    }
}

#[test]
fn the_critic_targets_compare_through_v_bar_at_beta_0_and_1() {
    // alpha' tiny: beta_1 is exactly 1 where the proposal is better and 0 where it is
    // worse, so the train-time switches are beta_1 itself and V-bar is one of the two
    // values; with beta and 1 - beta swapped V-bar would be the other one
    for (target, mu0) in [
        (Target::CompareThrough, (-0.3f32).atanh()),
        (Target::CompareThrough, (-0.1f32).atanh()),
        (Target::NStep, (-0.3f32).atanh()),
    ] {
        let (mut taac, batch) = known(mu0, (1e-7f32).ln());
        taac.config.target = target;
        let a_hat = mu0.tanh();
        let t_len = batch.length;
        let v_bar = |prev0: f32| {
            let beta1 = if q(a_hat) > q(prev0) { 1.0 } else { 0.0 };
            (1.0 - beta1) * q(prev0) + beta1 * q(a_hat)
        };
        let (mut expected, mut saw) = (0.0f64, [false; 2]);
        for seg in 0..batch.segments {
            let rows: Vec<SegmentRow> = (0..t_len)
                .map(|k| {
                    let r = seg * t_len + k;
                    let prev0 = batch.prev_action[(r, 0)];
                    saw[usize::from(q(a_hat) > q(prev0))] = true;
                    SegmentRow {
                        reward: batch.reward[r],
                        terminated: batch.terminated[r],
                        truncated: batch.truncated[r],
                        switched: batch.switched[r],
                        resampled: q(a_hat) > q(prev0),
                        vbar: v_bar(prev0),
                        // the final observation's previous action is the action taken
                        vbar_final: v_bar(batch.action[(r, 0)]),
                    }
                })
                .collect();
            let mut g = vec![0.0; t_len];
            segment_targets(&rows, 0.9, target, &mut g);
            for (k, &g_k) in g.iter().enumerate().take(t_len - 1) {
                let r = seg * t_len + k;
                let err = f64::from(q(batch.action[(r, 0)]) - g_k);
                // both replicas alike, each a mean over all rows
                expected += 2.0 * err * err / (batch.segments * t_len) as f64;
            }
        }
        assert!(
            saw[0] && saw[1] || target == Target::NStep,
            "both betas occur: {saw:?}"
        );
        let stats = taac.gradients(&batch, &mut rng(4));
        close(
            stats.critic_loss,
            expected as f32,
            &format!("critic loss, {target:?}, a_hat {a_hat}"),
        );
    }
}

#[test]
fn compare_through_targets_for_every_combination_of_flags() {
    // T = 3 (roots 0 and 1), gamma 0.5, rewards 1, 2, 4, V-bar 10, 20, 40 and V-bar at
    // the final observations 100, 200, 400. By hand, for each root k:
    //   G_1 = r_1 + gamma * (0 if term_1, else F_1 if trunc_1, else V_2)
    //   G_0 = r_0 + gamma * (0 if term_0, else F_0 if trunc_0,
    //                        else V_1 if the walk stops at 1 (b_1 or b~_1), else G_1)
    // with N-step never stopping. Every combination of rollout b, resampled b and
    // episode end (none, terminated, truncated) on every row: 4 096 segments.
    let gamma = 0.5;
    let (r, v, f) = ([1.0, 2.0, 4.0], [10.0, 20.0, 40.0], [100.0, 200.0, 400.0]);
    for bits in 0..(1u32 << 6) * 27 {
        let (flags, mut ends) = (bits % 64, bits / 64);
        let mut rows = Vec::new();
        for k in 0..3 {
            let end = ends % 3;
            ends /= 3;
            rows.push(SegmentRow {
                reward: r[k],
                terminated: end == 1,
                truncated: end == 2,
                switched: flags >> k & 1 == 1,
                resampled: flags >> (3 + k) & 1 == 1,
                vbar: v[k],
                vbar_final: f[k],
            });
        }
        let cont = |k: usize, walk_on: f32| {
            if rows[k].terminated {
                0.0
            } else if rows[k].truncated {
                f[k]
            } else {
                walk_on
            }
        };
        for target in [Target::CompareThrough, Target::NStep] {
            let g1 = r[1] + gamma * cont(1, v[2]);
            let stops = rows[1].switched || rows[1].resampled;
            let through = if target == Target::CompareThrough && stops {
                v[1]
            } else {
                g1
            };
            let g0 = r[0] + gamma * cont(0, through);
            let mut g = [f32::NAN; 3];
            segment_targets(&rows, gamma, target, &mut g);
            assert_eq!(g, [g0, g1, 0.0], "{target:?}, rows {rows:?}");
        }
    }
}

#[test]
fn the_policys_entropy_estimate_is_the_squashed_gaussians_entropy() {
    // -log pi of reparameterised samples, averaged, against the entropy of
    // tanh(N(mu, sigma^2)) by quadrature: H = ln(sigma sqrt(2 pi e)) + E[ln(1 - tanh(z)^2)]
    use rand_distr::{Distribution, StandardNormal};
    let mut g = rng(21);
    for (mu, sigma) in [(0.0f64, 1.0f64), (0.8, 0.3), (-1.5, 0.05), (2.5, 1.5)] {
        let n_grid = 40_001;
        let (lo, hi) = (mu - 12.0 * sigma, mu + 12.0 * sigma);
        let dz = (hi - lo) / (n_grid - 1) as f64;
        let mut jacobian = 0.0;
        for k in 0..n_grid {
            let z = lo + k as f64 * dz;
            let density = (-(z - mu).powi(2) / (2.0 * sigma * sigma)).exp()
                / (sigma * (2.0 * std::f64::consts::PI).sqrt());
            let weight = if k == 0 || k == n_grid - 1 { 0.5 } else { 1.0 };
            // ln(1 - tanh^2 z) = 2 (ln 2 - |z| - ln(1 + e^{-2|z|}))
            let log_det = 2.0 * (2f64.ln() - z.abs() - (-2.0 * z.abs()).exp().ln_1p());
            jacobian += weight * density * log_det * dz;
        }
        let exact =
            (sigma * (2.0 * std::f64::consts::PI * std::f64::consts::E).sqrt()).ln() + jacobian;
        let n = 200_000;
        let (mut sum, mut sum_sq) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let eps: f32 = StandardNormal.sample(&mut g);
            let s = taac_train::nn::gaussian::SquashedGaussian::sample(
                mu as f32,
                sigma.ln() as f32,
                (-20.0, 2.0),
                eps,
            );
            let x = -f64::from(s.log_prob);
            sum += x;
            sum_sq += x * x;
        }
        let mean = sum / n as f64;
        let se = ((sum_sq / n as f64 - mean * mean) / n as f64).sqrt();
        assert!(
            (mean - exact).abs() < 5.0 * se + 1e-3,
            "mu {mu}, sigma {sigma}: Monte Carlo {mean} +- {se}, quadrature {exact}"
        );
    }
}

#[test]
fn each_temperature_falls_while_its_entropy_is_above_target_and_rises_below() {
    // both entropies measured by the update itself, the targets set on either side of
    // anything they can be (a 2-d squashed Gaussian has at most 2 ln 2 nats; a switch
    // has between 0 and ln 2): the temperatures must move the way the entropies say,
    // update after update
    for (target_entropy, target_beta_entropy) in [(-50.0f32, 1e-6f32), (2.0, 0.7)] {
        let (mut taac, batch) = setup();
        taac.core.alpha.log = [0.0, 0.0];
        taac.config.common.target_entropy = target_entropy;
        taac.config.target_beta_entropy = target_beta_entropy;
        let mut g = rng(31);
        let mut before = taac.core.alpha.log;
        for step in 0..30 {
            let stats = taac.update(&batch, &mut g);
            let above = [
                stats.entropy > target_entropy,
                stats.beta_entropy > target_beta_entropy,
            ];
            for (which, name) in [(0, "alpha''"), (1, "alpha'")] {
                let fell = taac.core.alpha.log[which] < before[which];
                assert_eq!(
                    fell, above[which],
                    "update {step}: {name} {} -> {} with entropies {} / {}",
                    before[which], taac.core.alpha.log[which], stats.entropy, stats.beta_entropy
                );
            }
            before = taac.core.alpha.log;
        }
    }
}
