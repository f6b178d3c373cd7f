//! A fully connected layer on batches laid out with the batch on the rows, the layout in
//! which faer's kernels run fastest at these shapes (measured here: 8-11x faster than
//! the batch on the columns for the narrow output heads).
//!
//! `W` is stored `inputs x outputs`, so the forward pass is one GEMM `Y = X W` plus a
//! bias broadcast, and the backward pass two: `dW = X^T dY` and `dX = dY W^T`. Every
//! product runs with `Par::Seq`: faer's threading costs more than it gains below
//! 256 x 256 x 256 on two cores; the second core is used at a coarser grain.

use super::gemm::{Epilogue, product, product_with};
use faer::reborrow::ReborrowMut as _;
use faer::{Accum, Mat, MatMut, MatRef};
use rand::RngExt as _;

/// How a layer's weights are initialised (biases start at zero).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// Xavier (Glorot) uniform: `U(-l, l)`, `l = sqrt(6 / (fan_in + fan_out))`.
    XavierUniform,
    /// Variance scaling, fan-in, uniform: `l = gain * sqrt(3 / fan_in)`.
    VarianceScaling {
        /// Multiplier of the standard deviation.
        gain: f32,
    },
    /// `U(-limit, limit)`.
    Uniform {
        /// Half-width.
        limit: f32,
    },
}

/// `y = x W + b` with its gradient buffers.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Linear {
    /// Weights, `inputs x outputs`.
    #[serde(with = "crate::checkpoint::mat")]
    pub w: Mat<f32>,
    /// Biases, `outputs`.
    pub b: Vec<f32>,
    /// Gradient of the loss with respect to `w`.
    #[serde(with = "crate::checkpoint::mat")]
    pub grad_w: Mat<f32>,
    /// Gradient of the loss with respect to `b`.
    pub grad_b: Vec<f32>,
}

impl Linear {
    /// A layer initialised by `init` from `rng`.
    pub fn new(inputs: usize, outputs: usize, init: Init, rng: &mut impl rand::Rng) -> Self {
        let limit = match init {
            Init::XavierUniform => (6.0 / (inputs + outputs) as f32).sqrt(),
            Init::VarianceScaling { gain } => gain * (3.0 / inputs as f32).sqrt(),
            Init::Uniform { limit } => limit,
        };
        let w = Mat::from_fn(inputs, outputs, |_, _| rng.random_range(-limit..=limit));
        Self {
            w,
            b: vec![0.0; outputs],
            grad_w: Mat::zeros(inputs, outputs),
            grad_b: vec![0.0; outputs],
        }
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.w.nrows()
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.w.ncols()
    }

    /// `y = x W + b` for the `x.nrows()` rows of the batch, through a ReLU when `relu`
    /// (in the same pass over `y` as the bias).
    pub fn forward(&self, x: MatRef<'_, f32>, mut y: MatMut<'_, f32>, relu: bool) {
        let epilogue = Epilogue::Bias {
            bias: &self.b,
            relu,
        };
        product_with(y.rb_mut(), Accum::Replace, x, self.w.as_ref(), epilogue);
    }

    /// Given `dy = dL/dy` for input `x`: sets the parameter gradients (`Accum::Replace`)
    /// or adds to them (`Accum::Add`), and writes `dL/dx` into `dx` when asked, through
    /// the ReLU that produced `x` when `relu_input` (zero where `x <= 0`).
    pub fn backward(
        &mut self,
        x: MatRef<'_, f32>,
        dy: MatRef<'_, f32>,
        dx: Option<MatMut<'_, f32>>,
        relu_input: bool,
        accum: Accum,
    ) {
        product(self.grad_w.as_mut(), accum, x.transpose(), dy);
        for (j, g) in self.grad_b.iter_mut().enumerate() {
            let sum = sum_lanes(column(dy, j));
            *g = match accum {
                Accum::Replace => sum,
                Accum::Add => *g + sum,
            };
        }
        if let Some(dx) = dx {
            self.input_grad(dy, dx, relu_input.then_some(x));
        }
    }

    /// `dL/dx = dy W^T` only, leaving the parameter gradients alone (for a loss whose
    /// gradient must reach this layer's input but not its parameters); zero where
    /// `gate <= 0` when given (the input's ReLU).
    pub fn input_grad(
        &self,
        dy: MatRef<'_, f32>,
        dx: MatMut<'_, f32>,
        gate: Option<MatRef<'_, f32>>,
    ) {
        let epilogue = gate.map_or(Epilogue::None, Epilogue::Gate);
        product_with(dx, Accum::Replace, dy, self.w.transpose(), epilogue);
    }

    /// Multiply-adds of a forward pass over `rows` rows (for FLOP bounds).
    pub fn forward_macs(&self, rows: usize) -> usize {
        rows * self.inputs() * self.outputs()
    }

    /// `self = (1 - tau) self + tau other`, the Polyak update of a target copy.
    pub fn polyak_from(&mut self, other: &Linear, tau: f32) {
        for j in 0..self.w.ncols() {
            let src = other.w.col_as_slice(j);
            for (d, s) in self.w.col_as_slice_mut(j).iter_mut().zip(src) {
                *d = (1.0 - tau) * *d + tau * s;
            }
        }
        for (d, s) in self.b.iter_mut().zip(&other.b) {
            *d = (1.0 - tau) * *d + tau * s;
        }
    }
}

/// The sum of `values`, kept in 16 running sums (one per AVX-512 lane) that are added
/// up at the end: a single running sum is one dependent chain of adds, which does not
/// vectorise and took a tenth of an update's time.
pub fn sum_lanes(values: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 16];
    let mut chunks = values.chunks_exact(16);
    for chunk in &mut chunks {
        for (l, v) in lanes.iter_mut().zip(chunk) {
            *l += v;
        }
    }
    for (l, v) in lanes.iter_mut().zip(chunks.remainder()) {
        *l += v;
    }
    lanes.iter().sum()
}

/// Column `j` of a column-major view as a slice (the caches and batches are owned
/// column-major matrices, so their columns are contiguous).
///
/// # Panics
/// If the view's rows are not contiguous.
pub fn column(m: MatRef<'_, f32>, j: usize) -> &[f32] {
    m.col(j)
        .try_as_col_major()
        .expect("column-major view")
        .as_slice()
}

/// Column `j` of a column-major view as a mutable slice.
///
/// # Panics
/// If the view's rows are not contiguous.
pub fn column_mut(m: MatMut<'_, f32>, j: usize) -> &mut [f32] {
    m.col_mut(j)
        .try_as_col_major_mut()
        .expect("column-major view")
        .as_slice_mut()
}
