//! Weight matrices read in place in any [`WeightEncoding`]: rows, blocks of rows, split
//! points and single weights, so that the forward passes are written once for all three.
//!
//! Like the rest of the forward code, nothing here checks shapes: the tensors come from a
//! validated policy. A short or odd row gives wrong numbers, never a panic.

use crate::format::{F32Bytes, WeightEncoding};
use crate::kernel::{BLOCK, f16_to_f32};

/// One row of a weight matrix (the weights into one output), in the file's bytes.
#[derive(Clone, Copy)]
pub struct Row<'a> {
    encoding: WeightEncoding,
    /// The int8 row's scale (1 for the float encodings, unused).
    scale: f32,
    /// The row's weights after any scale.
    bytes: &'a [u8],
}

impl<'a> Row<'a> {
    fn new(encoding: WeightEncoding, row: &'a [u8]) -> Self {
        match encoding {
            WeightEncoding::Int8 => match row.split_first_chunk::<4>() {
                Some((scale, bytes)) => Self {
                    encoding,
                    scale: f32::from_le_bytes(*scale),
                    bytes,
                },
                None => Self {
                    encoding,
                    scale: 0.0,
                    bytes: &[],
                },
            },
            _ => Self {
                encoding,
                scale: 1.0,
                bytes: row,
            },
        }
    }

    fn width(&self) -> usize {
        weight_bytes(self.encoding)
    }

    /// The row's first `n` weights and the rest (the boundary of two concatenated
    /// inputs); an int8 row's scale goes with both parts.
    pub fn split(self, n: usize) -> (Self, Self) {
        let at = n.saturating_mul(self.width());
        let (head, tail) = self.bytes.split_at_checked(at).unwrap_or((self.bytes, &[]));
        (
            Self {
                bytes: head,
                ..self
            },
            Self {
                bytes: tail,
                ..self
            },
        )
    }

    /// The row's weights as the file stores them (after an int8 row's scale).
    pub fn bytes(self) -> &'a [u8] {
        self.bytes
    }

    /// What the row's sum is multiplied by: an int8 row's scale, else 1.
    pub fn scale(self) -> f32 {
        self.scale
    }

    /// Weights `start..start + len` (fewer past the end).
    pub fn segment(self, start: usize, len: usize) -> Self {
        let (_, rest) = self.split(start);
        rest.split(len).0
    }

    /// Weight `j` (0 past the end).
    pub fn get(self, j: usize) -> f32 {
        let at = j.saturating_mul(self.width());
        let b = |k: usize| self.bytes.get(at.saturating_add(k)).copied().unwrap_or(0);
        match self.encoding {
            WeightEncoding::F32 => f32::from_le_bytes([b(0), b(1), b(2), b(3)]),
            WeightEncoding::F16 => f16_to_f32(u16::from_le_bytes([b(0), b(1)])),
            WeightEncoding::Int8 => self.scale * f32::from(b(0) as i8),
        }
    }

    /// Every weight in order.
    pub fn values(self) -> impl Iterator<Item = f32> + 'a {
        let n = self.bytes.len() / self.width();
        (0..n).map(move |j| self.get(j))
    }
}

/// The rows of `weight`, a matrix of `inputs` columns stored as `encoding`.
pub fn rows<'a>(
    weight: &F32Bytes<'a>,
    encoding: WeightEncoding,
    inputs: usize,
) -> impl Iterator<Item = Row<'a>> + 'a {
    let step = encoding.row_bytes(inputs);
    let usable = if inputs == 0 {
        &[][..]
    } else {
        weight.as_bytes()
    };
    usable
        .chunks_exact(step.max(1))
        .map(move |r| Row::new(encoding, r))
}

/// Up to [`BLOCK`] consecutive rows of a layer and their biases, as the file stores
/// them: a whole block, or the layer's last few rows.
#[derive(Clone, Copy)]
pub struct Block<'a> {
    /// The rows' bytes, `len` rows of `step` bytes.
    rows: &'a [u8],
    /// The rows' biases' bytes.
    bias: &'a [u8],
    step: usize,
    /// How many rows (1 to [`BLOCK`]).
    pub len: usize,
    encoding: WeightEncoding,
}

impl<'a> Block<'a> {
    /// Whether this is a whole block.
    pub fn is_whole(&self) -> bool {
        self.len == BLOCK
    }

