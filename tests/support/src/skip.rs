//! A skip that shows: libtest has no "skipped" outcome and captures what a test prints,
//! so a test that cannot run on this machine (no Gymnasium venv, no AMX) would pass in
//! silence. [`skip`] writes to the process's own standard error, which the capture does
//! not take, so the line appears in the test run's output beside the pass; and where
//! `require` is set (CI sets `TAAC_REQUIRE_GYM` and, on an AMX machine,
//! `TAAC_REQUIRE_AMX`) it fails instead.

use std::io::Write;

/// Says that the current test does nothing here and why, or fails if `require` is set.
pub fn skip(why: &str, require: &str) {
    let test = std::thread::current()
        .name()
        .unwrap_or("a test")
        .to_string();
    assert!(
        std::env::var_os(require).is_none(),
        "{test}: {require} is set, so it must run: {why}"
    );
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test}: {why} (with {require}=1 this fails)"
    );
}
