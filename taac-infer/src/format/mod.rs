//! The policy file: one definition, used by the trainer to write and by the target to read.
//!
//! Byte layout (documented with a worked example in `docs/policy-format.md`):
//!
//! | field | encoding |
//! |---|---|
//! | magic | 4 bytes, [`MAGIC`] |
//! | version | postcard varint `u16`, [`FORMAT_VERSION`] |
//! | payload | postcard byte string: varint length, then (version 5) a postcard-encoded [`Wiring`] and a postcard-encoded [`Model`] |
//! | crc32 | 4 bytes little-endian, CRC-32/ISO-HDLC of every byte before it |
//!
//! Decoding checks, in this order: magic, version, envelope lengths, checksum, payload
//! structure, then every tensor's length and finiteness ([`validate`]). Nothing is
//! copied: the decoded [`Policy`] borrows the weights from the input bytes.

mod model;
#[cfg(feature = "std")]
mod quantize;
mod tensor;
mod validate;
mod wiring;

pub use model::{
    Activation, Actor, Critic, Dense, MAX_HIDDEN_LAYERS, MAX_HOLD_COUNTS, Model, ObsNorm, Switching,
};
#[cfg(feature = "std")]
pub use quantize::{Owned, encode_quantized, quantize, widened, widened_bias};
pub use tensor::{F32Bytes, F32Slice, Floats};
pub use validate::validate;
pub use wiring::{MAX_LABEL_BYTES, MAX_NAME_BYTES, WeightEncoding, Wiring};

use crate::error::{Dim, FormatError};
use serde::Serialize;

/// The first four bytes of every policy file.
pub const MAGIC: [u8; 4] = *b"TAAC";

/// The layout version this build writes. Bumped on any change to [`Model`]: 1, the
/// first; 2 added [`Model::switching`] (so SAC policies export); 3 added
/// [`Switching::Hold`] (so SAC-Nrep policies export); 4 added [`Switching::Count`] (so
/// SAC-Krep policies export); 5 put a [`Wiring`] before the model (the weights' encoding,
/// f32, f16 or int8, and what the file says about its plant).
pub const FORMAT_VERSION: u16 = 5;

/// The first version whose payload starts with a [`Wiring`].
pub const WIRING_SINCE: u16 = 5;

/// The oldest version this build reads: versions 2 and 3 are version 4's layout without
/// the later `Switching` variants, so their files decode unchanged; files before version
/// 5 have `f32` weights and say nothing about their plant.
pub const OLDEST_READABLE_VERSION: u16 = 2;

/// CRC-32/ISO-HDLC (the zlib/PNG CRC) with a 256-entry table: 1 KiB of flash.
const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Largest envelope header: magic, a 3-byte varint u16 and a 5-byte varint u32.
const MAX_HEAD: usize = 4 + 3 + 5;

/// A decoded, validated policy whose tensors borrow the file's bytes.
///
/// Obtained only through [`Policy::from_bytes`], so holding one means every check has
/// passed and the forward passes cannot fail on its shapes.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy<'a> {
    model: Model<F32Bytes<'a>>,
    wiring: Option<Wiring<'a, F32Bytes<'a>>>,
    version: u16,
    file_len: usize,
    crc32: u32,
}

impl Policy<'static> {
    /// No policy: zero dimensions, no networks, no file (`file_len` 0). What an unbound
    /// `Decider` holds; never the result of decoding.
    pub(crate) const EMPTY: Self = {
        const NONE: F32Bytes<'static> = F32Bytes::new(&[]);
        const LAYER: Dense<F32Bytes<'static>> = Dense {
            weight: NONE,
            bias: NONE,
        };
        Policy {
            model: Model {
                obs_dim: 0,
                act_dim: 0,
                hidden: heapless::Vec::new(),
                activation: Activation::Relu,
                obs_norm: None,
                action_low: NONE,
                action_high: NONE,
                log_std_min: 0.0,
                log_std_max: 0.0,
                actor: Actor {
                    prev_projection: LAYER,
                    trunk: heapless::Vec::new(),
                    mean: LAYER,
                    log_std: LAYER,
                },
                critic: Critic {
                    trunk: heapless::Vec::new(),
                    output: LAYER,
                },
                critic2: None,
                switch_alpha: 1.0,
                advantage_clip: false,
                switching: Switching::Critic,
            },
            wiring: None,
            version: 0,
            file_len: 0,
            crc32: 0,
        }
    };
}

