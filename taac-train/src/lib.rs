//! The TAAC trainer: TAAC and the seven comparison methods on batched networks with
//! hand-written backward passes, the training loop, checkpoints, export to
//! `taac-infer` policy files, sweeps and reports. The method itself, as implemented
//! here: `docs/algorithm.md`.
//!
//! Where things are:
//! - the learners under [`learner`], one module each, every one implementing
//!   [`learner::Learn`] (acting, a gradient step, its checkpoint, its export rule):
//!   [`learner::taac`] (TAAC, TAAC-1td, TAAC-Ntd), [`learner::sac`] (SAC, SAC-EZ, and
//!   with [`learner::repeat`] SAC-Nrep and SAC-Krep), [`learner::hybrid`] (SAC-Hybrid);
//!   [`learner::ez`] is SAC-EZ's exploration; [`learner`] itself holds what they share
//!   (the trait, the two-worker pool, actor sampling), [`learner::critics`] the twin
//!   critics every learner holds, [`learner::temperature`] its temperatures, and
//!   [`learner::state`] the core of both and every learner's checkpoint type;
//! - their parts: [`nn`] (layers, MLPs, the squashed Gaussian, Adam, the matrix-product
//!   backends), [`entropy`] (target entropies), [`normalizer`] (rewards), [`replay`]
//!   (segment replay), [`act`] (the single-row work space acting runs in);
//! - a run: [`config`] (methods, presets, `--set`), [`run`] (the [`run::Trainer`]:
//!   rollout, the update schedule, evaluation; [`run::Learner`] dispatches to the
//!   learners), [`checkpoint`] (binary checkpoints, read back checked), [`session`] (a run
//!   in its directory to its budget: the loop `train` runs), [`rundir`] (the run
//!   directory: its files, lock and atomic writes), [`metrics`] (`metrics.csv`,
//!   learning curves), [`error`] (why a step stopped);
//! - after a run: [`export`] (policy files and the parity check) with [`bound`] (the
//!   bound that check holds a file to), [`sweep`] and [`report`] (many runs, their
//!   summary beside [`paper`]'s numbers), [`bench`](mod@bench) (update speed and checkpoint cost).

pub mod act;
pub mod bench;
pub mod bound;
pub mod checkpoint;
pub mod config;
pub mod entropy;
pub mod error;
pub mod export;
pub mod learner;
pub mod metrics;
pub mod nn;
pub mod normalizer;
pub mod paper;
pub mod progress;
pub mod replay;
pub mod report;
pub mod run;
pub mod rundir;
pub mod session;
pub mod sweep;
