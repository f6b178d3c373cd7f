//! The learners, one module per method, and what every one of them shares: the
//! [`Learn`] trait the trainer drives them through, the twin critics ([`critics`]), the
//! temperatures ([`temperature`]), the core every learner has and its checkpoint
//! ([`state`]), running the two critic replicas on the two cores,
//! sampling the actor's squashed Gaussian for a batch, and building the critic's
//! `[s, a]` input.

pub mod critics;
pub mod ez;
pub mod hybrid;
pub mod repeat;
pub mod sac;
pub mod state;
pub mod taac;
pub mod temperature;

use crate::act::{Choice, Situation, Workspace};
use crate::error::Error;
use crate::nn::{Cache, Init, Mlp, SquashedGaussian};
use crate::replay::SegmentBatch;
use crate::run::{LearnerState, UpdateStats};
pub use critics::{Fit, TwinCritics, to_min};
use faer::{Mat, MatRef};
use rand_distr::{Distribution, StandardNormal};
use taac_infer::format::Model;

/// The [`Learn`] methods every learner writes alike from its fields (`config.common`,
/// `actor`, `core`, and TAAC's `projection` where named): its configuration's common
/// part, its acting work space, and moving its state in and out of [`LearnerState`]'s
/// `$variant` (its inherent `state` and `restore`).
macro_rules! learn_from_fields {
    ($variant:ident $(, $projection:ident)?) => {
        fn common(&self) -> &$crate::learner::Common {
            &self.config.common
        }

        fn workspace(&self) -> $crate::act::Workspace {
            // TAAC's projection where named, else none
            let projection: &[&$crate::nn::Mlp] = &[$(&self.$projection)?];
            let critic = &self.core.critics.online[0];
            $crate::act::Workspace::from_nets(projection.first().copied(), &self.actor, critic)
        }

        fn checkpoint(&self) -> $crate::run::LearnerState {
            $crate::run::LearnerState::$variant(Box::new(self.state()))
        }

        fn restore_checkpoint(
            &mut self,
            state: $crate::run::LearnerState,
        ) -> Result<(), $crate::error::Error> {
            match state {
                $crate::run::LearnerState::$variant(s) => self.restore(*s),
                _ => Err($crate::error::Error::BadFile(
                    "the checkpoint is of another method".into(),
                )),
            }
        }
    };
}
pub(crate) use learn_from_fields;

/// What each method's learner does for the trainer, implemented in its own module
/// ([`taac`]: TAAC and its two target variants; [`sac`]: SAC, SAC-EZ, SAC-Nrep and
/// SAC-Krep; [`hybrid`]: SAC-Hybrid) and dispatched by [`crate::run::Learner`]: its
/// configuration, how it acts, one gradient step, its checkpoint, and the policy file
/// it exports with its decision rule.
pub trait Learn {
    /// The dimensions, widths and constants of its configuration.
    fn common(&self) -> &Common;

    /// Single-row work space for acting with its networks.
    fn workspace(&self) -> Workspace;

    /// One decision in situation `at`.
    fn choose(&self, actor: &mut Workspace, at: Situation<'_>, rng: &mut impl rand::Rng) -> Choice;

    /// One gradient step on `batch`, and what it measured in the terms every learner
    /// reports.
    fn learn(&mut self, batch: &SegmentBatch, rng: &mut impl rand::Rng) -> UpdateStats;

    /// Its state for a checkpoint.
    fn checkpoint(&self) -> LearnerState;

    /// Continues from a checkpoint's state.
    ///
    /// # Errors
    /// A state of another method, or of other shapes.
    fn restore_checkpoint(&mut self, state: LearnerState) -> Result<(), Error>;

    /// The policy file's contents on a plant with `spec`, its decision rule included.
    ///
    /// # Errors
    /// What the format cannot hold (see [`Learn::exportable`]).
    fn export_model(&self, spec: &firmware_sim::Spec) -> Result<Model<Vec<f32>>, Error>;

    /// Whether the format holds its rule (the depth of its networks is checked apart).
    ///
    /// # Errors
    /// Why not.
    fn exportable(&self) -> Result<(), Error>;
}

/// What every learner's configuration holds: the plant's dimensions, the networks'
/// widths, the optimiser's rate and the soft actor-critic constants (TAAC, the SAC family
/// and SAC-Hybrid differ in what they add to these).
#[derive(Clone, Debug, PartialEq)]
pub struct Common {
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Hidden widths, for actor and critics.
    pub hidden: Vec<usize>,
    /// Adam learning rate, for networks and temperatures alike.
    pub lr: f32,
    /// Discount.
    pub gamma: f32,
    /// Polyak rate of the target critics.
    pub tau: f32,
    /// Log-std clip of the actor.
    pub log_std_range: (f32, f32),
    /// Target entropy of the action policy (Eq. 14).
    pub target_entropy: f32,
    /// Reward normalisation clip, or `None` for raw rewards.
    pub reward_clip: Option<f64>,
}

/// Runs `f` (a whole update) on one of the process's worker threads, so that the
/// [`pair`]s inside it hand work to the other worker through its queue rather than
/// each waking the pool from outside (measured: 0.3 ms of an update's 7.5 on AMX).
pub fn on_workers<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

/// Runs `first` and `second` at once on the process's two worker threads (rayon's
/// pool, started once: a thread spawned per call cost tens of microseconds, and each
/// new thread's first tile instruction a trap into the kernel).
pub fn pair<A, B>(first: impl FnOnce() -> A + Send, second: impl FnOnce() -> B + Send) -> (A, B)
where
    A: Send,
    B: Send,
{
    rayon::join(first, second)
}

/// Fills `noise` with independent standard-normal draws, in order: the `eps` of an
/// update's reparameterised actor samples, drawn from the run's generator so that its
/// seed fixes them.
pub fn draw_normal<'a>(noise: impl IntoIterator<Item = &'a mut f32>, rng: &mut impl rand::Rng) {
    for v in noise {
        *v = StandardNormal.sample(rng);
    }
}

