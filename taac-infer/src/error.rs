//! Error types, split by when they happen: [`FormatError`] when a file is loaded or
//! written, [`DecideError`] when a decision is asked for.
//!
//! Both are small `Copy` enums with no strings inside, so that firmware can store,
//! compare and report them without an allocator. Every variant names what was wrong
//! and, where it helps, where.

use core::fmt;

/// Which tensor of the file an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tensor {
    /// The network (or header block) the tensor belongs to.
    pub net: Net,
    /// The layer inside that network.
    pub layer: Layer,
    /// Weight matrix, bias vector, or a plain vector of values.
    pub param: Param,
}

/// The part of the policy a tensor belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Net {
    /// Observation normalisation and action bounds.
    Header,
    /// The actor `pi(a_hat | s, a_prev)`.
    Actor,
    /// A critic replica `Q_i(s, a)`, numbered from 0.
    Critic(u8),
}

/// A layer inside a network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Layer {
    /// Observation mean (normalisation).
    ObsMean,
    /// Observation standard deviation (normalisation).
    ObsStd,
    /// Lower actuator bounds.
    ActionLow,
    /// Upper actuator bounds.
    ActionHigh,
    /// Lowest observation values ([`crate::format::Wiring`]).
    ObsLow,
    /// Highest observation values ([`crate::format::Wiring`]).
    ObsHigh,
    /// The actor's linear projection of `a_prev` (action dim to obs dim).
    PrevProjection,
    /// Hidden layer `i` of a trunk, numbered from 0.
    Hidden(u8),
    /// The actor's mean head.
    MeanHead,
    /// The actor's log-std head.
    LogStdHead,
    /// The actor's switch head ([`crate::format::Switching::Gate`]).
    GateHead,
    /// A critic's output layer.
    Output,
}

/// Which parameter of a layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Param {
    /// A weight matrix, row-major `[outputs][inputs]`.
    Weight,
    /// A bias vector.
    Bias,
    /// A plain vector (normalisation statistics, bounds).
    Values,
}

/// A dimension that is checked against a compile-time capacity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Dim {
    /// Observation dimension.
    Obs,
    /// Action dimension.
    Act,
    /// Width of hidden layer `i`.
    Hidden(u8),
    /// Number of hidden layers.
    Depth,
}

/// A scalar field whose value is out of its legal range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Field {
    /// A dimension (observation, action or hidden width) is zero.
    ZeroDim(Dim),
    /// `std[i] <= 0` in the observation normalisation.
    ObsStd(u16),
    /// `low[i] >= high[i]` in the action bounds.
    ActionBounds(u16),
    /// The switching temperature alpha' is not strictly positive.
    SwitchAlpha,
    /// `log_std_min > log_std_max`.
    LogStdRange,
    /// A hold of zero ticks ([`crate::format::Switching::Hold`]).
    HoldTicks,
    /// A count rule over zero, or over more than
    /// [`crate::format::MAX_HOLD_COUNTS`], hold counts ([`crate::format::Switching::Count`]).
    HoldCounts(u8),
    /// A text of the file's [`crate::format::Wiring`] is too long, holds a control
    /// character, or (labels) has the wrong number of lines.
    Text(Text),
    /// The control period is negative or not finite.
    ControlPeriod,
    /// Observation channel `i`'s range has `low > high`, or a NaN end.
    ObservationRange(u16),
    /// An int8 row's scale is negative (a non-finite one is [`FormatError::NonFinite`]).
    WeightScale {
        /// Which weight matrix.
        tensor: Tensor,
        /// The row (output channel).
        row: u32,
    },
    /// The switching rule came in a later format version than the file's header says
    /// (a version-2 file cannot hold a `Hold` rule, which version 3 added).
    SwitchingVersion {
        /// The version the file's header gives.
        file: u16,
        /// The first version with the file's rule.
        needs: u16,
    },
}

/// A text field of [`crate::format::Wiring`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Text {
    /// The plant's name.
    Plant,
    /// The method's name.
    Method,
    /// The channel labels of one side.
    Labels(Side),
}

/// The networks' inputs or outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Observation channels (inputs).
    Observation,
    /// Action channels (outputs).
    Action,
}

