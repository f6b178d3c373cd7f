//! Plants and the software-in-the-loop harness for taac policies.
//!
//! - [`env`](mod@env): the environment interface the trainer, the harness and the Gymnasium
//!   bridge share ([`Env`], [`Plant`], [`Episode`]).
//! - [`plants`]: the built-in plants, pure Rust, each checked against golden
//!   trajectories recorded from its reference (Gymnasium 1.4.0, dm_control 1.0.52).
//! - [`registry`]: plants by name ([`make`], [`list`]).

pub mod bridge;
pub mod cli;
pub mod conditions;
pub mod env;
pub mod gym_random;
pub mod pil;
pub mod pipe;
pub mod plants;
pub mod plot;
pub mod policy_file;
pub mod registry;
pub mod sil;
pub mod trace;

pub use env::{
    Env, EnvError, Episode, FIRST_EVAL_SEED, Plant, Spec, Step, Success, TRAINING_SEED_BIT,
};
pub use registry::{MakeError, PLANTS, UnknownPlant, list, make, make_many};