/// Samples the squashed Gaussian whose `(mu, raw log-std)` are the first and second
/// halves of `out`'s columns, with the draws `noise`, into `samples` (row-major).
pub fn sample_rows(
    out: MatRef<'_, f32>,
    range: (f32, f32),
    samples: &mut [SquashedGaussian],
    noise: &[f32],
) {
    let a = out.ncols() / 2;
    for i in 0..out.nrows() {
        for k in 0..a {
            let j = i * a + k;
            samples[j] = SquashedGaussian::sample(out[(i, k)], out[(i, a + k)], range, noise[j]);
        }
    }
}

/// The actor's forward pass on `x`, sampled into `samples`.
pub fn sample_actor(
    actor: &Mlp,
    cache: &mut Cache,
    x: MatRef<'_, f32>,
    range: (f32, f32),
    samples: &mut [SquashedGaussian],
    noise: &[f32],
) {
    let out = actor.forward(x, cache);
    sample_rows(out, range, samples, noise);
}

/// Where the action columns of a critic input come from.
#[derive(Clone, Copy)]
pub enum Actions<'a> {
    /// Sampled actions, row-major.
    Sampled(&'a [SquashedGaussian]),
    /// A matrix of actions, one row per input row.
    Given(MatRef<'a, f32>),
}

/// Writes `[obs, actions]` into the first `obs.nrows()` rows of `x`.
pub fn concat(x: &mut Mat<f32>, obs: MatRef<'_, f32>, actions: Actions<'_>) {
    let o = obs.ncols();
    let a = x.ncols() - o;
    for i in 0..obs.nrows() {
        for d in 0..o {
            x[(i, d)] = obs[(i, d)];
        }
        for k in 0..a {
            x[(i, o + k)] = match actions {
                Actions::Sampled(s) => s[i * a + k].action,
                Actions::Given(m) => m[(i, k)],
            };
        }
    }
}

/// Copies rows `rows` of `from`, in that order, into the first `rows.len()` rows of `to`.
pub fn gather(to: &mut Mat<f32>, from: MatRef<'_, f32>, rows: &[usize]) {
    for j in 0..from.ncols() {
        for (dst, &i) in rows.iter().enumerate() {
            to[(dst, j)] = from[(i, j)];
        }
    }
}

/// Sum over a row's action dimensions of the sampled log-probabilities.
pub fn row_log_prob(samples: &[SquashedGaussian], row: usize, act_dim: usize) -> f32 {
    samples[row * act_dim..(row + 1) * act_dim]
        .iter()
        .map(|s| s.log_prob)
        .sum()
}

/// An actor body: `inputs -> hidden -> (mu, raw log-std)` for `act_dim` actions and
/// `extra` further outputs (SAC-Hybrid's switch logits), the trunk Xavier-uniform and the
/// heads variance-scaling with gain 0.3 (docs/algorithm.md section 2).
pub fn actor_net(
    inputs: usize,
    hidden: &[usize],
    act_dim: usize,
    extra: usize,
    rng: &mut impl rand::Rng,
) -> Mlp {
    Mlp::new(
        inputs,
        hidden,
        2 * act_dim + extra,
        Init::XavierUniform,
        Init::VarianceScaling { gain: 0.3 },
        rng,
    )
}

/// A SAC-family update's three critic inputs: the stored `[s, a]` that is regressed, the
/// target's input at the next state, and the actor's probe `[s, a~]`.
#[derive(Clone)]
pub struct CriticInputs {
    /// Regressed onto the targets.
    pub fit: Mat<f32>,
    /// Where the target critics are evaluated.
    pub next: Mat<f32>,
    /// Where the actor's loss reads the online critics.
    pub probe: Mat<f32>,
}

impl CriticInputs {
    /// Zeroed inputs of `rows x cols`.
    pub fn new(rows: usize, cols: usize) -> Self {
        Self {
            fit: Mat::zeros(rows, cols),
            next: Mat::zeros(rows, cols),
            probe: Mat::zeros(rows, cols),
        }
    }

    /// `fit = [here, stored]`, `next = [there, next_samples]`, `probe = [here, samples]`.
    pub fn fill(
        &mut self,
        (here, there): (MatRef<'_, f32>, MatRef<'_, f32>),
        stored: MatRef<'_, f32>,
        next_samples: &[SquashedGaussian],
        samples: &[SquashedGaussian],
    ) {
        concat(&mut self.fit, here, Actions::Given(stored));
        concat(&mut self.next, there, Actions::Sampled(next_samples));
        concat(&mut self.probe, here, Actions::Sampled(samples));
    }
}

/// Work space of one critic replica in a SAC-family update (SAC, its repeat variants,
/// SAC-Hybrid), so that the two replicas run on separate cores: the target pass, the
/// values at the target and at the probe, and the regression.
#[derive(Clone)]
pub struct Replica {
    target_cache: Cache,
    /// `Qbar_i` at the target input and `Q_i` at the probe input, row-major
    /// `rows x heads`.
    pub target_q: Vec<f32>,
    /// See `target_q`.
    pub probe_q: Vec<f32>,
    /// The regression and the probe's gradient.
    pub fit: Fit,
}

impl Replica {
    /// Work space for `rows` rows of `critic`.
    pub fn new(critic: &Mlp, rows: usize) -> Self {
        let heads = critic.outputs();
        Self {
            target_cache: critic.cache(rows),
            target_q: vec![0.0; rows * heads],
            probe_q: vec![0.0; rows * heads],
            fit: Fit::new(critic, rows),
        }
    }

    /// The pair's work spaces for `rows` rows of `critics`.
    pub fn pair(critics: &TwinCritics, rows: usize) -> [Self; 2] {
        let c = &critics.online[0];
        [Self::new(c, rows), Self::new(c, rows)]
    }
}

/// Phase 1 of a SAC-family update, each replica on its own core: the target critic at
/// `x.next` and the online critic at `x.probe`, both kept row-major in the replica.
pub fn critic_forward(critics: &mut TwinCritics, replicas: &mut [Replica; 2], x: &CriticInputs) {
    critics.both(replicas, |critic, target, r| {
        let t = target.forward(x.next.as_ref(), &mut r.target_cache);
        row_major(t, &mut r.target_q);
        let p = r.fit.probe(critic, x.probe.as_ref());
        row_major(p, &mut r.probe_q);
    });
}

/// Phase 2: each replica's regression of head `head(i)` of row `i` of `x.fit` onto
/// `y[i]` (mean over the rows) and its probe's `dq_probe` back to `x.probe`
/// ([`Fit::regress`]). Returns the summed loss.
pub fn critic_backward(
    critics: &mut TwinCritics,
    replicas: &mut [Replica; 2],
    x: &CriticInputs,
    y: &[f32],
    head: impl Fn(usize) -> usize + Sync,
) -> f32 {
    let inv = 1.0 / y.len() as f32;
    critics.both(replicas, |critic, _, r| {
        let targets = y.iter().enumerate().map(|(i, &y)| (head(i), y));
        r.fit
            .regress(critic, x.fit.as_ref(), targets, inv, x.probe.as_ref());
    });
    replicas[0].fit.loss + replicas[1].fit.loss
}

/// The actor's gradient through its squashed Gaussian head: per row `i` and action `k`,
/// `dL/da~` is the two replicas' probe input gradients `dx_probe` at column `col + k`
/// (where the probe holds `a~`), taken back to the mean (column `k` of `d_actor`) and the log std
/// (column `A + k`), with the entropy term `entropy_scale` (alpha over the batch size).
pub fn gaussian_head_grads(
    [f0, f1]: [&Fit; 2],
    col: usize,
    samples: &[SquashedGaussian],
    entropy_scale: f32,
    d_actor: &mut Mat<f32>,
) {
    let a = samples.len() / d_actor.nrows();
    for i in 0..d_actor.nrows() {
        for k in 0..a {
            let g_action = f0.dx_probe[(i, col + k)] + f1.dx_probe[(i, col + k)];
            let (d_mu, d_ls) = samples[i * a + k].backward(g_action, entropy_scale);
            d_actor[(i, k)] = d_mu;
            d_actor[(i, a + k)] = d_ls;
        }
    }
}

/// Copies a `rows x heads` network output into a row-major slice.
fn row_major(m: MatRef<'_, f32>, out: &mut [f32]) {
    let k = m.ncols();
    for i in 0..m.nrows() {
        for j in 0..k {
            out[i * k + j] = m[(i, j)];
        }
    }
}
