//! SAC's gradient step on the engine: twin critics with Polyak targets, the squashed
//! Gaussian actor, and the learned temperature (docs/algorithm.md section 11 and section 15, choice 2: the
//! entropy bonus of the soft target is masked at true terminals).
//!
//! The same learner is SAC-Nrep's and SAC-Krep's ([`Repeat`]): their rows are
//! macro-transitions of `f` frames, bootstrapped with `gamma^f`. SAC-Krep's critic has
//! one head per repeat count `k`; its soft value over counts is
//! `alpha' ln sum_k exp(Q_k / alpha')` (the Boltzmann count policy from the target
//! critic's values), its actor ascends the same soft value of the online critic at
//! `(s, a~)` (gradient `sum_k pi_k dQ_k/da~`, as TAAC's `beta*_1`), the regression fits the head of the stored count, and `alpha'` follows
//! the count policy's entropy at `(s, a~)` toward its target. With one head every one of
//! these is SAC's.
//!
//! One update samples nothing itself: it takes a mini-batch of transitions (segments
//! of length 1, each row with its own next observation) and computes all losses with
//! the parameters as they were, then steps the three optimisers, then the targets, as
//! ALF's single combined loss does. All buffers are allocated in [`Sac::new`].

use crate::act::{Choice, Mode, Situation, Workspace};
use crate::config::HoldRewards;
use crate::error::Error;
use crate::export;
use crate::learner::Learn;
use crate::learner::repeat::{Repeat, boltzmann, choose_count};
use crate::learner::state::{Core, Learned};
use crate::learner::temperature::Temperatures;
use crate::learner::{
    Common, CriticInputs, Replica, TwinCritics, actor_net, critic_backward, critic_forward,
    draw_normal, gaussian_head_grads, row_log_prob, sample_actor, to_min,
};
use crate::nn::{Adam, Cache, Grads, Mlp, SquashedGaussian};
use crate::normalizer::RewardNormalizer;
use crate::replay::SegmentBatch;
use crate::run::UpdateStats;
use faer::{Accum, Mat};
use taac_infer::format::Model;

/// SAC's hyperparameters (docs/algorithm.md section 12, SimpleControl defaults).
#[derive(Clone, Debug, PartialEq)]
pub struct SacConfig {
    /// Dimensions, widths and the constants every learner has.
    pub common: Common,
    /// Mini-batch rows.
    pub batch: usize,
    /// How the policy holds its actions (SAC, SAC-Nrep, SAC-Krep).
    pub repeat: Repeat,
    /// SAC-Krep: target entropy of the repeat-count policy (Eq. 15 with `K = N`).
    pub target_repeat_entropy: f32,
    /// How the reward normaliser takes a held action's reward (rows of several frames).
    pub hold_rewards: HoldRewards,
}

/// What one update measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SacStats {
    /// Mean over the batch of the summed squared TD errors of both critics.
    pub critic_loss: f32,
    /// Mean actor loss `alpha log pi - min Q`.
    pub actor_loss: f32,
    /// Current temperature.
    pub alpha: f32,
    /// Mean `-log pi` of the sampled actions.
    pub entropy: f32,
    /// Gradient of the temperature loss with respect to `log alpha`.
    pub alpha_grad: f32,
    /// SAC-Krep: the count policy's temperature `alpha'` (1 and unused otherwise).
    pub repeat_alpha: f32,
    /// SAC-Krep: mean entropy of the count policy at `(s, a~)`.
    pub repeat_entropy: f32,
    /// SAC-Krep: gradient of the loss with respect to `log alpha'`.
    pub repeat_alpha_grad: f32,
    /// Mean value of the policy's action, minimum of the replicas (SAC-Krep: the soft
    /// value over its counts).
    pub q: f32,
}

/// What of a [`Sac`] learner a checkpoint keeps: its actor, core and count temperature.
pub type SacState = Learned<Mlp, [f32; 1], CountTemperature>;

/// SAC-Krep's count temperature in a checkpoint (SAC's and SAC-Nrep's too, unused).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CountTemperature {
    log_alpha: [f32; 1],
    /// Its optimiser: none in a JSON checkpoint of a build before it had one.
    opt: Option<Adam>,
}

