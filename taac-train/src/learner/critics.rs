//! The twin critics every learner here trains (docs/algorithm.md section 2): two
//! independently initialised replicas, their Polyak targets and their optimiser; the two
//! replicas' work on the two cores; a loss in their minimum routed to the smaller one;
//! and each replica's regression onto targets with the actor's probe through it.
//!
//! What differs between the methods (which inputs the critics see, how many heads,
//! which rows are regressed onto what) stays in the method's module; the passes that are
//! the same for all of them live here once.

use crate::error::Error;
use crate::nn::{Adam, Cache, Grads, Init, Mlp};
use faer::{Accum, Mat, MatRef};

/// Two critic replicas `Q_i`, their Polyak targets `Qbar_i`, and the one Adam that
/// steps both replicas.
#[derive(Clone)]
pub struct TwinCritics {
    /// The online replicas.
    pub online: [Mlp; 2],
    /// Their Polyak targets.
    pub targets: [Mlp; 2],
    opt: Adam,
}

impl TwinCritics {
    /// Two independently initialised replicas on `inputs` inputs with `heads` outputs
    /// (1; SAC-Krep's one per repeat count; SAC-Hybrid's two), targets equal to them:
    /// hidden layers variance-scaling with gain sqrt(1/3) times ALF's ReLU gain sqrt(2),
    /// the output uniform in +-0.003 (docs/algorithm.md section 2).
    pub fn new(
        inputs: usize,
        hidden: &[usize],
        heads: usize,
        lr: f32,
        rng: &mut impl rand::Rng,
    ) -> Self {
        let hidden_init = Init::VarianceScaling {
            gain: (2.0f32 / 3.0).sqrt(),
        };
        let mut critic = || {
            Mlp::new(
                inputs,
                hidden,
                heads,
                hidden_init,
                Init::Uniform { limit: 0.003 },
                rng,
            )
        };
        let online = [critic(), critic()];
        Self {
            opt: Adam::for_mlps(lr, online.iter()),
            targets: online.clone(),
            online,
        }
    }

    /// Runs `f` on both replicas (online network, target, the caller's work space) at
    /// once, the second on the other worker: the replicas are independent until their
    /// values meet in a min.
    pub fn both<B: Send, F>(&mut self, bufs: &mut [B; 2], f: F)
    where
        F: Fn(&mut Mlp, &mut Mlp, &mut B) + Sync,
    {
        let ([c0, c1], [t0, t1], [b0, b1]) = (&mut self.online, &mut self.targets, bufs);
        let f = &f;
        super::pair(|| f(c0, t0, b0), || f(c1, t1, b1));
    }

    /// Steps both replicas on the gradients a [`Fit::regress`] left, then moves the
    /// targets toward them by `tau`.
    pub fn step(&mut self, tau: f32) {
        self.opt.step_mlps(self.online.iter_mut());
        for (t, o) in self.targets.iter_mut().zip(&self.online) {
            t.polyak_from(o, tau);
        }
    }

    /// The learned parts, for a checkpoint: replicas, targets, optimiser.
    pub fn parts(&self) -> ([Mlp; 2], [Mlp; 2], Adam) {
        (self.online.clone(), self.targets.clone(), self.opt.clone())
    }

    /// Takes a checkpoint's parts, if all four networks have this pair's shape.
    ///
    /// # Errors
    /// A network of another shape (a checkpoint of another run).
    pub fn restore(&mut self, online: [Mlp; 2], targets: [Mlp; 2], opt: Adam) -> Result<(), Error> {
        if !self.fits(&online, &targets) {
            return Err(Error::BadFile(OTHER_SHAPES.into()));
        }
        (self.online, self.targets, self.opt) = (online, targets, opt);
        Ok(())
    }

    /// True when a checkpoint's replicas and targets all have this pair's shape.
    pub fn fits(&self, online: &[Mlp; 2], targets: &[Mlp; 2]) -> bool {
        online
            .iter()
            .chain(targets)
            .all(|c| c.same_shape(&self.online[0]))
    }
}

/// Why a checkpoint's state does not fit a learner.
pub const OTHER_SHAPES: &str = "the checkpoint's networks have other shapes than this run's";

/// The gradient `g` of a loss in `min(q[0], q[1])`, split between the replicas: all of
/// it to the one that holds the min (the first on a tie), none to the other.
pub fn to_min(q: [f32; 2], g: f32) -> [f32; 2] {
    if q[1] < q[0] { [0.0, g] } else { [g, 0.0] }
}

