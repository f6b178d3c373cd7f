//! What the processor-in-the-loop firmware does to the board's memory directly, the
//! crate's one `unsafe` module: the CMSDK APB UART of Arm's MPS2 boards (UART0 at
//! `0x4000_4000` on mps2-an386), polled, as its byte channel to the host; and the stack's
//! paint, for its high-water mark. Both are volatile accesses to fixed addresses that no
//! Rust object owns.

/// UART0's registers.
const BASE: usize = 0x4000_4000;
const DATA: usize = BASE;
const STATE: usize = BASE + 0x4;
const CTRL: usize = BASE + 0x8;
const BAUDDIV: usize = BASE + 0x10;
/// STATE: the transmit buffer is full / a received byte waits.
const TX_FULL: u32 = 1;
const RX_FULL: u32 = 2;

fn read(register: usize) -> u32 {
    // SAFETY: `register` is one of the UART0 register addresses above, which the board
    // maps as device memory for the whole run; a 32-bit volatile read of it has no
    // effect beyond the peripheral's documented one.
    unsafe { core::ptr::read_volatile(register as *const u32) }
}

fn write(register: usize, value: u32) {
    // SAFETY: as in `read`: a documented UART0 register, written with a 32-bit volatile
    // store; nothing else in the program aliases that address.
    unsafe { core::ptr::write_volatile(register as *mut u32, value) }
}

/// Enables the transmitter and the receiver (the divider must be at least 16).
pub fn init() {
    write(BAUDDIV, 16);
    write(CTRL, 0b11);
}

/// Sends `bytes`, waiting while the transmit buffer is full.
pub fn send(bytes: &[u8]) {
    for &b in bytes {
        while read(STATE) & TX_FULL != 0 {}
        write(DATA, u32::from(b));
    }
}

/// Receives one byte, waiting for it.
pub fn receive() -> u8 {
    while read(STATE) & RX_FULL == 0 {}
    (read(DATA) & 0xff) as u8
}

/// Fills `out`.
pub fn receive_into(out: &mut [u8]) {
    for b in out {
        *b = receive();
    }
}

/// What an unused stack word holds.
const PAINT: u32 = 0xC0FF_EE11;
/// Words left unpainted below the stack pointer at the time of painting: the frames of
/// the painting itself.
const MARGIN: usize = 64;

unsafe extern "C" {
    /// cortex-m-rt's linker script: the end of `.bss` and `.uninit`, where the stack's
    /// room ends (there is no heap).
    static __sheap: u32;
    /// The top of the stack (the end of RAM).
    static _stack_start: u32;
}

fn bounds() -> (usize, usize) {
    (
        core::ptr::addr_of!(__sheap) as usize,
        core::ptr::addr_of!(_stack_start) as usize,
    )
}

/// Fills the unused stack (from the end of `.bss` to just below the current stack
/// pointer) with [`PAINT`].
pub fn paint_stack() {
    let (low, _) = bounds();
    let sp = cortex_m::register::msp::read() as usize;
    let high = sp.saturating_sub(4 * MARGIN);
    let mut at = low;
    while at + 4 <= high {
        // SAFETY: `at` lies between the end of `.bss`/`.uninit` (`__sheap`) and below the
        // live stack frames (the stack pointer less a margin): RAM that holds no Rust
        // object now, word-aligned as `__sheap` is (the linker script asserts it).
        unsafe { core::ptr::write_volatile(at as *mut u32, PAINT) };
        at += 4;
    }
}

/// The most stack used since [`paint_stack`], in bytes: from the top of the stack down to
/// the lowest word no longer holding the paint.
pub fn stack_high_water() -> usize {
    let (low, top) = bounds();
    let mut at = low;
    // SAFETY: as in `paint_stack`: word-aligned addresses of RAM at or above `__sheap`
    // and below the stack's top, read only.
    while at < top && unsafe { core::ptr::read_volatile(at as *const u32) } == PAINT {
        at += 4;
    }
    top - at
}
