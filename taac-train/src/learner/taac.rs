//! TAAC's gradient step (docs/algorithm.md sections 3, 5-9): the actor `pi(a_hat | s, a_prev)`,
//! the closed-form switch `beta*`, the compare-through N-step target with ALF's leaf
//! (decision 1), the actor loss with `beta_1*` detached, and both temperatures.
//!
//! A mini-batch is `B` segments of `T = N + 1` steps; every step is processed on its own
//! with its stored `a_prev`, and every step but a segment's last is a root of the critic
//! target. Losses are averaged over all `B * T` rows (section 9).
//!
//! Layout convention: row `k` of a segment holds `s_k`, `a_prev`, the executed `a_k`,
//! the rollout `b_k`, the reward `r_k` of the transition it started, and whether that
//! transition ended the episode. An episode end inside a segment stops the walk; a
//! truncated one bootstraps from the stored final observation.

use crate::act::{Choice, Mode, Situation, Workspace};
use crate::entropy;
use crate::error::Error;
use crate::export;
use crate::learner::Learn;
use crate::learner::state::{Core, Learned};
use crate::learner::{
    Actions, Common, Fit, TwinCritics, actor_net, concat, draw_normal, gather, gaussian_head_grads,
    row_log_prob, sample_actor, to_min,
};
use crate::nn::{Cache, Grads, Init, Mlp, SquashedGaussian};
use crate::normalizer::RewardNormalizer;
use crate::replay::SegmentBatch;
use crate::run::UpdateStats;
use faer::{Accum, Mat, MatRef};
use rand::RngExt as _;
use taac_infer::format::{Actor as InferActor, Model, Switching};

/// Which critic target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// TAAC: walk forward while both the rollout and a fresh train-time switch repeat
    /// (with `T = 2` this is TAAC-1td's one-step target).
    CompareThrough,
    /// TAAC-Ntd: plain N-step returns along the stored trajectory.
    NStep,
}

/// TAAC's hyperparameters.
#[derive(Clone, Debug, PartialEq)]
pub struct TaacConfig {
    /// Dimensions, widths and the constants every learner has.
    pub common: Common,
    /// Segments per mini-batch `B`.
    pub segments: usize,
    /// Steps per segment `T = N + 1`.
    pub length: usize,
    /// Target entropy of `beta` (Eq. 15, 0.19852 nats for delta 0.05).
    pub target_beta_entropy: f32,
    /// Clip the advantage at 0 in `beta*` (Locomotion).
    pub advantage_clip: bool,
    /// The critic target.
    pub target: Target,
}

/// What one update measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TaacStats {
    /// Critic loss (both replicas, mean over all rows).
    pub critic_loss: f32,
    /// Actor loss `-beta_1 Q(s, a_hat) + alpha'' log pi`, mean over rows.
    pub actor_loss: f32,
    /// `alpha''`, `alpha'`.
    pub alpha_pi: f32,
    /// The switch temperature.
    pub alpha_beta: f32,
    /// Mean `-log pi`.
    pub entropy: f32,
    /// Mean entropy of `beta*`.
    pub beta_entropy: f32,
    /// Mean `beta_0*`, the probability of repeating.
    pub repeat: f32,
    /// Mean `Q(s, a_hat)`, minimum of the replicas.
    pub q: f32,
    /// Gradients of the temperature losses with respect to `log alpha''`, `log alpha'`.
    pub alpha_grads: [f32; 2],
}

/// `beta_1* = sigmoid(A / alpha')`, `A = q1 - q0` (clipped at 0 if asked).
pub fn switch_probability(q0: f32, q1: f32, alpha_beta: f32, advantage_clip: bool) -> f32 {
    let mut adv = q1 - q0;
    if advantage_clip {
        adv = adv.max(0.0);
    }
    let x = adv / alpha_beta.max(1e-10);
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        x.exp() / (1.0 + x.exp())
    }
}

