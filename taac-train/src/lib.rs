//! The TAAC trainer's learning engine: batched networks with hand-written backward
//! passes on faer, the squashed Gaussian, Adam, entropy targets, the reward normaliser
//! and segment replay. The methods, the CLI and export build on these (issue 5).

pub mod act;
pub mod bench;
pub mod bound;
pub mod checkpoint;
pub mod config;
pub mod entropy;
pub mod error;
pub mod export;
pub mod ez;
pub mod hybrid;
pub mod learner;
pub mod metrics;
pub mod nn;
pub mod normalizer;
pub mod paper;
pub mod repeat;
pub mod replay;
pub mod report;
pub mod run;
pub mod rundir;
pub mod sac;
pub mod sweep;
pub mod taac;
