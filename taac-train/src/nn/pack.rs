//! Rounding f32 operands to bf16 and laying them out as the AMX kernel
//! ([`super::amx`]) reads them. Safe code: the layouts are plain index arithmetic.
//!
//! Both layouts cut the operand into blocks of [`BLOCK`] values (16 rows of 32 bf16,
//! 1 KB), ordered so that one row block's `k` blocks follow each other:
//! - *rows* (the kernel's left operand `TA`, `R x K`): block `(rb, kb)` holds rows
//!   `16 rb..` and columns `32 kb..`, value `(r, k)` at `r * 32 + k` inside it.
//! - *VNNI* (the right operand `TB`, `K x C`): block `(cb, kb)` holds rows `32 kb..`
//!   and columns `16 cb..`, the pair of rows `2 p, 2 p + 1` of column `c` side by side
//!   at `p * 32 + c * 2`, as `tdpbf16ps` multiplies them.
//!
//! The number of row (column) blocks is rounded up to an even count, since the kernel
//! works on pairs; everything past the operand's edge is zero.
//!
//! Each packer has a path for the two layouts the networks hand it (column-major
//! matrices and their transposes), reading contiguous slices.

use super::amx::BLOCK;
use faer::MatRef;

/// `x` rounded to the nearest bf16 (ties to even); NaN stays NaN (quiet), infinities
/// stay infinite, and finite values past bf16's largest round to infinity.
#[inline]
pub fn to_bf16(x: f32) -> u16 {
    let bits = x.to_bits();
    let rounded = (bits.wrapping_add(0x7fff + ((bits >> 16) & 1)) >> 16) as u16;
    if x.is_nan() {
        ((bits >> 16) as u16) | 0x0040
    } else {
        rounded
    }
}

/// The f32 value of a bf16.
#[inline]
pub fn from_bf16(h: u16) -> f32 {
    f32::from_bits(u32::from(h) << 16)
}

/// Blocks of 16 needed for `n`, rounded up to an even count.
pub fn block_pairs(n: usize) -> usize {
    n.div_ceil(32)
}

/// Blocks of 32 needed along `k`.
pub fn kblocks(k: usize) -> usize {
    k.div_ceil(32)
}

/// Rounds `src` into `dst`, a contiguous run of bf16 slots.
fn round_into(dst: &mut [u16], src: &[f32]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = to_bf16(s);
    }
}

/// Packs `src` (`R x K`) in the rows layout into `dst` (resized to fit).
pub fn rows(src: MatRef<'_, f32>, dst: &mut Vec<u16>) {
    let (r, k) = (src.nrows(), src.ncols());
    let kb = kblocks(k);
    let len = block_pairs(r) * 2 * kb * BLOCK;
    dst.clear();
    dst.resize(len, 0);
    let at =
        |row: usize, col: usize| ((row / 16) * kb + col / 32) * BLOCK + (row % 16) * 32 + col % 32;
    if let Some(src) = src.try_as_row_major() {
        // each row's K values are contiguous: round them 32 at a time into the row's slots
        for row in 0..r {
            let values = src.row(row).as_slice();
            for (b, chunk) in values.chunks(32).enumerate() {
                let start = at(row, 32 * b);
                round_into(&mut dst[start..start + chunk.len()], chunk);
            }
        }
    } else if let Some(src) = src.try_as_col_major() {
        for col in 0..k {
            for (row, &v) in src.col(col).as_slice().iter().enumerate() {
                dst[at(row, col)] = to_bf16(v);
            }
        }
    } else {
        for col in 0..k {
            for row in 0..r {
                dst[at(row, col)] = to_bf16(src[(row, col)]);
            }
        }
    }
}

