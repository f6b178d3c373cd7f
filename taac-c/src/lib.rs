//! A C interface to `taac-infer` (`include/taac.h` declares it): a decider built in
//! storage the caller owns, decisions into the caller's buffers, results as negative
//! codes. No allocation, and no panic: the panic handler refers to a symbol defined
//! nowhere, so a program links against this library only if no panic is reachable.
//!
//! The header is generated from this file by cbindgen (`cbindgen.toml`; CI checks that
//! the committed one is what cbindgen writes): `cbindgen --config cbindgen.toml --crate
//! taac-c --output include/taac.h`, in this directory.
//!
//! This file is the crate's one `unsafe` module, as a C ABI demands: every pointer comes
//! from C and is checked for null, size and alignment before it is used.
#![no_std]
#![allow(unsafe_code)]

use core::ffi::{c_char, c_int, c_void};
use taac_infer::{DecideError, Decider, FormatError, Mode};

/// The decider behind the C handle: observations up to 64, actions up to 16, hidden
/// layers up to 256 wide.
type CDecider = Decider<'static, 64, 16, 256>;

/// A decider, as C sees it: opaque, built by `taac_decider_init` in the caller's storage.
pub struct TaacDecider {
    _opaque: [u8; 0],
}

/// Bytes of a decider's storage (`taac_decider_size()` returns the exact value; this
/// bounds it).
pub const TAAC_DECIDER_BYTES: usize = 8192;
/// Alignment of a decider's storage (`taac_decider_align()` returns the exact value).
pub const TAAC_DECIDER_ALIGN: usize = 8;

const _: () = assert!(core::mem::size_of::<CDecider>() <= TAAC_DECIDER_BYTES);
const _: () = assert!(core::mem::align_of::<CDecider>() <= TAAC_DECIDER_ALIGN);

/// Evaluation mode: the mean action, the better option.
pub const TAAC_GREEDY: c_int = 0;
/// Rollout mode: sampled from the policy's seeded generator.
pub const TAAC_SAMPLED: c_int = 1;

/// Success. Every other result is negative; `taac_error_name()` names it.
pub const TAAC_OK: c_int = 0;
/// A required pointer is NULL.
pub const TAAC_ERR_NULL: c_int = -1;
/// The storage is too small or misaligned.
pub const TAAC_ERR_STORAGE: c_int = -2;
/// A mode other than `TAAC_GREEDY`, `TAAC_SAMPLED`.
pub const TAAC_ERR_MODE: c_int = -3;
/// The file ends early.
pub const TAAC_ERR_TRUNCATED: c_int = -10;
/// Not a policy file.
pub const TAAC_ERR_BAD_MAGIC: c_int = -11;
/// A format version this build cannot read.
pub const TAAC_ERR_VERSION: c_int = -12;
/// The CRC does not match.
pub const TAAC_ERR_CHECKSUM: c_int = -13;
/// Bytes after the checksum.
pub const TAAC_ERR_TRAILING: c_int = -14;
/// The payload is not a model.
pub const TAAC_ERR_MALFORMED: c_int = -15;
/// A dimension over the capacities (observations 64, actions 16, hidden layers 256).
pub const TAAC_ERR_OVER_CAPACITY: c_int = -16;
/// A tensor of the wrong length or layer count.
pub const TAAC_ERR_SHAPE: c_int = -17;
/// A NaN or infinite weight.
pub const TAAC_ERR_NON_FINITE: c_int = -18;
/// A value out of its range.
pub const TAAC_ERR_INVALID_VALUE: c_int = -19;
/// Another format error.
pub const TAAC_ERR_FORMAT: c_int = -20;
/// The observation has the wrong length.
pub const TAAC_ERR_OBS_LENGTH: c_int = -30;
/// A NaN or infinite reading.
pub const TAAC_ERR_NON_FINITE_OBS: c_int = -31;
/// The networks overflowed on an extreme reading.
pub const TAAC_ERR_OVERFLOW: c_int = -32;
/// The action buffer is shorter than the action.
pub const TAAC_ERR_ACTION_LENGTH: c_int = -33;
/// Another decision error.
pub const TAAC_ERR_DECIDE: c_int = -34;

/// The header's code of a format error.
fn format_code(e: FormatError) -> c_int {
    match e {
        FormatError::Truncated => TAAC_ERR_TRUNCATED,
        FormatError::BadMagic { .. } => TAAC_ERR_BAD_MAGIC,
        FormatError::UnsupportedVersion { .. } => TAAC_ERR_VERSION,
        FormatError::Checksum { .. } => TAAC_ERR_CHECKSUM,
        FormatError::TrailingBytes { .. } => TAAC_ERR_TRAILING,
        FormatError::Malformed => TAAC_ERR_MALFORMED,
        FormatError::OverCapacity { .. } => TAAC_ERR_OVER_CAPACITY,
        FormatError::LengthMismatch { .. } | FormatError::LayerCount { .. } => TAAC_ERR_SHAPE,
        FormatError::NonFinite { .. } => TAAC_ERR_NON_FINITE,
        FormatError::InvalidValue { .. } => TAAC_ERR_INVALID_VALUE,
        _ => TAAC_ERR_FORMAT,
    }
}

