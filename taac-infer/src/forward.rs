//! Forward passes of the actor and the critics over weights read in place.
//!
//! Every output is `b + scale * (w . x)`, the sum the plain loop of [`crate::kernel`] in
//! the order of the input's elements (for a concatenated input `[s, a]`, `s` first), so
//! the fused and blocked evaluations below give the bits of the textbook one, row by row.
//!
//! Memory: two activation vectors of the largest hidden width, whatever the depth. The
//! critic is evaluated on `(s, a_prev)` and `(s, a_hat)` together when its trunk has at
//! most two layers: each weight is loaded once for both inputs, the `s` part of the
//! first layer is summed once, and the last hidden layer is fused with the output (its
//! outputs used a block of rows at a time, never stored), so the two vectors hold the
//! first layer's outputs for both inputs. Deeper critics are evaluated one input at a
//! time.
//!
//! Every function here trusts the shapes: it is only called on a validated [`Policy`](crate::Policy)
//! whose widths fit the scratch buffers. Out-of-shape input would give wrong numbers,
//! never a panic.

use crate::format::{Activation, Critic, Dense, F32Bytes, Floats, WeightEncoding};
use crate::kernel::{BLOCK, sum_short, sum1, sum1x2, sum4, sum4x2};
use crate::weights::{Block, biases, blocks, row, rows};

type Layer<'a> = Dense<F32Bytes<'a>>;

/// Inputs this short (a first layer's observation, action and projection) are summed
/// row by row and inline: for them a blocked kernel's set-up costs more than its sums.
const SHORT: usize = 16;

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

    fn blocks<'a>(self, layer: &Layer<'a>, inputs: usize) -> impl Iterator<Item = Block<'a>> + 'a {
        blocks(&layer.weight, &layer.bias, self.weights, inputs)
    }

    /// `layer`'s outputs.
    fn outputs(self, layer: &Layer<'_>) -> usize {
        self.weights.biases_in(layer.bias.byte_len())
    }

    /// A block's outputs `b + scale * (w . x)` at one input.
    fn block(self, b: &Block<'_>, x: Input<'_>) -> [f32; BLOCK] {
        let (n, m) = (x.head.len(), x.tail.len());
        let mut sums = [0.0f32; BLOCK];
        if b.is_whole() {
            sums = sum4(sums, self.weights, b.segments(0, n), x.head);
            if m > 0 {
                sums = sum4(sums, self.weights, b.segments(n, m), x.tail);
            }
        } else {
            for (r, s) in sums.iter_mut().enumerate().take(b.len) {
                let (h, t) = b.row(r).split(n);
                *s = sum1(0.0, self.weights, h.bytes(), x.head);
                *s = sum1(*s, self.weights, t.bytes(), x.tail);
            }
        }
        b.finish(sums.map(|s| [s])).map(|[o]| o)
    }

    /// A block's outputs at the two inputs of `x`, each weight loaded once for both.
    fn block_pair(self, b: &Block<'_>, x: Pair<'_>) -> [[f32; 2]; BLOCK] {
        let (n, m) = (x.shared.len(), x.lane0.len());
        let lanes = [x.lane0, x.lane1];
        let mut sums = [[0.0f32; 2]; BLOCK];
        if b.is_whole() {
            if n > 0 {
                let shared = sum4([0.0; BLOCK], self.weights, b.segments(0, n), x.shared);
                sums = shared.map(|s| [s, s]);
            }
            sums = sum4x2(sums, self.weights, b.segments(n, m), lanes);
        } else {
            for (r, s) in sums.iter_mut().enumerate().take(b.len) {
                let (sh, l) = b.row(r).split(n);
                let base = sum1(0.0, self.weights, sh.bytes(), x.shared);
                *s = sum1x2([base, base], self.weights, l.bytes(), lanes);
            }
        }
        b.finish(sums)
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
    let enc = net.weights;
    if x.len() <= SHORT {
        let rows = rows(&layer.weight, enc, x.len()).zip(biases(&layer.bias, enc));
        for (o, (r, b)) in out.iter_mut().zip(rows) {
            let (h, t) = r.split(x.head.len());
            let sum = sum_short(
                sum_short(0.0, enc, h.bytes(), x.head),
                enc,
                t.bytes(),
                x.tail,
            );
            *o = b + r.scale() * sum;
        }
        return;
    }
    for (o, b) in out.chunks_mut(BLOCK).zip(net.blocks(layer, x.len())) {
        for (o, v) in o.iter_mut().zip(net.block(&b, x)) {
            *o = v;
        }
    }
}

