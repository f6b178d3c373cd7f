//! What a version-5 file says about itself before its networks: how its weights are
//! stored, and what a firmware engineer needs to wire it to a plant (which plant and
//! method made it, the order, names, units and ranges of its inputs and outputs, and the
//! control period).
//!
//! Everything here is read in place, as the tensors are: the texts borrow the file.

use serde::{Deserialize, Serialize};

use super::tensor::Floats;
use crate::error::{Field, FormatError, Layer, Net, Param, Side, Tensor, Text};

/// Longest plant or method name, in bytes.
pub const MAX_NAME_BYTES: usize = 128;

/// Longest label of one observation or action channel, in bytes.
pub const MAX_LABEL_BYTES: usize = 64;

/// How a file stores its layers' parameters (every `Dense`'s weight matrix and bias).
/// Normalisation, bounds and scalars are always `f32`.
///
/// | encoding | one row of `inputs` weights | biases |
/// |---|---|---|
/// | `F32` | `4 * inputs` bytes, little-endian IEEE single | f32 |
/// | `F16` | `2 * inputs` bytes, little-endian IEEE half | f16 |
/// | `Int8` | a little-endian `f32` scale `s`, then `inputs` signed bytes `q`; the weight is `s * q` | f16 |
///
/// `Int8` is symmetric per output channel (one scale per row, no zero point). Only the
/// parameters are narrowed: the activations stay `f32`, so a decision costs the same
/// multiply-adds and the flash is about 2 or 4 times smaller. (An int8 file's biases are
/// halves because they are a tenth of a small network's bytes, and a half's error,
/// `2^-11` relative, is a twentieth of an int8 weight's.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[repr(u8)]
pub enum WeightEncoding {
    /// 32-bit floats, as every file before version 5.
    #[default]
    F32 = 0,
    /// 16-bit floats (IEEE binary16).
    F16 = 1,
    /// 8-bit integers with one `f32` scale per output channel.
    Int8 = 2,
}

impl WeightEncoding {
    /// All encodings, in tag order.
    pub const ALL: [WeightEncoding; 3] = [Self::F32, Self::F16, Self::Int8];

    /// Bytes of one row of `inputs` weights.
    pub const fn row_bytes(self, inputs: usize) -> usize {
        match self {
            Self::F32 => 4 * inputs,
            Self::F16 => 2 * inputs,
            Self::Int8 => 4 + inputs,
        }
    }

    /// How a layer's biases are stored: f32 in an f32 file, f16 in a narrow one.
    pub const fn bias_encoding(self) -> Self {
        match self {
            Self::F32 => Self::F32,
            Self::F16 | Self::Int8 => Self::F16,
        }
    }

    /// Bytes of one bias.
    pub const fn bias_bytes(self) -> usize {
        self.bias_encoding().row_bytes(1)
    }

    /// The number of biases (a layer's outputs) in `byte_len` bytes of them.
    pub const fn biases_in(self, byte_len: usize) -> usize {
        match byte_len.checked_div(self.bias_bytes()) {
            Some(n) => n,
            None => 0,
        }
    }

    /// The name used on command lines and by `inspect`: `f32`, `f16` or `int8`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::F32 => "f32",
            Self::F16 => "f16",
            Self::Int8 => "int8",
        }
    }
}

impl core::fmt::Display for WeightEncoding {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// The self-description of a version-5 file (the first part of its payload).
///
/// Every text and range may be left empty (not known): a file written by a tool that
/// does not know its plant is still a valid file. When given, the labels are one line
/// per channel in the order the networks read and write them, `name (unit)` by
/// convention, and the observation range has one value per channel (`-inf`/`inf` where
/// the plant is unbounded).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wiring<'a, T> {
    /// How the weight matrices are stored.
    pub weights: WeightEncoding,
    /// The plant the policy was trained on (a registry name, or `gym:Id`).
    pub plant: &'a str,
    /// The method that trained it (`taac`, `sac`, ...).
    pub method: &'a str,
    /// Seconds between two decisions on the plant it was trained on; `0` if not known.
    pub control_period: f32,
    /// One line per observation channel, or empty.
    pub observations: &'a str,
    /// Lowest value of each observation channel the plant produces, or empty.
    pub observation_low: T,
    /// Highest value of each observation channel, or empty.
    pub observation_high: T,
    /// One line per action channel, or empty.
    pub actions: &'a str,
}

