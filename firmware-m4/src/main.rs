//! The decision loop of a firmware that runs a taac policy, as a firmware engineer would
//! write it for a Cortex-M4F (here the memory map of a Nordic nRF52840, run under QEMU's
//! mps2-an386 board): the policy file in flash, the `Decider` in a static, one decision
//! per control period timed by SysTick, and on any error the last command held.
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
/// The control period: 50 Hz.
const PERIOD_TICKS: u32 = CORE_HZ / 50;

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
    // lives in .bss, not on the stack, and is built once
    static mut DECIDER: Option<Policy> = None;
    let Some(mut peripherals) = cortex_m::Peripherals::take() else {
        finish(false, "the core peripherals were taken")
    };
    let syst = &mut peripherals.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(PERIOD_TICKS - 1);
    syst.clear_current();
    syst.enable_counter();

    let decider = match Decider::from_bytes(core::hint::black_box(POLICY), 1) {
        Ok(d) => DECIDER.insert(d),
        Err(e) => {
            hprintln!("the policy file is refused: {}", e);
            finish(false, "the policy loads")
        }
    };
    let mut command = [0.0f32; 1];
    let (mut first_ok, mut held_on_error) = (false, false);
    for (tick, reading) in READINGS.iter().enumerate() {
        // one decision per period: wait for SysTick to wrap
        while !syst.has_wrapped() {}
        match decider.decide(reading, Mode::Greedy) {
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
