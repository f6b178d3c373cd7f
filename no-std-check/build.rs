//! Links the binary freestanding: no C runtime start files (we provide `_start`).
//! libc stays on the link line only for memcpy/memset, which compiler-builtins leaves to
//! the platform on this target. Set here rather than in rustflags, which would also
//! apply to the build scripts of the dependencies.
fn main() {
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
    println!("cargo:rustc-link-arg-bins=-lc");
}
