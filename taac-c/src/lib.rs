//! A C interface to `taac-infer` (`include/taac.h` declares it): a decider built in
//! storage the caller owns, decisions into the caller's buffers, results as negative
//! codes. No allocation, and no panic: the panic handler refers to a symbol defined
//! nowhere, so a program links against this library only if no panic is reachable.
//!
//! This file is the crate's one `unsafe` module, as a C ABI demands: every pointer comes
//! from C and is checked for null, size and alignment before it is used.
#![no_std]
#![allow(unsafe_code)]

use core::ffi::{c_char, c_int};
use taac_infer::{DecideError, Decider, FormatError, Mode};

/// The decider behind the C handle: observations up to 64, actions up to 16, hidden
/// layers up to 256 wide.
type CDecider = Decider<'static, 64, 16, 256>;

/// `TAAC_DECIDER_BYTES` and `TAAC_DECIDER_ALIGN` of the header bound the real size.
const _: () = assert!(core::mem::size_of::<CDecider>() <= 8192);
const _: () = assert!(core::mem::align_of::<CDecider>() <= 8);

const OK: c_int = 0;
const ERR_NULL: c_int = -1;
const ERR_STORAGE: c_int = -2;
const ERR_MODE: c_int = -3;

/// The header's code of a format error.
fn format_code(e: FormatError) -> c_int {
    match e {
        FormatError::Truncated => -10,
        FormatError::BadMagic { .. } => -11,
        FormatError::UnsupportedVersion { .. } => -12,
        FormatError::Checksum { .. } => -13,
        FormatError::TrailingBytes { .. } => -14,
        FormatError::Malformed => -15,
        FormatError::OverCapacity { .. } => -16,
        FormatError::LengthMismatch { .. } | FormatError::LayerCount { .. } => -17,
        FormatError::NonFinite { .. } => -18,
        FormatError::InvalidValue { .. } => -19,
        _ => -20,
    }
}

/// The header's code of a decision error.
fn decide_code(e: DecideError) -> c_int {
    match e {
        DecideError::ObservationLength { .. } => -30,
        DecideError::NonFiniteObservation { .. } => -31,
        DecideError::NumericOverflow => -32,
        DecideError::ActionLength { .. } => -33,
        _ => -34,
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

/// Decodes the policy and builds a decider in `storage`.
///
/// # Safety
/// `storage` must be valid for writes of `storage_len` bytes and not used otherwise while
/// the decider lives; `policy` must be valid for reads of `policy_len` bytes, unchanged,
/// for as long as the decider is used; `decider` must be valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_decider_init(
    storage: *mut u8,
    storage_len: usize,
    policy: *const u8,
    policy_len: usize,
    seed: u64,
    decider: *mut *mut CDecider,
) -> c_int {
    if storage.is_null() || policy.is_null() || decider.is_null() {
        return ERR_NULL;
    }
    if storage_len < taac_decider_size() || !(storage as usize).is_multiple_of(taac_decider_align())
    {
        return ERR_STORAGE;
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
            unsafe { decider.write(at) };
            OK
        }
        Err(e) => format_code(e),
    }
}

/// The decider behind a handle, if the handle is not null.
///
/// # Safety
/// A non-null `decider` must come from [`taac_decider_init`] and still be alive.
unsafe fn handle<'a>(decider: *mut CDecider) -> Option<&'a mut CDecider> {
    // SAFETY: a non-null handle points at a `CDecider` that `taac_decider_init` wrote
    // and that the caller has not reused (its contract); `as_mut` gives `None` for null.
    unsafe { decider.as_mut() }
}

/// Observation dimension of the decider's policy (0 for a null handle).
///
/// # Safety
/// As [`taac_decide`]'s `decider`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_obs_dim(decider: *const CDecider) -> usize {
    // SAFETY: the caller's contract; only read through the shared reference.
    unsafe { handle(decider.cast_mut()) }.map_or(0, |d| usize::from(d.policy().model().obs_dim))
}

/// Action dimension of the decider's policy (0 for a null handle).
///
/// # Safety
/// As [`taac_decide`]'s `decider`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_act_dim(decider: *const CDecider) -> usize {
    // SAFETY: the caller's contract; only read through the shared reference.
    unsafe { handle(decider.cast_mut()) }.map_or(0, |d| usize::from(d.policy().model().act_dim))
}

/// Starts an episode.
///
/// # Safety
/// As [`taac_decide`]'s `decider`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_reset(decider: *mut CDecider) {
    // SAFETY: the caller's contract.
    if let Some(d) = unsafe { handle(decider) } {
        d.reset();
    }
}

/// One decision at `obs`; the command (plant units) into `action`, what was chosen into
/// `info` (if not null).
///
/// # Safety
/// `decider` must come from [`taac_decider_init`]; `obs` must be valid for reads of
/// `obs_len` floats, `action` for writes of `action_len` floats, `info` (if not null)
/// for a write; none may overlap the decider's storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn taac_decide(
    decider: *mut CDecider,
    obs: *const f32,
    obs_len: usize,
    mode: c_int,
    action: *mut f32,
    action_len: usize,
    info: *mut Info,
) -> c_int {
    // SAFETY: the caller's contract for `decider`.
    let Some(d) = (unsafe { handle(decider) }) else {
        return ERR_NULL;
    };
    if obs.is_null() || action.is_null() {
        return ERR_NULL;
    }
    let mode = match mode {
        0 => Mode::Greedy,
        1 => Mode::Sampled,
        _ => return ERR_MODE,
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
            OK
        }
        Err(e) => decide_code(e),
    }
}

/// `taac_decision` of the header.
#[repr(C)]
pub struct Info {
    /// 1: acted on the proposal.
    pub switched: u8,
    /// The value of repeating.
    pub q_repeat: f32,
    /// The value of switching.
    pub q_switch: f32,
}

/// The name of a result code, as a NUL-terminated string with static lifetime.
#[unsafe(no_mangle)]
pub extern "C" fn taac_error_name(code: c_int) -> *const c_char {
    let name: &'static [u8] = match code {
        0 => b"TAAC_OK\0",
        -1 => b"TAAC_ERR_NULL\0",
        -2 => b"TAAC_ERR_STORAGE\0",
        -3 => b"TAAC_ERR_MODE\0",
        -10 => b"TAAC_ERR_TRUNCATED\0",
        -11 => b"TAAC_ERR_BAD_MAGIC\0",
        -12 => b"TAAC_ERR_VERSION\0",
        -13 => b"TAAC_ERR_CHECKSUM\0",
        -14 => b"TAAC_ERR_TRAILING\0",
        -15 => b"TAAC_ERR_MALFORMED\0",
        -16 => b"TAAC_ERR_OVER_CAPACITY\0",
        -17 => b"TAAC_ERR_SHAPE\0",
        -18 => b"TAAC_ERR_NON_FINITE\0",
        -19 => b"TAAC_ERR_INVALID_VALUE\0",
        -20 => b"TAAC_ERR_FORMAT\0",
        -30 => b"TAAC_ERR_OBS_LENGTH\0",
        -31 => b"TAAC_ERR_NON_FINITE_OBS\0",
        -32 => b"TAAC_ERR_OVERFLOW\0",
        -33 => b"TAAC_ERR_ACTION_LENGTH\0",
        -34 => b"TAAC_ERR_DECIDE\0",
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
