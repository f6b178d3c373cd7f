//! Sums of weight rows times activations, the weights read in place as the file stores
//! them. Almost all of a decision's time is spent here.
//!
//! **The arithmetic.** Every sum is the plain loop, whatever the kernel: start from the
//! accumulator given, then for each weight in order `acc = acc + w_j * x_j`, the product
//! rounded to f32 and then added (no fused multiply-add: Rust never contracts one, and
//! the Cortex-M4's `VMLA` is the chained, twice-rounded multiply-accumulate). So every
//! target computes the same bits as the host, and a kernel that does several rows or
//! inputs at once gives each the bits of [`sum1`] alone; the tests hold every kernel to
//! that.
//!
//! **The shape of the work.** A row's weights are read a word at a time (two f32, four
//! halves or four int8, widened by the encoding's [`Widen`]): a Cortex-M reads an
//! unaligned 4-byte word in one `LDR` (the file's tensors have no alignment), and two
//! words per turn halve the loop's own instructions. Four rows go
//! together ([`sum4`]), so each activation is loaded once for four weights, and with two
//! inputs ([`sum4x2`], the critic's `Q(s, a_prev)` and `Q(s, a_hat)`) each weight is loaded
//! once for both. Eight accumulators, the four row words and the two activations fit the
//! Cortex-M4F's 32 single-precision registers, so the loop body is loads and `VMLA`s.
//!
//! A row shorter or longer than its input is not an error here: the zips stop at the
//! shorter one. [`crate::format::validate`] has already guaranteed the lengths match.

use crate::format::WeightEncoding;

/// Rows summed together by [`sum4`] and [`sum4x2`].
pub const BLOCK: usize = 4;

/// `acc + w . x` for one row of `encoding`'s bytes.
#[inline]
pub fn sum1(acc: f32, encoding: WeightEncoding, w: &[u8], x: &[f32]) -> f32 {
    match encoding {
        WeightEncoding::F32 => row1(acc, w, x, F32s),
        WeightEncoding::F16 => row1(acc, w, x, F16s),
        WeightEncoding::Int8 => row1(acc, w, x, I8s),
    }
}

/// [`sum1`] inlined, for the few weights of a head row that meet one block of
/// activations (a call would cost more than the sum).
#[inline(always)]
pub fn sum_short(acc: f32, encoding: WeightEncoding, w: &[u8], x: &[f32]) -> f32 {
    let one = |a: f32, (xi, wi): (&f32, f32)| a + wi * xi;
    match encoding {
        WeightEncoding::F32 => x
            .iter()
            .zip(w.as_chunks::<4>().0.iter().map(|b| F32s.one(*b)))
            .fold(acc, one),
        WeightEncoding::F16 => x
            .iter()
            .zip(w.as_chunks::<2>().0.iter().map(|b| F16s.one(*b)))
            .fold(acc, one),
        WeightEncoding::Int8 => x.iter().zip(w.iter().map(|b| I8s.one([*b]))).fold(acc, one),
    }
}

/// [`sum1`] for four rows at once.
#[inline]
pub fn sum4(acc: [f32; 4], encoding: WeightEncoding, w: [&[u8]; 4], x: &[f32]) -> [f32; 4] {
    match encoding {
        WeightEncoding::F32 => row4(acc, w, x, F32s),
        WeightEncoding::F16 => row4(acc, w, x, F16s),
        WeightEncoding::Int8 => row4(acc, w, x, I8s),
    }
}

/// [`sum1`] of one row with two inputs: `(acc[0] + w . x0, acc[1] + w . x1)`.
#[inline]
pub fn sum1x2(acc: [f32; 2], encoding: WeightEncoding, w: &[u8], x: [&[f32]; 2]) -> [f32; 2] {
    match encoding {
        WeightEncoding::F32 => pair1(acc, w, x, F32s),
        WeightEncoding::F16 => pair1(acc, w, x, F16s),
        WeightEncoding::Int8 => pair1(acc, w, x, I8s),
    }
}

