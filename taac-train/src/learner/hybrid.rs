//! SAC-Hybrid (docs/algorithm.md sections 11 and 15): the factored policy
//! `pi(a_hat | s, a_prev) pi_b(b | s, a_prev)`, whose switch does not see `a_hat` and is
//! learned by gradient, not in closed form; TAAC's contrast.
//!
//! - The actor takes `[s, a_prev]` and outputs `(mu, raw log-std)` for `a_hat` and two
//!   switch logits (an extra head; App. I.3: no extra networks).
//! - The critic `Q(s, a_prev, a_hat)` has two heads, `b = 0` (repeat `a_prev`) and
//!   `b = 1` (act `a_hat`); two replicas, min, Polyak targets, as SAC.
//! - Target: `y = r + gamma (1 - term) V(s', a)`, `a` the executed action, with the exact
//!   expectation over `b'`: `V = sum_b' p_b' (min_i Qbar_i[b'] - alpha' ln p_b')
//!   - alpha'' ln pi(a_hat' | s', a)` (soft, masked at terminals: decision 2).
//! - Actor loss: `alpha'' ln pi(a~) + sum_b p_b (alpha' ln p_b - min_i Q_i(s, a_prev, a~)[b])`,
//!   reparameterised in `a~` and exact in `p`, so its logits get
//!   `dL/dl_j = p_j (g_j - sum_b p_b g_b)`, `g_b = alpha' ln p_b - Q_b`.
//! - Temperatures: `alpha''` toward Eq. 14's entropy, `alpha'` toward Eq. 15's (K = 2).
//!
//! Replay rows of this method hold the proposal `a_hat` in `action` (the critic's input;
//! the executed action is `a_hat` if `switched`, else `prev_action`).

use crate::act::{Choice, Mode, Situation, Workspace};
use crate::error::Error;
use crate::export;
use crate::learner::Learn;
use crate::learner::state::{Core, Learned};
use crate::learner::{
    Common, CriticInputs, Replica, TwinCritics, critic_backward, critic_forward, draw_normal,
    gaussian_head_grads, row_log_prob, sample_rows, to_min,
};
use crate::nn::{Cache, Grads, Mlp, SquashedGaussian};
use crate::normalizer::RewardNormalizer;
use crate::replay::SegmentBatch;
use crate::run::UpdateStats;
use faer::{Accum, Mat, MatRef};
use rand::RngExt as _;
use taac_infer::format::{Model, Switching};

/// SAC-Hybrid's hyperparameters.
#[derive(Clone, Debug, PartialEq)]
pub struct HybridConfig {
    /// Dimensions, widths and the constants every learner has.
    pub common: Common,
    /// Mini-batch rows.
    pub batch: usize,
    /// Target entropy of the switch (Eq. 15, K = 2).
    pub target_switch_entropy: f32,
}

/// What one update measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HybridStats {
    /// Mean over the batch of the summed squared TD errors of both critics.
    pub critic_loss: f32,
    /// Mean actor loss (the policy's and the switch's parts).
    pub actor_loss: f32,
    /// Mean `-ln pi(a~)`.
    pub entropy: f32,
    /// Mean entropy of the switch.
    pub switch_entropy: f32,
    /// Gradients of the temperature loss with respect to `ln alpha''` and `ln alpha'`.
    pub alpha_grads: [f32; 2],
    /// Mean expected value of the switch's options at the proposal, `sum_b p_b min Q_b`.
    pub q: f32,
    /// Mean probability of switching.
    pub switch: f32,
}

/// What of a [`Hybrid`] learner a checkpoint keeps: its actor and core.
pub type HybridState = Learned<Mlp, [f32; 2], ()>;

/// The SAC-Hybrid learner.
#[derive(Clone)]
pub struct Hybrid {
    /// Configuration.
    pub config: HybridConfig,
    /// Actor: `[s, a_prev] -> (mu, raw log-std, switch logits)`.
    pub actor: Mlp,
    /// The two critic replicas `Q_i(s, a_prev, a_hat) -> (Q[b = 0], Q[b = 1])` and their
    /// targets; `(ln alpha'', ln alpha')`, the action policy's and the switch's
    /// temperatures; the normaliser and the actor's optimiser.
    pub core: Core<2>,
    buf: Buffers,
    replica: [Replica; 2],
}