/// Packs `src` (`K x C`) in the VNNI layout into `dst` (resized to fit).
pub fn vnni(src: MatRef<'_, f32>, dst: &mut Vec<u16>) {
    let (k, c) = (src.nrows(), src.ncols());
    let kb = kblocks(k);
    let len = block_pairs(c) * 2 * kb * BLOCK;
    dst.clear();
    dst.resize(len, 0);
    let at = |row: usize, col: usize| {
        ((col / 16) * kb + row / 32) * BLOCK + ((row % 32) / 2) * 32 + (col % 16) * 2 + row % 2
    };
    if let Some(src) = src.try_as_row_major() {
        // rows are contiguous along C: interleave rows 2p and 2p + 1 column by column
        for p in 0..k.div_ceil(2) {
            let even = src.row(2 * p).as_slice();
            for (b, chunk) in even.chunks(16).enumerate() {
                let start = at(2 * p, 16 * b);
                for (i, &v) in chunk.iter().enumerate() {
                    dst[start + 2 * i] = to_bf16(v);
                }
            }
            if 2 * p + 1 < k {
                let odd = src.row(2 * p + 1).as_slice();
                for (b, chunk) in odd.chunks(16).enumerate() {
                    let start = at(2 * p + 1, 16 * b);
                    for (i, &v) in chunk.iter().enumerate() {
                        dst[start + 2 * i] = to_bf16(v);
                    }
                }
            }
        }
    } else if let Some(src) = src.try_as_col_major() {
        // columns are contiguous along K: each pair of rows is two neighbouring values
        for col in 0..c {
            let values = src.col(col).as_slice();
            for (p, pair) in values.chunks(2).enumerate() {
                let start = at(2 * p, col);
                round_into(&mut dst[start..start + pair.len()], pair);
            }
        }
    } else {
        for col in 0..c {
            for row in 0..k {
                dst[at(row, col)] = to_bf16(src[(row, col)]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    #[test]
    fn rounding_to_bf16() {
        // exact values survive; ties go to the even mantissa; overflow becomes infinity
        assert_eq!(from_bf16(to_bf16(1.5)), 1.5);
        assert_eq!(to_bf16(f32::from_bits(0x3f80_8000)), 0x3f80); // tie, even below
        assert_eq!(to_bf16(f32::from_bits(0x3f81_8000)), 0x3f82); // tie, even above
        assert_eq!(to_bf16(f32::from_bits(0x3f80_8001)), 0x3f81); // past the tie
        assert_eq!(to_bf16(f32::MAX), 0x7f80);
        assert_eq!(to_bf16(f32::NEG_INFINITY), 0xff80);
        assert!(from_bf16(to_bf16(f32::NAN)).is_nan());
        assert_eq!(to_bf16(-0.0), 0x8000);
        // relative error at most 2^-8
        for i in 1..2000 {
            let x = i as f32 * 0.7311 - 500.0;
            assert!((from_bf16(to_bf16(x)) - x).abs() <= x.abs() * 2f32.powi(-8));
        }
    }

    /// Unpacks value `(row, col)` of a rows-layout buffer.
    fn rows_at(p: &[u16], kb: usize, row: usize, col: usize) -> u16 {
        p[((row / 16) * kb + col / 32) * BLOCK + (row % 16) * 32 + col % 32]
    }

    #[test]
    fn both_layouts_from_either_storage_order() {
        let m = Mat::<f32>::from_fn(37, 45, |i, j| (i * 100 + j) as f32);
        let t = Mat::<f32>::from_fn(45, 37, |i, j| (j * 100 + i) as f32);
        let flipped = Mat::<f32>::from_fn(37, 45, |i, j| ((36 - i) * 100 + j) as f32);
        // column-major, row-major, and neither (a reversed view has row stride -1)
        for src in [
            m.as_ref(),
            t.as_ref().transpose(),
            flipped.as_ref().reverse_rows(),
        ] {
            let mut p = Vec::new();
            rows(src, &mut p);
            assert_eq!(p.len(), 4 * 2 * BLOCK); // 37 rows -> 4 blocks of 16, 45 -> 2 k blocks
            for i in 0..64 {
                for j in 0..64 {
                    let want = if i < 37 && j < 45 {
                        to_bf16((i * 100 + j) as f32)
                    } else {
                        0
                    };
                    assert_eq!(rows_at(&p, 2, i, j), want, "rows ({i}, {j})");
                }
            }
            vnni(src, &mut p);
            assert_eq!(p.len(), 4 * 2 * BLOCK); // 45 cols -> 4 blocks of 16, 37 rows -> 2 k blocks
            for i in 0..64 {
                for j in 0..64 {
                    let want = if i < 37 && j < 45 {
                        to_bf16((i * 100 + j) as f32)
                    } else {
                        0
                    };
                    let at = ((j / 16) * 2 + i / 32) * BLOCK
                        + ((i % 32) / 2) * 32
                        + (j % 16) * 2
                        + i % 2;
                    assert_eq!(p[at], want, "vnni ({i}, {j})");
                }
            }
        }
    }
}
