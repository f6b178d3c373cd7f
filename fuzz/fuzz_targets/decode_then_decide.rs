//! Arbitrary bytes as a policy file: decoding must return an error or a policy whose
//! decisions keep their contract; nothing may panic.
#![no_main]

mod shared;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| shared::decode_then_decide(bytes));
