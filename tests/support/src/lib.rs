//! What the workspace's tests share, as a crate each test package dev-depends on (not
//! files included across crates): [`cli`], for the command-line tests of both binaries
//! (each binary's tests live in its own package to reach the binary), and [`skip`], a
//! test that cannot run on a machine saying so.

pub mod cli;
pub mod skip;