impl<'a> Policy<'a> {
    /// Decodes and validates a policy file, reading the weights in place.
    ///
    /// # Errors
    /// A [`FormatError`] naming the first problem; see the module docs for the order.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, FormatError> {
        let (version, rest) = magic_and_version(bytes)?;
        let (payload, rest) = postcard::take_from_bytes::<&[u8]>(rest).map_err(decode_error)?;
        let (stored, rest) = rest
            .split_first_chunk::<4>()
            .ok_or(FormatError::Truncated)?;
        if !rest.is_empty() {
            return Err(FormatError::TrailingBytes {
                count: u32::try_from(rest.len()).unwrap_or(u32::MAX),
            });
        }
        let covered = bytes.len() - rest.len() - 4;
        let computed = CRC32.checksum(bytes.get(..covered).unwrap_or_default());
        let stored = u32::from_le_bytes(*stored);
        if stored != computed {
            return Err(FormatError::Checksum { stored, computed });
        }
        let (wiring, payload) = if version >= WIRING_SINCE {
            let (wiring, rest) = postcard::take_from_bytes::<Wiring<'a, F32Bytes<'a>>>(payload)
                .map_err(decode_error)?;
            (Some(wiring), rest)
        } else {
            (None, payload)
        };
        check_depth(payload)?;
        let (model, extra) =
            postcard::take_from_bytes::<Model<F32Bytes<'a>>>(payload).map_err(decode_error)?;
        if !extra.is_empty() {
            return Err(FormatError::Malformed);
        }
        let weights = wiring.map_or(WeightEncoding::F32, |w| w.weights);
        validate(&model, weights)?;
        if let Some(wiring) = &wiring {
            wiring::validate_wiring(
                wiring,
                usize::from(model.obs_dim),
                usize::from(model.act_dim),
            )?;
        }
        let needs = model.switching.since_version();
        if needs > version {
            return Err(FormatError::InvalidValue {
                field: crate::error::Field::SwitchingVersion {
                    file: version,
                    needs,
                },
            });
        }
        Ok(Self {
            model,
            wiring,
            version,
            file_len: bytes.len(),
            crc32: stored,
        })
    }

    /// The decoded model; its tensors borrow the file.
    pub fn model(&self) -> &Model<F32Bytes<'a>> {
        &self.model
    }

    /// What a version-5 file says about itself; `None` for older files (whose weights
    /// are f32).
    pub fn wiring(&self) -> Option<&Wiring<'a, F32Bytes<'a>>> {
        self.wiring.as_ref()
    }

    /// How the weight matrices are stored.
    pub fn weights(&self) -> WeightEncoding {
        self.wiring.map_or(WeightEncoding::F32, |w| w.weights)
    }

    /// Number of weights in `layer`'s matrix, whatever their encoding.
    fn weight_count(&self, layer: &Dense<F32Bytes<'_>>) -> usize {
        let bytes = layer.weight.byte_len();
        match self.weights() {
            WeightEncoding::F32 => bytes / 4,
            WeightEncoding::F16 => bytes / 2,
            WeightEncoding::Int8 => bytes.saturating_sub(4 * self.bias_count(layer)),
        }
    }

    /// Number of biases (outputs) of `layer`.
    fn bias_count(&self, layer: &Dense<F32Bytes<'_>>) -> usize {
        self.weights().biases_in(layer.bias.byte_len())
    }

    /// The format version the file was written in (from [`OLDEST_READABLE_VERSION`] to
    /// [`FORMAT_VERSION`]).
    pub fn version(&self) -> u16 {
        self.version
    }

    /// Size of the file in bytes (its flash footprint).
    pub fn file_len(&self) -> usize {
        self.file_len
    }

    /// The file's CRC-32.
    pub fn crc32(&self) -> u32 {
        self.crc32
    }

    /// Multiply-adds of one decision (greedy or sampled): every actor weight once, and
    /// every critic weight twice, for the previous action and for the proposal (once
    /// under [`Switching::Count`], for the proposal, and under [`Switching::Gate`], for
    /// both together; the gate's own head counts with the actor). On a
    /// single-issue microcontroller this dominates the decision's cycles; on the host it
    /// is the repeatable measure of the work (time is noisy).
    pub fn multiply_adds_per_decision(&self) -> usize {
        let m = &self.model;
        let count = |d: &Dense<F32Bytes<'_>>| self.weight_count(d);
        let weights = |layers: &[Dense<F32Bytes<'_>>]| -> usize {
            layers.iter().map(|d| self.weight_count(d)).sum()
        };
        let gate = match &m.switching {
            Switching::Gate(g) => count(g),
            _ => 0,
        };
        let actor = count(&m.actor.prev_projection)
            + weights(&m.actor.trunk)
            + count(&m.actor.mean)
            + count(&m.actor.log_std)
            + gate;
        let critics: usize = m
            .critics()
            .map(|c| weights(&c.trunk) + count(&c.output))
            .sum();
        let passes = match m.switching {
            Switching::Count(_) | Switching::Gate(_) => 1,
            _ => 2,
        };
        actor + passes * critics
    }

    /// The smallest `Decider` capacities that hold this policy: `(OBS, ACT, HID)`, the
    /// observation and action dimensions and the widest hidden layer.
    pub fn capacities(&self) -> (usize, usize, usize) {
        let m = &self.model;
        let hid = m.hidden.iter().copied().max().map_or(0, usize::from);
        (usize::from(m.obs_dim), usize::from(m.act_dim), hid)
    }

    /// Bytes of decision state a `Decider` of exactly [`Policy::capacities`] needs
    /// ([`crate::state_bytes`]).
    pub fn state_bytes(&self) -> usize {
        let (obs, act, hid) = self.capacities();
        crate::state_bytes(obs, act, hid)
    }

    /// Number of parameters (weights and biases) in the actor and critics.
    pub fn parameter_count(&self) -> usize {
        let m = &self.model;
        let dense = |d: &Dense<F32Bytes<'_>>| self.weight_count(d) + self.bias_count(d);
        let actor = dense(&m.actor.prev_projection)
            + m.actor.trunk.iter().map(dense).sum::<usize>()
            + dense(&m.actor.mean)
            + dense(&m.actor.log_std);
        let critics: usize = m
            .critics()
            .map(|c| c.trunk.iter().map(dense).sum::<usize>() + dense(&c.output))
            .sum();
        actor + critics
    }
}