/// The SAC learner: networks, optimisers and every buffer an update needs.
#[derive(Clone)]
pub struct Sac {
    /// Configuration.
    pub config: SacConfig,
    /// Actor: `s -> (mu, raw log-std)` in the first and second `act_dim` columns.
    pub actor: Mlp,
    /// The two critic replicas `Q_i(s, a)` and their targets, `alpha` (the action
    /// policy's temperature), the normaliser and the actor's optimiser.
    pub core: Core<1>,
    /// `alpha'` of SAC-Krep's count policy (stepped only with more than one count).
    pub repeat_alpha: Temperatures<1>,
    buf: Buffers,
    replica: [Replica; 2],
}

/// Preallocated work space of the actor and the shared inputs.
#[derive(Clone)]
struct Buffers {
    /// Caches of the actor on `s'` (target) and on `s` (its own loss).
    next_cache: Cache,
    actor_cache: Cache,
    /// `[s, a]`, `[s', a']`, `[s, a~]`.
    x: CriticInputs,
    y: Vec<f32>,
    d_actor: Mat<f32>,
    next_samples: Vec<SquashedGaussian>,
    samples: Vec<SquashedGaussian>,
    rewards: Vec<f32>,
    /// Per row, the discounts of its frames summed (`hold_rewards=per-frame`).
    hold_weights: Vec<f32>,
    /// The count policy at `(s, a~)`, `B x heads`.
    probs: Vec<f32>,
    /// Standard normal draws for the two actor samples.
    noise: [Vec<f32>; 2],
}

impl Sac {
    /// A learner with freshly initialised networks (docs/algorithm.md section 2).
    pub fn new(config: SacConfig, rng: &mut impl rand::Rng) -> Self {
        let (o, a, h, b) = (
            config.common.obs_dim,
            config.common.act_dim,
            config.common.hidden.clone(),
            config.batch,
        );
        let k = config.repeat.heads();
        let actor = actor_net(o, &h, a, 0, rng);
        let critics = TwinCritics::new(o + a, &h, k, config.common.lr, rng);
        let unset = SquashedGaussian::sample(0.0, 0.0, (0.0, 0.0), 0.0);
        let buf = Buffers {
            next_cache: actor.cache(b),
            actor_cache: actor.cache(b),
            x: CriticInputs::new(b, o + a),
            y: vec![0.0; b],
            d_actor: Mat::zeros(b, 2 * a),
            next_samples: vec![unset; b * a],
            samples: vec![unset; b * a],
            rewards: vec![0.0; b],
            hold_weights: vec![0.0; b],
            probs: vec![0.0; b * k],
            noise: [vec![0.0; b * a], vec![0.0; b * a]],
        };
        Self {
            repeat_alpha: Temperatures::new(config.common.lr, &[1]),
            replica: Replica::pair(&critics, b),
            core: Core::new(&config.common, critics, &[1], [&actor]),
            config,
            actor,
            buf,
        }
    }

    /// The learned state, for a checkpoint.
    pub fn state(&self) -> SacState {
        let count = CountTemperature {
            log_alpha: self.repeat_alpha.log,
            opt: Some(self.repeat_alpha.opt().clone()),
        };
        Learned::new(self.actor.clone(), &self.core, count)
    }

    /// Restores a checkpoint's state.
    ///
    /// # Errors
    /// Networks of other shapes than this learner's.
    pub fn restore(&mut self, s: SacState) -> Result<(), Error> {
        let fits = |actor: &Mlp| actor.same_shape(&self.actor);
        let (actor, CountTemperature { log_alpha, opt }) = s.restore(fits, &mut self.core)?;
        self.actor = actor;
        match opt {
            Some(opt) => self.repeat_alpha.restore(log_alpha, opt),
            // a checkpoint from before SAC-Krep's temperature had an optimiser: this
            // run's fresh one stays
            None => self.repeat_alpha.log = log_alpha,
        }
        Ok(())
    }

