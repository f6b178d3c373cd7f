//! Why something in this crate failed. [`Error`] is what every fallible function returns:
//! its variant says whose fault it is (the command's, a file's, the machine's, the
//! plant's), which is what a caller branches on; its message says what and where, whole,
//! in one line. The errors of the crates below it ([`EnvError`], [`MakeError`],
//! [`FormatError`], [`DecideError`]) pass through typed.
//!
//! [`StepError`] is why a training step or an evaluation stopped: the plant failed, or a
//! value that must be finite was not. A run that meets one stops at once, so the last
//! checkpoint on disk (written before the bad value was seen) stays the one a resume
//! starts from.

use firmware_sim::plot::PlotError;
use firmware_sim::{EnvError, MakeError};
use taac_infer::error::{DecideError, FormatError};

/// Why an operation failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A name, setting, flag value or combination that is not valid: the command must
    /// change (an unknown method, `lr=-1`, a sweep with no seeds).
    #[error("{0}")]
    Invalid(String),
    /// A file that is not what it must be: damaged, of another run or build, too large,
    /// or not a run directory's. Nothing was changed.
    #[error("{0}")]
    BadFile(String),
    /// Valid, but beyond this machine, build or file format (bf16 without AMX, a run
    /// whose networks a policy file cannot hold).
    #[error("{0}")]
    Unsupported(String),
    /// Another process holds the run directory.
    #[error("{0}")]
    Locked(String),
    /// The operating system refused a read, a write, a directory or a process.
    #[error("{what}: {source}")]
    Io {
        /// What was being done, with the path (`cannot write runs/x/config.json`).
        what: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A run of a sweep failed (its log holds the rest).
    #[error("{0}")]
    RunFailed(String),
    /// A state this crate built that it could not serialise: a bug, to report.
    #[error("{0}")]
    Internal(String),
    /// The plant could not be made.
    #[error(transparent)]
    Plant(#[from] MakeError),
    /// The plant refused a reset or a step.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The policy file format refused a model or a file.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A figure could not be drawn or written.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The deployed decision refused an input.
    #[error(transparent)]
    Decide(#[from] DecideError),
    /// A run stopped.
    #[error(transparent)]
    Step(#[from] StepError),
}

impl Error {
    /// An [`Error::Io`]: `what` was being done when `source` happened.
    pub fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        Self::Io {
            what: what.into(),
            source,
        }
    }
}

/// Why [`crate::run::Trainer::step`] or an evaluation could not go on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The plant failed (only a bridged one can).
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The plant returned a NaN or infinite observation.
    #[error(
        "the plant returned a non-finite observation at frame {frame}: element {index} is {value}"
    )]
    NonFiniteObservation {
        /// Frames done when it was seen.
        frame: u64,
        /// The element.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// The plant returned a NaN or infinite reward.
    #[error("the plant returned a non-finite reward at frame {frame}: {value}")]
    NonFiniteReward {
        /// Frames done when it was seen.
        frame: u64,
        /// The reward.
        value: f64,
    },
    /// An update's loss was NaN or infinite: the networks diverged.
    #[error(
        "update {update} gave a non-finite {loss} loss ({value}): the networks diverged (a smaller lr or a reward_clip may help)"
    )]
    NonFiniteLoss {
        /// The update, counted from 1.
        update: u64,
        /// Which loss.
        loss: &'static str,
        /// Its value.
        value: f32,
    },
}

/// `obs` if every element is finite.
///
/// # Errors
/// [`StepError::NonFiniteObservation`] naming the first element that is not.
pub fn finite_obs(obs: &[f32], frame: u64) -> Result<(), StepError> {
    match obs.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(StepError::NonFiniteObservation {
            frame,
            index,
            value: obs[index],
        }),
    }
}

/// `reward` if finite.
///
/// # Errors
/// [`StepError::NonFiniteReward`].
pub fn finite_reward(value: f64, frame: u64) -> Result<(), StepError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(StepError::NonFiniteReward { frame, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_bad_element_is_named() {
        assert_eq!(finite_obs(&[0.0, 1.0], 3), Ok(()));
        let e = finite_obs(&[0.0, f32::INFINITY, f32::NAN], 7).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the plant returned a non-finite observation at frame 7: element 1 is inf"
        );
        assert!(
            finite_reward(f64::NAN, 2)
                .unwrap_err()
                .to_string()
                .ends_with("frame 2: NaN")
        );
    }
}