/// The header's code of a decision error.
fn decide_code(e: DecideError) -> c_int {
    match e {
        DecideError::ObservationLength { .. } => TAAC_ERR_OBS_LENGTH,
        DecideError::NonFiniteObservation { .. } => TAAC_ERR_NON_FINITE_OBS,
        DecideError::NumericOverflow => TAAC_ERR_OVERFLOW,
        DecideError::ActionLength { .. } => TAAC_ERR_ACTION_LENGTH,
        _ => TAAC_ERR_DECIDE,
    }
}

/// Bytes a decider's storage needs.
#[unsafe(no_mangle)]
pub extern "C" fn taac_decider_size() -> usize {
    core::mem::size_of::<CDecider>()
}

/// Alignment a decider's storage needs.
#[unsafe(no_mangle)]
pub extern "C" fn taac_decider_align() -> usize {
    core::mem::align_of::<CDecider>()
}

/// Decodes `policy` and builds a decider in `storage`; on success sets `*decider`.
///
/// # Safety
/// `storage` must be valid for writes of `storage_len` bytes and not used otherwise while
/// the decider lives; `policy` must be valid for reads of `policy_len` bytes, unchanged,
/// for as long as the decider is used (a policy in flash is); `decider` must be valid
/// for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_decider_init(
    storage: *mut c_void,
    storage_len: usize,
    policy: *const u8,
    policy_len: usize,
    seed: u64,
    decider: *mut *mut TaacDecider,
) -> c_int {
    if storage.is_null() || policy.is_null() || decider.is_null() {
        return TAAC_ERR_NULL;
    }
    if storage_len < taac_decider_size() || !(storage as usize).is_multiple_of(taac_decider_align())
    {
        return TAAC_ERR_STORAGE;
    }
    // SAFETY: `policy` is non-null and, by the caller's contract, valid for `policy_len`
    // bytes that stay unchanged while the decider (which borrows them) is used: the
    // 'static lifetime stands for that promise.
    let bytes: &'static [u8] = unsafe { core::slice::from_raw_parts(policy, policy_len) };
    match CDecider::from_bytes(bytes, seed) {
        Ok(d) => {
            let at = storage.cast::<CDecider>();
            // SAFETY: `at` is non-null, aligned for a `CDecider` and valid for
            // `size_of::<CDecider>()` bytes (checked above); nothing else uses the storage
            // (the caller's contract), so writing without dropping old contents is sound.
            unsafe { at.write(d) };
            // SAFETY: `decider` is non-null and valid for a write (the caller's contract).
            unsafe { decider.write(at.cast()) };
            TAAC_OK
        }
        Err(e) => format_code(e),
    }
}

/// The decider behind a handle, if the handle is not null.
///
/// # Safety
/// A non-null `decider` must come from [`taac_decider_init`] and still be alive.
unsafe fn handle<'a>(decider: *mut TaacDecider) -> Option<&'a mut CDecider> {
    // SAFETY: a non-null handle points at a `CDecider` that `taac_decider_init` wrote
    // and that the caller has not reused (its contract); `as_mut` gives `None` for null.
    unsafe { decider.cast::<CDecider>().as_mut() }
}

/// Observation dimension of the decider's policy (0 for a null handle).
///
/// # Safety
/// As [`taac_decide`]'s `decider`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_obs_dim(decider: *const TaacDecider) -> usize {
    // SAFETY: the caller's contract; only read through the shared reference.
    unsafe { handle(decider.cast_mut()) }.map_or(0, |d| usize::from(d.policy().model().obs_dim))
}

/// Action dimension of the decider's policy (0 for a null handle).
///
/// # Safety
/// As [`taac_decide`]'s `decider`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_act_dim(decider: *const TaacDecider) -> usize {
    // SAFETY: the caller's contract; only read through the shared reference.
    unsafe { handle(decider.cast_mut()) }.map_or(0, |d| usize::from(d.policy().model().act_dim))
}

/// Starts an episode: the previous action becomes zero.
///
/// # Safety
/// As [`taac_decide`]'s `decider`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_reset(decider: *mut TaacDecider) {
    // SAFETY: the caller's contract.
    if let Some(d) = unsafe { handle(decider) } {
        d.reset();
    }
}