/// Why a policy file could not be loaded (or written).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FormatError {
    /// The bytes end before the structure does.
    Truncated,
    /// The first four bytes are not [`crate::format::MAGIC`].
    BadMagic {
        /// The bytes found instead.
        found: [u8; 4],
    },
    /// The file was written by a format version this build cannot read.
    UnsupportedVersion {
        /// Version found in the file.
        found: u16,
    },
    /// The CRC-32 stored in the file does not match its contents.
    Checksum {
        /// CRC stored in the file.
        stored: u32,
        /// CRC computed over the bytes read.
        computed: u32,
    },
    /// Bytes follow the checksum.
    TrailingBytes {
        /// How many.
        count: u32,
    },
    /// The payload is not a valid encoding (bad varint, enum tag, bool or length).
    Malformed,
    /// A dimension of the file exceeds what this build was compiled to hold.
    OverCapacity {
        /// Which dimension.
        dim: Dim,
        /// The compile-time capacity.
        capacity: u32,
        /// The value in the file.
        found: u32,
    },
    /// A tensor does not have the size its dimensions call for.
    LengthMismatch {
        /// Which tensor.
        tensor: Tensor,
        /// Expected size in bytes (4 per `f32`; weights as the file's
        /// [`crate::format::WeightEncoding`] stores them).
        expected_bytes: u64,
        /// Size found in the file, in bytes.
        found_bytes: u64,
    },
    /// A network's trunk has a different number of layers than the header's hidden sizes.
    LayerCount {
        /// Which network.
        net: Net,
        /// Layers the header declares.
        expected: u8,
        /// Layers found.
        found: u8,
    },
    /// A weight or statistic is NaN or infinite.
    NonFinite {
        /// Which tensor.
        tensor: Tensor,
        /// Index of the first offending element.
        index: u32,
    },
    /// A scalar or vector entry is outside its legal range.
    InvalidValue {
        /// Which field.
        field: Field,
    },
    /// Encoding only: the output buffer is too small.
    BufferTooSmall {
        /// Bytes the encoding needs.
        needed: u32,
    },
}

/// Why a decision could not be taken. The decision state is unchanged after any of these.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecideError {
    /// The observation has the wrong number of elements.
    ObservationLength {
        /// The policy's observation dimension.
        expected: u16,
        /// Elements given.
        found: u32,
    },
    /// Observation element `index` is NaN or infinite.
    NonFiniteObservation {
        /// Index of the first offending element.
        index: u16,
    },
    /// The networks produced a NaN or infinity from a finite but extreme observation.
    NumericOverflow,
    /// An action given to the decider has the wrong number of elements.
    ActionLength {
        /// The policy's action dimension.
        expected: u16,
        /// Elements given.
        found: u32,
    },
    /// Action element `index` is not finite or outside `[-1, 1]`.
    InvalidAction {
        /// Index of the first offending element.
        index: u16,
    },
    /// The decider has no policy yet ([`crate::Decider::unbound`] before
    /// [`crate::Decider::bind`]).
    Unbound,
}

impl fmt::Display for Net {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Net::Header => f.write_str("header"),
            Net::Actor => f.write_str("actor"),
            Net::Critic(i) => write!(f, "critic {i}"),
        }
    }
}

impl fmt::Display for Layer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Layer::ObsMean => f.write_str("observation mean"),
            Layer::ObsStd => f.write_str("observation std"),
            Layer::ActionLow => f.write_str("action low bound"),
            Layer::ActionHigh => f.write_str("action high bound"),
            Layer::ObsLow => f.write_str("observation low bound"),
            Layer::ObsHigh => f.write_str("observation high bound"),
            Layer::PrevProjection => f.write_str("a_prev projection"),
            Layer::Hidden(i) => write!(f, "hidden layer {i}"),
            Layer::MeanHead => f.write_str("mean head"),
            Layer::LogStdHead => f.write_str("log-std head"),
            Layer::GateHead => f.write_str("switch head"),
            Layer::Output => f.write_str("output layer"),
        }
    }
}