/// [`sum1x2`] for four rows at once: `acc[r][i] + w_r . x_i`.
#[inline]
pub fn sum4x2(
    acc: [[f32; 2]; 4],
    encoding: WeightEncoding,
    w: [&[u8]; 4],
    x: [&[f32]; 2],
) -> [[f32; 2]; 4] {
    match encoding {
        WeightEncoding::F32 => pair4(acc, w, x, F32s),
        WeightEncoding::F16 => pair4(acc, w, x, F16s),
        WeightEncoding::Int8 => pair4(acc, w, x, I8s),
    }
}

/// How an encoding's bytes widen to f32 weights: a word of `W` bytes to `K` weights
/// (the loops' unit), and one weight of `B` bytes (a row's last few, when its length is
/// not a whole number of words).
trait Widen<const W: usize, const K: usize, const B: usize>: Copy {
    fn word(self, w: [u8; W]) -> [f32; K];
    fn one(self, w: [u8; B]) -> f32;
}

/// Little-endian f32, two to a word.
#[derive(Clone, Copy)]
struct F32s;

impl Widen<8, 2, 4> for F32s {
    #[inline(always)]
    fn word(self, w: [u8; 8]) -> [f32; 2] {
        let (lo, hi) = split_word(w);
        [self.one(lo), self.one(hi)]
    }

    #[inline(always)]
    fn one(self, w: [u8; 4]) -> f32 {
        f32::from_le_bytes(w)
    }
}

/// Little-endian IEEE halves, four to a word, widened exactly.
#[derive(Clone, Copy)]
struct F16s;

impl Widen<8, 4, 2> for F16s {
    #[inline(always)]
    fn word(self, w: [u8; 8]) -> [f32; 4] {
        let [b0, b1, b2, b3, b4, b5, b6, b7] = w;
        [[b0, b1], [b2, b3], [b4, b5], [b6, b7]].map(|h| self.one(h))
    }

    #[inline(always)]
    fn one(self, w: [u8; 2]) -> f32 {
        f16_to_f32(u16::from_le_bytes(w))
    }
}

/// Signed bytes, four to a word (the caller applies the row's scale).
#[derive(Clone, Copy)]
struct I8s;

impl Widen<4, 4, 1> for I8s {
    #[inline(always)]
    fn word(self, w: [u8; 4]) -> [f32; 4] {
        w.map(|b| self.one([b]))
    }

    #[inline(always)]
    fn one(self, [b]: [u8; 1]) -> f32 {
        f32::from(b as i8)
    }
}

/// An 8-byte word's two halves.
#[inline(always)]
fn split_word(w: [u8; 8]) -> ([u8; 4], [u8; 4]) {
    let [b0, b1, b2, b3, b4, b5, b6, b7] = w;
    ([b0, b1, b2, b3], [b4, b5, b6, b7])
}

/// One row against one input.
///
/// The kernels are kept out of line (one copy per shape and encoding): inlined into the
/// layer loops, their accumulators were spilled to the stack. Rows are zipped, not
/// indexed, so each loop has one trip count and no bounds checks.
#[inline(never)]
fn row1<const W: usize, const K: usize, const B: usize>(
    acc: f32,
    w: &[u8],
    x: &[f32],
    e: impl Widen<W, K, B>,
) -> f32 {
    let mut a = acc;
    let (xs, xt) = x.as_chunks::<K>();
    let (words, tail) = w.as_chunks::<W>();
    for (xk, word) in xs.iter().zip(words) {
        for (xi, wi) in xk.iter().zip(e.word(*word)) {
            a += wi * xi;
        }
    }
    for (xi, wi) in xt.iter().zip(tail.as_chunks::<B>().0) {
        a += e.one(*wi) * xi;
    }
    a
}