/// What a segment's critic targets are computed from (row `k` of the segment).
#[derive(Clone, Copy, Debug)]
pub struct SegmentRow {
    /// Reward of transition `k` (normalised).
    pub reward: f32,
    /// Transition `k` reached a true terminal.
    pub terminated: bool,
    /// The time limit ended the episode after transition `k`.
    pub truncated: bool,
    /// Rollout switch `b_k`.
    pub switched: bool,
    /// Train-time switch sampled at row `k`.
    pub resampled: bool,
    /// `V-bar` at row `k` (beta-weighted target value at `s_k`).
    pub vbar: f32,
    /// `V-bar` at the final observation after transition `k` (used when truncated).
    pub vbar_final: f32,
}

/// The critic targets `G_k` of one segment's roots `k = 0 .. T - 2` (section 6.2):
/// `G_k = r_k + gamma (1 - term_k) A`, where the continuation `A` is `V-bar` at the
/// final observation after a truncation, `V-bar_{k+1}` at the segment's end or where
/// the walk stops (rollout or train-time switch at `k + 1`), and `G_{k+1}` otherwise.
pub fn segment_targets(rows: &[SegmentRow], gamma: f32, target: Target, out: &mut [f32]) {
    let t = rows.len();
    for k in (0..t.saturating_sub(1)).rev() {
        let r = &rows[k];
        let next = &rows[k + 1];
        let cont = if r.terminated {
            0.0
        } else if r.truncated {
            r.vbar_final
        } else if k + 1 == t - 1 {
            next.vbar
        } else {
            let stop = match target {
                Target::CompareThrough => next.switched || next.resampled,
                Target::NStep => false,
            };
            if stop { next.vbar } else { out[k + 1] }
        };
        out[k] = r.reward + gamma * cont;
    }
    if let Some(last) = out.get_mut(t.wrapping_sub(1)) {
        *last = 0.0;
    }
}

/// The actor and the values of both switch options for a set of rows.
#[derive(Clone)]
struct Eval {
    proj_cache: Cache,
    trunk_cache: Cache,
    x_actor: Mat<f32>,
    samples: Vec<SquashedGaussian>,
    noise: Vec<f32>,
    xq_prev: Mat<f32>,
    xq_hat: Mat<f32>,
    /// The rows of `xq_prev` and `xq_hat` whose `V-bar` is asked for, gathered.
    xt_prev: Mat<f32>,
    xt_hat: Mat<f32>,
    replica: [EvalReplica; 2],
    beta1: Vec<f32>,
    q_hat: Vec<f32>,
    vbar: Vec<f32>,
}

/// One critic replica's share of an [`Eval`]: both options online, both at the
/// targets, and (training only) the regression with the actor's probe at `a_hat`.
#[derive(Clone)]
struct EvalReplica {
    prev_cache: Cache,
    target_cache: Cache,
    q_prev: Vec<f32>,
    q_hat: Vec<f32>,
    tq_prev: Vec<f32>,
    tq_hat: Vec<f32>,
    fit: Fit,
}

/// What of a [`Taac`] learner a checkpoint keeps: everything learned, no work space.
pub type TaacState = Learned<TaacActor, [f32; 2], ()>;

/// TAAC's actor in a checkpoint: its two networks ([`Taac::projection`] and
/// [`Taac::actor`], which checkpoints name the trunk).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TaacActor {
    projection: Mlp,
    trunk: Mlp,
}

/// The networks one evaluation of both options reads: the actor's two parts, and the
/// critics and their targets (mutably: their caches).
struct Nets<'n> {
    projection: &'n Mlp,
    actor: &'n Mlp,
    critics: &'n mut TwinCritics,
}

/// The [`Nets`] of a [`Taac`], borrowed field by field, so that its other fields (the
/// evaluation's work space, the rows) stay free to borrow beside them.
macro_rules! nets {
    ($taac:expr) => {
        Nets {
            projection: &$taac.projection,
            actor: &$taac.actor,
            critics: &mut $taac.core.critics,
        }
    };
}

/// The rows one evaluation values: observations, previous actions, and the rows at
/// which `V-bar` is wanted.
struct Rows<'r> {
    obs: MatRef<'r, f32>,
    prev: MatRef<'r, f32>,
    vbar_rows: &'r [usize],
}

