//! Forward passes of the actor and the critics over weights read in place.
//!
//! Memory: two activation vectors of the largest hidden width, whatever the depth. The
//! last hidden layer is fused with the linear heads that read it (each of its outputs is
//! used as soon as it is computed and never stored), so a two-layer trunk needs one
//! vector per input. The critic is evaluated on `(s, a_prev)` and `(s, a_hat)` together
//! when its trunk has at most two layers: row by row, so each weight comes from memory
//! once (the second input reads the row from L1), and the `s` part of the first layer
//! is computed once. Deeper critics are evaluated one input at a time.
//!
//! Every function here trusts the shapes: it is only called on a validated [`Policy`](crate::Policy)
//! whose widths fit the scratch buffers. Out-of-shape input would give wrong numbers,
//! never a panic.

use crate::format::{Activation, Critic, Dense, F32Bytes, Floats, WeightEncoding};
use crate::weights::{Row, biases, row, rows};

type Layer<'a> = Dense<F32Bytes<'a>>;

/// What every layer of a policy shares: its hidden activation and how its weights are
/// stored.
#[derive(Clone, Copy)]
pub struct Net {
    /// The hidden layers' activation.
    pub activation: Activation,
    /// The weight matrices' encoding.
    pub weights: WeightEncoding,
}

impl Net {
    fn activate(self, x: f32) -> f32 {
        activate(self.activation, x)
    }

    fn rows<'a>(self, layer: &Layer<'a>, inputs: usize) -> impl Iterator<Item = Row<'a>> + 'a {
        rows(&layer.weight, self.weights, inputs)
    }

    /// `layer`'s biases, widened to f32.
    fn biases<'a>(self, layer: &Layer<'a>) -> impl Iterator<Item = f32> + 'a {
        biases(&layer.bias, self.weights)
    }

    /// `layer`'s outputs.
    fn outputs(self, layer: &Layer<'_>) -> usize {
        self.weights.biases_in(layer.bias.byte_len())
    }
}

/// One input vector, the concatenation `[head, tail]` (e.g. `[s, a]`).
#[derive(Clone, Copy)]
pub struct Input<'x> {
    head: &'x [f32],
    tail: &'x [f32],
}

impl<'x> Input<'x> {
    /// The concatenation of two segments.
    pub fn concat(head: &'x [f32], tail: &'x [f32]) -> Self {
        Self { head, tail }
    }

    fn one(x: &'x [f32]) -> Self {
        Self { head: x, tail: &[] }
    }

    fn len(&self) -> usize {
        self.head.len() + self.tail.len()
    }

    fn dot(&self, row: Row<'_>) -> f32 {
        let (h, t) = row.split(self.head.len());
        h.dot(self.head) + t.dot(self.tail)
    }
}

/// Two input vectors `[shared, lane0]` and `[shared, lane1]`.
#[derive(Clone, Copy)]
struct Pair<'x> {
    shared: &'x [f32],
    lane0: &'x [f32],
    lane1: &'x [f32],
}

impl Pair<'_> {
    fn len(&self) -> usize {
        self.shared.len() + self.lane0.len()
    }

    fn dot(&self, row: Row<'_>) -> (f32, f32) {
        let (s, l) = row.split(self.shared.len());
        let base = s.dot(self.shared);
        // The second pass over `l` reads it from L1 (see `kernel`).
        (base + l.dot(self.lane0), base + l.dot(self.lane1))
    }
}

#[inline]
fn activate(activation: Activation, x: f32) -> f32 {
    match activation {
        Activation::Relu => x.max(0.0),
        Activation::Tanh => crate::math::tanh(x),
    }
}

/// The first `n` elements, or all of `buf` if it is shorter (never panics).
pub fn prefix(buf: &[f32], n: usize) -> &[f32] {
    buf.get(..n).unwrap_or(buf)
}

/// The first `n` elements, or all of `buf` if it is shorter (never panics; unlike
/// `split_at_mut`, which keeps a panic branch the optimiser cannot always remove).
pub fn prefix_mut(buf: &mut [f32], n: usize) -> &mut [f32] {
    let n = n.min(buf.len());
    match buf.split_at_mut_checked(n) {
        Some((head, _)) => head,
        None => &mut [],
    }
}

/// `out = W x + b` (no activation).
pub fn linear(net: Net, layer: &Layer<'_>, x: Input<'_>, out: &mut [f32]) {
    let rows = net.rows(layer, x.len()).zip(net.biases(layer));
    for (o, (row, b)) in out.iter_mut().zip(rows) {
        *o = b + x.dot(row);
    }
}