/// Four rows against one input.
#[inline(never)]
fn row4<const W: usize, const K: usize, const B: usize>(
    acc: [f32; 4],
    w: [&[u8]; 4],
    x: &[f32],
    e: impl Widen<W, K, B>,
) -> [f32; 4] {
    let mut a = acc;
    let (xs, xt) = x.as_chunks::<K>();
    let [(w0, t0), (w1, t1), (w2, t2), (w3, t3)] = w.map(|r| r.as_chunks::<W>());
    let words = w0.iter().zip(w1).zip(w2).zip(w3);
    for (xk, (((p0, p1), p2), p3)) in xs.iter().zip(words) {
        step4(&mut a, xk, [*p0, *p1, *p2, *p3].map(|p| e.word(p)));
    }
    let [t0, t1, t2, t3] = [t0, t1, t2, t3].map(|t| t.as_chunks::<B>().0);
    let tails = t0.iter().zip(t1).zip(t2).zip(t3);
    for (xi, (((p0, p1), p2), p3)) in xt.iter().zip(tails) {
        step4(
            &mut a,
            core::slice::from_ref(xi),
            [*p0, *p1, *p2, *p3].map(|p| [e.one(p)]),
        );
    }
    a
}

/// `a[r] += v[r][k] * x[k]` for each `k` in order (`x` has at most `K` values).
#[inline(always)]
fn step4<const K: usize>(a: &mut [f32; 4], x: &[f32], v: [[f32; K]; 4]) {
    let [a0, a1, a2, a3] = a;
    let [v0, v1, v2, v3] = v;
    for ((((xi, b0), b1), b2), b3) in x.iter().zip(v0).zip(v1).zip(v2).zip(v3) {
        *a0 += b0 * xi;
        *a1 += b1 * xi;
        *a2 += b2 * xi;
        *a3 += b3 * xi;
    }
}

/// One row against two inputs.
#[inline(never)]
fn pair1<const W: usize, const K: usize, const B: usize>(
    acc: [f32; 2],
    w: &[u8],
    x: [&[f32]; 2],
    e: impl Widen<W, K, B>,
) -> [f32; 2] {
    let [mut a0, mut a1] = acc;
    let [(x0s, x0t), (x1s, x1t)] = x.map(|x| x.as_chunks::<K>());
    let (words, tail) = w.as_chunks::<W>();
    for ((x0k, x1k), word) in x0s.iter().zip(x1s).zip(words) {
        for ((y0, y1), wi) in x0k.iter().zip(x1k).zip(e.word(*word)) {
            a0 += wi * y0;
            a1 += wi * y1;
        }
    }
    for ((y0, y1), wi) in x0t.iter().zip(x1t).zip(tail.as_chunks::<B>().0) {
        let wi = e.one(*wi);
        a0 += wi * y0;
        a1 += wi * y1;
    }
    [a0, a1]
}

/// Four rows against two inputs: each weight is loaded once for both.
#[inline(never)]
fn pair4<const W: usize, const K: usize, const B: usize>(
    acc: [[f32; 2]; 4],
    w: [&[u8]; 4],
    x: [&[f32]; 2],
    e: impl Widen<W, K, B>,
) -> [[f32; 2]; 4] {
    let mut a = acc;
    let [(x0s, x0t), (x1s, x1t)] = x.map(|x| x.as_chunks::<K>());
    let [(w0, t0), (w1, t1), (w2, t2), (w3, t3)] = w.map(|r| r.as_chunks::<W>());
    let words = w0.iter().zip(w1).zip(w2).zip(w3);
    for ((x0k, x1k), (((p0, p1), p2), p3)) in x0s.iter().zip(x1s).zip(words) {
        step4x2(&mut a, [x0k, x1k], [*p0, *p1, *p2, *p3].map(|p| e.word(p)));
    }
    let [t0, t1, t2, t3] = [t0, t1, t2, t3].map(|t| t.as_chunks::<B>().0);
    let tails = t0.iter().zip(t1).zip(t2).zip(t3);
    for ((y0, y1), (((p0, p1), p2), p3)) in x0t.iter().zip(x1t).zip(tails) {
        let v = [*p0, *p1, *p2, *p3].map(|p| [e.one(p)]);
        step4x2(
            &mut a,
            [core::slice::from_ref(y0), core::slice::from_ref(y1)],
            v,
        );
    }
    a
}

