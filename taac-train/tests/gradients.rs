//! Finite-difference checks of every backward pass, against an f64 re-implementation of
//! the forward pass (central differences with h = 1e-6 in f64, so the only error left is
//! the f32 rounding of the analytic gradient: tolerance 1e-4 relative).

use faer::{Accum, Mat};
use rand::SeedableRng;
use taac_train::nn::{Grads, Init, Linear, Mlp};

fn rng(seed: u64) -> rand_xoshiro::Xoshiro256PlusPlus {
    rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// The network's forward pass in f64 with weights `w[l][i][j]` and biases `b[l][j]`.
fn forward64(w: &[Vec<Vec<f64>>], b: &[Vec<f64>], x: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut h: Vec<Vec<f64>> = x.to_vec();
    for l in 0..w.len() {
        h = h
            .iter()
            .map(|row| {
                (0..b[l].len())
                    .map(|j| {
                        let z = b[l][j]
                            + row
                                .iter()
                                .enumerate()
                                .map(|(i, v)| v * w[l][i][j])
                                .sum::<f64>();
                        if l + 1 < w.len() { z.max(0.0) } else { z }
                    })
                    .collect()
            })
            .collect();
    }
    h
}

fn loss64(w: &[Vec<Vec<f64>>], b: &[Vec<f64>], x: &[Vec<f64>], c: &Mat<f32>) -> f64 {
    let y = forward64(w, b, x);
    y.iter()
        .enumerate()
        .map(|(i, row)| {
            row.iter()
                .enumerate()
                .map(|(j, v)| v * f64::from(c[(i, j)]))
                .sum::<f64>()
        })
        .sum()
}

fn close(analytic: f32, numeric: f64, what: &str) {
    let tol = 1e-4 * (1.0 + numeric.abs());
    assert!(
        (f64::from(analytic) - numeric).abs() < tol,
        "{what}: analytic {analytic} vs numeric {numeric}"
    );
}

fn check(net: &mut Mlp, rows: usize, seed: u64) {
    use rand::RngExt as _;
    let mut g = rng(seed);
    let x = Mat::from_fn(rows, net.inputs(), |_, _| g.random_range(-1.5f32..1.5));
    let c = Mat::from_fn(rows, net.outputs(), |_, _| g.random_range(-1.0f32..1.0));
    let mut cache = net.cache(rows + 3);
    net.forward(x.as_ref(), &mut cache);
    let mut dx = Mat::zeros(rows, net.inputs());
    net.backward(
        x.as_ref(),
        &mut cache,
        c.as_ref(),
        Some(dx.as_mut()),
        Grads::Params(Accum::Replace),
    );

    let w: Vec<Vec<Vec<f64>>> = net
        .layers
        .iter()
        .map(|l| {
            (0..l.inputs())
                .map(|i| (0..l.outputs()).map(|j| f64::from(l.w[(i, j)])).collect())
                .collect()
        })
        .collect();
    let b: Vec<Vec<f64>> = net
        .layers
        .iter()
        .map(|l| l.b.iter().map(|v| f64::from(*v)).collect())
        .collect();
    let x64: Vec<Vec<f64>> = (0..rows)
        .map(|i| (0..net.inputs()).map(|j| f64::from(x[(i, j)])).collect())
        .collect();
    let h = 1e-6;
    for (l, layer) in net.layers.iter().enumerate() {
        for i in 0..layer.inputs() {
            for j in 0..layer.outputs() {
                let (mut wp, mut wm) = (w.clone(), w.clone());
                wp[l][i][j] += h;
                wm[l][i][j] -= h;
                let fd = (loss64(&wp, &b, &x64, &c) - loss64(&wm, &b, &x64, &c)) / (2.0 * h);
                close(layer.grad_w[(i, j)], fd, &format!("layer {l} w[{i}][{j}]"));
            }
        }
        for j in 0..layer.outputs() {
            let (mut bp, mut bm) = (b.clone(), b.clone());
            bp[l][j] += h;
            bm[l][j] -= h;
            let fd = (loss64(&w, &bp, &x64, &c) - loss64(&w, &bm, &x64, &c)) / (2.0 * h);
            close(layer.grad_b[j], fd, &format!("layer {l} b[{j}]"));
        }
    }
    for r in 0..rows {
        for k in 0..net.inputs() {
            let (mut xp, mut xm) = (x64.clone(), x64.clone());
            xp[r][k] += h;
            xm[r][k] -= h;
            let fd = (loss64(&w, &b, &xp, &c) - loss64(&w, &b, &xm, &c)) / (2.0 * h);
            close(dx[(r, k)], fd, &format!("input [{r}][{k}]"));
        }
    }
}

#[test]
fn linear_layer_gradients() {
    let mut net = Mlp {
        layers: vec![Linear::new(4, 3, Init::XavierUniform, &mut rng(1))],
    };
    for l in &mut net.layers {
        l.b.iter_mut()
            .enumerate()
            .for_each(|(j, b)| *b = 0.1 * j as f32);
    }
    check(&mut net, 5, 10);
}

#[test]
fn relu_mlp_gradients_for_actor_and_critic_shapes() {
    // actor-like: [s, proj(a_prev)] -> hidden -> (mean, log-std) heads as one output layer
    let mut actor = Mlp::new(
        6,
        &[16, 12],
        2,
        Init::XavierUniform,
        Init::VarianceScaling { gain: 0.3 },
        &mut rng(2),
    );
    check(&mut actor, 7, 20);
    // critic-like: [s, a] -> hidden -> scalar
    let mut critic = Mlp::new(
        4,
        &[10, 10, 8],
        1,
        Init::VarianceScaling { gain: 1.0 },
        Init::Uniform { limit: 0.003 },
        &mut rng(3),
    );
    for l in &mut critic.layers {
        l.b.iter_mut().for_each(|b| *b = 0.05);
    }
    check(&mut critic, 9, 30);
}

#[test]
fn accumulated_and_input_only_gradients() {
    use rand::RngExt as _;
    let mut net = Mlp::new(
        3,
        &[8],
        2,
        Init::XavierUniform,
        Init::XavierUniform,
        &mut rng(4),
    );
    let mut g = rng(5);
    let x = Mat::from_fn(4, 3, |_, _| g.random_range(-1.0f32..1.0));
    let c = Mat::from_fn(4, 2, |_, _| g.random_range(-1.0f32..1.0));
    let mut cache = net.cache(4);
    net.forward(x.as_ref(), &mut cache);
    net.backward(
        x.as_ref(),
        &mut cache,
        c.as_ref(),
        None,
        Grads::Params(Accum::Replace),
    );
    let once = net.layers[0].grad_w.clone();
    net.backward(
        x.as_ref(),
        &mut cache,
        c.as_ref(),
        None,
        Grads::Params(Accum::Add),
    );
    let twice = &net.layers[0].grad_w;
    for j in 0..once.ncols() {
        for i in 0..once.nrows() {
            assert!((twice[(i, j)] - 2.0 * once[(i, j)]).abs() < 1e-6);
        }
    }
    // input-only leaves the parameter gradients untouched and gives the same dx
    let before = net.layers[1].grad_w.clone();
    let mut dx_full = Mat::zeros(4, 3);
    let mut dx_only = Mat::zeros(4, 3);
    net.backward(
        x.as_ref(),
        &mut cache,
        c.as_ref(),
        Some(dx_full.as_mut()),
        Grads::Params(Accum::Replace),
    );
    let after_full = net.layers[1].grad_w.clone();
    net.backward(
        x.as_ref(),
        &mut cache,
        c.as_ref(),
        Some(dx_only.as_mut()),
        Grads::InputOnly,
    );
    assert_eq!(net.layers[1].grad_w, after_full);
    assert_eq!(dx_full, dx_only);
    assert_ne!(before, Mat::<f32>::zeros(8, 2));
}

#[test]
fn polyak_moves_a_target_by_tau() {
    let online = Mlp::new(
        2,
        &[3],
        1,
        Init::XavierUniform,
        Init::XavierUniform,
        &mut rng(6),
    );
    let mut target = Mlp::new(
        2,
        &[3],
        1,
        Init::XavierUniform,
        Init::XavierUniform,
        &mut rng(7),
    );
    let before = target.clone();
    target.polyak_from(&online, 0.005);
    let (t, o, b) = (
        &target.layers[0].w,
        &online.layers[0].w,
        &before.layers[0].w,
    );
    for j in 0..t.ncols() {
        for i in 0..t.nrows() {
            let want = 0.995 * b[(i, j)] + 0.005 * o[(i, j)];
            assert!((t[(i, j)] - want).abs() < 1e-7);
        }
    }
    let mut copy = before.clone();
    copy.polyak_from(&online, 1.0);
    assert_eq!(copy.layers[0].w, online.layers[0].w, "tau = 1 copies");
}