/// The whole file's length as its first bytes declare it (magic, version and payload
/// length; [`HEAD_BYTES`] bytes are always enough), so that a host reads a policy without
/// reading past it: a file of another kind is refused after four bytes, and no read is
/// larger than the length the header declares.
///
/// # Errors
/// [`FormatError::BadMagic`], [`FormatError::UnsupportedVersion`], or
/// [`FormatError::Truncated`] when `head` ends inside the header.
pub fn declared_len(head: &[u8]) -> Result<usize, FormatError> {
    let (_, rest) = magic_and_version(head)?;
    let (payload, rest) = postcard::take_from_bytes::<u32>(rest).map_err(decode_error)?;
    let header = head.len() - rest.len();
    usize::try_from(payload)
        .ok()
        .and_then(|p| p.checked_add(header + 4))
        .ok_or(FormatError::Malformed)
}

/// The version of a file that starts with [`MAGIC`] and a readable version, and the
/// bytes after them.
fn magic_and_version(bytes: &[u8]) -> Result<(u16, &[u8]), FormatError> {
    let (magic, rest) = bytes
        .split_first_chunk::<4>()
        .ok_or(FormatError::Truncated)?;
    if *magic != MAGIC {
        return Err(FormatError::BadMagic { found: *magic });
    }
    let (version, rest) = postcard::take_from_bytes::<u16>(rest).map_err(decode_error)?;
    if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(FormatError::UnsupportedVersion { found: version });
    }
    Ok((version, rest))
}

/// The most bytes [`declared_len`] needs to see.
pub const HEAD_BYTES: usize = MAX_HEAD;

/// Reports a hidden-layer count over [`MAX_HIDDEN_LAYERS`] as a capacity error rather
/// than the generic `Malformed` the fixed-capacity list would give.
///
/// The payload starts `obs_dim, act_dim, hidden.len()`, all varints, so the count can be
/// read without decoding the rest.
fn check_depth(payload: &[u8]) -> Result<(), FormatError> {
    let ((_, _, depth), _) =
        postcard::take_from_bytes::<(u16, u16, u32)>(payload).map_err(decode_error)?;
    if depth as usize > MAX_HIDDEN_LAYERS {
        return Err(FormatError::OverCapacity {
            dim: Dim::Depth,
            capacity: MAX_HIDDEN_LAYERS as u32,
            found: depth,
        });
    }
    Ok(())
}

fn decode_error(e: postcard::Error) -> FormatError {
    match e {
        postcard::Error::DeserializeUnexpectedEnd => FormatError::Truncated,
        _ => FormatError::Malformed,
    }
}

/// Size in bytes of the file [`encode`] writes for `model` and `wiring`.
///
/// # Errors
/// As [`encode`], except [`FormatError::BufferTooSmall`].
pub fn encoded_len<T: Floats + Serialize>(
    model: &Model<T>,
    wiring: &Wiring<'_, T>,
) -> Result<usize, FormatError> {
    validate(model, wiring.weights)?;
    wiring::validate_wiring(
        wiring,
        usize::from(model.obs_dim),
        usize::from(model.act_dim),
    )?;
    let payload = payload_len(model, wiring)?;
    Ok(head_len(payload)? + payload + 4)
}

