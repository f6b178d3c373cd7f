//! The decision loop of a firmware that runs a taac policy, as a firmware engineer would
//! write it for a Cortex-M4F (here the memory map of a Nordic nRF52840, run under QEMU's
//! mps2-an386 board): the policy file in flash, the `Decider` a static bound in place,
//! one decision per control period (the file's own, timed by SysTick), a decision that
//! overruns its period reported, and on any error the last command held.
//!
//! The sensor is a scripted list of readings (the board has none), and the actuator a
//! line on the semihosting console per tick. The first reading is the format tests'
//! hand-computed case: the decision must be to switch, to the action 9.241418 (the
//! golden `tiny-v5.taac`); a NaN reading later must be refused and the command held.
//! The exit status says whether both happened.
#![no_std]
#![no_main]

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use taac_infer::{Decider, Mode};

/// The policy, placed in flash (`.rodata`) as the firmware image carries it.
static POLICY: &[u8] = include_bytes!("../../taac-infer/tests/data/tiny-v5.taac");

/// Observation, action and hidden-width capacities of the decider: the file's own
/// (2, 1, 2); `firmware-sim inspect` prints them for any file.
type Policy = Decider<'static, 2, 1, 2>;

/// SysTick counts the core clock: 25 MHz on mps2-an386.
const CORE_HZ: u32 = 25_000_000;
/// The control period when the file does not say its own: 50 Hz.
const DEFAULT_PERIOD_S: f32 = 0.02;

/// What the sensor reads, tick by tick (a NaN: a broken wire).
const READINGS: [[f32; 2]; 5] = [
    [3.0, 0.25],
    [1.0, -2.0],
    [f32::NAN, 0.0],
    [0.0, 0.0],
    [-1.0, 0.5],
];

#[entry]
fn main() -> ! {
    // cortex-m-rt makes a `static mut` declared here a safe `&'static mut`: the decider
    // is a constant in RAM, bound to the file in place (no copy of it on the stack)
    static mut DECIDER: Policy = Policy::unbound();
    let Some(mut peripherals) = cortex_m::Peripherals::take() else {
        finish(false, "the core peripherals were taken")
    };
    let decider = &mut *DECIDER;
    if let Err(e) = decider.bind(core::hint::black_box(POLICY), 1) {
        hprintln!("the policy file is refused: {}", e);
        finish(false, "the policy loads")
    }
    // the control period the policy was trained at, when its file says it
    let period = match decider.policy().wiring().map(|w| w.control_period) {
        Some(p) if p > 0.0 => p,
        _ => {
            hprintln!(
                "the file does not say its control period: {} s",
                DEFAULT_PERIOD_S
            );
            DEFAULT_PERIOD_S
        }
    };
    // SysTick's reload is 24 bits: periods up to 0.67 s at 25 MHz
    let period_ticks = ((period * CORE_HZ as f32) as u32).clamp(2, 1 << 24);
    let syst = &mut peripherals.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(period_ticks - 1);
    syst.clear_current();
    syst.enable_counter();

    let mut command = [0.0f32; 1];
    let (mut first_ok, mut held_on_error) = (false, false);
    for (tick, reading) in READINGS.iter().enumerate() {
        // one decision per period: wait for SysTick to wrap
        while !syst.has_wrapped() {}
        let decision = decider.decide(reading, Mode::Greedy);
        // a wrap during the decision: it took longer than the period, and the next
        // tick starts late (reported, not hidden)
        if syst.has_wrapped() {
            hprintln!(
                "tick {}: the decision overran its {} s period",
                tick,
                period
            );
        }
        match decision {
            Ok(d) => {
                command.copy_from_slice(d.action());
                hprintln!(
                    "tick {}: {} -> command {}",
                    tick,
                    if d.switched { "switch" } else { "repeat" },
                    command[0]
                );
                if tick == 0 {
                    first_ok = d.switched && (command[0] - 9.241_418).abs() < 1e-4;
                }
            }
            Err(e) => {
                // the command of the last good decision stays on the actuator
                hprintln!("tick {}: {:?}; holding command {}", tick, e, command[0]);
                held_on_error = true;
            }
        }
    }
    finish(
        first_ok && held_on_error,
        "first decision switch 9.241418, the NaN reading refused",
    )
}

/// Says how the run went and ends QEMU with a matching exit status.
fn finish(ok: bool, what: &str) -> ! {
    hprintln!("{}: {}", if ok { "PASS" } else { "FAIL" }, what);
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    #[allow(clippy::empty_loop)]
    loop {}
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}
