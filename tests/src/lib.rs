//! End-to-end tests across crates live in this crate's `tests/` folder; this library
//! holds the helpers they share.
