//! Batched networks with hand-written backward passes.

pub mod adam;
pub mod amx;
pub mod gaussian;
pub mod gemm;
pub mod linear;
pub mod mlp;
pub mod pack;

pub use adam::Adam;
pub use gaussian::SquashedGaussian;
pub use linear::{Init, Linear};
pub use mlp::{Cache, Grads, Mlp};