fn hidden(net: Net, layer: &Layer<'_>, x: Input<'_>, out: &mut [f32]) {
    linear(net, layer, x, out);
    for o in out.iter_mut() {
        *o = net.activate(*o);
    }
}

/// The last hidden layer fused with the linear heads that read it: each head `k` gets
/// `W_k g + b_k` where `g = act(layer(x))` is consumed element by element.
fn last_with_heads<const N: usize>(
    net: Net,
    last: &Layer<'_>,
    x: Input<'_>,
    heads: [(&Layer<'_>, &mut [f32]); N],
) {
    let width = net.outputs(last);
    let mut heads = heads;
    for (head, out) in heads.iter_mut() {
        for (o, b) in out.iter_mut().zip(net.biases(head)) {
            *o = b;
        }
    }
    let rows = net.rows(last, x.len()).zip(net.biases(last));
    for (j, (r, b)) in rows.enumerate() {
        let g = net.activate(b + x.dot(r));
        for (head, out) in heads.iter_mut() {
            for (k, o) in out.iter_mut().enumerate() {
                *o += row(&head.weight, net.weights, width, k).get(j) * g;
            }
        }
    }
}

/// A trunk followed by linear heads, for one input; `bufs` are the two activation vectors.
pub fn mlp<const N: usize>(
    net: Net,
    trunk: &[Layer<'_>],
    input: Input<'_>,
    bufs: [&mut [f32]; 2],
    heads: [(&Layer<'_>, &mut [f32]); N],
) {
    let Some((last, inner)) = trunk.split_last() else {
        return;
    };
    let Some((first, middle)) = inner.split_first() else {
        return last_with_heads(net, last, input, heads);
    };
    let [mut cur, mut next] = bufs;
    let mut width = net.outputs(first);
    hidden(net, first, input, prefix_mut(cur, width));
    for layer in middle {
        let out = net.outputs(layer);
        hidden(
            net,
            layer,
            Input::one(prefix(cur, width)),
            prefix_mut(next, out),
        );
        core::mem::swap(&mut cur, &mut next);
        width = out;
    }
    last_with_heads(net, last, Input::one(prefix(cur, width)), heads);
}

/// `(Q(s, a0), Q(s, a1))` for one critic replica.
pub fn critic_pair(
    net: Net,
    critic: &Critic<F32Bytes<'_>>,
    s: &[f32],
    a0: &[f32],
    a1: &[f32],
    bufs: [&mut [f32]; 2],
) -> (f32, f32) {
    let out = &critic.output;
    match critic.trunk.as_slice() {
        [last] => last_with_output_pair(
            net,
            last,
            Pair {
                shared: s,
                lane0: a0,
                lane1: a1,
            },
            out,
        ),
        [first, last] => {
            let [b0, b1] = bufs;
            let width = net.outputs(first);
            let (h0, h1) = (prefix_mut(b0, width), prefix_mut(b1, width));
            let rows = net.rows(first, s.len() + a0.len()).zip(net.biases(first));
            let x = Pair {
                shared: s,
                lane0: a0,
                lane1: a1,
            };
            for ((o0, o1), (row, b)) in h0.iter_mut().zip(h1.iter_mut()).zip(rows) {
                let (d0, d1) = x.dot(row);
                *o0 = net.activate(b + d0);
                *o1 = net.activate(b + d1);
            }
            let x = Pair {
                shared: &[],
                lane0: h0,
                lane1: h1,
            };
            last_with_output_pair(net, last, x, out)
        }
        _ => {
            let [b0, b1] = bufs;
            let mut q0 = [0.0f32];
            let mut q1 = [0.0f32];
            mlp(
                net,
                &critic.trunk,
                Input::concat(s, a0),
                [&mut *b0, &mut *b1],
                [(out, &mut q0)],
            );
            mlp(
                net,
                &critic.trunk,
                Input::concat(s, a1),
                [b0, b1],
                [(out, &mut q1)],
            );
            let ([q0], [q1]) = (q0, q1);
            (q0, q1)
        }
    }
}

/// The last hidden layer fused with a scalar output, for two inputs at once.
fn last_with_output_pair(net: Net, last: &Layer<'_>, x: Pair<'_>, out: &Layer<'_>) -> (f32, f32) {
    let b_out = net.biases(out).next().unwrap_or(0.0);
    let (mut q0, mut q1) = (b_out, b_out);
    let width = net.outputs(last);
    let rows = net
        .rows(last, x.len())
        .zip(net.biases(last))
        .zip(row(&out.weight, net.weights, width, 0).values());
    for ((r, b), w) in rows {
        let (d0, d1) = x.dot(r);
        q0 += w * net.activate(b + d0);
        q1 += w * net.activate(b + d1);
    }
    (q0, q1)
}
