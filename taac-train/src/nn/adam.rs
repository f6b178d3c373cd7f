//! Adam with TensorFlow's placement of epsilon (ALF's `AdamTF`, which the paper used):
//! `theta -= lr * sqrt(1 - b2^t) / (1 - b1^t) * m / (sqrt(v) + eps)`, with
//! `beta1 = 0.9`, `beta2 = 0.999`, `eps = 1e-7` (docs/algorithm.md section 9).
//!
//! The moments live beside the parameters, one optimiser per parameter group; nothing is
//! allocated after construction.

use super::linear::Linear;
use super::mlp::Mlp;

/// The moment estimates of one parameter tensor.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Moments {
    m: Vec<f32>,
    v: Vec<f32>,
}

impl Moments {
    fn new(n: usize) -> Self {
        Self {
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }
}

/// Adam over a fixed list of parameter tensors.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Added to `sqrt(v)`.
    pub eps: f32,
    step: u32,
    moments: Vec<Moments>,
}

impl Adam {
    /// The paper's Adam for tensors of the given sizes.
    pub fn new(lr: f32, sizes: impl IntoIterator<Item = usize>) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-7,
            step: 0,
            moments: sizes.into_iter().map(Moments::new).collect(),
        }
    }

    /// Adam for every weight and bias of `nets`, in order.
    pub fn for_mlps<'a>(lr: f32, nets: impl IntoIterator<Item = &'a Mlp>) -> Self {
        let sizes: Vec<usize> = nets
            .into_iter()
            .flat_map(|n| n.layers.iter())
            .flat_map(|l| [l.w.nrows() * l.w.ncols(), l.b.len()])
            .collect();
        Self::new(lr, sizes)
    }

    /// Steps taken.
    pub fn steps(&self) -> u32 {
        self.step
    }

    /// Starts a step: advances the counter and returns the bias-corrected step size.
    fn begin(&mut self) -> f32 {
        self.step += 1;
        let t = self.step as i32;
        self.lr * (1.0 - self.beta2.powi(t)).sqrt() / (1.0 - self.beta1.powi(t))
    }

    /// Updates elements `offset..` of tensor `index` from `params` and `grads`.
    fn update(
        &mut self,
        index: usize,
        offset: usize,
        lr_t: f32,
        params: &mut [f32],
        grads: &[f32],
    ) {
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        let mo = &mut self.moments[index];
        let (m, v) = (&mut mo.m[offset..], &mut mo.v[offset..]);
        for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= lr_t * *m / (v.sqrt() + eps);
        }
    }

    /// One step on plain scalars, laid end to end across this optimiser's tensors in
    /// order (a learner's log-temperatures: TAAC's two over two tensors of one element,
    /// SAC-Hybrid's two over one tensor of two; the tensor split only matters to the
    /// moments' layout in a checkpoint, since Adam treats every element on its own).
    ///
    /// # Panics
    /// If `params` or `grads` do not hold exactly as many scalars as the tensors.
    pub fn step_flat(&mut self, params: &mut [f32], grads: &[f32]) {
        let total: usize = self.moments.iter().map(|m| m.m.len()).sum();
        assert_eq!((params.len(), grads.len()), (total, total), "scalar count");
        let lr_t = self.begin();
        let (mut params, mut grads) = (params, grads);
        for index in 0..self.moments.len() {
            let len = self.moments[index].m.len();
            let (p, rest_p) = params.split_at_mut(len);
            let (g, rest_g) = grads.split_at(len);
            self.update(index, 0, lr_t, p, g);
            (params, grads) = (rest_p, rest_g);
        }
    }

    /// One step on every layer of `nets`, from their gradient buffers.
    pub fn step_mlps<'a>(&mut self, nets: impl IntoIterator<Item = &'a mut Mlp>) {
        let lr_t = self.begin();
        let mut index = 0;
        for net in nets {
            for layer in &mut net.layers {
                index = self.update_layer(index, lr_t, layer);
            }
        }
        assert_eq!(index, self.moments.len(), "tensor count changed");
    }

    /// Updates a layer's weights (column by column: faer pads columns, so each is a
    /// contiguous slice but the matrix is not) and biases.
    fn update_layer(&mut self, index: usize, lr_t: f32, layer: &mut Linear) -> usize {
        let rows = layer.w.nrows();
        for j in 0..layer.w.ncols() {
            let grads = layer.grad_w.col_as_slice(j);
            self.update(index, j * rows, lr_t, layer.w.col_as_slice_mut(j), grads);
        }
        self.update(index + 1, 0, lr_t, &mut layer.b, &layer.grad_b);
        index + 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-computed: with g constant, m_1 = 0.1 g, v_1 = 0.001 g^2, the corrected step
    /// is lr * sqrt(0.001) / 0.1 * 0.1 g / (sqrt(0.001) |g| + eps) ~= lr * sign(g).
    #[test]
    fn first_steps_match_the_formula() {
        let mut adam = Adam::new(0.1, [2]);
        let mut p = [1.0f32, -2.0];
        let g = [0.5f32, -4.0];
        adam.step_flat(&mut p, &g);
        let expect = |p0: f32, g: f32| {
            let lr_t = 0.1 * (1.0f32 - 0.999).sqrt() / (1.0 - 0.9);
            p0 - lr_t * (0.1 * g) / ((0.001 * g * g).sqrt() + 1e-7)
        };
        assert!((p[0] - expect(1.0, 0.5)).abs() < 1e-6, "{}", p[0]);
        assert!((p[1] - expect(-2.0, -4.0)).abs() < 1e-6);
        assert!((p[0] - 0.9).abs() < 1e-5 && (p[1] + 1.9).abs() < 1e-5);
        // second step, same gradient: m_2 = 0.19 g, v_2 = 0.001999 g^2
        adam.step_flat(&mut p, &g);
        let lr_t = 0.1 * (1.0f32 - 0.999f32.powi(2)).sqrt() / (1.0 - 0.81);
        let step0 = lr_t * (0.19 * 0.5) / ((0.001999f32 * 0.25).sqrt() + 1e-7);
        assert!((p[0] - (expect(1.0, 0.5) - step0)).abs() < 1e-5, "{}", p[0]);
        assert_eq!(adam.steps(), 2);
    }

    #[test]
    fn mlp_step_matches_slice_step() {
        use crate::nn::{Init, Mlp};
        use rand::SeedableRng;
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let mut net = Mlp::new(
            3,
            &[4],
            2,
            Init::XavierUniform,
            Init::XavierUniform,
            &mut rng,
        );
        for l in &mut net.layers {
            for j in 0..l.grad_w.ncols() {
                for i in 0..l.grad_w.nrows() {
                    l.grad_w[(i, j)] = (i as f32 - j as f32) * 0.1;
                }
            }
            l.grad_b
                .iter_mut()
                .enumerate()
                .for_each(|(i, g)| *g = i as f32);
        }
        let mut twin = net.clone();
        let mut a = Adam::for_mlps(0.01, [&net]);
        a.step_mlps([&mut net]);
        // the same update through plain slices
        let mut b = Adam::for_mlps(0.01, [&twin]);
        let mut params: Vec<Vec<f32>> = Vec::new();
        let mut grads: Vec<Vec<f32>> = Vec::new();
        for l in &twin.layers {
            params.push(
                (0..l.w.ncols())
                    .flat_map(|j| l.w.col(j).iter().copied().collect::<Vec<_>>())
                    .collect(),
            );
            grads.push(
                (0..l.w.ncols())
                    .flat_map(|j| l.grad_w.col(j).iter().copied().collect::<Vec<_>>())
                    .collect(),
            );
            params.push(l.b.clone());
            grads.push(l.grad_b.clone());
        }
        let mut flat: Vec<f32> = params.concat();
        b.step_flat(&mut flat, &grads.concat());
        let mut rest = flat.as_slice();
        for p in &mut params {
            let (head, tail) = rest.split_at(p.len());
            p.copy_from_slice(head);
            rest = tail;
        }
        let l0 = &net.layers[0];
        assert_eq!(
            l0.w.col(1).iter().copied().collect::<Vec<_>>(),
            params[0][3..6].to_vec()
        );
        assert_eq!(net.layers[1].b, params[3]);
        twin.layers.clear();
    }
}