/// One replica's work space for its regression onto targets and the actor's probe
/// through it: the probe's forward pass (its `[s, a~]` input) is kept for the backward
/// pass that takes the actor's gradient back to `a~`.
#[derive(Clone)]
pub struct Fit {
    fit_cache: Cache,
    probe_cache: Cache,
    dq: Mat<f32>,
    /// `dL/dQ_i` of the actor's loss at the probe, `rows x heads` (the method's, usually
    /// through [`to_min`]).
    pub dq_probe: Mat<f32>,
    /// `dL/d(probe input)`, set by [`Fit::regress`].
    pub dx_probe: Mat<f32>,
    /// This replica's regression loss, set by [`Fit::regress`].
    pub loss: f32,
}

impl Fit {
    /// Work space for up to `rows` rows of `critic`.
    pub fn new(critic: &Mlp, rows: usize) -> Self {
        let heads = critic.outputs();
        Self {
            fit_cache: critic.cache(rows),
            probe_cache: critic.cache(rows),
            dq: Mat::zeros(rows, heads),
            dq_probe: Mat::zeros(rows, heads),
            dx_probe: Mat::zeros(rows, critic.inputs()),
            loss: 0.0,
        }
    }

    /// `critic` at the actor's probe `x`, kept for [`Fit::regress`]'s input gradient.
    pub fn probe<'c>(&'c mut self, critic: &Mlp, x: MatRef<'_, f32>) -> MatRef<'c, f32> {
        critic.forward(x, &mut self.probe_cache)
    }

    /// The squared error of head `h_j` of row `j` of `critic(x)` against `y_j`, for the
    /// `(h_j, y_j)` of `targets` (one per row of `x`), weighted by `scale` (one over the
    /// rows the loss averages over), into `critic`'s parameter gradients and
    /// [`Fit::loss`]; then `dq_probe` back through the last [`Fit::probe`] (input `probe`)
    /// into [`Fit::dx_probe`].
    pub fn regress(
        &mut self,
        critic: &mut Mlp,
        x: MatRef<'_, f32>,
        targets: impl Iterator<Item = (usize, f32)>,
        scale: f32,
        probe: MatRef<'_, f32>,
    ) {
        let q = critic.forward(x, &mut self.fit_cache);
        let mut loss = 0.0;
        for (j, (h, y)) in targets.enumerate() {
            let err = q[(j, h)] - y;
            loss += err * err * scale;
            for k in 0..q.ncols() {
                self.dq[(j, k)] = if k == h { 2.0 * err * scale } else { 0.0 };
            }
        }
        self.loss = loss;
        critic.backward(
            x,
            &mut self.fit_cache,
            self.dq.as_ref().subrows(0, x.nrows()),
            None,
            Grads::Params(Accum::Replace),
        );
        critic.backward(
            probe,
            &mut self.probe_cache,
            self.dq_probe.as_ref(),
            Some(self.dx_probe.as_mut()),
            Grads::InputOnly,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_min_takes_the_whole_gradient_and_a_tie_goes_to_the_first() {
        assert_eq!(to_min([1.0, 2.0], -0.5), [-0.5, 0.0]);
        assert_eq!(to_min([2.0, 1.0], -0.5), [0.0, -0.5]);
        assert_eq!(to_min([1.0, 1.0], 3.0), [3.0, 0.0]);
    }

    #[test]
    fn a_step_moves_the_targets_by_tau_toward_the_stepped_replicas() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let mut twins = TwinCritics::new(3, &[4], 1, 1e-2, &mut rng);
        assert_ne!(
            twins.online[0].layers[0].w[(0, 0)],
            twins.online[1].layers[0].w[(0, 0)],
            "independent initialisations"
        );
        let before = twins.targets.clone();
        for c in &mut twins.online {
            c.layers[0].grad_w.fill(1.0);
        }
        twins.step(0.25);
        for (t, (b, o)) in twins.targets.iter().zip(before.iter().zip(&twins.online)) {
            let (t, b, o) = (
                t.layers[0].w[(0, 0)],
                b.layers[0].w[(0, 0)],
                o.layers[0].w[(0, 0)],
            );
            assert!((t - (0.75 * b + 0.25 * o)).abs() < 1e-6, "{t} {b} {o}");
        }
    }

    #[test]
    fn a_checkpoint_of_other_shapes_is_refused_and_changes_nothing() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(2);
        let mut twins = TwinCritics::new(3, &[4], 1, 1e-2, &mut rng);
        let other = TwinCritics::new(3, &[5], 1, 1e-2, &mut rng);
        let (o, t, a) = other.parts();
        let kept = twins.online[0].layers[0].w[(0, 0)];
        assert!(matches!(twins.restore(o, t, a), Err(Error::BadFile(m)) if m == OTHER_SHAPES));
        assert_eq!(twins.online[0].layers[0].w[(0, 0)], kept);
    }
}
