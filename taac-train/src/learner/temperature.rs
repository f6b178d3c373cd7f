//! The learned entropy temperatures (docs/algorithm.md, "the temperatures"): each
//! learner keeps `ln alpha` rather than `alpha`, so that a gradient step cannot make a
//! temperature negative, and steps them with their own Adam.

use crate::nn::Adam;

/// `N` log-temperatures and the Adam that steps them.
///
/// The optimiser's tensor layout (TAAC's two temperatures as two tensors of one element,
/// SAC-Hybrid's as one tensor of two) is each method's, kept as it was because it is part
/// of the checkpoint; the steps are the same either way, element by element.
#[derive(Clone)]
pub struct Temperatures<const N: usize> {
    /// `ln alpha` of each.
    pub log: [f32; N],
    opt: Adam,
}

impl<const N: usize> Temperatures<N> {
    /// Every `alpha = 1` (`ln alpha = 0`), stepped at `lr` by an Adam over tensors of
    /// `sizes` (which hold `N` elements in all).
    ///
    /// # Panics
    /// If `sizes` do not add up to `N`.
    pub fn new(lr: f32, sizes: &[usize]) -> Self {
        assert_eq!(sizes.iter().sum::<usize>(), N, "scalar count");
        Self {
            log: [0.0; N],
            opt: Adam::new(lr, sizes.iter().copied()),
        }
    }

    /// The temperatures `alpha = exp(ln alpha)`.
    pub fn alphas(&self) -> [f32; N] {
        self.log.map(f32::exp)
    }

    /// One Adam step on `d loss / d ln alpha`.
    pub fn step(&mut self, grads: [f32; N]) {
        self.opt.step_flat(&mut self.log, &grads);
    }

    /// The optimiser, for a checkpoint (beside [`Temperatures::log`]).
    pub fn opt(&self) -> &Adam {
        &self.opt
    }

    /// Takes a checkpoint's log-temperatures and optimiser.
    pub fn restore(&mut self, log: [f32; N], opt: Adam) {
        (self.log, self.opt) = (log, opt);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_adams_on_each_temperature_whatever_the_tensor_layout() {
        let mut two_tensors = Temperatures::<2>::new(0.1, &[1, 1]);
        let mut one_tensor = Temperatures::<2>::new(0.1, &[2]);
        assert_eq!(two_tensors.alphas(), [1.0, 1.0]);
        for grads in [[0.5, -4.0], [1.0, 2.0]] {
            two_tensors.step(grads);
            one_tensor.step(grads);
        }
        assert_eq!(two_tensors.log, one_tensor.log);
        // the first step of Adam moves each by about lr against its gradient's sign
        let mut t = Temperatures::<1>::new(0.1, &[1]);
        t.step([3.0]);
        assert!((t.log[0] + 0.1).abs() < 1e-4, "{}", t.log[0]);
        assert!((t.alphas()[0] - (-0.1f32).exp()).abs() < 1e-4);
    }

    #[test]
    #[should_panic(expected = "scalar count")]
    fn a_layout_of_another_size_is_refused() {
        let _ = Temperatures::<2>::new(0.1, &[1]);
    }
}