    /// Row `r` (an empty row past the block).
    pub fn row(&self, r: usize) -> Row<'a> {
        let start = r.saturating_mul(self.step);
        let bytes = self
            .rows
            .get(start..start.saturating_add(self.step))
            .unwrap_or(&[]);
        Row::new(self.encoding, bytes)
    }

    /// Weights `start..start + len` of each row (the row's scale left out).
    ///
    /// Straight from the block's bytes rather than through [`Block::row`]: this runs
    /// once per block and segment of every layer, so its few instructions count.
    pub fn segments(&self, start: usize, len: usize) -> [&'a [u8]; BLOCK] {
        // wrapping, not saturating: a validated file's offsets are far from overflow, and
        // an out-of-range one still gives an empty segment, never a panic
        let width = weight_bytes(self.encoding);
        let from = lead_bytes(self.encoding).wrapping_add(start.wrapping_mul(width));
        let to = from.wrapping_add(len.wrapping_mul(width));
        let mut at = 0usize;
        core::array::from_fn(|_| {
            let segment = self
                .rows
                .get(at.wrapping_add(from)..at.wrapping_add(to))
                .unwrap_or(&[]);
            at = at.wrapping_add(self.step);
            segment
        })
    }

    /// `b + scale * sum` for each row and each of `L` inputs, from the sums `w . x`.
    pub fn finish<const L: usize>(&self, sums: [[f32; L]; BLOCK]) -> [[f32; L]; BLOCK] {
        let mut out = sums;
        if self.encoding == WeightEncoding::Int8 {
            let mut rest = self.rows;
            for o in out.iter_mut() {
                let (row, tail) = rest.split_at_checked(self.step).unwrap_or((rest, &[]));
                rest = tail;
                let scale = row
                    .first_chunk::<4>()
                    .map_or(0.0, |s| f32::from_le_bytes(*s));
                for v in o.iter_mut() {
                    *v *= scale;
                }
            }
        }
        let add = |o: &mut [f32; L], b: f32| {
            for v in o.iter_mut() {
                *v += b;
            }
        };
        match self.encoding.bias_encoding() {
            WeightEncoding::F32 => {
                for (o, b) in out.iter_mut().zip(self.bias.as_chunks::<4>().0) {
                    add(o, f32::from_le_bytes(*b));
                }
            }
            _ => {
                for (o, b) in out.iter_mut().zip(self.bias.as_chunks::<2>().0) {
                    add(o, f16_to_f32(u16::from_le_bytes(*b)));
                }
            }
        }
        out
    }
}

/// Bytes of one weight.
fn weight_bytes(encoding: WeightEncoding) -> usize {
    match encoding {
        WeightEncoding::F32 => 4,
        WeightEncoding::F16 => 2,
        WeightEncoding::Int8 => 1,
    }
}

/// Bytes before a row's first weight: an int8 row's scale.
fn lead_bytes(encoding: WeightEncoding) -> usize {
    match encoding {
        WeightEncoding::Int8 => 4,
        _ => 0,
    }
}

/// The rows of `weight` and their biases in blocks of [`BLOCK`] (the last one shorter
/// when the outputs are not a whole number of blocks).
pub fn blocks<'a>(
    weight: &F32Bytes<'a>,
    bias: &F32Bytes<'a>,
    encoding: WeightEncoding,
    inputs: usize,
) -> impl Iterator<Item = Block<'a>> + 'a {
    let step = encoding.row_bytes(inputs);
    let bias_step = encoding.bias_bytes();
    let (mut rows, mut biases) = (weight.as_bytes(), bias.as_bytes());
    core::iter::from_fn(move || {
        let len = rows.len().checked_div(step)?.min(BLOCK);
        if len == 0 || inputs == 0 {
            return None;
        }
        let (block, rest) = rows.split_at_checked(len * step)?;
        let (bias, bias_rest) = biases
            .split_at_checked(len * bias_step)
            .unwrap_or((biases, &[]));
        (rows, biases) = (rest, bias_rest);
        Some(Block {
            rows: block,
            bias,
            step,
            len,
            encoding,
        })
    })
}

/// Row `k` of `weight` (an empty row past the end).
pub fn row<'a>(
    weight: &F32Bytes<'a>,
    encoding: WeightEncoding,
    inputs: usize,
    k: usize,
) -> Row<'a> {
    let step = encoding.row_bytes(inputs);
    let start = k.saturating_mul(step);
    let bytes = weight
        .as_bytes()
        .get(start..start.saturating_add(step))
        .unwrap_or(&[]);
    Row::new(encoding, bytes)
}

/// The biases in `bias`: f32 in an f32 file, halves in a narrow one, read as a row of
/// their own encoding.
///
/// By index ([`Row::values`]), not `chunks_exact`: zipped with a layer's rows, a
/// `ChunksExact` divides by its chunk size to size the zip, a division the optimiser
/// cannot prove safe, and so a panic path the no-panic link check refuses.
pub fn biases<'a>(bias: &F32Bytes<'a>, encoding: WeightEncoding) -> impl Iterator<Item = f32> + 'a {
    Row::new(encoding.bias_encoding(), bias.as_bytes()).values()
}