#[derive(Clone)]
struct Buffers {
    actor_cache: Cache,
    next_cache: Cache,
    /// `[s, a_prev]` and `[s', a]`.
    x_actor: Mat<f32>,
    x_next: Mat<f32>,
    /// `[s, a_prev, a_hat]` stored, `[s', a, a_hat']`, `[s, a_prev, a~]`.
    x: CriticInputs,
    samples: Vec<SquashedGaussian>,
    next_samples: Vec<SquashedGaussian>,
    /// Switch probabilities at `(s, a_prev)` and `(s', a)`, `B x 2` row-major.
    probs: Vec<f32>,
    next_probs: Vec<f32>,
    y: Vec<f32>,
    rewards: Vec<f32>,
    d_actor: Mat<f32>,
    noise: [Vec<f32>; 2],
}

/// `softmax(l0, l1)` and its logarithms.
pub fn switch_distribution(l0: f32, l1: f32) -> ([f32; 2], [f32; 2]) {
    let top = l0.max(l1);
    let lse = top + ((l0 - top).exp() + (l1 - top).exp()).ln();
    let log_p = [l0 - lse, l1 - lse];
    ([log_p[0].exp(), log_p[1].exp()], log_p)
}

impl Hybrid {
    /// A learner with freshly initialised networks.
    pub fn new(config: HybridConfig, rng: &mut impl rand::Rng) -> Self {
        let (o, a, b) = (config.common.obs_dim, config.common.act_dim, config.batch);
        let actor = crate::learner::actor_net(o + a, &config.common.hidden, a, 2, rng);
        let critics = TwinCritics::new(o + 2 * a, &config.common.hidden, 2, config.common.lr, rng);
        let unset = SquashedGaussian::sample(0.0, 0.0, (0.0, 0.0), 0.0);
        let buf = Buffers {
            actor_cache: actor.cache(b),
            next_cache: actor.cache(b),
            x_actor: Mat::zeros(b, o + a),
            x_next: Mat::zeros(b, o + a),
            x: CriticInputs::new(b, o + 2 * a),
            samples: vec![unset; b * a],
            next_samples: vec![unset; b * a],
            probs: vec![0.0; 2 * b],
            next_probs: vec![0.0; 2 * b],
            y: vec![0.0; b],
            rewards: vec![0.0; b],
            d_actor: Mat::zeros(b, 2 * a + 2),
            noise: [vec![0.0; b * a], vec![0.0; b * a]],
        };
        Self {
            replica: Replica::pair(&critics, b),
            core: Core::new(&config.common, critics, &[2], [&actor]),
            config,
            actor,
            buf,
        }
    }

    /// The learned state, for a checkpoint.
    pub fn state(&self) -> HybridState {
        Learned::new(self.actor.clone(), &self.core, ())
    }

    /// Restores a checkpoint's state.
    ///
    /// # Errors
    /// Networks of other shapes than this learner's.
    pub fn restore(&mut self, s: HybridState) -> Result<(), Error> {
        let fits = |actor: &Mlp| actor.same_shape(&self.actor);
        (self.actor, ()) = s.restore(fits, &mut self.core)?;
        Ok(())
    }

