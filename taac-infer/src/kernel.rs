//! Dot products of a weight row, read in place as little-endian bytes, with activations.
//!
//! Almost all of a decision's time is spent here. The loops keep eight independent
//! partial sums, which lets the compiler use SIMD lanes (floating-point addition is not
//! reassociated otherwise).
//!
//! The critic's two evaluations, `Q(s, a_prev)` and `Q(s, a_hat)`, take each row twice
//! in a row (see `forward`): the second read hits L1, so each weight comes from memory
//! once. A fused two-input loop was measured slower (4 vs 11 GMAC/s on the dev machine:
//! the compiler vectorised it poorly), so it is not used.
//!
//! A row shorter or longer than its input is not an error here: the zip stops at the
//! shorter one. [`crate::format::validate`] has already guaranteed the lengths match.

/// Number of partial sums per dot product.
const LANES: usize = 16;

/// `w . x`, with `w` as `4 * x.len()` little-endian bytes.
///
/// Short inputs (the observation and action parts of a first layer, a few elements
/// each) take an inline scalar loop; long ones the out-of-line vector loop.
#[inline]
pub fn dot(w: &[u8], x: &[f32]) -> f32 {
    if x.len() < 2 * LANES {
        let words = w.as_chunks::<4>().0.iter();
        words
            .zip(x)
            .map(|(wi, xi)| f32::from_le_bytes(*wi) * xi)
            .sum()
    } else {
        dot_long(w, x)
    }
}

/// The vector loop of [`dot`].
///
/// Kept out of line on purpose: inlined into the layer loops, the compiler stopped
/// vectorising it (callgrind: about 3 instructions per multiply-add instead of 1).
#[inline(never)]
fn dot_long(w: &[u8], x: &[f32]) -> f32 {
    let (wc, wt) = w.as_chunks::<{ 4 * LANES }>();
    let (xc, xt) = x.as_chunks::<LANES>();
    let mut acc = [0.0f32; LANES];
    for (wb, xb) in wc.iter().zip(xc) {
        for ((a, wi), xi) in acc.iter_mut().zip(wb.as_chunks::<4>().0).zip(xb) {
            *a += f32::from_le_bytes(*wi) * xi;
        }
    }
    // A plain left-to-right sum: a pairwise tree here made the compiler shuffle lanes
    // inside the main loop (twice the instructions).
    let mut sum: f32 = acc.iter().sum();
    for (wi, xi) in wt.as_chunks::<4>().0.iter().zip(xt) {
        sum += f32::from_le_bytes(*wi) * xi;
    }
    sum
}

/// `w . x`, with `w` as `2 * x.len()` little-endian IEEE half-precision bytes.
///
/// The same sums in the same order as [`dot`]'s, each weight widened by [`f16_to_f32`]
/// (exactly): a half file decides as the `f32` file of its widened weights would.
#[inline]
pub fn dot_f16(w: &[u8], x: &[f32]) -> f32 {
    dot_by::<2>(w, x, |b| f16_to_f32(u16::from_le_bytes(b)))
}

/// `q . x` with `q` as `x.len()` signed bytes (the caller applies the row's scale); the
/// sums as [`dot`]'s.
#[inline]
pub fn dot_i8(q: &[u8], x: &[f32]) -> f32 {
    dot_by::<1>(q, x, |[b]| f32::from(b as i8))
}

/// [`dot`]'s loops over weights of `B` bytes each, widened by `widen`.
#[inline(always)]
fn dot_by<const B: usize>(w: &[u8], x: &[f32], widen: impl Fn([u8; B]) -> f32) -> f32 {
    let elements = w.as_chunks::<B>().0;
    if x.len() < 2 * LANES {
        return elements.iter().zip(x).map(|(wi, xi)| widen(*wi) * xi).sum();
    }
    let (wc, wt) = elements.as_chunks::<LANES>();
    let (xc, xt) = x.as_chunks::<LANES>();
    let mut acc = [0.0f32; LANES];
    for (wb, xb) in wc.iter().zip(xc) {
        for ((a, wi), xi) in acc.iter_mut().zip(wb).zip(xb) {
            *a += widen(*wi) * xi;
        }
    }
    let mut sum: f32 = acc.iter().sum();
    for (wi, xi) in wt.iter().zip(xt) {
        sum += widen(*wi) * xi;
    }
    sum
}

/// An IEEE half's bits widened to `f32`, exactly, for every finite half (validated files
/// hold no others).
///
/// Branch-free, so that the dot loop stays a straight line: the half's exponent and
/// mantissa, shifted into an `f32`'s places, are the value times `2^-112` (for normal and
/// subnormal halves alike), and multiplying by `2^112` is exact. The `half` crate (the
/// encoder's, and this function's reference in the tests) branches on subnormals.
#[inline(always)]
pub fn f16_to_f32(h: u16) -> f32 {
    const TWO_POW_112: f32 = 5.192_297e33;
    let magnitude = f32::from_bits(u32::from(h & 0x7fff) << 13) * TWO_POW_112;
    f32::from_bits(magnitude.to_bits() | (u32::from(h & 0x8000) << 16))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes(v: &[f32]) -> std::vec::Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn dot_matches_naive_sum_for_every_tail_length() {
        for n in 0..40 {
            let w: std::vec::Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
            let x: std::vec::Vec<f32> = (0..n).map(|i| 1.0 - i as f32 * 0.05).collect();
            let naive: f64 = w
                .iter()
                .zip(&x)
                .map(|(a, b)| f64::from(*a) * f64::from(*b))
                .sum();
            let got = dot(&bytes(&w), &x);
            assert!(
                (f64::from(got) - naive).abs() < 1e-5,
                "n={n}: {got} vs {naive}"
            );
        }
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
    fn narrow_dots_match_their_widened_weights() {
        for n in [0, 1, 15, 16, 17, 33, 64, 70] {
            let x: std::vec::Vec<f32> = (0..n).map(|i| 1.0 - i as f32 * 0.05).collect();
            let halves: std::vec::Vec<u16> = (0..n)
                .map(|i| half::f16::from_f32((i as f32 * 0.37).sin()).to_bits())
                .collect();
            let h: std::vec::Vec<u8> = halves.iter().flat_map(|h| h.to_le_bytes()).collect();
            let wide: std::vec::Vec<f32> = halves.iter().map(|&h| f16_to_f32(h)).collect();
            assert_eq!(dot_f16(&h, &x), dot(&bytes(&wide), &x), "f16, n={n}");
            let q: std::vec::Vec<u8> = (0..n).map(|i| ((i * 7) % 255) as u8).collect();
            let wide: std::vec::Vec<f32> = q.iter().map(|&b| f32::from(b as i8)).collect();
            assert_eq!(dot_i8(&q, &x), dot(&bytes(&wide), &x), "int8, n={n}");
        }
    }

    #[test]
    fn hand_computed_dot() {
        let w = bytes(&[1.0, 2.0, 3.0]);
        assert_eq!(dot(&w, &[4.0, 5.0, 6.0]), 32.0);
        // 1.0, -2.0 and 0.5 as halves; -3 and 5 as int8
        assert_eq!(dot_f16(&[0x00, 0x3c, 0x00, 0xc0], &[4.0, 5.0]), -6.0);
        assert_eq!(f16_to_f32(0x3800), 0.5);
        assert_eq!(f16_to_f32(0x0001), 2f32.powi(-24), "the smallest subnormal");
        assert_eq!(dot_i8(&[(-3i8) as u8, 5], &[2.0, 1.0]), -1.0);
    }
}