/// One decision at `obs` (`obs_len` values): writes the command, in the plant's units,
/// into `action` (`action_len >= taac_act_dim()`) and, if `info` is not NULL, what was
/// chosen. On an error nothing is written and the decider's state is unchanged: hold the
/// last command.
///
/// # Safety
/// `decider` must come from [`taac_decider_init`]; `obs` must be valid for reads of
/// `obs_len` floats, `action` for writes of `action_len` floats, `info` (if not null)
/// for a write; none may overlap the decider's storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_decide(
    decider: *mut TaacDecider,
    obs: *const f32,
    obs_len: usize,
    mode: c_int,
    action: *mut f32,
    action_len: usize,
    info: *mut Info,
) -> c_int {
    // SAFETY: the caller's contract for `decider`.
    let Some(d) = (unsafe { handle(decider) }) else {
        return TAAC_ERR_NULL;
    };
    if obs.is_null() || action.is_null() {
        return TAAC_ERR_NULL;
    }
    let mode = match mode {
        TAAC_GREEDY => Mode::Greedy,
        TAAC_SAMPLED => Mode::Sampled,
        _ => return TAAC_ERR_MODE,
    };
    let act_dim = usize::from(d.policy().model().act_dim);
    if action_len < act_dim {
        return decide_code(DecideError::ActionLength {
            expected: d.policy().model().act_dim,
            found: u32::try_from(action_len).unwrap_or(u32::MAX),
        });
    }
    // SAFETY: `obs` is non-null and valid for `obs_len` reads (the caller's contract).
    let reading = unsafe { core::slice::from_raw_parts(obs, obs_len) };
    match d.decide(reading, mode) {
        Ok(decision) => {
            // SAFETY: `action` is non-null and valid for `action_len >= act_dim` writes
            // (checked above, and the caller's contract).
            let out = unsafe { core::slice::from_raw_parts_mut(action, action_len) };
            for (o, a) in out.iter_mut().zip(decision.action()) {
                *o = *a;
            }
            // SAFETY: `info` is null (skipped) or valid for a write (the contract).
            if let Some(info) = unsafe { info.as_mut() } {
                *info = Info {
                    switched: u8::from(decision.switched),
                    q_repeat: decision.q_repeat,
                    q_switch: decision.q_switch,
                };
            }
            TAAC_OK
        }
        Err(e) => decide_code(e),
    }
}

/// What a decision chose, beside its action (`taac_decision` in C).
#[repr(C)]
pub struct Info {
    /// 1: acted on the new proposal; 0: repeated the previous action.
    pub switched: u8,
    /// The critic's value of repeating (NaN on a held tick).
    pub q_repeat: f32,
    /// Its value of switching.
    pub q_switch: f32,
}

/// The name of a result code, e.g. "TAAC_ERR_CHECKSUM" (a NUL-terminated string with
/// static lifetime).
#[unsafe(no_mangle)]
pub extern "C" fn taac_error_name(code: c_int) -> *const c_char {
    let name: &'static [u8] = match code {
        TAAC_OK => b"TAAC_OK\0",
        TAAC_ERR_NULL => b"TAAC_ERR_NULL\0",
        TAAC_ERR_STORAGE => b"TAAC_ERR_STORAGE\0",
        TAAC_ERR_MODE => b"TAAC_ERR_MODE\0",
        TAAC_ERR_TRUNCATED => b"TAAC_ERR_TRUNCATED\0",
        TAAC_ERR_BAD_MAGIC => b"TAAC_ERR_BAD_MAGIC\0",
        TAAC_ERR_VERSION => b"TAAC_ERR_VERSION\0",
        TAAC_ERR_CHECKSUM => b"TAAC_ERR_CHECKSUM\0",
        TAAC_ERR_TRAILING => b"TAAC_ERR_TRAILING\0",
        TAAC_ERR_MALFORMED => b"TAAC_ERR_MALFORMED\0",
        TAAC_ERR_OVER_CAPACITY => b"TAAC_ERR_OVER_CAPACITY\0",
        TAAC_ERR_SHAPE => b"TAAC_ERR_SHAPE\0",
        TAAC_ERR_NON_FINITE => b"TAAC_ERR_NON_FINITE\0",
        TAAC_ERR_INVALID_VALUE => b"TAAC_ERR_INVALID_VALUE\0",
        TAAC_ERR_FORMAT => b"TAAC_ERR_FORMAT\0",
        TAAC_ERR_OBS_LENGTH => b"TAAC_ERR_OBS_LENGTH\0",
        TAAC_ERR_NON_FINITE_OBS => b"TAAC_ERR_NON_FINITE_OBS\0",
        TAAC_ERR_OVERFLOW => b"TAAC_ERR_OVERFLOW\0",
        TAAC_ERR_ACTION_LENGTH => b"TAAC_ERR_ACTION_LENGTH\0",
        TAAC_ERR_DECIDE => b"TAAC_ERR_DECIDE\0",
        _ => b"unknown taac result\0",
    };
    name.as_ptr().cast()
}

unsafe extern "C" {
    /// Defined nowhere: a program links only if no panic path survived optimisation.
    fn taac_c_panic_is_reachable() -> !;
}

#[cfg(not(test))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    // SAFETY: never executed; the call exists only to fail the link (see above).
    unsafe { taac_c_panic_is_reachable() }
}