    /// One gradient step on `batch` (segments of length 1).
    pub fn update(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> HybridStats {
        let stats = self.gradients(batch, rng);
        self.core
            .step(self.config.common.tau, [&mut self.actor], stats.alpha_grads);
        stats
    }

    /// The losses of `batch` and their gradients, left in the networks' gradient
    /// buffers; nothing is stepped.
    ///
    /// # Panics
    /// If the batch's shape differs from the configuration.
    pub fn gradients(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> HybridStats {
        let n = batch.rows(self.config.batch);
        let c = &self.config.common;
        let (o, a, gamma, range) = (c.obs_dim, c.act_dim, c.gamma, c.log_std_range);
        let [alpha, alpha_b] = self.core.alpha.alphas();
        let b = &mut self.buf;

        RewardNormalizer::apply(self.core.normalizer.as_mut(), &batch.reward, &mut b.rewards);

        // actor inputs: [s, a_prev] and [s', a] with a the executed action
        for i in 0..n {
            for d in 0..o {
                b.x_actor[(i, d)] = batch.obs[(i, d)];
                b.x_next[(i, d)] = batch.next_obs[(i, d)];
            }
            for k in 0..a {
                let prev = batch.prev_action[(i, k)];
                b.x_actor[(i, o + k)] = prev;
                b.x_next[(i, o + k)] = if batch.switched[i] {
                    batch.action[(i, k)]
                } else {
                    prev
                };
            }
        }
        draw_normal(b.noise.iter_mut().flatten(), rng);
        let actor = &self.actor;
        let (cache, x, samples, probs, noise) = (
            &mut b.next_cache,
            &b.x_next,
            &mut b.next_samples,
            &mut b.next_probs,
            &b.noise,
        );
        let (actor_cache, x_actor, own_samples, own_probs) =
            (&mut b.actor_cache, &b.x_actor, &mut b.samples, &mut b.probs);
        crate::learner::pair(
            || {
                let out = actor.forward(x.as_ref(), cache);
                sample_rows(out.subcols(0, 2 * a), range, samples, &noise[0]);
                switch_rows(out, a, probs);
            },
            || {
                let out = actor.forward(x_actor.as_ref(), actor_cache);
                sample_rows(out.subcols(0, 2 * a), range, own_samples, &noise[1]);
                switch_rows(out, a, own_probs);
            },
        );
        // critic inputs [x_actor or x_next, a_hat]
        b.x.fill(
            (b.x_actor.as_ref(), b.x_next.as_ref()),
            batch.action.as_ref(),
            &b.next_samples,
            &b.samples,
        );
        critic_forward(&mut self.core.critics, &mut self.replica, &b.x);

        let [r0, r1] = &mut self.replica;
        let (mut actor_loss, mut entropy, mut switch_entropy) = (0.0, 0.0, 0.0);
        let (mut q_mean, mut switch) = (0.0, 0.0);
        let inv = 1.0 / n as f32;
        for i in 0..n {
            // the target: exact over b', one sample of a_hat'
            let live = if batch.terminated[i] { 0.0 } else { 1.0 };
            let mut value = -alpha * row_log_prob(&b.next_samples, i, a);
            for s in 0..2 {
                let p = b.next_probs[2 * i + s];
                let q = r0.target_q[2 * i + s].min(r1.target_q[2 * i + s]);
                value += p * (q - alpha_b * p.max(f32::MIN_POSITIVE).ln());
            }
            b.y[i] = b.rewards[i] + gamma * live * value;

            // the actor's loss and its gradients in Q (per replica) and in the logits
            let log_pi = row_log_prob(&b.samples, i, a);
            let (p, log_p) = (
                [b.probs[2 * i], b.probs[2 * i + 1]],
                [0, 1].map(|s| b.probs[2 * i + s].max(f32::MIN_POSITIVE).ln()),
            );
            let mut g = [0.0; 2];
            for s in 0..2 {
                let (qa, qb) = (r0.probe_q[2 * i + s], r1.probe_q[2 * i + s]);
                g[s] = alpha_b * log_p[s] - qa.min(qb);
                [r0.fit.dq_probe[(i, s)], r1.fit.dq_probe[(i, s)]] = to_min([qa, qb], -p[s] * inv);
            }
            let mean = p[0] * g[0] + p[1] * g[1];
            actor_loss += (alpha * log_pi + mean) * inv;
            for (s, &p_s) in p.iter().enumerate() {
                q_mean += p_s * r0.probe_q[2 * i + s].min(r1.probe_q[2 * i + s]) * inv;
            }
            switch += p[1] * inv;
            entropy -= log_pi * inv;
            switch_entropy -= (p[0] * log_p[0] + p[1] * log_p[1]) * inv;
            for s in 0..2 {
                b.d_actor[(i, 2 * a + s)] = p[s] * (g[s] - mean) * inv;
            }
        }

        // the regression fits the head of the stored switch
        let switched = &batch.switched;
        let critic_loss =
            critic_backward(&mut self.core.critics, &mut self.replica, &b.x, &b.y, |i| {
                usize::from(switched[i])
            });

        // the action head through the squashed Gaussian (a~ is the probe's last columns)
        gaussian_head_grads(
            [&self.replica[0].fit, &self.replica[1].fit],
            o + a,
            &b.samples,
            alpha * inv,
            &mut b.d_actor,
        );
        self.actor.backward(
            b.x_actor.as_ref(),
            &mut b.actor_cache,
            b.d_actor.as_ref(),
            None,
            Grads::Params(Accum::Replace),
        );

        let targets = [
            self.config.common.target_entropy,
            self.config.target_switch_entropy,
        ];
        HybridStats {
            critic_loss,
            actor_loss,
            entropy,
            switch_entropy,
            q: q_mean,
            switch,
            alpha_grads: [entropy - targets[0], switch_entropy - targets[1]],
        }
    }
}

/// The switch probabilities from the logits in columns `2A, 2A + 1` of each row.
fn switch_rows(out: MatRef<'_, f32>, a: usize, probs: &mut [f32]) {
    for i in 0..out.nrows() {
        let (p, _) = switch_distribution(out[(i, 2 * a)], out[(i, 2 * a + 1)]);
        probs[2 * i..2 * i + 2].copy_from_slice(&p);
    }
}

impl Learn for Hybrid {
    crate::learner::learn_from_fields!(Hybrid);

    /// SAC-Hybrid's decision: `a_hat` and the switch from the actor's two heads, the
    /// switch sampled in rollout (and before training: the method collects with its own
    /// policy, as SAC) and its mode in evaluation.
    fn choose(&self, actor: &mut Workspace, at: Situation<'_>, rng: &mut impl rand::Rng) -> Choice {
        let Situation { obs, prev, mode } = at;
        for (j, v) in obs.iter().chain(prev).enumerate() {
            actor.x_actor[(0, j)] = *v;
        }
        let mode = if mode == Mode::Uniform {
            Mode::Sampled
        } else {
            mode
        };
        let (o, a) = (obs.len(), prev.len());
        let proposal = actor.propose(
            &self.actor,
            (o + a, a),
            self.config.common.log_std_range,
            mode,
            rng,
        );
        let out = actor.trunk_cache.output();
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

    fn learn(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> UpdateStats {
        let s = self.update(batch, rng);
        UpdateStats {
            critic_loss: s.critic_loss,
            actor_loss: s.actor_loss,
            alpha: self.core.alpha.alphas()[0],
            switch_alpha: self.core.alpha.alphas()[1],
            entropy: s.entropy,
            switch_entropy: s.switch_entropy,
            q: s.q,
            switch: s.switch,
        }
    }

    /// Under [`Switching::Gate`]: its actor reads `[s, a_prev]` directly, which the
    /// format's `[s, proj(a_prev)]` carries exactly with a projection that copies
    /// `a_prev` into the first `A` of its `O` outputs (zeros after) and a first layer
    /// whose projection columns are `a_prev`'s weights, then zeros. The switch logits
    /// become the gate head; the 2-head critics on `[s, a_prev, a_hat]` come along as
    /// the format's critics (telemetry).
    fn export_model(&self, spec: &firmware_sim::Spec) -> Result<Model<Vec<f32>>, Error> {
        let c = &self.config.common;
        export::fits_projection(c)?;
        let actor = export::flat_actor(&self.actor, c, true)?;
        let heads = self
            .actor
            .layers
            .last()
            .ok_or_else(|| Error::Internal("an actor without layers".into()))?;
        Ok(Model {
            switching: Switching::Gate(export::dense(heads, 2 * c.act_dim..2 * c.act_dim + 2)),
            switch_alpha: self.core.alpha.alphas()[1],
            ..export::model(c, spec, actor, &self.core.critics.online)?
        })
    }

    fn exportable(&self) -> Result<(), Error> {
        export::fits_projection(&self.config.common)
    }
}
