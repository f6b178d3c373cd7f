//! Links with cortex-m-rt's `link.x` (which includes `memory.x` from this directory).
//! Given here rather than as a target rustflag, so that a `RUSTFLAGS` in the
//! environment (CI sets `-D warnings`) does not drop it.

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    println!("cargo:rustc-link-search={dir}");
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rustc-link-arg=-Tlink.x");
}