/// The actor loss and the statistics measured beside it.
#[derive(Default)]
struct Probe {
    actor_loss: f32,
    entropy: f32,
    beta_entropy: f32,
    repeat: f32,
    q: f32,
}

/// The TAAC learner.
#[derive(Clone)]
pub struct Taac {
    /// Configuration.
    pub config: TaacConfig,
    /// The projection of `a_prev` to `obs_dim` values (one linear layer).
    pub projection: Mlp,
    /// The actor after the projection: `[s, proj(a_prev)] -> (mu, raw log-std)`.
    pub actor: Mlp,
    /// Critic replicas `Q_i(s, a)` and their targets, `alpha''` (policy) and `alpha'`
    /// (switch), the reward normaliser and the actor's optimiser (over both networks).
    pub core: Core<2>,
    batch_eval: Eval,
    final_eval: Eval,
    rewards: Vec<f32>,
    resampled: Vec<bool>,
    targets_g: Vec<f32>,
    vbar_final: Vec<f32>,
    finals: Vec<usize>,
    final_obs: Mat<f32>,
    final_prev: Mat<f32>,
    xq_act: Mat<f32>,
    xq_root: Mat<f32>,
    /// Rows of a batch that are roots of a critic target (all but a segment's last).
    roots: Vec<usize>,
    /// Rows whose `V-bar` a target may read (all but a segment's first).
    later: Vec<usize>,
    /// `0 .. rows`, for evaluations that need `V-bar` everywhere.
    every: Vec<usize>,
    d_trunk: Mat<f32>,
    dx_actor: Mat<f32>,
    d_proj: Mat<f32>,
    seg_rows: Vec<SegmentRow>,
}

impl Taac {
    /// A learner with freshly initialised networks.
    pub fn new(config: TaacConfig, rng: &mut impl rand::Rng) -> Self {
        let (o, a, h) = (
            config.common.obs_dim,
            config.common.act_dim,
            config.common.hidden.clone(),
        );
        let (rows, t_len) = (config.segments * config.length, config.length);
        let projection = Mlp::new(a, &[], o, Init::XavierUniform, Init::XavierUniform, rng);
        let actor = actor_net(2 * o, &h, a, 0, rng);
        let critics = TwinCritics::new(o + a, &h, 1, config.common.lr, rng);
        let critic = &critics.online[0];
        let replica = || EvalReplica {
            prev_cache: critic.cache(rows),
            target_cache: critic.cache(rows),
            q_prev: vec![0.0; rows],
            q_hat: vec![0.0; rows],
            tq_prev: vec![0.0; rows],
            tq_hat: vec![0.0; rows],
            fit: Fit::new(critic, rows),
        };
        let unset = SquashedGaussian::sample(0.0, 0.0, (0.0, 0.0), 0.0);
        let eval = || Eval {
            proj_cache: projection.cache(rows),
            trunk_cache: actor.cache(rows),
            x_actor: Mat::zeros(rows, 2 * o),
            samples: vec![unset; rows * a],
            noise: vec![0.0; rows * a],
            xq_prev: Mat::zeros(rows, o + a),
            xq_hat: Mat::zeros(rows, o + a),
            xt_prev: Mat::zeros(rows, o + a),
            xt_hat: Mat::zeros(rows, o + a),
            replica: [replica(), replica()],
            beta1: vec![0.0; rows],
            q_hat: vec![0.0; rows],
            vbar: vec![0.0; rows],
        };
        Self {
            batch_eval: eval(),
            final_eval: eval(),
            rewards: vec![0.0; rows],
            resampled: vec![false; rows],
            targets_g: vec![0.0; rows],
            vbar_final: vec![0.0; rows],
            finals: Vec::with_capacity(rows),
            final_obs: Mat::zeros(rows, o),
            final_prev: Mat::zeros(rows, a),
            xq_act: Mat::zeros(rows, o + a),
            xq_root: Mat::zeros(rows, o + a),
            roots: (0..rows).filter(|i| i % t_len < t_len - 1).collect(),
            later: (0..rows).filter(|i| i % t_len != 0).collect(),
            every: (0..rows).collect(),
            d_trunk: Mat::zeros(rows, 2 * a),
            dx_actor: Mat::zeros(rows, 2 * o),
            d_proj: Mat::zeros(rows, o),
            seg_rows: Vec::with_capacity(config.length),
            core: Core::new(&config.common, critics, &[1, 1], [&projection, &actor]),
            config,
            projection,
            actor,
        }
    }

