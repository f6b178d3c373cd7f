//! Dot products of a weight row, read in place as little-endian bytes, with activations.
//!
//! Almost all of a decision's time is spent here. The loops keep eight independent
//! partial sums, which lets the compiler use SIMD lanes (floating-point addition is not
//! reassociated otherwise), and [`dot2`] applies one row to two inputs so that the
//! critic's two evaluations, `Q(s, a_prev)` and `Q(s, a_hat)`, read each weight once.
//!
//! A row shorter or longer than its input is not an error here: the zip stops at the
//! shorter one. [`crate::format::validate`] has already guaranteed the lengths match.

/// Number of partial sums per dot product.
const LANES: usize = 8;

/// Adds the eight partial sums in a fixed pairwise order.
#[inline(always)]
fn reduce(acc: [f32; LANES]) -> f32 {
    let [a, b, c, d, e, f, g, h] = acc;
    ((a + e) + (b + f)) + ((c + g) + (d + h))
}

/// `w . x`, with `w` as `4 * x.len()` little-endian bytes.
#[inline]
pub fn dot(w: &[u8], x: &[f32]) -> f32 {
    let (wc, wt) = w.as_chunks::<{ 4 * LANES }>();
    let (xc, xt) = x.as_chunks::<LANES>();
    let mut acc = [0.0f32; LANES];
    for (wb, xb) in wc.iter().zip(xc) {
        for ((a, wi), xi) in acc.iter_mut().zip(wb.as_chunks::<4>().0).zip(xb) {
            *a += f32::from_le_bytes(*wi) * xi;
        }
    }
    let mut sum = reduce(acc);
    for (wi, xi) in wt.as_chunks::<4>().0.iter().zip(xt) {
        sum += f32::from_le_bytes(*wi) * xi;
    }
    sum
}

/// `(w . x0, w . x1)`, reading `w` once.
#[inline]
pub fn dot2(w: &[u8], x0: &[f32], x1: &[f32]) -> (f32, f32) {
    let (wc, wt) = w.as_chunks::<{ 4 * LANES }>();
    let (c0, t0) = x0.as_chunks::<LANES>();
    let (c1, t1) = x1.as_chunks::<LANES>();
    let mut acc0 = [0.0f32; LANES];
    let mut acc1 = [0.0f32; LANES];
    for ((wb, xb0), xb1) in wc.iter().zip(c0).zip(c1) {
        let lanes = acc0.iter_mut().zip(acc1.iter_mut());
        for ((((a0, a1), wi), xi0), xi1) in lanes.zip(wb.as_chunks::<4>().0).zip(xb0).zip(xb1) {
            let wv = f32::from_le_bytes(*wi);
            *a0 += wv * xi0;
            *a1 += wv * xi1;
        }
    }
    let (mut s0, mut s1) = (reduce(acc0), reduce(acc1));
    for ((wi, xi0), xi1) in wt.as_chunks::<4>().0.iter().zip(t0).zip(t1) {
        let wv = f32::from_le_bytes(*wi);
        s0 += wv * xi0;
        s1 += wv * xi1;
    }
    (s0, s1)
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
            let naive: f64 = w.iter().zip(&x).map(|(a, b)| f64::from(*a) * f64::from(*b)).sum();
            let got = dot(&bytes(&w), &x);
            assert!((f64::from(got) - naive).abs() < 1e-5, "n={n}: {got} vs {naive}");
            let y: std::vec::Vec<f32> = x.iter().map(|v| -2.0 * v).collect();
            let (a, b) = dot2(&bytes(&w), &x, &y);
            assert_eq!(a, got);
            assert_eq!(b, dot(&bytes(&w), &y));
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
