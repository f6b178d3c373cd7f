#![doc = include_str!("../README.md")]
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable,
        clippy::todo,
        clippy::unimplemented
    )
)]

mod decide;
pub mod error;
pub mod format;
mod forward;
mod kernel;
mod math;
mod rng;
mod weights;

pub use decide::{Decider, Decision, Mode, state_bytes};

/// The kernels, for the benches only (feature `_bench`); not part of the API.
#[cfg(feature = "_bench")]
#[doc(hidden)]
pub mod __bench {
    pub use crate::kernel::{sum1, sum4x2};
}
pub use error::{DecideError, FormatError};
pub use format::Policy;

/// Capacities of the shipped configuration for the paper's SimpleControl networks:
/// hidden (256, 256), up to 32 observation and 8 action dimensions.
pub type Decider256<'a> = Decider<'a, 32, 8, 256>;