/// Validates `model` and `wiring` and writes them as a policy file of version
/// [`FORMAT_VERSION`] into `out`; returns the bytes written. The model's weight matrices
/// must already be in `wiring.weights`' encoding (`quantize`, feature `std`, makes them so).
///
/// # Errors
/// Any [`validate`] error (the encoder refuses to write a file the decoder would reject),
/// or [`FormatError::BufferTooSmall`] with the size needed.
pub fn encode<T: Floats + Serialize>(
    model: &Model<T>,
    wiring: &Wiring<'_, T>,
    out: &mut [u8],
) -> Result<usize, FormatError> {
    let needed = encoded_len(model, wiring)?;
    write(model, wiring, needed, out)
}

/// Writes the file of `needed` bytes ([`encoded_len`], which has validated both) into
/// `out`; returns `needed`.
fn write<T: Floats + Serialize>(
    model: &Model<T>,
    wiring: &Wiring<'_, T>,
    needed: usize,
    out: &mut [u8],
) -> Result<usize, FormatError> {
    let too_small = FormatError::BufferTooSmall {
        needed: u32::try_from(needed).unwrap_or(u32::MAX),
    };
    let out = out.get_mut(..needed).ok_or(too_small)?;
    let payload = payload_len(model, wiring)?;
    let (head, body) = out
        .split_at_mut_checked(head_len(payload)?)
        .ok_or(too_small)?;
    write_head(payload, head)?;
    let body = body.get_mut(..payload).ok_or(too_small)?;
    let used = postcard::to_slice(wiring, body)
        .map_err(|_| too_small)?
        .len();
    postcard::to_slice(model, body.get_mut(used..).ok_or(too_small)?).map_err(|_| too_small)?;
    let (covered, crc) = out.split_at_mut_checked(needed - 4).ok_or(too_small)?;
    if let Some(crc) = crc.first_chunk_mut::<4>() {
        *crc = CRC32.checksum(covered).to_le_bytes();
    }
    Ok(needed)
}

/// Whether `name` can name a C array: letters, digits and `_`, not starting with a digit.
pub fn is_c_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Encodes `model` and `wiring` into a new vector (host tools only).
///
/// # Errors
/// As [`encode`], never [`FormatError::BufferTooSmall`].
#[cfg(feature = "std")]
pub fn encode_to_vec<T: Floats + Serialize>(
    model: &Model<T>,
    wiring: &Wiring<'_, T>,
) -> Result<std::vec::Vec<u8>, FormatError> {
    let needed = encoded_len(model, wiring)?;
    let mut out = std::vec![0u8; needed];
    write(model, wiring, needed, &mut out)?;
    Ok(out)
}

fn payload_len<T: Serialize>(
    model: &Model<T>,
    wiring: &Wiring<'_, T>,
) -> Result<usize, FormatError> {
    let wiring =
        postcard::serialize_with_flavor(wiring, Counter(0)).map_err(|_| FormatError::Malformed)?;
    let model =
        postcard::serialize_with_flavor(model, Counter(0)).map_err(|_| FormatError::Malformed)?;
    Ok(wiring + model)
}

fn head_len(payload: usize) -> Result<usize, FormatError> {
    let mut scratch = [0u8; MAX_HEAD];
    write_head(payload, &mut scratch)
}

/// Writes magic, version and payload length into `out`; returns the bytes used.
fn write_head(payload: usize, out: &mut [u8]) -> Result<usize, FormatError> {
    let len = u32::try_from(payload).map_err(|_| FormatError::Malformed)?;
    let too_small = FormatError::BufferTooSmall {
        needed: MAX_HEAD as u32,
    };
    let (magic, rest) = out.split_first_chunk_mut::<4>().ok_or(too_small)?;
    *magic = MAGIC;
    let version = postcard::to_slice(&FORMAT_VERSION, rest)
        .map_err(|_| too_small)?
        .len();
    let rest = rest.get_mut(version..).ok_or(too_small)?;
    let length = postcard::to_slice(&len, rest).map_err(|_| too_small)?.len();
    Ok(4 + version + length)
}

/// A postcard flavor that only counts bytes, to size buffers before writing.
struct Counter(usize);

impl postcard::ser_flavors::Flavor for Counter {
    type Output = usize;

    fn try_push(&mut self, _: u8) -> postcard::Result<()> {
        self.0 += 1;
        Ok(())
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.0 += data.len();
        Ok(())
    }

    fn finalize(self) -> postcard::Result<usize> {
        Ok(self.0)
    }
}