impl fmt::Display for Tensor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let param = match self.param {
            Param::Weight => " weight",
            Param::Bias => " bias",
            Param::Values => "",
        };
        write!(f, "{} {}{}", self.net, self.layer, param)
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Side::Observation => "observation",
            Side::Action => "action",
        })
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Dim::Obs => f.write_str("observation dimension"),
            Dim::Act => f.write_str("action dimension"),
            Dim::Hidden(i) => write!(f, "width of hidden layer {i}"),
            Dim::Depth => f.write_str("number of hidden layers"),
        }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Field::ZeroDim(d) => write!(f, "{d} is zero"),
            Field::ObsStd(i) => write!(f, "observation std[{i}] is not positive"),
            Field::ActionBounds(i) => write!(f, "action bound low[{i}] >= high[{i}]"),
            Field::SwitchAlpha => f.write_str("switch temperature alpha' is not positive"),
            Field::LogStdRange => f.write_str("log_std_min > log_std_max"),
            Field::HoldTicks => f.write_str("a hold of zero ticks"),
            Field::HoldCounts(n) => write!(
                f,
                "a choice among {n} hold counts (1 to {} allowed)",
                crate::format::MAX_HOLD_COUNTS
            ),
            Field::Text(Text::Plant) => write!(
                f,
                "the plant name is over {} bytes or holds a control character",
                crate::format::MAX_NAME_BYTES
            ),
            Field::Text(Text::Method) => write!(
                f,
                "the method name is over {} bytes or holds a control character",
                crate::format::MAX_NAME_BYTES
            ),
            Field::Text(Text::Labels(side)) => write!(
                f,
                "the {side} labels are not one line of 1 to {} printable bytes per channel",
                crate::format::MAX_LABEL_BYTES
            ),
            Field::ControlPeriod => f.write_str("the control period is negative or not finite"),
            Field::ObservationRange(i) => {
                write!(f, "observation range low[{i}] > high[{i}] or NaN")
            }
            Field::WeightScale { tensor, row } => {
                write!(f, "{tensor} row {row} has a negative int8 scale")
            }
            Field::SwitchingVersion { file, needs } => write!(
                f,
                "a version-{file} file with a switching rule of version {needs} and later"
            ),
        }
    }
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FormatError::Truncated => f.write_str("policy file is truncated"),
            FormatError::BadMagic { found } => {
                write!(f, "not a taac policy file (magic bytes {found:02x?})")
            }
            FormatError::UnsupportedVersion { found } => write!(
                f,
                "unsupported policy format version {found} (this build reads versions {} to {})",
                crate::format::OLDEST_READABLE_VERSION,
                crate::format::FORMAT_VERSION
            ),
            FormatError::Checksum { stored, computed } => write!(
                f,
                "checksum mismatch: file says {stored:#010x}, contents give {computed:#010x}"
            ),
            FormatError::TrailingBytes { count } => {
                write!(f, "{count} unexpected bytes after the checksum")
            }
            FormatError::Malformed => f.write_str("policy payload is malformed"),
            FormatError::OverCapacity {
                dim,
                capacity,
                found,
            } => write!(
                f,
                "{dim} is {found}, over this build's capacity of {capacity}"
            ),
            FormatError::LengthMismatch {
                tensor,
                expected_bytes,
                found_bytes,
            } => write!(
                f,
                "{tensor} is {found_bytes} bytes, expected {expected_bytes}"
            ),
            FormatError::LayerCount {
                net,
                expected,
                found,
            } => write!(
                f,
                "{net} has {found} hidden layers, the header declares {expected}"
            ),
            FormatError::NonFinite { tensor, index } => {
                write!(f, "{tensor} value {index} is not finite")
            }
            FormatError::InvalidValue { field } => write!(f, "invalid value: {field}"),
            FormatError::BufferTooSmall { needed } => {
                write!(f, "output buffer too small: {needed} bytes needed")
            }
        }
    }
}

impl fmt::Display for DecideError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecideError::ObservationLength { expected, found } => write!(
                f,
                "observation has {found} elements, the policy expects {expected}"
            ),
            DecideError::NonFiniteObservation { index } => {
                write!(f, "observation element {index} is not finite")
            }
            DecideError::NumericOverflow => {
                f.write_str("networks overflowed to a non-finite value on this observation")
            }
            DecideError::ActionLength { expected, found } => {
                write!(
                    f,
                    "action has {found} elements, the policy acts on {expected}"
                )
            }
            DecideError::InvalidAction { index } => {
                write!(f, "action element {index} is not finite or outside [-1, 1]")
            }
            DecideError::Unbound => f.write_str("the decider has no policy bound to it"),
        }
    }
}

impl core::error::Error for FormatError {}
impl core::error::Error for DecideError {}