fn hidden(net: Net, layer: &Layer<'_>, x: Input<'_>, out: &mut [f32]) {
    linear(net, layer, x, out);
    for o in out.iter_mut() {
        *o = net.activate(*o);
    }
}

/// A trunk followed by linear heads, for one input; `bufs` are the two activation vectors.
///
/// The last hidden layer goes into whichever vector is free, and the heads read it as
/// any layer reads its input (four rows at a time: a head of one row is a single sum
/// along the layer).
pub fn mlp<const N: usize>(
    net: Net,
    trunk: &[Layer<'_>],
    input: Input<'_>,
    bufs: [&mut [f32]; 2],
    heads: [(&Layer<'_>, &mut [f32]); N],
) {
    let Some((first, rest)) = trunk.split_first() else {
        return;
    };
    let [mut cur, mut next] = bufs;
    let mut width = net.outputs(first);
    hidden(net, first, input, prefix_mut(cur, width));
    for layer in rest {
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
    for (head, out) in heads {
        linear(net, head, Input::one(prefix(cur, width)), out);
    }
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
    let x = Pair {
        shared: s,
        lane0: a0,
        lane1: a1,
    };
    match critic.trunk.as_slice() {
        [last] => last_with_output_pair(net, last, x, out),
        [first, last] => {
            let [b0, b1] = bufs;
            let width = net.outputs(first);
            let (h0, h1) = (prefix_mut(b0, width), prefix_mut(b1, width));
            if x.len() <= SHORT {
                short_pair(net, first, x, [&mut *h0, &mut *h1]);
            } else {
                let outs = h0.chunks_mut(BLOCK).zip(h1.chunks_mut(BLOCK));
                for ((o0, o1), b) in outs.zip(net.blocks(first, x.len())) {
                    let v = net.block_pair(&b, x);
                    for ((o0, o1), [v0, v1]) in o0.iter_mut().zip(o1.iter_mut()).zip(v) {
                        *o0 = net.activate(v0);
                        *o1 = net.activate(v1);
                    }
                }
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

/// `layer` at both inputs of a short `x`, row by row (see [`SHORT`]), activated.
fn short_pair(net: Net, layer: &Layer<'_>, x: Pair<'_>, out: [&mut [f32]; 2]) {
    let enc = net.weights;
    let [h0, h1] = out;
    let rows = rows(&layer.weight, enc, x.len()).zip(biases(&layer.bias, enc));
    for ((o0, o1), (r, b)) in h0.iter_mut().zip(h1.iter_mut()).zip(rows) {
        let (shared, lane) = r.split(x.shared.len());
        let base = sum_short(0.0, enc, shared.bytes(), x.shared);
        let v0 = sum_short(base, enc, lane.bytes(), x.lane0);
        let v1 = sum_short(base, enc, lane.bytes(), x.lane1);
        *o0 = net.activate(b + r.scale() * v0);
        *o1 = net.activate(b + r.scale() * v1);
    }
}

/// The last hidden layer fused with a scalar output, for two inputs at once: the
/// layer's outputs are used a block at a time, never stored (the two activation vectors
/// hold the first layer's).
fn last_with_output_pair(net: Net, last: &Layer<'_>, x: Pair<'_>, out: &Layer<'_>) -> (f32, f32) {
    let width = net.outputs(last);
    let w = row(&out.weight, net.weights, width, 0);
    let (mut q0, mut q1) = (0.0f32, 0.0f32);
    for (j, b) in net.blocks(last, x.len()).enumerate() {
        let v = net.block_pair(&b, x);
        let g0 = v.map(|[v0, _]| net.activate(v0));
        let g1 = v.map(|[_, v1]| net.activate(v1));
        let seg = w.segment(j * BLOCK, b.len).bytes();
        q0 = sum_short(q0, net.weights, seg, prefix(&g0, b.len));
        q1 = sum_short(q1, net.weights, seg, prefix(&g1, b.len));
    }
    let bias = crate::weights::biases(&out.bias, net.weights)
        .next()
        .unwrap_or(0.0);
    (bias + w.scale() * q0, bias + w.scale() * q1)
}
