//! A multilayer perceptron: ReLU hidden layers, a linear output, and a [`Cache`] of
//! activations and gradients sized once for the largest batch, so that forward and
//! backward passes allocate nothing.

use super::linear::{Init, Linear};
use faer::{Accum, Mat, MatMut, MatRef};

/// Which gradients a backward pass computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grads {
    /// Parameter gradients, replacing (`Accum::Replace`) or adding to (`Accum::Add`) what
    /// is there, plus the input gradient if asked.
    Params(Accum),
    /// Only the input gradient (the actor loss differentiates the critic with respect to
    /// its action input, never its parameters).
    InputOnly,
}

/// Hidden layers with ReLU, then a linear output layer.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mlp {
    /// The layers, input to output.
    pub layers: Vec<Linear>,
}

/// Per-layer activations and their gradients for up to `rows` rows.
#[derive(Clone, Debug)]
pub struct Cache {
    acts: Vec<Mat<f32>>,
    grads: Vec<Mat<f32>>,
    rows: usize,
}

impl Cache {
    /// Rows this cache holds.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The output of the last forward pass (all `rows` rows; the first `n` are valid
    /// after a forward pass over `n`).
    pub fn output(&self) -> MatRef<'_, f32> {
        self.acts
            .last()
            .map_or(MatRef::from_column_major_slice(&[], 0, 0), |m| m.as_ref())
    }
}

impl Mlp {
    /// `inputs -> hidden... -> outputs`, hidden layers initialised by `hidden_init`, the
    /// output layer by `output_init`.
    pub fn new(
        inputs: usize,
        hidden: &[usize],
        outputs: usize,
        hidden_init: Init,
        output_init: Init,
        rng: &mut impl rand::Rng,
    ) -> Self {
        let mut layers = Vec::with_capacity(hidden.len() + 1);
        let mut width = inputs;
        for &h in hidden {
            layers.push(Linear::new(width, h, hidden_init, rng));
            width = h;
        }
        layers.push(Linear::new(width, outputs, output_init, rng));
        Self { layers }
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.layers.first().map_or(0, Linear::inputs)
    }

    /// True when `other` has the same layers, in inputs and outputs (a checkpoint's
    /// network fits this one).
    pub fn same_shape(&self, other: &Mlp) -> bool {
        let shape = |m: &Mlp| {
            m.layers
                .iter()
                .map(|l| (l.inputs(), l.outputs()))
                .collect::<Vec<_>>()
        };
        shape(self) == shape(other)
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, Linear::outputs)
    }

    /// A cache for batches of up to `rows` rows.
    pub fn cache(&self, rows: usize) -> Cache {
        let buffers = || {
            self.layers
                .iter()
                .map(|l| Mat::zeros(rows, l.outputs()))
                .collect()
        };
        Cache {
            acts: buffers(),
            grads: buffers(),
            rows,
        }
    }

    /// Forward pass over the rows of `x`; returns the output rows (also kept in `cache`).
    ///
    /// # Panics
    /// If `x` has more rows than `cache` holds, or the wrong number of columns.
    pub fn forward<'c>(&self, x: MatRef<'_, f32>, cache: &'c mut Cache) -> MatRef<'c, f32> {
        let n = x.nrows();
        assert!(
            n <= cache.rows,
            "batch of {n} rows, cache holds {}",
            cache.rows
        );
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            let (done, rest) = cache.acts.split_at_mut(l);
            let input = if l == 0 {
                x
            } else {
                done[l - 1].as_ref().subrows(0, n)
            };
            layer.forward(input, rest[0].as_mut().subrows_mut(0, n), l < last);
        }
        cache.acts[last].as_ref().subrows(0, n)
    }

    /// Backward pass for the batch last run forward on `x`, given `dout = dL/d output`.
    /// Writes `dL/dx` into `dx` when given.
    pub fn backward(
        &mut self,
        x: MatRef<'_, f32>,
        cache: &mut Cache,
        dout: MatRef<'_, f32>,
        dx: Option<MatMut<'_, f32>>,
        grads: Grads,
    ) {
        let n = x.nrows();
        let last = self.layers.len() - 1;
        let mut dx = dx;
        for l in (0..=last).rev() {
            let (below, here) = cache.grads.split_at_mut(l);
            let dy = if l == last {
                dout
            } else {
                here[0].as_ref().subrows(0, n)
            };
            let input = if l == 0 {
                x
            } else {
                cache.acts[l - 1].as_ref().subrows(0, n)
            };
            let target = if l == 0 {
                dx.take()
            } else {
                Some(below[l - 1].as_mut().subrows_mut(0, n))
            };
            let layer = &mut self.layers[l];
            // a hidden layer's input came out of a ReLU (it is that ReLU's output), so
            // its gradient goes back through it
            let relu_input = l > 0;
            match grads {
                Grads::Params(accum) => layer.backward(input, dy, target, relu_input, accum),
                Grads::InputOnly => {
                    if let Some(t) = target {
                        layer.input_grad(dy, t, relu_input.then_some(input));
                    }
                }
            }
        }
    }

    /// Polyak update from `online`: `self = (1 - tau) self + tau online`.
    pub fn polyak_from(&mut self, online: &Mlp, tau: f32) {
        for (t, o) in self.layers.iter_mut().zip(&online.layers) {
            t.polyak_from(o, tau);
        }
    }

    /// Multiply-adds of one forward pass over `rows` rows.
    pub fn forward_macs(&self, rows: usize) -> usize {
        self.layers.iter().map(|l| l.forward_macs(rows)).sum()
    }

    /// Multiply-adds of the backward pass of a parameter update over `rows` rows: every
    /// layer's weight gradient (a forward pass's worth), and the input gradient of every
    /// layer but the first (nothing below it needs one).
    pub fn backward_macs(&self, rows: usize) -> usize {
        let input_grads: usize = self
            .layers
            .iter()
            .skip(1)
            .map(|l| l.forward_macs(rows))
            .sum();
        self.forward_macs(rows) + input_grads
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// By hand, 3 -> 4 -> 2 over 5 rows: the products are 5x3 by 3x4 (60 multiply-adds)
    /// and 5x4 by 4x2 (40); the backward pass repeats both for the weight gradients and
    /// the second for the input gradient of its layer (the first needs none).
    #[test]
    fn multiply_adds_are_counted_per_product() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
        let net = Mlp::new(
            3,
            &[4],
            2,
            Init::XavierUniform,
            Init::XavierUniform,
            &mut rng,
        );
        assert_eq!(net.forward_macs(5), 100);
        assert_eq!(net.backward_macs(5), 140);
    }
}