    /// Samples `a_hat` at the first `obs.nrows()` rows and values both options: `q0`,
    /// `q1` (min over the online replicas) and `beta_1*` at every row, and `V-bar` from
    /// the targets at `vbar_rows` only (NaN elsewhere): the targets are a quarter of an
    /// update's products, and no critic target reads `V-bar` at a segment's first row.
    fn evaluate(
        nets: Nets<'_>,
        config: &TaacConfig,
        alpha_beta: f32,
        e: &mut Eval,
        at: Rows<'_>,
        rng: &mut impl rand::Rng,
    ) {
        let Nets {
            projection,
            actor: trunk,
            critics,
        } = nets;
        let Rows {
            obs,
            prev,
            vbar_rows,
        } = at;
        let (n, o, a) = (obs.nrows(), config.common.obs_dim, config.common.act_dim);
        draw_normal(&mut e.noise[..n * a], rng);
        let p = projection.forward(prev, &mut e.proj_cache);
        for i in 0..n {
            for d in 0..o {
                e.x_actor[(i, d)] = obs[(i, d)];
                e.x_actor[(i, o + d)] = p[(i, d)];
            }
        }
        let x = e.x_actor.as_ref().subrows(0, n);
        sample_actor(
            trunk,
            &mut e.trunk_cache,
            x,
            config.common.log_std_range,
            &mut e.samples,
            &e.noise,
        );
        concat(&mut e.xq_prev, obs, Actions::Given(prev));
        concat(&mut e.xq_hat, obs, Actions::Sampled(&e.samples));
        gather(&mut e.xt_prev, e.xq_prev.as_ref(), vbar_rows);
        gather(&mut e.xt_hat, e.xq_hat.as_ref(), vbar_rows);
        let m = vbar_rows.len();
        let (xq_prev, xq_hat, xt_prev, xt_hat) = (
            e.xq_prev.as_ref().subrows(0, n),
            e.xq_hat.as_ref().subrows(0, n),
            e.xt_prev.as_ref().subrows(0, m),
            e.xt_hat.as_ref().subrows(0, m),
        );
        critics.both(&mut e.replica, |critic, target, r| {
            let copy = |dst: &mut Vec<f32>, m: MatRef<'_, f32>| {
                dst[..m.nrows()].copy_from_slice(crate::nn::linear::column(m, 0))
            };
            copy(&mut r.q_prev, critic.forward(xq_prev, &mut r.prev_cache));
            copy(&mut r.q_hat, r.fit.probe(critic, xq_hat));
            copy(&mut r.tq_prev, target.forward(xt_prev, &mut r.target_cache));
            copy(&mut r.tq_hat, target.forward(xt_hat, &mut r.target_cache));
        });
        let [r0, r1] = &e.replica;
        for i in 0..n {
            let q0 = r0.q_prev[i].min(r1.q_prev[i]);
            let q1 = r0.q_hat[i].min(r1.q_hat[i]);
            e.beta1[i] = switch_probability(q0, q1, alpha_beta, config.advantage_clip);
            e.q_hat[i] = q1;
            e.vbar[i] = f32::NAN;
        }
        for (j, &i) in vbar_rows.iter().enumerate() {
            let (t0, t1) = (
                r0.tq_prev[j].min(r1.tq_prev[j]),
                r0.tq_hat[j].min(r1.tq_hat[j]),
            );
            e.vbar[i] = (1.0 - e.beta1[i]) * t0 + e.beta1[i] * t1;
        }
    }

    /// The learned state, for a checkpoint.
    pub fn state(&self) -> TaacState {
        let actor = TaacActor {
            projection: self.projection.clone(),
            trunk: self.actor.clone(),
        };
        Learned::new(actor, &self.core, ())
    }

    /// Restores a checkpoint's state.
    ///
    /// # Errors
    /// Networks of other shapes than this learner's (a checkpoint of another run).
    pub fn restore(&mut self, s: TaacState) -> Result<(), Error> {
        let fits = |a: &TaacActor| {
            a.projection.same_shape(&self.projection) && a.trunk.same_shape(&self.actor)
        };
        let (TaacActor { projection, trunk }, ()) = s.restore(fits, &mut self.core)?;
        (self.projection, self.actor) = (projection, trunk);
        Ok(())
    }

    /// One gradient step: [`Taac::gradients`], then the optimisers and the targets.
    pub fn update(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> TaacStats {
        let stats = self.gradients(batch, rng);
        let actor = [&mut self.projection, &mut self.actor];
        self.core
            .step(self.config.common.tau, actor, stats.alpha_grads);
        stats
    }

    /// The losses of `batch` and their gradients in the networks' buffers.
    ///
    /// # Panics
    /// If the batch's shape differs from the configuration.
    pub fn gradients(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> TaacStats {
        let c = &self.config;
        assert_eq!(
            (batch.segments, batch.length),
            (c.segments, c.length),
            "batch shape"
        );
        let [alpha_pi, alpha_beta] = self.core.alpha.alphas();
        RewardNormalizer::apply(
            self.core.normalizer.as_mut(),
            &batch.reward,
            &mut self.rewards,
        );
        self.value_options(batch, alpha_beta, rng);
        self.value_truncations(batch, alpha_beta, rng);
        self.critic_targets(batch);
        let probe = self.actor_probe(alpha_pi);
        let critic_loss = self.regress_critics(batch);
        self.actor_backward(batch, alpha_pi);
        let c = &self.config;
        TaacStats {
            critic_loss,
            actor_loss: probe.actor_loss,
            alpha_pi,
            alpha_beta,
            entropy: probe.entropy,
            beta_entropy: probe.beta_entropy,
            repeat: probe.repeat,
            q: probe.q,
            alpha_grads: [
                probe.entropy - c.common.target_entropy,
                probe.beta_entropy - c.target_beta_entropy,
            ],
        }
    }

    /// Both options at every row of `batch` (`a_hat`, `q0`, `q1`, `beta_1*`, `V-bar` at
    /// the rows a target reads), and each row's resampled switch.
    fn value_options(&mut self, batch: &SegmentBatch, alpha_beta: f32, rng: &mut impl rand::Rng) {
        let at = Rows {
            obs: batch.obs.as_ref(),
            prev: batch.prev_action.as_ref(),
            vbar_rows: &self.later,
        };
        Self::evaluate(
            nets!(self),
            &self.config,
            alpha_beta,
            &mut self.batch_eval,
            at,
            rng,
        );
        for (b, &p) in self.resampled.iter_mut().zip(&self.batch_eval.beta1) {
            *b = rng.random::<f32>() < p;
        }
    }

    /// `V-bar` at the final observations of truncations inside a segment's roots.
    fn value_truncations(
        &mut self,
        batch: &SegmentBatch,
        alpha_beta: f32,
        rng: &mut impl rand::Rng,
    ) {
        let c = &self.config;
        let (t_len, o, a) = (c.length, c.common.obs_dim, c.common.act_dim);
        let rows = c.segments * t_len;
        self.finals.clear();
        self.finals
            .extend((0..rows).filter(|&r| batch.truncated[r] && r % t_len < t_len - 1));
        let m = self.finals.len();
        if m == 0 {
            return;
        }
        for (j, &r) in self.finals.iter().enumerate() {
            for d in 0..o {
                self.final_obs[(j, d)] = batch.next_obs[(r, d)];
            }
            for d in 0..a {
                self.final_prev[(j, d)] = batch.action[(r, d)];
            }
        }
        let at = Rows {
            obs: self.final_obs.as_ref().subrows(0, m),
            prev: self.final_prev.as_ref().subrows(0, m),
            vbar_rows: &self.every[..m],
        };
        Self::evaluate(
            nets!(self),
            &self.config,
            alpha_beta,
            &mut self.final_eval,
            at,
            rng,
        );
        for (j, &r) in self.finals.iter().enumerate() {
            self.vbar_final[r] = self.final_eval.vbar[j];
        }
    }

    /// The critics' targets, segment by segment.
    fn critic_targets(&mut self, batch: &SegmentBatch) {
        let c = &self.config;
        let t_len = c.length;
        let e = &self.batch_eval;
        for seg in 0..c.segments {
            self.seg_rows.clear();
            for k in 0..t_len {
                let r = seg * t_len + k;
                self.seg_rows.push(SegmentRow {
                    reward: self.rewards[r],
                    terminated: batch.terminated[r],
                    truncated: batch.truncated[r],
                    switched: batch.switched[r],
                    resampled: self.resampled[r],
                    vbar: e.vbar[r],
                    vbar_final: self.vbar_final[r],
                });
            }
            let out = &mut self.targets_g[seg * t_len..(seg + 1) * t_len];
            segment_targets(&self.seg_rows, c.common.gamma, c.target, out);
        }
    }

    /// The actor loss `-beta_1 Q(s, a_hat) + alpha'' log pi` and the statistics beside
    /// it; its gradient seeded on the min replica's probe.
    fn actor_probe(&mut self, alpha_pi: f32) -> Probe {
        let c = &self.config;
        let (rows, a) = (c.segments * c.length, c.common.act_dim);
        let e = &mut self.batch_eval;
        let scale = 1.0 / rows as f32;
        let mut out = Probe::default();
        let [r0, r1] = &mut e.replica;
        for i in 0..rows {
            let log_pi = row_log_prob(&e.samples, i, a);
            let beta1 = e.beta1[i];
            out.actor_loss += (-beta1 * e.q_hat[i] + alpha_pi * log_pi) * scale;
            out.q += e.q_hat[i] * scale;
            out.entropy -= log_pi * scale;
            out.beta_entropy += entropy::binary(f64::from(beta1)) as f32 * scale;
            out.repeat += (1.0 - beta1) * scale;
            [r0.fit.dq_probe[(i, 0)], r1.fit.dq_probe[(i, 0)]] =
                to_min([r0.q_hat[i], r1.q_hat[i]], -beta1 * scale);
        }
        out
    }

    /// The critics' regression on the segments' roots (the other rows' errors are zero)
    /// and the actor's probe through their action input; the critic loss.
    fn regress_critics(&mut self, batch: &SegmentBatch) -> f32 {
        let rows = self.config.segments * self.config.length;
        let scale = 1.0 / rows as f32;
        let e = &mut self.batch_eval;
        concat(
            &mut self.xq_act,
            batch.obs.as_ref(),
            Actions::Given(batch.action.as_ref()),
        );
        gather(&mut self.xq_root, self.xq_act.as_ref(), &self.roots);
        let (roots, g) = (&self.roots, &self.targets_g);
        let xq_root = self.xq_root.as_ref().subrows(0, roots.len());
        let xq_hat = e.xq_hat.as_ref();
        self.core.critics.both(&mut e.replica, |critic, _, r| {
            let targets = roots.iter().map(|&i| (0, g[i]));
            r.fit.regress(critic, xq_root, targets, scale, xq_hat);
        });
        e.replica[0].fit.loss + e.replica[1].fit.loss
    }

    /// The actor's gradients: the squashed Gaussian, the actor, then the projection of
    /// `a_prev`.
    fn actor_backward(&mut self, batch: &SegmentBatch, alpha_pi: f32) {
        let c = &self.config;
        let (rows, o) = (c.segments * c.length, c.common.obs_dim);
        let scale = 1.0 / rows as f32;
        let e = &mut self.batch_eval;
        gaussian_head_grads(
            [&e.replica[0].fit, &e.replica[1].fit],
            o,
            &e.samples,
            alpha_pi * scale,
            &mut self.d_trunk,
        );
        let (x_actor, d_trunk) = (e.x_actor.as_ref(), self.d_trunk.as_ref());
        let dx = Some(self.dx_actor.as_mut());
        self.actor.backward(
            x_actor,
            &mut e.trunk_cache,
            d_trunk,
            dx,
            Grads::Params(Accum::Replace),
        );
        for i in 0..rows {
            for d in 0..o {
                // the observation half is detached; the projection half trains the projection
                self.d_proj[(i, d)] = self.dx_actor[(i, o + d)];
            }
        }
        let d_proj = self.d_proj.as_ref();
        self.projection.backward(
            batch.prev_action.as_ref(),
            &mut e.proj_cache,
            d_proj,
            None,
            Grads::Params(Accum::Replace),
        );
    }

    /// Floating-point operations of one update's matrix products, for the bench.
    pub fn update_flops(&self) -> f64 {
        let rows = self.config.segments * self.config.length;
        let fwd = |m: &Mlp| m.forward_macs(rows) as f64;
        let bwd_params = |m: &Mlp| m.backward_macs(rows) as f64;
        let critic = &self.core.critics.online[0];
        // the targets read only `later` rows, the regression only `roots`
        let part = |n: usize| n as f64 / rows as f64;
        let (targets, regression) = (part(self.later.len()), part(self.roots.len()));
        let macs = fwd(&self.projection) + fwd(&self.actor)
            + fwd(critic) * 2.0 * (2.0 + 2.0 * targets + regression) // q(s, a_prev), q(s, a_hat)
            + bwd_params(critic) * 2.0 * regression
            + fwd(critic) * 2.0 // probe input gradient
            + bwd_params(&self.actor)
            + fwd(&self.actor) // its input gradient, for the projection
            + fwd(&self.projection);
        2.0 * macs
    }
}

impl Learn for Taac {
    crate::learner::learn_from_fields!(Taac, projection);

    /// TAAC's two-stage decision.
    fn choose(&self, actor: &mut Workspace, at: Situation<'_>, rng: &mut impl rand::Rng) -> Choice {
        let Situation { obs, prev, mode } = at;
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
            actor.prev_row[(0, j)] = *v;
        }
        let cache = actor.proj_cache.as_mut().expect("built for TAAC");
        let p = self
            .projection
            .forward(actor.prev_row.as_ref().subcols(0, prev.len()), cache);
        for d in 0..o {
            actor.x_actor[(0, d)] = obs[d];
            actor.x_actor[(0, o + d)] = p[(0, d)];
        }
        let cols = (2 * o, prev.len());
        let a_hat = actor.propose(
            &self.actor,
            cols,
            self.config.common.log_std_range,
            mode,
            rng,
        );
        let q0 = actor.value(&self.core.critics.online, obs, prev);
        let q1 = actor.value(&self.core.critics.online, obs, &a_hat);
        let switched = match mode {
            Mode::Greedy => q1 > q0,
            _ => {
                let beta1 = switch_probability(
                    q0,
                    q1,
                    self.core.alpha.alphas()[1],
                    self.config.advantage_clip,
                );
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

    fn learn(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> UpdateStats {
        let s = self.update(batch, rng);
        UpdateStats {
            critic_loss: s.critic_loss,
            actor_loss: s.actor_loss,
            alpha: s.alpha_pi,
            switch_alpha: s.alpha_beta,
            entropy: s.entropy,
            switch_entropy: s.beta_entropy,
            q: s.q,
            switch: 1.0 - s.repeat,
        }
    }

    /// The actor as the file's, the critics as its critics, under [`Switching::Critic`].
    fn export_model(&self, spec: &firmware_sim::Spec) -> Result<Model<Vec<f32>>, Error> {
        let c = &self.config;
        let a = c.common.act_dim;
        let heads = self
            .actor
            .layers
            .last()
            .ok_or_else(|| Error::Internal("an actor without layers".into()))?;
        let actor = InferActor {
            prev_projection: export::dense(&self.projection.layers[0], 0..c.common.obs_dim),
            trunk: export::trunk(&self.actor),
            mean: export::dense(heads, 0..a),
            log_std: export::dense(heads, a..2 * a),
        };
        Ok(Model {
            switch_alpha: self.core.alpha.alphas()[1],
            advantage_clip: c.advantage_clip,
            switching: Switching::Critic,
            ..export::model(&c.common, spec, actor, &self.core.critics.online)?
        })
    }

    fn exportable(&self) -> Result<(), Error> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(reward: f32, vbar: f32) -> SegmentRow {
        SegmentRow {
            reward,
            terminated: false,
            truncated: false,
            switched: false,
            resampled: false,
            vbar,
            vbar_final: 0.0,
        }
    }

    #[test]
    fn beta_star_by_hand() {
        // sigmoid((2 - 1) / 0.5) = sigmoid(2)
        assert!((switch_probability(1.0, 2.0, 0.5, false) - 0.880_797).abs() < 1e-6);
        assert!((switch_probability(2.0, 1.0, 0.5, false) - 0.119_203).abs() < 1e-6);
        // clipped: a losing proposal is a coin flip
        assert_eq!(switch_probability(2.0, 1.0, 0.5, true), 0.5);
        assert_eq!(switch_probability(0.0, 1e6, 1e-12, false), 1.0);
    }

    /// T = 4 (N = 3), gamma 0.5, rewards 1, 2, 3, 4, V-bar 10, 20, 30, 40.
    #[test]
    fn compare_through_targets_by_hand() {
        let gamma = 0.5;
        let base = [
            row(1.0, 10.0),
            row(2.0, 20.0),
            row(3.0, 30.0),
            row(4.0, 40.0),
        ];
        let mut g = [0.0; 4];
        // everything repeats: full 3-step returns, bootstrapped from V-bar_3
        segment_targets(&base, gamma, Target::CompareThrough, &mut g);
        let g2 = 3.0 + 0.5 * 40.0;
        let g1 = 2.0 + 0.5 * g2;
        let g0 = 1.0 + 0.5 * g1;
        assert_eq!(g, [g0, g1, g2, 0.0]);
        // the rollout switched at step 2: roots 0 and 1 stop there, taking V-bar_2
        let mut rows = base;
        rows[2].switched = true;
        segment_targets(&rows, gamma, Target::CompareThrough, &mut g);
        assert_eq!(
            g,
            [1.0 + 0.5 * (2.0 + 0.5 * 30.0), 2.0 + 0.5 * 30.0, g2, 0.0]
        );
        // a train-time switch at step 1 stops root 0 at V-bar_1; N-step ignores both
        rows[1].resampled = true;
        segment_targets(&rows, gamma, Target::CompareThrough, &mut g);
        assert_eq!(g[0], 1.0 + 0.5 * 20.0);
        segment_targets(&rows, gamma, Target::NStep, &mut g);
        assert_eq!(g, [g0, g1, g2, 0.0]);
    }

    #[test]
    fn episode_ends_inside_a_segment() {
        let gamma = 0.5;
        let mut rows = [
            row(1.0, 10.0),
            row(2.0, 20.0),
            row(3.0, 30.0),
            row(4.0, 40.0),
        ];
        // transition 1 terminates: G_1 = r_1, and root 0 walks into it
        rows[1].terminated = true;
        let mut g = [0.0; 4];
        segment_targets(&rows, gamma, Target::CompareThrough, &mut g);
        assert_eq!(g[1], 2.0);
        assert_eq!(g[0], 1.0 + 0.5 * 2.0);
        assert_eq!(
            g[2],
            3.0 + 0.5 * 40.0,
            "the next episode's roots are their own"
        );
        // a truncation instead bootstraps from the final observation's V-bar
        rows[1].terminated = false;
        rows[1].truncated = true;
        rows[1].vbar_final = 100.0;
        segment_targets(&rows, gamma, Target::CompareThrough, &mut g);
        assert_eq!(g[1], 2.0 + 0.5 * 100.0);
        assert_eq!(g[0], 1.0 + 0.5 * g[1]);
    }

    #[test]
    fn one_step_target_with_two_rows() {
        let rows = [row(1.0, 10.0), row(2.0, 20.0)];
        let mut g = [0.0; 2];
        segment_targets(&rows, 0.9, Target::CompareThrough, &mut g);
        assert_eq!(g, [1.0 + 0.9 * 20.0, 0.0]);
    }
}