impl<'a, T: Default> Wiring<'a, T> {
    /// A file that says nothing about its plant, with weights stored as `weights`.
    pub fn unknown(weights: WeightEncoding) -> Self {
        Self {
            weights,
            plant: "",
            method: "",
            control_period: 0.0,
            observations: "",
            observation_low: T::default(),
            observation_high: T::default(),
            actions: "",
        }
    }
}

impl<'a, T> Wiring<'a, T> {
    /// The observation channels' labels in order (none when not given).
    pub fn observation_labels(&self) -> impl Iterator<Item = &'a str> {
        lines(self.observations)
    }

    /// The action channels' labels in order (none when not given).
    pub fn action_labels(&self) -> impl Iterator<Item = &'a str> {
        lines(self.actions)
    }
}

/// The lines of a label block; an empty block has none.
fn lines(block: &str) -> impl Iterator<Item = &str> {
    let given = !block.is_empty();
    block.split('\n').filter(move |_| given)
}

/// Checks `wiring` against the model's dimensions: texts are short and printable, label
/// blocks have one line per channel, the period is finite and not negative, and each
/// observation range is ordered (infinite ends allowed, NaN not).
pub(crate) fn validate_wiring<T: Floats>(
    wiring: &Wiring<'_, T>,
    obs: usize,
    act: usize,
) -> Result<(), FormatError> {
    text(wiring.plant, MAX_NAME_BYTES, Text::Plant)?;
    text(wiring.method, MAX_NAME_BYTES, Text::Method)?;
    if !(wiring.control_period.is_finite() && wiring.control_period >= 0.0) {
        return Err(invalid(Field::ControlPeriod));
    }
    labels(wiring.observations, obs, Text::Labels(Side::Observation))?;
    labels(wiring.actions, act, Text::Labels(Side::Action))?;
    let (low, high) = (&wiring.observation_low, &wiring.observation_high);
    if low.is_empty() && high.is_empty() {
        return Ok(());
    }
    for (tensor, layer) in [(low, Layer::ObsLow), (high, Layer::ObsHigh)] {
        let id = Tensor {
            net: Net::Header,
            layer,
            param: Param::Values,
        };
        super::validate::sized(tensor, 4 * obs as u64, id)?;
    }
    // a NaN end is not ordered with the other, so this refuses it too
    let ordered = |lo: f32, hi: f32| matches!(lo.partial_cmp(&hi), Some(o) if o.is_le());
    match low
        .values()
        .zip(high.values())
        .position(|(lo, hi)| !ordered(lo, hi))
    {
        Some(i) => Err(invalid(Field::ObservationRange(i as u16))),
        None => Ok(()),
    }
}

/// A name: at most `max` bytes, no control characters (empty allowed).
fn text(s: &str, max: usize, which: Text) -> Result<(), FormatError> {
    if s.len() > max || s.chars().any(char::is_control) {
        return Err(invalid(Field::Text(which)));
    }
    Ok(())
}

/// A label block: empty, or exactly `count` lines, each 1 to [`MAX_LABEL_BYTES`] bytes
/// without control characters.
fn labels(block: &str, count: usize, which: Text) -> Result<(), FormatError> {
    if block.is_empty() {
        return Ok(());
    }
    let mut n = 0usize;
    for line in block.split('\n') {
        n += 1;
        if line.is_empty() || line.len() > MAX_LABEL_BYTES || line.chars().any(char::is_control) {
            return Err(invalid(Field::Text(which)));
        }
    }
    if n != count {
        return Err(invalid(Field::Text(which)));
    }
    Ok(())
}

fn invalid(field: Field) -> FormatError {
    FormatError::InvalidValue { field }
}
