//! Acting with a learner's networks one observation at a time: rollout (sampled) and
//! evaluation by mode (docs/algorithm.md section 4), for TAAC and SAC alike.
//!
//! TAAC proposes `a_hat` from `pi(. | s, a_prev)`, values `q0 = Q(s, a_prev)` and
//! `q1 = Q(s, a_hat)` (min over the online replicas) and switches with `beta*`: sampled
//! in rollout, `q1 > q0` in evaluation. SAC always "switches" to its own action;
//! SAC-Nrep then holds it for N frames, SAC-Krep for a count drawn from its critic's
//! heads (their mode in evaluation).

use crate::hybrid::{Hybrid, switch_distribution};
use crate::nn::{Cache, Mlp, SquashedGaussian};
use crate::repeat::{Repeat, choose_count};
use crate::sac::Sac;
use crate::taac::{Taac, switch_probability};
use faer::Mat;
use rand::RngExt as _;
use rand_distr::{Distribution, StandardNormal};

/// How actions are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Rollout: sample the actor and the switch.
    Sample,
    /// Evaluation: `tanh(mu)` and `argmax beta`.
    Greedy,
    /// Before training starts: `a_hat ~ U[-1, 1]^A`, `b ~ U{0, 1}` (TAAC's initial collection).
    Uniform,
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

/// Single-row work space for acting.
#[derive(Clone)]
pub struct Actor {
    proj_cache: Option<Cache>,
    trunk_cache: Cache,
    critic_cache: Cache,
    prev_row: Mat<f32>,
    x_actor: Mat<f32>,
    x_critic: Mat<f32>,
    /// The critic's heads at one input (min over replicas), and SAC-Krep's count
    /// probabilities: kept here so that a decision allocates nothing.
    q: Vec<f32>,
    probs: Vec<f32>,
}

impl Actor {
    /// Work space for a TAAC learner's networks.
    pub fn for_taac(t: &Taac) -> Self {
        Self::from_nets(Some(&t.projection), &t.trunk, &t.critics[0])
    }

    /// Work space for a SAC learner's networks.
    pub fn for_sac(s: &Sac) -> Self {
        Self::from_nets(None, &s.actor, &s.critics[0])
    }

    /// Work space for a SAC-Hybrid learner's networks.
    pub fn for_hybrid(h: &Hybrid) -> Self {
        Self::from_nets(None, &h.actor, &h.critics[0])
    }

    fn from_nets(proj: Option<&Mlp>, trunk: &Mlp, critic: &Mlp) -> Self {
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
    fn propose(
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
    fn values(&mut self, critics: &[Mlp; 2], obs: &[f32], a: &[f32]) -> &[f32] {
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
    fn value(&mut self, critics: &[Mlp; 2], obs: &[f32], a: &[f32]) -> f32 {
        self.values(critics, obs, a)[0]
    }

    /// TAAC's two-stage decision.
    pub fn taac(
        &mut self,
        t: &Taac,
        obs: &[f32],
        prev: &[f32],
        mode: Mode,
        rng: &mut impl rand::Rng,
    ) -> Choice {
        let o = obs.len();
        if mode == Mode::Uniform {
            let a_hat: Vec<f32> = prev.iter().map(|_| rng.random_range(-1.0..=1.0)).collect();
            let switched = rng.random::<bool>();
            let action = if switched { a_hat } else { prev.to_vec() };
            return Choice {
                action,
                switched,
                values: None,
                hold: 1,
                proposal: None,
            };
        }
        for (j, v) in prev.iter().enumerate() {
            self.prev_row[(0, j)] = *v;
        }
        let cache = self.proj_cache.as_mut().expect("built for TAAC");
        let p = t
            .projection
            .forward(self.prev_row.as_ref().subcols(0, prev.len()), cache);
        for d in 0..o {
            self.x_actor[(0, d)] = obs[d];
            self.x_actor[(0, o + d)] = p[(0, d)];
        }
        let cols = (2 * o, prev.len());
        let a_hat = self.propose(&t.trunk, cols, t.config.common.log_std_range, mode, rng);
        let q0 = self.value(&t.critics, obs, prev);
        let q1 = self.value(&t.critics, obs, &a_hat);
        let switched = match mode {
            Mode::Greedy => q1 > q0,
            _ => {
                let beta1 =
                    switch_probability(q0, q1, t.log_alpha[1].exp(), t.config.advantage_clip);
                rng.random::<f32>() < beta1
            }
        };
        let action = if switched { a_hat } else { prev.to_vec() };
        Choice {
            action,
            switched,
            values: Some((q0, q1)),
            hold: 1,
            proposal: None,
        }
    }

    /// SAC's action and how long to hold it (SAC collects with its own stochastic actor
    /// from the start).
    pub fn sac(&mut self, s: &Sac, obs: &[f32], mode: Mode, rng: &mut impl rand::Rng) -> Choice {
        for (d, v) in obs.iter().enumerate() {
            self.x_actor[(0, d)] = *v;
        }
        let mode = if mode == Mode::Uniform {
            Mode::Sample
        } else {
            mode
        };
        let cols = (obs.len(), s.config.common.act_dim);
        let action = self.propose(&s.actor, cols, s.config.common.log_std_range, mode, rng);
        let hold = match s.config.repeat {
            Repeat::Never => 1,
            Repeat::Fixed(n) => n,
            Repeat::Learned(_) => {
                self.values(&s.critics, obs, &action);
                let greedy = mode == Mode::Greedy;
                let alpha = s.log_alpha_repeat.exp();
                choose_count(&self.q, &mut self.probs, alpha, greedy, rng)
            }
        };
        Choice {
            action,
            switched: true,
            values: None,
            hold,
            proposal: None,
        }
    }

    /// SAC-Hybrid's decision: `a_hat` and the switch from the actor's two heads, the
    /// switch sampled in rollout (and before training: the method collects with its own
    /// policy, as SAC) and its mode in evaluation.
    pub fn hybrid(
        &mut self,
        h: &Hybrid,
        obs: &[f32],
        prev: &[f32],
        mode: Mode,
        rng: &mut impl rand::Rng,
    ) -> Choice {
        for (j, v) in obs.iter().chain(prev).enumerate() {
            self.x_actor[(0, j)] = *v;
        }
        let mode = if mode == Mode::Uniform {
            Mode::Sample
        } else {
            mode
        };
        let (o, a) = (obs.len(), prev.len());
        let proposal = self.propose(
            &h.actor,
            (o + a, a),
            h.config.common.log_std_range,
            mode,
            rng,
        );
        let out = self.trunk_cache.output();
        let (p, _) = switch_distribution(out[(0, 2 * a)], out[(0, 2 * a + 1)]);
        let switched = match mode {
            Mode::Greedy => p[1] > p[0],
            _ => rng.random::<f32>() < p[1],
        };
        Choice {
            action: if switched {
                proposal.clone()
            } else {
                prev.to_vec()
            },
            switched,
            values: None,
            hold: 1,
            proposal: Some(proposal),
        }
    }
}
