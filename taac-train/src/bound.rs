//! How far a policy file with f16 or int8 weights may decide from its f32 networks, at
//! one observation: the bound the export check holds a quantised file to.
//!
//! For a layer `y = W x + b` whose weights are stored as `W' = W + E` and whose input
//! arrives as `x' = x + d`, `|y' - y| = |W' d + E x| <= |W'| |d| + |E| |x|` elementwise
//! (exact arithmetic). Both sides compute in f32, each in its own summation order: a dot
//! product of `n` terms (the bias counted) is within `gamma_n * sum |w_i x_i|` of exact,
//! `gamma_n = n u / (1 - n u)`, `u = 2^-24` (Higham, Accuracy and Stability of Numerical
//! Algorithms, section 3.1), so the two results differ by up to twice that. ReLU and tanh
//! are 1-Lipschitz, so the bound passes through them (with a few ulps for tanh's own
//! rounding), and so does the action's tanh squash. Evaluated along the f32 networks'
//! activations `x` in f64, layer by layer, it bounds what quantisation and rounding can
//! do at this observation: the export check's tolerance then only covers what no bound
//! here models (the normalisation's division, libm against std).

use taac_infer::format::{Activation, Dense, Model, Switching, WeightEncoding};

type Layer = Dense<Vec<f32>>;

/// Bounds at one observation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Bound {
    /// On each element of the proposal, in network units.
    pub action: f64,
    /// On each critic value (min over the replicas), and under the gate rule on each
    /// switch logit.
    pub value: f64,
}

/// The bound at normalised observation `s` and previous action `prev` (network units)
/// of `narrow` (the file's weights, widened to f32) against `wide` (the f32 networks).
pub fn at(wide: &Model<Vec<f32>>, narrow: &Model<Vec<f32>>, s: &[f64], prev: &[f64]) -> Bound {
    let act = wide.activation;
    // a_prev's projection: exact input, so only E x
    let (proj, d_proj) = layer(
        &wide.actor.prev_projection,
        &narrow.actor.prev_projection,
        prev,
        &vec![0.0; prev.len()],
        None,
    );
    let x: Vec<f64> = s.iter().chain(&proj).copied().collect();
    let dx: Vec<f64> = vec![0.0; s.len()].into_iter().chain(d_proj).collect();
    let (h, dh) = trunk(&wide.actor.trunk, &narrow.actor.trunk, act, x, dx);
    let (mean, d_mean) = layer(&wide.actor.mean, &narrow.actor.mean, &h, &dh, None);
    // the squash's tanh: 1-Lipschitz, plus its own rounding on each side
    let action = max(&d_mean) + 4.0 * UNIT_ROUNDOFF;
    let a_hat: Vec<f64> = mean.iter().map(|m| m.tanh()).collect();
    let mut value = 0.0f64;
    if let (Switching::Gate(g), Switching::Gate(gn)) = (&wide.switching, &narrow.switching) {
        value = max(&layer(g, gn, &h, &dh, None).1);
    }
    // the critics at [s, a_hat] with a_hat off by `action`, and at [s, prev] exactly;
    // under the gate rule at [s, prev, a_hat]
    let inputs: Vec<(Vec<f64>, Vec<f64>)> = match wide.switching {
        Switching::Gate(_) => vec![(
            s.iter().chain(prev).chain(&a_hat).copied().collect(),
            zeros(s.len() + prev.len())
                .chain(d_mean.iter().copied())
                .collect(),
        )],
        _ => vec![
            (
                s.iter().chain(prev).copied().collect(),
                zeros(s.len() + prev.len()).collect(),
            ),
            (
                s.iter().chain(&a_hat).copied().collect(),
                zeros(s.len()).chain(d_mean.iter().copied()).collect(),
            ),
        ],
    };
    for (c, cn) in wide.critics().zip(narrow.critics()) {
        for (x, dx) in &inputs {
            let (h, dh) = trunk(&c.trunk, &cn.trunk, act, x.clone(), dx.clone());
            value = value.max(max(&layer(&c.output, &cn.output, &h, &dh, None).1));
        }
    }
    Bound { action, value }
}

/// How many of `narrow`'s parameters are further from `wide`'s than storing them as
/// `weights` rounds: weights in f16 to nearest (half an ulp, `2^-11 |w|`, or `2^-25`
/// among the subnormals), in int8 within half the row's scale `max |w| / 127`, in f32
/// not at all; biases as halves in both narrow encodings, equal in f32. Any is a file
/// that is not these networks, however small its effect on the decisions.
pub fn weights_off(
    wide: &Model<Vec<f32>>,
    narrow: &Model<Vec<f32>>,
    weights: WeightEncoding,
) -> usize {
    let mut off = 0;
    for (w, n) in layers(wide).into_iter().zip(layers(narrow)) {
        // biases: f32 in an f32 file (equal), halves in a narrow one (to nearest)
        let bias_allowed = |b: f32| match weights {
            WeightEncoding::F32 => 0.0,
            _ => b.abs() * 2f32.powi(-11) + 2f32.powi(-25),
        };
        off += w
            .bias
            .iter()
            .zip(&n.bias)
            .filter(|&(&b, &q)| {
                (b - q)
                    .abs()
                    .partial_cmp(&bias_allowed(b))
                    .is_none_or(|o| o.is_gt())
            })
            .count();
        let inputs = w.weight.len() / w.bias.len().max(1);
        for (row, nrow) in w
            .weight
            .chunks(inputs.max(1))
            .zip(n.weight.chunks(inputs.max(1)))
        {
            let max = row.iter().fold(0f32, |m, v| m.max(v.abs()));
            for (&v, &q) in row.iter().zip(nrow) {
                let allowed = match weights {
                    WeightEncoding::F32 => 0.0,
                    WeightEncoding::F16 => v.abs() * 2f32.powi(-11) + 2f32.powi(-25),
                    WeightEncoding::Int8 => max / 127.0 * 0.5 + max * 1e-6,
                };
                // NaN counts as off
                if (v - q)
                    .abs()
                    .partial_cmp(&allowed)
                    .is_none_or(|o| o.is_gt())
                {
                    off += 1;
                }
            }
        }
    }
    off
}