    /// One gradient step on `batch` (segments of length 1: row `i` is one transition).
    ///
    /// The two critic replicas are independent until their values meet in a min, so
    /// their work runs on the two cores in two phases: the forward passes, then (after
    /// the targets and the actor's min are known) the backward passes.
    ///
    /// # Panics
    /// If the batch's shape differs from the configuration.
    pub fn update(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> SacStats {
        let stats = self.gradients(batch, rng);
        self.core.step(
            self.config.common.tau,
            [&mut self.actor],
            [stats.alpha_grad],
        );
        if self.config.repeat.heads() > 1 {
            self.repeat_alpha.step([stats.repeat_alpha_grad]);
        }
        stats
    }

    /// The losses of `batch` and their gradients, left in the networks' gradient
    /// buffers; nothing is stepped. [`Sac::update`] is this followed by the optimisers.
    pub fn gradients(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> SacStats {
        let n = batch.rows(self.config.batch);
        let c = &self.config.common;
        let (o, a, gamma, range) = (c.obs_dim, c.act_dim, c.gamma, c.log_std_range);
        let heads = self.config.repeat.heads();
        let ([alpha], [alpha_k]) = (self.core.alpha.alphas(), self.repeat_alpha.alphas());
        let b = &mut self.buf;

        // rewards, normalised from the sampled batch (App. I.1), a hold's as one reward or
        // frame by frame
        let norm = self.core.normalizer.as_mut();
        match self.config.hold_rewards {
            HoldRewards::Whole => RewardNormalizer::apply(norm, &batch.reward, &mut b.rewards),
            HoldRewards::PerFrame => {
                for (w, &f) in b.hold_weights.iter_mut().zip(&batch.frames) {
                    *w = (0..f).map(|j| gamma.powi(i32::from(j))).sum();
                }
                RewardNormalizer::apply_per_frame(
                    norm,
                    &batch.reward,
                    &b.hold_weights,
                    &mut b.rewards,
                );
            }
        }

        // the actor on s' (for the soft target) and on s (for its own loss)
        draw_normal(b.noise.iter_mut().flatten(), rng);
        let actor = &self.actor;
        let noise = &b.noise;
        let (next_cache, next_samples) = (&mut b.next_cache, &mut b.next_samples);
        let (actor_cache, samples) = (&mut b.actor_cache, &mut b.samples);
        crate::learner::pair(
            || {
                sample_actor(
                    actor,
                    next_cache,
                    batch.next_obs.as_ref(),
                    range,
                    next_samples,
                    &noise[0],
                );
            },
            || {
                sample_actor(
                    actor,
                    actor_cache,
                    batch.obs.as_ref(),
                    range,
                    samples,
                    &noise[1],
                );
            },
        );
        b.x.fill(
            (batch.obs.as_ref(), batch.next_obs.as_ref()),
            batch.action.as_ref(),
            &b.next_samples,
            &b.samples,
        );
        critic_forward(&mut self.core.critics, &mut self.replica, &b.x);

        // soft target y = r + gamma^f (1 - term) (V(s', a') - alpha log pi(a'|s')), V the
        // soft value over counts of min_i Qbar_i (SAC: min_i Qbar_i(s', a') itself), and the
        // actor loss alpha log pi(a~|s) - alpha' ln sum_k exp(min_i Q_i(s, a~, k) / alpha')
        let [r0, r1] = &mut self.replica;
        let (mut actor_loss, mut entropy, mut repeat_entropy) = (0.0, 0.0, 0.0);
        let mut q_mean = 0.0;
        let mut q = vec![0.0; heads];
        for i in 0..n {
            let log_pi_next = row_log_prob(&b.next_samples, i, a);
            let live = if batch.terminated[i] { 0.0 } else { 1.0 };
            let row = i * heads..(i + 1) * heads;
            for (k, q) in q.iter_mut().enumerate() {
                *q = r0.target_q[i * heads + k].min(r1.target_q[i * heads + k]);
            }
            let (value, _) = boltzmann(&q, alpha_k, &mut b.probs[row.clone()]);
            let discount = gamma.powi(i32::from(batch.frames[i]));
            b.y[i] = b.rewards[i] + discount * live * (value - alpha * log_pi_next);
            for (k, q) in q.iter_mut().enumerate() {
                *q = r0.probe_q[i * heads + k].min(r1.probe_q[i * heads + k]);
            }
            // the soft value over counts, whose gradient in a~ is sum_k pi_k dQ_k/da~
            let (soft, h) = boltzmann(&q, alpha_k, &mut b.probs[row]);
            let log_pi = row_log_prob(&b.samples, i, a);
            actor_loss += (alpha * log_pi - soft) / n as f32;
            q_mean += soft / n as f32;
            entropy -= log_pi / n as f32;
            repeat_entropy += h / n as f32;
            for k in 0..heads {
                let g = -b.probs[i * heads + k] / n as f32;
                let q = [r0.probe_q[i * heads + k], r1.probe_q[i * heads + k]];
                [r0.fit.dq_probe[(i, k)], r1.fit.dq_probe[(i, k)]] = to_min(q, g);
            }
        }

        // phase 2, per replica: regression backward (parameters) on the head of the
        // stored count (a hold cut short by the episode's end had the outcome of the
        // shorter count), probe backward (input)
        let frames = &batch.frames;
        let critic_loss =
            critic_backward(&mut self.core.critics, &mut self.replica, &b.x, &b.y, |i| {
                usize::from(frames[i]).clamp(1, heads) - 1
            });

        // the actor through the squashed Gaussian
        gaussian_head_grads(
            [&self.replica[0].fit, &self.replica[1].fit],
            o,
            &b.samples,
            alpha / n as f32,
            &mut b.d_actor,
        );
        self.actor.backward(
            batch.obs.as_ref(),
            &mut b.actor_cache,
            b.d_actor.as_ref(),
            None,
            Grads::Params(Accum::Replace),
        );

        SacStats {
            critic_loss,
            actor_loss,
            q: q_mean,
            alpha,
            entropy,
            // temperature: log alpha * sg(-log pi - target), mean over the batch
            alpha_grad: entropy - self.config.common.target_entropy,
            repeat_alpha: alpha_k,
            repeat_entropy,
            repeat_alpha_grad: if heads > 1 {
                repeat_entropy - self.config.target_repeat_entropy
            } else {
                0.0
            },
        }
    }

    /// Floating-point operations of one update's matrix products (`2 m n k` each):
    /// the basis of the bench's bound.
    pub fn update_flops(&self) -> f64 {
        let n = self.config.batch;
        let fwd = |m: &Mlp| m.forward_macs(n) as f64;
        let bwd_params = |m: &Mlp| m.backward_macs(n) as f64;
        let bwd_input = |m: &Mlp| fwd(m);
        let critic = &self.core.critics.online[0];
        let macs = fwd(&self.actor) * 2.0 // next-state and current-state samples
            + fwd(critic) * 2.0 * 3.0 // targets, regression, actor probe; two replicas
            + bwd_params(critic) * 2.0
            + bwd_input(critic) * 2.0
            + bwd_params(&self.actor);
        2.0 * macs
    }
}

impl Learn for Sac {
    crate::learner::learn_from_fields!(Sac);

    /// SAC's action and how long to hold it (SAC collects with its own stochastic actor
    /// from the start).
    fn choose(&self, actor: &mut Workspace, at: Situation<'_>, rng: &mut impl rand::Rng) -> Choice {
        let Situation { obs, mode, .. } = at;
        for (d, v) in obs.iter().enumerate() {
            actor.x_actor[(0, d)] = *v;
        }
        let mode = if mode == Mode::Uniform {
            Mode::Sampled
        } else {
            mode
        };
        let cols = (obs.len(), self.config.common.act_dim);
        let action = actor.propose(
            &self.actor,
            cols,
            self.config.common.log_std_range,
            mode,
            rng,
        );
        let hold = match self.config.repeat {
            Repeat::Never => 1,
            Repeat::Fixed(n) => n,
            Repeat::Learned(_) => {
                actor.values(&self.core.critics.online, obs, &action);
                let greedy = mode == Mode::Greedy;
                let [alpha] = self.repeat_alpha.alphas();
                choose_count(&actor.q, &mut actor.probs, alpha, greedy, rng)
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

    fn learn(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> UpdateStats {
        let counts = self.config.repeat.heads() > 1;
        let s = self.update(batch, rng);
        // only SAC-Krep has a second stage with a temperature of its own
        let krep = |v: f32| if counts { v } else { f32::NAN };
        UpdateStats {
            critic_loss: s.critic_loss,
            actor_loss: s.actor_loss,
            alpha: s.alpha,
            switch_alpha: krep(s.repeat_alpha),
            entropy: s.entropy,
            switch_entropy: krep(s.repeat_entropy),
            q: s.q,
            switch: f32::NAN,
        }
    }

    /// Its actor `pi(a | s)` becomes a TAAC-shaped actor whose previous-action
    /// projection and weights are zero, under `Switching::Always` (SAC, SAC-EZ),
    /// `Switching::Hold` (SAC-Nrep: one decision per N ticks) or `Switching::Count`
    /// (SAC-Krep: its N-head critic picks each hold, at its count temperature).
    fn export_model(&self, spec: &firmware_sim::Spec) -> Result<Model<Vec<f32>>, Error> {
        let c = &self.config;
        let (switching, switch_alpha) = export::sac_rule(self)?;
        let actor = export::flat_actor(&self.actor, &c.common, false)?;
        Ok(Model {
            switching,
            switch_alpha,
            ..export::model(&c.common, spec, actor, &self.core.critics.online)?
        })
    }

    fn exportable(&self) -> Result<(), Error> {
        export::sac_rule(self).map(|_| ())
    }
}