/// `a[r][i] += v[r][k] * x[i][k]` for each `k` in order.
#[inline(always)]
fn step4x2<const K: usize>(a: &mut [[f32; 2]; 4], x: [&[f32]; 2], v: [[f32; K]; 4]) {
    let [[a00, a01], [a10, a11], [a20, a21], [a30, a31]] = a;
    let [v0, v1, v2, v3] = v;
    let [x0, x1] = x;
    let weights = v0.into_iter().zip(v1).zip(v2).zip(v3);
    for ((y0, y1), (((b0, b1), b2), b3)) in x0.iter().zip(x1).zip(weights) {
        *a00 += b0 * y0;
        *a01 += b0 * y1;
        *a10 += b1 * y0;
        *a11 += b1 * y1;
        *a20 += b2 * y0;
        *a21 += b2 * y1;
        *a30 += b3 * y0;
        *a31 += b3 * y1;
    }
}

/// An IEEE half's bits widened to `f32`, exactly, for every finite half (validated files
/// hold no others).
///
/// Branch-free, so that the loops stay a straight line: the half's sign, exponent and
/// mantissa, shifted into an `f32`'s places, are the value times `2^-112` (for normal
/// and subnormal halves alike), and multiplying by `2^112` is exact. The `half` crate
/// (the encoder's, and this function's reference in the tests) branches on subnormals.
/// (Cortex-M FPUs widen a half in one `VCVTB`, but Rust's `asm!` gives their registers
/// only to targets with its `vfp2` feature, which the single-precision M-profile targets
/// do not have; this costs about five instructions instead.)
#[inline(always)]
pub fn f16_to_f32(h: u16) -> f32 {
    const TWO_POW_112: f32 = 5.192_297e33;
    let h = u32::from(h);
    f32::from_bits(((h & 0x7fff) << 13) | ((h & 0x8000) << 16)) * TWO_POW_112
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    fn bytes(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    /// The definition, written out: from `acc`, each product rounded, then added, in order.
    fn plain(acc: f32, w: &[f32], x: &[f32]) -> f32 {
        let mut a = acc;
        for (wi, xi) in w.iter().zip(x) {
            a += wi * xi;
        }
        a
    }

    /// Weights of `encoding` as the file stores them, and the values they stand for.
    fn row(encoding: WeightEncoding, n: usize, seed: usize) -> (Vec<u8>, Vec<f32>) {
        let value = |i: usize| ((i * 7 + seed * 13) as f32 * 0.37).sin() * 1.7;
        match encoding {
            WeightEncoding::F32 => {
                let v: Vec<f32> = (0..n).map(value).collect();
                (bytes(&v), v)
            }
            WeightEncoding::F16 => {
                let h: Vec<u16> = (0..n)
                    .map(|i| half::f16::from_f32(value(i)).to_bits())
                    .collect();
                let b = h.iter().flat_map(|h| h.to_le_bytes()).collect();
                (
                    b,
                    h.iter()
                        .map(|&h| half::f16::from_bits(h).to_f32())
                        .collect(),
                )
            }
            WeightEncoding::Int8 => {
                let q: Vec<u8> = (0..n).map(|i| ((i * 37 + seed * 11) % 255) as u8).collect();
                let v = q.iter().map(|&b| f32::from(b as i8)).collect();
                (q, v)
            }
        }
    }

    fn input(n: usize, seed: usize) -> Vec<f32> {
        (0..n)
            .map(|i| 1.0 - (i + seed) as f32 * 0.0517 + ((i * seed) as f32).cos() * 1e-3)
            .collect()
    }

    #[test]
    fn every_kernel_gives_the_plain_loops_bits_for_every_length_and_encoding() {
        for encoding in WeightEncoding::ALL {
            for n in (0..=41).chain([64, 255, 256, 257]) {
                let rows: Vec<(Vec<u8>, Vec<f32>)> = (0..4).map(|r| row(encoding, n, r)).collect();
                let (x0, x1) = (input(n, 1), input(n, 2));
                let start = [0.0, 0.25, -3.5, 1e-3];
                let want0: Vec<f32> = (0..4).map(|r| plain(start[r], &rows[r].1, &x0)).collect();
                let want1: Vec<f32> = (0..4).map(|r| plain(-start[r], &rows[r].1, &x1)).collect();
                let w: [&[u8]; 4] = core::array::from_fn(|r| rows[r].0.as_slice());
                let what = format!("{encoding}, n={n}");
                for r in 0..4 {
                    let one = sum1(start[r], encoding, w[r], &x0);
                    assert_eq!(one.to_bits(), want0[r].to_bits(), "sum1 {what}");
                    let short = sum_short(start[r], encoding, w[r], &x0);
                    assert_eq!(short.to_bits(), want0[r].to_bits(), "sum_short {what}");
                    let [p0, p1] = sum1x2([start[r], -start[r]], encoding, w[r], [&x0, &x1]);
                    assert_eq!(
                        [p0.to_bits(), p1.to_bits()],
                        [want0[r].to_bits(), want1[r].to_bits()],
                        "sum1x2 {what}"
                    );
                }
                let four = sum4(start, encoding, w, &x0);
                for r in 0..4 {
                    assert_eq!(four[r].to_bits(), want0[r].to_bits(), "sum4 {what} row {r}");
                }
                let acc = core::array::from_fn(|r| [start[r], -start[r]]);
                let both = sum4x2(acc, encoding, w, [&x0, &x1]);
                for r in 0..4 {
                    assert_eq!(
                        both[r][0].to_bits(),
                        want0[r].to_bits(),
                        "sum4x2 {what} row {r}"
                    );
                    assert_eq!(
                        both[r][1].to_bits(),
                        want1[r].to_bits(),
                        "sum4x2 {what} row {r}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_sum_is_the_plain_loop_not_a_rearranged_one() {
        // 1e8 + 1 - 1e8 in order is 0 in f32 (the 1 is lost); any regrouping that adds
        // the two large terms first gives 1
        let w = bytes(&[1e8, 1.0, -1e8]);
        assert_eq!(sum1(0.0, WeightEncoding::F32, &w, &[1.0, 1.0, 1.0]), 0.0);
        let [a, ..] = sum4(
            [0.0; 4],
            WeightEncoding::F32,
            [&w, &w, &w, &w],
            &[1.0, 1.0, 1.0],
        );
        assert_eq!(a, 0.0);
    }

    #[test]
    fn every_finite_half_widens_as_the_half_crate_does() {
        for h in 0..=u16::MAX {
            let reference = half::f16::from_bits(h);
            if reference.is_finite() {
                assert_eq!(
                    f16_to_f32(h).to_bits(),
                    reference.to_f32().to_bits(),
                    "{h:#06x}"
                );
            }
        }
    }

    #[test]
    fn hand_computed_sums() {
        let w = bytes(&[1.0, 2.0, 3.0]);
        assert_eq!(sum1(0.0, WeightEncoding::F32, &w, &[4.0, 5.0, 6.0]), 32.0);
        assert_eq!(sum1(1.0, WeightEncoding::F32, &w, &[4.0, 5.0, 6.0]), 33.0);
        // 1.0, -2.0 and 0.5 as halves; -3 and 5 as int8
        let h = [0x00, 0x3c, 0x00, 0xc0, 0x00, 0x38];
        assert_eq!(sum1(0.0, WeightEncoding::F16, &h, &[4.0, 5.0, 2.0]), -5.0);
        assert_eq!(f16_to_f32(0x3800), 0.5);
        assert_eq!(f16_to_f32(0x0001), 2f32.powi(-24), "the smallest subnormal");
        let q = [(-3i8) as u8, 5];
        assert_eq!(sum1(0.0, WeightEncoding::Int8, &q, &[2.0, 1.0]), -1.0);
        assert_eq!(
            sum1x2(
                [0.0, 1.0],
                WeightEncoding::Int8,
                &q,
                [&[2.0, 1.0], &[0.0, 1.0]]
            ),
            [-1.0, 6.0]
        );
    }
}
