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

/// Splits a row at element `n` (the boundary between two concatenated inputs).
#[inline]
pub fn split_row(row: &[u8], n: usize) -> (&[u8], &[u8]) {
    row.split_at_checked(n.saturating_mul(4))
        .unwrap_or((row, &[]))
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
    fn hand_computed_dot() {
        let w = bytes(&[1.0, 2.0, 3.0]);
        assert_eq!(dot(&w, &[4.0, 5.0, 6.0]), 32.0);
        let (l, r) = split_row(&w, 1);
        assert_eq!((l.len(), r.len()), (4, 8));
        assert_eq!(split_row(&w, 9), (&w[..], &[][..]));
    }
}
