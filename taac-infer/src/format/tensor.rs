//! The two sides of a tensor in the file: [`F32Bytes`], a view over little-endian `f32`
//! bytes read in place (possibly from flash), and [`F32Slice`], host floats to encode.
//!
//! In a file whose weights are f16 or int8 ([`super::WeightEncoding`]), each weight
//! matrix is an [`F32Bytes`] too, holding that encoding's bytes: its [`Floats`] view of
//! them as `f32` means nothing, and only the forward code (which knows the encoding)
//! reads them.
//!
//! Both encode to the same bytes: a postcard byte string, i.e. a varint byte count
//! (`4 * len`) followed by each value as 4 little-endian bytes. Encoding the count in
//! bytes rather than in elements is what lets the decoder borrow the data instead of
//! copying it element by element.

use serde::de::{Deserialize, Deserializer};
use serde::ser::{Serialize, SerializeSeq, Serializer};

/// Read access to a vector of `f32`, whichever side of the format it lives on.
pub trait Floats {
    /// Number of bytes this tensor occupies in the file (`4 * len` when well formed).
    fn byte_len(&self) -> usize;
    /// Element `index`, or `None` past the end.
    fn value(&self, index: usize) -> Option<f32>;
    /// All elements in order (a sequential scan, much faster than [`Floats::value`] per
    /// index when checking a whole tensor).
    fn values(&self) -> impl Iterator<Item = f32> + '_;
    /// The tensor's bytes as the file stores them (how f16 and int8 weights are checked).
    fn raw(&self) -> impl Iterator<Item = u8> + '_;
    /// Number of whole `f32` elements.
    fn len(&self) -> usize {
        self.byte_len() / 4
    }
    /// True when there are no elements.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A tensor decoded in place: a borrowed run of little-endian `f32` bytes.
///
/// Nothing is copied at load time; each value is read when a layer needs it, so the
/// weights can stay in flash. The bytes need no particular alignment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct F32Bytes<'a> {
    bytes: &'a [u8],
}

impl<'a> F32Bytes<'a> {
    /// Wraps raw little-endian bytes.
    pub const fn new(bytes: &'a [u8]) -> Self {
        Self { bytes }
    }

    /// The raw bytes, as stored in the file.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The values in order.
    pub fn iter(&self) -> impl Iterator<Item = f32> + 'a {
        self.bytes
            .as_chunks::<4>()
            .0
            .iter()
            .map(|b| f32::from_le_bytes(*b))
    }
}

impl Floats for F32Bytes<'_> {
    fn byte_len(&self) -> usize {
        self.bytes.len()
    }

    fn values(&self) -> impl Iterator<Item = f32> + '_ {
        self.iter()
    }

    fn raw(&self) -> impl Iterator<Item = u8> + '_ {
        self.bytes.iter().copied()
    }

    fn value(&self, index: usize) -> Option<f32> {
        let start = index.checked_mul(4)?;
        let chunk = self.bytes.get(start..start.checked_add(4)?)?;
        let (word, _) = chunk.split_first_chunk::<4>()?;
        Some(f32::from_le_bytes(*word))
    }
}

impl Serialize for F32Bytes<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_bytes(self.bytes)
    }
}

impl<'de: 'a, 'a> Deserialize<'de> for F32Bytes<'a> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        <&'de [u8]>::deserialize(deserializer).map(F32Bytes::new)
    }
}

/// Host floats to be written to a file; serialises to exactly the bytes that
/// [`F32Bytes`] reads back.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct F32Slice<'a>(pub &'a [f32]);

impl Floats for F32Slice<'_> {
    fn byte_len(&self) -> usize {
        self.0.len().saturating_mul(4)
    }

    fn values(&self) -> impl Iterator<Item = f32> + '_ {
        self.0.iter().copied()
    }

    fn raw(&self) -> impl Iterator<Item = u8> + '_ {
        self.0.iter().flat_map(|v| v.to_le_bytes())
    }

    fn value(&self, index: usize) -> Option<f32> {
        self.0.get(index).copied()
    }
}

impl Serialize for F32Slice<'_> {
    /// A postcard sequence of `u8` is byte-for-byte a postcard byte string, so the
    /// values can be written without first gathering them into one byte buffer.
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut seq = serializer.serialize_seq(Some(self.byte_len()))?;
        for v in self.0 {
            for byte in v.to_le_bytes() {
                seq.serialize_element(&byte)?;
            }
        }
        seq.end()
    }
}
