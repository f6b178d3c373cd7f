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
    // the PIL firmware's decider capacities: OBS,ACT,HID (the host decider's by
    // default, so that any file it runs runs here); a build for one file gives that
    // file's (`firmware-sim inspect` prints them), and so the RAM that file needs
    let capacities = std::env::var("TAAC_PIL_CAPACITIES").unwrap_or_else(|_| "64,16,1024".into());
    let dims: Vec<usize> = capacities
        .split(',')
        .map(|d| d.trim().parse().unwrap_or(0))
        .collect();
    let [obs, act, hid] = dims[..] else {
        panic!("TAAC_PIL_CAPACITIES must be OBS,ACT,HID (e.g. 2,1,256), not {capacities:?}");
    };
    if obs == 0 || act == 0 || hid == 0 {
        panic!("TAAC_PIL_CAPACITIES must be three positive numbers, not {capacities:?}");
    }
    let alias = format!(
        "/// The decider's capacities (build.rs, from TAAC_PIL_CAPACITIES).\ntype Target = taac_infer::Decider<'static, {obs}, {act}, {hid}>;\n"
    );
    if let Err(e) = std::fs::write(out.join("capacities.rs"), alias) {
        panic!("cannot write capacities.rs into the build directory: {e}");
    }
    println!("cargo:rerun-if-env-changed=TAAC_PIL_CAPACITIES");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory");
    println!("cargo:rustc-link-arg=-Tlink.x");
}
