//! Weight matrices read in place in any [`WeightEncoding`]: rows, split points and dot
//! products, so that the forward passes are written once for all three.
//!
//! Like the rest of the forward code, nothing here checks shapes: the tensors come from a
//! validated policy. A short or odd row gives wrong numbers, never a panic.

use crate::format::{F32Bytes, WeightEncoding};
use crate::kernel::{dot, dot_f16, dot_i8, f16_to_f32};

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
        match self.encoding {
            WeightEncoding::F32 => 4,
            WeightEncoding::F16 => 2,
            WeightEncoding::Int8 => 1,
        }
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

    /// `w . x`. For int8, `s * (q . x)`: the scale once per row (part).
    pub fn dot(self, x: &[f32]) -> f32 {
        match self.encoding {
            WeightEncoding::F32 => dot(self.bytes, x),
            WeightEncoding::F16 => dot_f16(self.bytes, x),
            WeightEncoding::Int8 => self.scale * dot_i8(self.bytes, x),
        }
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
