//! The processor-in-the-loop firmware: `taac-infer` decides on the emulated Cortex-M4F
//! what `firmware-sim run --pil` asks, over UART0, so that a closed loop on the host's
//! plant runs with every decision made by the target build (`firmware-sim/src/pil.rs`
//! is the other end and documents the protocol).
//!
//! Built with `--features pil`: the board's full memory (4 MiB of code memory at 0, 4 MiB
//! of RAM at `0x2000_0000`), for a policy file of up to 3 MiB received into RAM.
#![no_std]
#![no_main]

#[path = "../board.rs"]
mod board;

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug;
use taac_infer::{DecideError, Mode};

// `type Target = Decider<'static, OBS, ACT, HID>`: by default the capacities of
// `firmware-sim`'s host decider, so that any file it runs runs here; built with
// `TAAC_PIL_CAPACITIES=OBS,ACT,HID`, one file's own (the RAM a firmware for it needs).
include!(concat!(env!("OUT_DIR"), "/capacities.rs"));

/// The largest policy file received.
const MAX_POLICY: usize = 3 << 20;

/// SysTick's reload: the longest count it can time.
const RELOAD: u32 = 0x00ff_ffff;

#[entry]
fn main() -> ! {
    static mut POLICY: [u8; MAX_POLICY] = [0; MAX_POLICY];
    // a constant, bound in place below: no copy of the decider on the stack
    static mut DECIDER: Target = Target::unbound();
    board::paint_stack();
    board::init();
    let Some(mut core) = cortex_m::Peripherals::take() else {
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    };
    let syst = &mut core.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(RELOAD);
    syst.clear_current();
    syst.enable_counter();
    board::send(b"R");
    // first, the policy: P len:u32 bytes; reply 0, or 1 and a message (one policy per
    // run: from here on the buffer is only read, by the decider)
    let len = loop {
        if board::receive() != b'P' {
            refuse(b"the first request must load the policy");
            continue;
        }
        let mut n = [0u8; 4];
        board::receive_into(&mut n);
        let len = u32::from_le_bytes(n) as usize;
        if len > MAX_POLICY {
            refuse(b"the policy file is larger than the target's buffer");
            continue;
        }
        board::receive_into(&mut POLICY[..len]);
        board::send(&[0]);
        break len;
    };
    let policy: &'static [u8] = &POLICY[..len];
    loop {
        match board::receive() {
            // S seed:u64: bind the policy to a decider seeded so; reply 0 or 1
            b'S' => {
                let mut s = [0u8; 8];
                board::receive_into(&mut s);
                match DECIDER.bind(policy, u64::from_le_bytes(s)) {
                    Ok(()) => board::send(&[0]),
                    Err(taac_infer::FormatError::OverCapacity { .. }) => {
                        refuse(b"the policy is larger than this build's decider capacities")
                    }
                    Err(_) => refuse(b"the policy file is refused"),
                }
            }
            // E: a new episode
            b'E' => {
                DECIDER.reset();
                board::send(&[0]);
            }
            // D mode:u8 n:u8 obs:f32*n: one decision; reply status, then on 0 the
            // switch, q_repeat, q_switch, SysTick counts of the decision, m:u8, action*m
            b'D' => {
                let mode = board::receive();
                let n = usize::from(board::receive());
                let mut obs = [0.0f32; 64];
                for o in obs.iter_mut().take(n) {
                    let mut b = [0u8; 4];
                    board::receive_into(&mut b);
                    *o = f32::from_le_bytes(b);
                }
                let d = &mut *DECIDER;
                if !d.is_bound() {
                    refuse(b"no policy is bound");
                    continue;
                }
                let mode = if mode == 1 {
                    Mode::Sampled
                } else {
                    Mode::Greedy
                };
                let before = cortex_m::peripheral::SYST::get_current();
                let decision = d.decide(&obs[..n.min(64)], mode);
                let after = cortex_m::peripheral::SYST::get_current();
                // SysTick counts down, wrapping at RELOAD
                let counts = before.wrapping_sub(after) & RELOAD;
                match decision {
                    Ok(dec) => {
                        board::send(&[0, u8::from(dec.switched)]);
                        board::send(&dec.q_repeat.to_le_bytes());
                        board::send(&dec.q_switch.to_le_bytes());
                        board::send(&counts.to_le_bytes());
                        let action = dec.net_action();
                        board::send(&[action.len() as u8]);
                        for a in action {
                            board::send(&a.to_le_bytes());
                        }
                    }
                    Err(e) => board::send(&[2, error_code(e)]),
                }
            }
            // M: the stack's high-water mark so far, u32 bytes
            b'M' => board::send(&(board::stack_high_water() as u32).to_le_bytes()),
            // Q: the run is over
            b'Q' => debug::exit(debug::EXIT_SUCCESS),
            _ => refuse(b"unknown request"),
        }
    }
}

/// Status 1 and a message: length byte, then the text.
fn refuse(why: &[u8]) {
    board::send(&[1, why.len() as u8]);
    board::send(why);
}

/// The decision errors as one byte each (the host names them).
fn error_code(e: DecideError) -> u8 {
    match e {
        DecideError::ObservationLength { .. } => 1,
        DecideError::NonFiniteObservation { .. } => 2,
        DecideError::NumericOverflow => 3,
        _ => 4,
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}
