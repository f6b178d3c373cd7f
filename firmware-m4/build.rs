//! Links with cortex-m-rt's `link.x`, which includes a `memory.x`: `memory/nrf52840.x`
//! (a Nordic nRF52840's map) for the firmware example, or `memory/mps2-an386.x` (the
//! whole emulated board) under the `pil` feature, copied into the build's output
//! directory (none lies in the package root, where the linker would find it first). Given here rather
//! than as a target rustflag, so that a `RUSTFLAGS` in the environment (CI sets
//! `-D warnings`) does not drop it.

use std::path::PathBuf;

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into()));
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into()));
    let map = if std::env::var_os("CARGO_FEATURE_PIL").is_some() {
        "memory/mps2-an386.x"
    } else {
        "memory/nrf52840.x"
    };
    if let Err(e) = std::fs::copy(dir.join(map), out.join("memory.x")) {
        panic!("cannot copy {map} into the build directory: {e}");
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory");
    println!("cargo:rustc-link-arg=-Tlink.x");
}
