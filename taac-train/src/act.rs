//! Acting with a learner's networks one observation at a time: the single-row work
//! space every learner acts in ([`Workspace`]), the modes of acting (rollout, evaluation,
//! the initial collection; docs/algorithm.md section 4) and what a decision is
//! ([`Choice`]). Each learner's own decision rule lives with it (`Learn::choose` in
//! [`crate::learner::taac`], [`crate::learner::sac`], [`crate::learner::hybrid`]).

use crate::nn::{Cache, Mlp, SquashedGaussian};
use faer::Mat;
use rand_distr::{Distribution, StandardNormal};

/// How actions are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Rollout: sample the actor and the switch.
    Sampled,
    /// Evaluation: `tanh(mu)` and `argmax beta`.
    Greedy,
    /// Before training starts: `a_hat ~ U[-1, 1]^A`, `b ~ U{0, 1}` (TAAC's initial collection).
    Uniform,
}

/// What one decision is made from.
#[derive(Clone, Copy, Debug)]
pub struct Situation<'a> {
    /// The observation.
    pub obs: &'a [f32],
    /// The action executed before it (what repeating would repeat).
    pub prev: &'a [f32],
    /// How to choose.
    pub mode: Mode,
}

/// One decision.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// The executed action in `[-1, 1]^A`.
    pub action: Vec<f32>,
    /// True when the new action was taken (always, for SAC).
    pub switched: bool,
    /// `(q0, q1)` for TAAC, where they were computed.
    pub values: Option<(f32, f32)>,
    /// Frames to execute `action` for before deciding again (1 but for SAC-Nrep and
    /// SAC-Krep).
    pub hold: usize,
    /// SAC-Hybrid's proposal `a_hat`, which its replay rows keep in place of the
    /// executed action (its critic values `a_hat` whether or not it was taken).
    pub proposal: Option<Vec<f32>>,
}

/// Single-row work space for acting: the caches and input rows a decision runs in, made
/// once per learner so that acting allocates nothing.
#[derive(Clone)]
pub struct Workspace {
    pub(crate) proj_cache: Option<Cache>,
    pub(crate) trunk_cache: Cache,
    critic_cache: Cache,
    pub(crate) prev_row: Mat<f32>,
    pub(crate) x_actor: Mat<f32>,
    x_critic: Mat<f32>,
    /// The critic's heads at one input (min over replicas), and SAC-Krep's count
    /// probabilities: kept here so that a decision allocates nothing.
    pub(crate) q: Vec<f32>,
    pub(crate) probs: Vec<f32>,
}

impl Workspace {
    /// Work space for a learner's networks: its previous-action projection (TAAC's),
    /// its actor trunk and one of its critics.
    pub(crate) fn from_nets(proj: Option<&Mlp>, trunk: &Mlp, critic: &Mlp) -> Self {
        Self {
            proj_cache: proj.map(|p| p.cache(1)),
            trunk_cache: trunk.cache(1),
            critic_cache: critic.cache(1),
            prev_row: Mat::zeros(1, trunk.outputs() / 2),
            x_actor: Mat::zeros(1, trunk.inputs()),
            x_critic: Mat::zeros(1, critic.inputs()),
            q: vec![0.0; critic.outputs()],
            probs: vec![0.0; critic.outputs()],
        }
    }

    /// Samples or takes the mode of the `a`-dimensional squashed Gaussian from `trunk`
    /// on the first `cols` columns of `x_actor` (its output stays in `trunk_cache`).
    pub(crate) fn propose(
        &mut self,
        trunk: &Mlp,
        (cols, a): (usize, usize),
        range: (f32, f32),
        mode: Mode,
        rng: &mut impl rand::Rng,
    ) -> Vec<f32> {
        let x = self.x_actor.as_ref().subcols(0, cols);
        let out = trunk.forward(x, &mut self.trunk_cache);
        (0..a)
            .map(|k| {
                let eps = if mode == Mode::Greedy {
                    0.0
                } else {
                    StandardNormal.sample(rng)
                };
                SquashedGaussian::sample(out[(0, k)], out[(0, a + k)], range, eps).action
            })
            .collect()
    }

    /// `min_i Q_i(s, a)`, head by head.
    pub(crate) fn values(&mut self, critics: &[Mlp; 2], obs: &[f32], a: &[f32]) -> &[f32] {
        for (j, v) in obs.iter().chain(a).enumerate() {
            self.x_critic[(0, j)] = *v;
        }
        let first = critics[0].forward(self.x_critic.as_ref(), &mut self.critic_cache);
        for (k, q) in self.q.iter_mut().enumerate() {
            *q = first[(0, k)];
        }
        let second = critics[1].forward(self.x_critic.as_ref(), &mut self.critic_cache);
        for (k, q) in self.q.iter_mut().enumerate() {
            *q = q.min(second[(0, k)]);
        }
        &self.q
    }

    /// `min_i Q_i(s, a)` of a one-head critic.
    pub(crate) fn value(&mut self, critics: &[Mlp; 2], obs: &[f32], a: &[f32]) -> f32 {
        self.values(critics, obs, a)[0]
    }
}
