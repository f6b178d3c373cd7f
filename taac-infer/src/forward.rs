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

use crate::format::{Activation, Critic, Dense, F32Bytes, Floats};
use crate::kernel::{dot, split_row};

type Layer<'a> = Dense<F32Bytes<'a>>;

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

    fn dot(&self, row: &[u8]) -> f32 {
        let (h, t) = split_row(row, self.head.len());
        dot(h, self.head) + dot(t, self.tail)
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

    fn dot(&self, row: &[u8]) -> (f32, f32) {
        let (s, l) = split_row(row, self.shared.len());
        let base = dot(s, self.shared);
        // The second pass over `l` reads it from L1 (see `kernel`).
        (base + dot(l, self.lane0), base + dot(l, self.lane1))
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
pub fn linear(layer: &Layer<'_>, x: Input<'_>, out: &mut [f32]) {
    let rows = layer.weight.rows(x.len()).zip(layer.bias.iter());
    for (o, (row, b)) in out.iter_mut().zip(rows) {
        *o = b + x.dot(row);
    }
}

fn hidden(layer: &Layer<'_>, act: Activation, x: Input<'_>, out: &mut [f32]) {
    linear(layer, x, out);
    for o in out.iter_mut() {
        *o = activate(act, *o);
    }
}

/// The last hidden layer fused with the linear heads that read it: each head `k` gets
/// `W_k g + b_k` where `g = act(layer(x))` is consumed element by element.
fn last_with_heads<const N: usize>(
    last: &Layer<'_>,
    act: Activation,
    x: Input<'_>,
    heads: [(&Layer<'_>, &mut [f32]); N],
) {
    let width = last.bias.len();
    let mut heads = heads;
    for (head, out) in heads.iter_mut() {
        for (o, b) in out.iter_mut().zip(head.bias.iter()) {
            *o = b;
        }
    }
    let rows = last.weight.rows(x.len()).zip(last.bias.iter());
    for (j, (row, b)) in rows.enumerate() {
        let g = activate(act, b + x.dot(row));
        for (head, out) in heads.iter_mut() {
            for (k, o) in out.iter_mut().enumerate() {
                *o += head.weight.value(k * width + j).unwrap_or(0.0) * g;
            }
        }
    }
}

/// A trunk followed by linear heads, for one input; `bufs` are the two activation vectors.
pub fn mlp<const N: usize>(
    trunk: &[Layer<'_>],
    act: Activation,
    input: Input<'_>,
    bufs: [&mut [f32]; 2],
    heads: [(&Layer<'_>, &mut [f32]); N],
) {
    let Some((last, inner)) = trunk.split_last() else {
        return;
    };
    let Some((first, middle)) = inner.split_first() else {
        return last_with_heads(last, act, input, heads);
    };
    let [mut cur, mut next] = bufs;
    let mut width = first.bias.len();
    hidden(first, act, input, prefix_mut(cur, width));
    for layer in middle {
        let out = layer.bias.len();
        hidden(
            layer,
            act,
            Input::one(prefix(cur, width)),
            prefix_mut(next, out),
        );
        core::mem::swap(&mut cur, &mut next);
        width = out;
    }
    last_with_heads(last, act, Input::one(prefix(cur, width)), heads);
}

/// `(Q(s, a0), Q(s, a1))` for one critic replica.
pub fn critic_pair(
    critic: &Critic<F32Bytes<'_>>,
    act: Activation,
    s: &[f32],
    a0: &[f32],
    a1: &[f32],
    bufs: [&mut [f32]; 2],
) -> (f32, f32) {
    let out = &critic.output;
    match critic.trunk.as_slice() {
        [last] => last_with_output_pair(
            last,
            act,
            Pair {
                shared: s,
                lane0: a0,
                lane1: a1,
            },
            out,
        ),
        [first, last] => {
            let [b0, b1] = bufs;
            let width = first.bias.len();
            let (h0, h1) = (prefix_mut(b0, width), prefix_mut(b1, width));
            let rows = first.weight.rows(s.len() + a0.len()).zip(first.bias.iter());
            let x = Pair {
                shared: s,
                lane0: a0,
                lane1: a1,
            };
            for ((o0, o1), (row, b)) in h0.iter_mut().zip(h1.iter_mut()).zip(rows) {
                let (d0, d1) = x.dot(row);
                *o0 = activate(act, b + d0);
                *o1 = activate(act, b + d1);
            }
            let x = Pair {
                shared: &[],
                lane0: h0,
                lane1: h1,
            };
            last_with_output_pair(last, act, x, out)
        }
        _ => {
            let [b0, b1] = bufs;
            let mut q0 = [0.0f32];
            let mut q1 = [0.0f32];
            mlp(
                &critic.trunk,
                act,
                Input::concat(s, a0),
                [&mut *b0, &mut *b1],
                [(out, &mut q0)],
            );
            mlp(
                &critic.trunk,
                act,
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
fn last_with_output_pair(
    last: &Layer<'_>,
    act: Activation,
    x: Pair<'_>,
    out: &Layer<'_>,
) -> (f32, f32) {
    let b_out = out.bias.value(0).unwrap_or(0.0);
    let (mut q0, mut q1) = (b_out, b_out);
    let rows = last
        .weight
        .rows(x.len())
        .zip(last.bias.iter())
        .zip(out.weight.iter());
    for ((row, b), w) in rows {
        let (d0, d1) = x.dot(row);
        q0 += w * activate(act, b + d0);
        q1 += w * activate(act, b + d1);
    }
    (q0, q1)
}
