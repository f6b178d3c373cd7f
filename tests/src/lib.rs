//! End-to-end tests across the crates live in this crate's `tests/` folder: train
//! briefly, export, decode, run in the loop, and reject bad files.
