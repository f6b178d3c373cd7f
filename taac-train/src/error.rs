//! Why a training step or an evaluation stopped: the plant failed, or a value that must
//! be finite was not. A run that meets one stops at once, so the last checkpoint on disk
//! (written before the bad value was seen) stays the one a resume starts from.

use firmware_sim::EnvError;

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
