//! The built-in plants, each named after the reference it reproduces.

pub mod cartpole;
pub mod chain;
pub mod mountain_car;
pub mod mujoco_pendulums;
pub mod pendulum;

pub use cartpole::{Cartpole, Task};
pub use mountain_car::MountainCar;
pub use mujoco_pendulums::{InvertedDoublePendulum, InvertedPendulum};
pub use pendulum::Pendulum;