/// Every layer of `m` in file order.
fn layers(m: &Model<Vec<f32>>) -> Vec<&Layer> {
    let a = &m.actor;
    let mut out: Vec<&Layer> = vec![&a.prev_projection];
    out.extend(&a.trunk);
    out.extend([&a.mean, &a.log_std]);
    if let Switching::Gate(g) = &m.switching {
        out.push(g);
    }
    for c in m.critics() {
        out.extend(&c.trunk);
        out.push(&c.output);
    }
    out
}

/// f32's unit roundoff, `2^-24`.
const UNIT_ROUNDOFF: f64 = 5.960_464_477_539_063e-8;

/// `gamma_n = n u / (1 - n u)`: the relative error bound of an `n`-term f32 sum.
fn gamma(n: usize) -> f64 {
    let nu = n as f64 * UNIT_ROUNDOFF;
    nu / (1.0 - nu).max(f64::MIN_POSITIVE)
}

fn zeros(n: usize) -> impl Iterator<Item = f64> {
    std::iter::repeat_n(0.0, n)
}

fn max(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(*x))
}

fn trunk(
    wide: &[Layer],
    narrow: &[Layer],
    act: Activation,
    x: Vec<f64>,
    dx: Vec<f64>,
) -> (Vec<f64>, Vec<f64>) {
    wide.iter()
        .zip(narrow)
        .fold((x, dx), |(x, dx), (w, n)| layer(w, n, &x, &dx, Some(act)))
}

/// `act(W x + b)` of the f32 layer `w`, and the bound `|W'| dx + |W' - W| |x|` on the
/// narrow layer `n`'s deviation from it (unchanged by a 1-Lipschitz activation).
fn layer(
    w: &Layer,
    n: &Layer,
    x: &[f64],
    dx: &[f64],
    act: Option<Activation>,
) -> (Vec<f64>, Vec<f64>) {
    let inputs = x.len();
    let rounding = 2.0 * gamma(inputs + 1);
    let rows = w
        .weight
        .chunks(inputs.max(1))
        .zip(n.weight.chunks(inputs.max(1)));
    rows.zip(w.bias.iter().zip(&n.bias))
        .map(|((wr, nr), (b, nb))| {
            let mut y = f64::from(*b);
            // a narrow file's bias is a half: its own error first
            let mut d = (f64::from(*nb) - y).abs();
            // sum |w'_i x'_i| with |x'_i| <= |x_i| + dx_i, the bias counted
            let mut magnitude = y.abs();
            for (((&wi, &ni), &xi), &dxi) in wr.iter().zip(nr).zip(x).zip(dx) {
                let (wi, ni) = (f64::from(wi), f64::from(ni));
                y += wi * xi;
                d += ni.abs() * dxi + (ni - wi).abs() * xi.abs();
                magnitude += ni.abs() * (xi.abs() + dxi);
            }
            d += rounding * magnitude;
            match act {
                Some(Activation::Relu) => (y.max(0.0), d),
                // libm's and std's tanh are each within an ulp or so: four in all
                Some(Activation::Tanh) => (y.tanh(), d + 4.0 * UNIT_ROUNDOFF),
                None => (y, d),
            }
        })
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense(weight: &[f32], bias: &[f32]) -> Layer {
        Dense {
            weight: weight.to_vec(),
            bias: bias.to_vec(),
        }
    }

    #[test]
    fn a_layer_bound_is_the_hand_computed_one() {
        // W = [1, -2], W' = [1.25, -2], x = [2, 3], dx = [0.5, 0]: y = 2 - 6 + 1 = -3;
        // bound = |1.25| 0.5 + |-2| 0 + 0.25 * 2 + 0 * 3 = 1.125, plus the rounding
        // 2 gamma_3 (|1| + 1.25 * 2.5 + 2 * 3) = 2 gamma_3 * 10.125
        let rounding = 2.0 * gamma(3) * 10.125;
        let (y, d) = layer(
            &dense(&[1.0, -2.0], &[1.0]),
            &dense(&[1.25, -2.0], &[1.0]),
            &[2.0, 3.0],
            &[0.5, 0.0],
            None,
        );
        assert_eq!((y, d), (vec![-3.0], vec![1.125 + rounding]));
        // through ReLU the value is clipped, the bound kept
        let (y, d) = layer(
            &dense(&[1.0, -2.0], &[1.0]),
            &dense(&[1.25, -2.0], &[1.0]),
            &[2.0, 3.0],
            &[0.5, 0.0],
            Some(Activation::Relu),
        );
        assert_eq!((y, d), (vec![0.0], vec![1.125 + rounding]));
        // 3u / (1 - 3u): 3u to first order
        assert!((gamma(3) / (3.0 * 2f64.powi(-24)) - 1.0).abs() < 1e-6);
    }
}
