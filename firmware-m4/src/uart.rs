//! The CMSDK APB UART of Arm's MPS2 boards (UART0 at `0x4000_4000` on mps2-an386), polled:
//! the byte channel of the processor-in-the-loop firmware. The crate's one `unsafe`
//! module: a memory-mapped peripheral is reached only through volatile accesses to its
//! fixed addresses.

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
