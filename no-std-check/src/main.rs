//! Decodes the golden policy and takes decisions with no std and no allocator. If any
//! dependency of `taac-infer` pulls std in, this fails to build with a duplicate
//! `panic_impl` lang item naming the culprit; if one needs an allocator, it fails to
//! link (there is no `#[global_allocator]`); and if any panic is reachable from decoding
//! or deciding, it fails to link (see the panic handler).
#![no_std]
#![no_main]

use core::panic::PanicInfo;
use taac_infer::{Decider, Mode};

/// The golden file of the format tests, placed in flash (`.rodata`) as firmware would.
static POLICY: &[u8] = include_bytes!("../../taac-infer/tests/data/tiny-v5.taac");

/// The same model under the learned-count and learned-switch rules (`Switching::Count`,
/// `Switching::Gate`), whose decision paths are separate, and with f16 and int8 weights
/// (format version 5), whose dot products are.
static RULES: [&[u8]; 4] = [
    include_bytes!("../../taac-infer/tests/data/tiny-count-v5.taac"),
    include_bytes!("../../taac-infer/tests/data/tiny-gate-v5.taac"),
    include_bytes!("../../taac-infer/tests/data/tiny-f16-v5.taac"),
    include_bytes!("../../taac-infer/tests/data/tiny-int8-v5.taac"),
];

unsafe extern "C" {
    /// Defined nowhere. The panic handler calls it, so the binary links only if the
    /// optimiser removed every path to a panic: a link error naming this symbol means
    /// something in decode or decide can panic.
    fn taac_panic_is_reachable() -> !;
}

#[panic_handler]
fn panic(_: &PanicInfo<'_>) -> ! {
    // SAFETY: never executed; the call exists only to fail the link (see above).
    unsafe { taac_panic_is_reachable() }
}

/// Decodes the policy and runs a few decisions; the exit status says how it went:
/// 0 when the first greedy decision is the hand-computed one (switch, action 9.2414).
fn run() -> i32 {
    // the bytes pass through `black_box`, so the optimiser cannot read the file at
    // compile time and fold away the paths its contents decide (and the panics on
    // them): the link check then holds for any file, not for this one
    let policy = core::hint::black_box(POLICY);
    #[cfg(feature = "planted-panic")]
    if policy.get(5).is_some_and(|&b| b == 0xff) {
        // a panic on a path only the file's bytes decide: with the bytes hidden this
        // must fail the link (CI builds it and requires the failure)
        panic!("planted");
    }
    let Ok(mut decider) = Decider::<2, 1, 2>::from_bytes(policy, 1) else {
        return 1;
    };
    let Ok(first) = decider.decide(&[3.0, 0.25], Mode::Greedy) else {
        return 2;
    };
    let expected = first.switched && first.action().iter().all(|a| (a - 9.241_418).abs() < 1e-4);
    for obs in [[1.0f32, -2.0], [0.0, 0.0]] {
        for mode in [Mode::Greedy, Mode::Sampled] {
            if decider.decide(core::hint::black_box(&obs), mode).is_err() {
                return 3;
            }
        }
    }
    for policy in RULES {
        let Ok(mut decider) = Decider::<2, 1, 2>::from_bytes(core::hint::black_box(policy), 1)
        else {
            return 5;
        };
        for mode in [Mode::Greedy, Mode::Sampled, Mode::Sampled, Mode::Greedy] {
            if decider
                .decide(core::hint::black_box(&[3.0, 0.25]), mode)
                .is_err()
            {
                return 6;
            }
        }
    }
    if expected { 0 } else { 4 }
}

/// Entry point, in place of the C runtime's: the kernel enters with a 16-byte aligned
/// stack and no return address, so align, call into Rust, and never come back.
#[unsafe(naked)]
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    core::arch::naked_asm!("xor ebp, ebp", "and rsp, -16", "call {entry}", "ud2", entry = sym entry)
}

extern "C" fn entry() -> ! {
    let status = run();
    // SAFETY: the Linux x86_64 `exit_group` system call (231) takes a status and does
    // not return; no memory is passed.
    unsafe {
        core::arch::asm!("syscall", in("rax") 231, in("rdi") status, options(noreturn, nostack));
    }
}

/// The host's precompiled `core` refers to an unwinding personality even with
/// `panic = "abort"`; nothing unwinds here, so an empty one satisfies the linker (a
/// bare-metal target needs none).
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}
