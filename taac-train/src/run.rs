//! The training loop: roll out on the plants, store segments, and after the initial
//! collection run `num_updates_per_train_iter` updates on fresh mini-batches for every
//! `unroll_length` steps stored per environment; evaluate by mode every `eval_interval`
//! frames (docs/algorithm.md sections 4 and 9).
//!
//! Every decision is held for `Choice::hold` frames (one but for SAC-Nrep and SAC-Krep)
//! and stored as one row when it ends: so a "step" of the schedule is a stored
//! (macro-)transition, as for an algorithm behind an action-repeat wrapper, while
//! `frames` counts every environment frame.

use crate::act::{Choice, Mode, Situation, Workspace};
use crate::config::{Hyper, Method};
use crate::entropy;
use crate::error::{Error, StepError, finite_obs, finite_reward};
use crate::learner::ez::{self, Explorer};
use crate::learner::hybrid::{Hybrid, HybridConfig, HybridState};
use crate::learner::repeat::Repeat;
use crate::learner::sac::{Sac, SacConfig, SacState};
use crate::learner::taac::{Taac, TaacConfig, TaacState, Target};
use crate::learner::{Common, Learn as _};
use crate::nn::gemm::{self, Backend};
use crate::replay::{Replay, SegmentBatch, Transition};
use firmware_sim::Env;
use rand::SeedableRng;

type Rng = rand_xoshiro::Xoshiro256PlusPlus;

/// The learner of a run.
pub enum Learner {
    /// TAAC and its target variants.
    Taac(Box<Taac>),
    /// SAC, SAC-EZ, SAC-Nrep and SAC-Krep.
    Sac(Box<Sac>),
    /// SAC-Hybrid.
    Hybrid(Box<Hybrid>),
}

/// `body` with `$l` bound to the learner inside `learner` (a [`Learner`] or a
/// reference to one), whichever method it is: the one place that lists the learners.
#[macro_export]
macro_rules! each_learner {
    ($learner:expr, $l:ident => $body:expr) => {
        match $learner {
            $crate::run::Learner::Taac($l) => $body,
            $crate::run::Learner::Sac($l) => $body,
            $crate::run::Learner::Hybrid($l) => $body,
        }
    };
}

impl Learner {
    /// The dimensions, widths and constants of its configuration.
    pub fn common(&self) -> &Common {
        each_learner!(self, l => l.common())
    }

    /// Single-row work space for acting with this learner's networks.
    pub fn workspace(&self) -> Workspace {
        each_learner!(self, l => l.workspace())
    }

    /// One decision in situation `at`.
    pub fn choose(
        &self,
        actor: &mut Workspace,
        at: Situation<'_>,
        rng: &mut impl rand::Rng,
    ) -> Choice {
        // acting runs the f32 forward pass an exported file runs, whatever the
        // backend of the updates
        gemm::exact_f32(|| each_learner!(self, l => l.choose(actor, at, rng)))
    }

    /// One gradient step, and what it measured.
    fn update(&mut self, batch: &SegmentBatch, rng: &mut Rng) -> UpdateStats {
        crate::learner::on_workers(|| each_learner!(self, l => l.learn(batch, rng)))
    }

    /// Its state for a checkpoint.
    fn checkpoint(&self) -> LearnerState {
        each_learner!(self, l => l.checkpoint())
    }

    /// Continues from a checkpoint's state.
    fn restore(&mut self, state: LearnerState) -> Result<(), Error> {
        each_learner!(self, l => l.restore_checkpoint(state))
    }
}

impl Method {
    /// Steps per sampled segment: TAAC's `mini_batch_length`, 2 for TAAC-1td (one
    /// transition and the step its target reads), 1 for the SAC family.
    pub fn segment_length(self, hyper: &Hyper) -> usize {
        match self {
            Method::Taac | Method::TaacNtd => hyper.mini_batch_length,
            Method::Taac1td => 2,
            _ => 1,
        }
    }

    /// A fresh learner of this method for a plant of `o` observations and `a` actions,
    /// its networks drawn from `rng`.
    pub fn build(self, hyper: &Hyper, o: usize, a: usize, rng: &mut Rng) -> Learner {
        let length = self.segment_length(hyper);
        let common = Common {
            obs_dim: o,
            act_dim: a,
            hidden: hyper.hidden.clone(),
            lr: hyper.lr,
            gamma: hyper.gamma,
            tau: hyper.tau,
            log_std_range: (hyper.log_std_min, hyper.log_std_max),
            target_entropy: entropy::continuous(a, hyper.entropy_delta) as f32,
            reward_clip: (hyper.reward_clip > 0.0).then_some(hyper.reward_clip),
        };
        let n = hyper.repeat_n();
        let repeat = match self {
            Method::SacNrep => Repeat::Fixed(n),
            Method::SacKrep => Repeat::Learned(n),
            _ => Repeat::Never,
        };
        let target_repeat_entropy = if repeat.heads() > 1 {
            entropy::discrete(n, hyper.beta_entropy_delta) as f32
        } else {
            0.0
        };
        match self {
            Method::SacHybrid => Learner::Hybrid(Box::new(Hybrid::new(
                HybridConfig {
                    common,
                    batch: hyper.mini_batch_size,
                    target_switch_entropy: entropy::discrete(2, hyper.beta_entropy_delta) as f32,
                },
                rng,
            ))),
            m if m.is_sac() => Learner::Sac(Box::new(Sac::new(
                SacConfig {
                    common,
                    batch: hyper.mini_batch_size,
                    repeat,
                    target_repeat_entropy,
                    hold_rewards: hyper.hold_rewards,
                },
                rng,
            ))),
            _ => Learner::Taac(Box::new(Taac::new(
                TaacConfig {
                    common,
                    segments: hyper.mini_batch_size,
                    length,
                    target_beta_entropy: entropy::discrete(2, hyper.beta_entropy_delta) as f32,
                    advantage_clip: hyper.advantage_clip,
                    target: if self == Method::TaacNtd {
                        Target::NStep
                    } else {
                        Target::CompareThrough
                    },
                },
                rng,
            ))),
        }
    }
}

/// What an update measured, in the terms every learner shares (`NaN` where a learner has
/// no such quantity: SAC has no second stage).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Critic loss (both replicas).
    pub critic_loss: f32,
    /// Actor loss.
    pub actor_loss: f32,
    /// The policy's temperature `alpha''` (SAC's `alpha`).
    pub alpha: f32,
    /// The second stage's temperature `alpha'` (SAC-Krep's count temperature).
    pub switch_alpha: f32,
    /// The policy's entropy estimate, `-log pi`.
    pub entropy: f32,
    /// The second stage's entropy (the switch's; SAC-Krep's count policy's).
    pub switch_entropy: f32,
    /// Mean critic value at the policy's action, minimum of the replicas.
    pub q: f32,
    /// Mean probability of switching (TAAC's `beta_1*`, SAC-Hybrid's gate).
    pub switch: f32,
}

impl UpdateStats {
    /// Every value, in the order of `metrics.csv`'s columns.
    pub fn values(&self) -> [f32; 8] {
        [
            self.critic_loss,
            self.actor_loss,
            self.alpha,
            self.switch_alpha,
            self.entropy,
            self.switch_entropy,
            self.q,
            self.switch,
        ]
    }

    /// Every field, in the order of [`UpdateStats::values`], to fill in.
    pub fn fields(&mut self) -> [&mut f32; 8] {
        [
            &mut self.critic_loss,
            &mut self.actor_loss,
            &mut self.alpha,
            &mut self.switch_alpha,
            &mut self.entropy,
            &mut self.switch_entropy,
            &mut self.q,
            &mut self.switch,
        ]
    }
}

/// A learner's checkpointed state.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub enum LearnerState {
    /// TAAC.
    Taac(Box<TaacState>),
    /// SAC and its repeating variants.
    Sac(Box<SacState>),
    /// SAC-Hybrid.
    Hybrid(Box<HybridState>),
}

/// Everything a run needs to resume (besides its configuration, in `config.json`).
/// `R` is how the replay is held: owned, or borrowed for a checkpoint written without
/// copying it.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TrainerState<R = Replay> {
    frames: u64,
    updates: u64,
    recent_returns: Vec<f64>,
    rollout_repeats: (u64, u64),
    episodes: Vec<u64>,
    /// Rows stored since the last training iteration (absent in older checkpoints).
    #[serde(default)]
    pending: usize,
    #[serde(default)]
    warmup: (u64, u64),
    rng: Rng,
    replay: R,
    learner: LearnerState,
    /// What the run was built from, so that a configuration edited after the
    /// checkpoint is refused rather than silently continued (absent in older ones).
    #[serde(default)]
    settings: Option<Settings>,
}

/// The plant, method, seed and resolved hyperparameters of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    plant: String,
    method: String,
    seed: u64,
    hyper: Hyper,
}

impl Settings {
    /// The first difference from `now` (the configuration a resume is built from), if
    /// any. SAC-EZ's annealing length is left out: it follows the frame budget, which a
    /// resume may extend.
    fn differs(&self, now: &Settings) -> Option<String> {
        let plain = |s: &Settings| {
            let mut v = serde_json::to_value(s).unwrap_or_default();
            if let Some(h) = v
                .get_mut("hyper")
                .and_then(serde_json::Value::as_object_mut)
            {
                h.remove("ez_epsilon_frames");
            }
            v
        };
        let (was, is) = (plain(self), plain(now));
        let fields = |v: &serde_json::Value| -> Vec<(String, serde_json::Value)> {
            let mut out = Vec::new();
            if let Some(o) = v.as_object() {
                for (k, x) in o {
                    match x.as_object() {
                        Some(inner) => {
                            out.extend(inner.iter().map(|(k, y)| (k.clone(), y.clone())))
                        }
                        None => out.push((k.clone(), x.clone())),
                    }
                }
            }
            out
        };
        let now_fields = fields(&is);
        fields(&was).into_iter().find_map(|(k, w)| {
            let n = now_fields
                .iter()
                .find(|(kk, _)| *kk == k)
                .map(|(_, v)| v.clone());
            (n.as_ref() != Some(&w)).then(|| {
                format!(
                    "{k} was {w} when the checkpoint was written and is {} now",
                    n.map_or_else(|| "absent".into(), |v| v.to_string())
                )
            })
        })
    }
}

/// The result of an evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Return of each episode.
    pub returns: Vec<f64>,
    /// Share of steps that repeated the previous action, first steps excluded.
    pub repeat_ratio: f64,
    /// Every tick of every episode: the action executed (network units) and whether it
    /// repeated the previous one (a held frame does), for comparing a run with its
    /// policy file in the loop action for action.
    pub ticks: Vec<Vec<(Vec<f32>, bool)>>,
}

impl Evaluation {
    /// Mean return.
    pub fn mean(&self) -> f64 {
        self.returns.iter().sum::<f64>() / self.returns.len().max(1) as f64
    }
}

/// One parallel environment's rollout state.
struct Stream {
    env: Box<dyn Env>,
    /// SAC-EZ's exploratory option (unused by the other methods).
    explorer: Explorer,
    obs: Vec<f32>,
    prev: Vec<f32>,
    /// The decision being executed, if it holds for more frames.
    hold: Option<Hold>,
    episode_return: f64,
    episodes: u64,
}

/// A decision held open-loop, and the (macro-)transition it adds up to.
struct Hold {
    obs: Vec<f32>,
    prev: Vec<f32>,
    /// What is executed.
    action: Vec<f32>,
    /// What the row keeps: the executed action, or SAC-Hybrid's proposal.
    stored: Vec<f32>,
    switched: bool,
    /// Frames still to execute.
    left: usize,
    frames: u16,
    /// `sum_i gamma^i r_i` over the frames so far.
    reward: f64,
    discount: f64,
}

impl Hold {
    fn new(obs: Vec<f32>, prev: Vec<f32>, choice: Choice) -> Self {
        Self {
            obs,
            prev,
            stored: choice.proposal.unwrap_or_else(|| choice.action.clone()),
            action: choice.action,
            switched: choice.switched,
            left: choice.hold.clamp(1, usize::from(u16::MAX)),
            frames: 0,
            reward: 0.0,
            discount: 1.0,
        }
    }

    /// Counts one executed frame and its reward.
    fn add(&mut self, reward: f64, gamma: f64) {
        self.reward += self.discount * reward;
        self.discount *= gamma;
        self.frames += 1;
        self.left -= 1;
    }
}

/// A training run in memory.
pub struct Trainer {
    /// The method.
    pub method: Method,
    /// The hyperparameters.
    pub hyper: Hyper,
    /// The learner.
    pub learner: Learner,
    streams: Vec<Stream>,
    eval_env: Box<dyn Env>,
    replay: Replay,
    batch: SegmentBatch,
    workspace: Workspace,
    rng: Rng,
    seed: u64,
    plant: String,
    /// Environment frames so far (all environments).
    pub frames: u64,
    /// Returns of the most recent finished training episodes.
    pub recent_returns: Vec<f64>,
    /// Gradient updates so far.
    pub updates: u64,
    /// Share of rollout steps that repeated, over the last evaluation interval.
    rollout_repeats: (u64, u64),
    /// Rows stored since the last training iteration.
    pending: usize,
    /// Episodes finished during the initial collection, and how many succeeded.
    warmup: (u64, u64),
    /// Where the updates' matrix products run.
    pub backend: Backend,
    /// Sums of the updates' statistics since they were last taken, and their count.
    stats: (StatSums, u64),
}

/// [`UpdateStats`] summed in f64.
#[derive(Clone, Copy, Debug, Default)]
struct StatSums([f64; 8]);

impl Trainer {
    /// A fresh run of `method` on `plant`.
    ///
    /// # Errors
    /// An unknown plant.
    pub fn new(plant: &str, method: Method, hyper: Hyper, seed: u64) -> Result<Self, Error> {
        let eval_env = firmware_sim::make(plant)?;
        let envs = firmware_sim::make_many(plant, hyper.num_envs)?;
        Self::with_envs(plant, envs, eval_env, method, hyper, seed)
    }

    /// A fresh run of `method` on environments of the caller's own (any [`Env`]: a plant
    /// of a user's crate wrapped in [`firmware_sim::Episode`], say): `envs` (one per
    /// `hyper.num_envs`) to train on and `eval_env` to evaluate on, all of one spec.
    /// `plant` names them in checkpoints and messages.
    ///
    /// # Errors
    /// The wrong number of environments, environments of different specs, or a failed
    /// reset.
    pub fn with_envs(
        plant: &str,
        envs: Vec<Box<dyn Env>>,
        eval_env: Box<dyn Env>,
        method: Method,
        hyper: Hyper,
        seed: u64,
    ) -> Result<Self, Error> {
        if envs.len() != hyper.num_envs {
            return Err(Error::Invalid(format!(
                "{} environments given for num_envs = {}",
                envs.len(),
                hyper.num_envs
            )));
        }
        let same = |s: &firmware_sim::Spec, t: &firmware_sim::Spec| {
            (s.obs_dim, &s.action_low, &s.action_high) == (t.obs_dim, &t.action_low, &t.action_high)
        };
        if envs.iter().any(|e| !same(e.spec(), eval_env.spec())) {
            return Err(Error::Invalid(
                "the environments differ in observation or action dimensions".into(),
            ));
        }
        let backend = Backend::resolve(hyper.precision)?;
        gemm::select(backend);
        let spec = eval_env.spec().clone();
        let (o, a) = (spec.obs_dim, spec.act_dim());
        let mut rng = Rng::seed_from_u64(seed);
        let length = method.segment_length(&hyper);
        let learner = method.build(&hyper, o, a, &mut rng);
        let workspace = learner.workspace();
        let mut streams = Vec::with_capacity(hyper.num_envs);
        for (e, mut env) in envs.into_iter().enumerate() {
            let mut obs = vec![0.0; o];
            env.reset(episode_seed(seed, e, 0), &mut obs)?;
            streams.push(Stream {
                env,
                explorer: Explorer::default(),
                obs,
                prev: vec![0.0; a],
                hold: None,
                episode_return: 0.0,
                episodes: 0,
            });
        }
        let replay = Replay::new(hyper.num_envs, hyper.replay_size, o, a);
        let batch = replay.batch(hyper.mini_batch_size, length);
        Ok(Self {
            method,
            hyper,
            learner,
            streams,
            eval_env,
            replay,
            batch,
            workspace,
            rng,
            seed,
            plant: plant.to_owned(),
            frames: 0,
            recent_returns: Vec::new(),
            updates: 0,
            rollout_repeats: (0, 0),
            pending: 0,
            warmup: (0, 0),
            backend,
            stats: Default::default(),
        })
    }

    fn choose(&mut self, obs: &[f32], prev: &[f32], mode: Mode) -> Choice {
        let at = Situation { obs, prev, mode };
        self.learner.choose(&mut self.workspace, at, &mut self.rng)
    }

    /// SAC-EZ: replaces the policy's `choice` on stream `e` by an exploratory option's
    /// action when one runs or starts (a continued option counts as a repeat).
    ///
    /// Epsilon's schedule starts where the policy starts acting, at the end of the
    /// initial collection: the collection explores already, and a schedule
    /// counted from frame 0 would be at its floor by then whenever the collection is as
    /// long as the annealing (as in simple-control: 1e4 frames each).
    fn explore(&mut self, e: usize, choice: &mut Choice) {
        let spec = self.eval_env.spec();
        let (cap, act_dim) = (spec.max_steps, spec.act_dim());
        let anneal = self.hyper.ez_epsilon_frames as u64;
        // SAC-EZ holds nothing, so each collected frame stored one row
        let since = self
            .frames
            .saturating_sub(self.hyper.initial_collect_steps as u64);
        let step = self.streams[e]
            .explorer
            .step(since, anneal, cap, act_dim, &mut self.rng);
        if let ez::Step::Explore { action, continued } = step {
            choice.action = action;
            choice.switched = !continued;
        }
    }

    /// One frame of every environment; then, once training has started, the training
    /// iterations that the rows stored so far call for.
    ///
    /// # Errors
    /// An environment that failed (only a bridged one can). The run in memory is then
    /// part-way through a step: resume it from its last checkpoint.
    pub fn step(&mut self) -> Result<(), StepError> {
        let collecting = self.collecting();
        let mode = if collecting {
            Mode::Uniform
        } else {
            Mode::Sampled
        };
        let gamma = f64::from(self.hyper.gamma);
        for e in 0..self.streams.len() {
            if self.streams[e].hold.is_none() {
                let (obs, prev) = (self.streams[e].obs.clone(), self.streams[e].prev.clone());
                let mut choice = self.choose(&obs, &prev, mode);
                if self.method == Method::SacEz && !collecting {
                    self.explore(e, &mut choice);
                }
                self.rollout_repeats.0 += u64::from(!choice.switched);
                self.streams[e].hold = Some(Hold::new(obs, prev, choice));
            } else {
                self.rollout_repeats.0 += 1; // a held frame repeats
            }
            self.rollout_repeats.1 += 1;
            let s = &mut self.streams[e];
            let Some(hold) = s.hold.as_mut() else {
                continue; // set above
            };
            let mut next = vec![0.0; s.obs.len()];
            let step = s.env.step(&hold.action, &mut next)?;
            finite_obs(&next, self.frames)?;
            finite_reward(step.reward, self.frames)?;
            hold.add(step.reward, gamma);
            s.episode_return += step.reward;
            self.frames += 1;
            let ended = step.terminated || step.truncated;
            let action = hold.action.clone();
            if (ended || hold.left == 0)
                && let Some(h) = s.hold.take()
            {
                self.replay.push(
                    e,
                    &Transition {
                        obs: &h.obs,
                        prev_action: &h.prev,
                        action: &h.stored,
                        switched: h.switched,
                        reward: h.reward as f32,
                        terminated: step.terminated,
                        truncated: step.truncated,
                        next_obs: &next,
                        frames: h.frames,
                    },
                );
                self.pending += 1;
            }
            if ended {
                if collecting {
                    self.warmup.0 += 1;
                    let success = self.eval_env.spec().success;
                    self.warmup.1 += u64::from(success.judge(step.terminated, s.episode_return));
                }
                s.episodes += 1;
                self.recent_returns.push(s.episode_return);
                if self.recent_returns.len() > 10 {
                    self.recent_returns.remove(0);
                }
                s.episode_return = 0.0;
                s.prev.iter_mut().for_each(|p| *p = 0.0);
                s.explorer.end_episode();
                let seed = episode_seed(self.seed, e, s.episodes);
                s.env.reset(seed, &mut s.obs)?;
                finite_obs(&s.obs, self.frames)?;
            } else {
                s.obs = next;
                s.prev = action;
            }
        }
        if collecting {
            self.pending = 0;
            return Ok(());
        }
        let per_iteration = self.hyper.unroll_length * self.streams.len();
        while self.pending >= per_iteration {
            self.pending -= per_iteration;
            for _ in 0..self.hyper.num_updates_per_train_iter {
                if !self.replay.sample(&mut self.batch, &mut self.rng) {
                    break;
                }
                let stats = self.learner.update(&self.batch, &mut self.rng);
                self.updates += 1;
                let losses = [stats.critic_loss, stats.actor_loss];
                for (sum, value) in self.stats.0.0.iter_mut().zip(stats.values()) {
                    *sum += f64::from(value);
                }
                self.stats.1 += 1;
                for (loss, value) in ["critic", "actor"].into_iter().zip(losses) {
                    if !value.is_finite() {
                        return Err(StepError::NonFiniteLoss {
                            update: self.updates,
                            loss,
                            value,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The run's state for a checkpoint.
    pub fn state(&self) -> TrainerState {
        self.state_with(self.replay.clone())
    }

    /// The state with `replay` in place of the trainer's own.
    fn state_with<R>(&self, replay: R) -> TrainerState<R> {
        TrainerState {
            frames: self.frames,
            updates: self.updates,
            recent_returns: self.recent_returns.clone(),
            rollout_repeats: self.rollout_repeats,
            episodes: self.streams.iter().map(|s| s.episodes).collect(),
            pending: self.pending,
            warmup: self.warmup,
            rng: self.rng.clone(),
            replay,
            learner: self.learner.checkpoint(),
            settings: Some(self.settings()),
        }
    }

    fn settings(&self) -> Settings {
        Settings {
            plant: self.plant.clone(),
            method: self.method.name().into(),
            seed: self.seed,
            hyper: self.hyper.clone(),
        }
    }

    /// What a checkpoint's structure cannot show: it was made by this configuration,
    /// its replay positions and counters agree with each other, and its generator can
    /// draw (an all-zero xoshiro state gives zeros forever, and sampling would hang).
    fn check(&self, s: &TrainerState) -> Result<(), Error> {
        if let Some(why) = s
            .settings
            .as_ref()
            .and_then(|was| was.differs(&self.settings()))
        {
            return Err(Error::BadFile(format!(
                "the run's configuration changed since: {why} (config.json was edited?)"
            )));
        }
        s.replay.check()?;
        let mut probe = s.rng.clone();
        if (0..4).all(|_| rand::RngExt::random::<u64>(&mut probe) == 0) {
            return Err(Error::BadFile("its generator state is all zeros".into()));
        }
        let per_iteration = self.hyper.unroll_length * self.hyper.num_envs;
        let consistent = s.frames > 0
            && s.replay.len() as u64 <= s.frames
            && s.updates
                <= s.frames
                    .saturating_mul(self.hyper.num_updates_per_train_iter as u64)
            && s.pending < per_iteration.max(1)
            && s.rollout_repeats.0 <= s.rollout_repeats.1
            && s.warmup.1 <= s.warmup.0;
        if !consistent {
            return Err(Error::BadFile(format!(
                "its counters disagree (frames {}, {} rows stored, updates {}, pending {}, rollout repeats {:?}, warm-up {:?})",
                s.frames,
                s.replay.len(),
                s.updates,
                s.pending,
                s.rollout_repeats,
                s.warmup
            )));
        }
        Ok(())
    }

    /// Continues from a checkpoint of a run with the same configuration. Every stream
    /// starts a fresh episode (the one in progress at the checkpoint is not kept).
    ///
    /// # Errors
    /// A checkpoint of another method, plant or network shape.
    pub fn restore(&mut self, s: TrainerState) -> Result<(), Error> {
        self.check(&s)?;
        self.learner.restore(s.learner)?;
        if s.episodes.len() != self.streams.len() {
            return Err(Error::BadFile(
                "the checkpoint has another number of environments".into(),
            ));
        }
        let probe = self.replay.batch(1, 1);
        let restored = s.replay.batch(1, 1);
        if (probe.obs.ncols(), probe.action.ncols())
            != (restored.obs.ncols(), restored.action.ncols())
        {
            return Err(Error::BadFile(
                "the checkpoint's replay is of another plant".into(),
            ));
        }
        self.frames = s.frames;
        self.updates = s.updates;
        self.recent_returns = s.recent_returns;
        self.rollout_repeats = s.rollout_repeats;
        self.pending = s.pending;
        self.warmup = s.warmup;
        self.rng = s.rng;
        self.replay = s.replay;
        self.replay.settle();
        for (e, (stream, episodes)) in self.streams.iter_mut().zip(s.episodes).enumerate() {
            stream.episodes = episodes + 1;
            stream.episode_return = 0.0;
            stream.hold = None;
            stream.prev.iter_mut().for_each(|p| *p = 0.0);
            let seed = episode_seed(self.seed, e, stream.episodes);
            stream.env.reset(seed, &mut stream.obs)?;
        }
        Ok(())
    }

    /// Fills every stream's replay to `rows` random transitions and counts them as
    /// frames, as a run of that many frames would have them: for measuring checkpoints of
    /// a long run without training one (`taac-train bench --checkpoints`).
    pub fn fill_replay_with_noise(&mut self, rows: usize, rng: &mut impl rand::Rng) {
        use rand::RngExt as _;
        let spec = self.eval_env.spec().clone();
        let mut noise = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random::<f32>()).collect() };
        for env in 0..self.streams.len() {
            for t in 0..rows {
                let (obs, next) = (noise(spec.obs_dim), noise(spec.obs_dim));
                let (prev, action) = (noise(spec.act_dim()), noise(spec.act_dim()));
                self.replay.push(
                    env,
                    &crate::replay::Transition {
                        obs: &obs,
                        prev_action: &prev,
                        action: &action,
                        switched: t % 2 == 0,
                        reward: obs[0],
                        terminated: false,
                        truncated: t % 1000 == 999,
                        next_obs: &next,
                        frames: 1,
                    },
                );
            }
        }
        self.frames = self.frames.max((rows * self.streams.len()) as u64);
    }

    /// Writes the run's checkpoint to `path` (binary, [`crate::checkpoint`]), atomically
    /// and durably, without copying the replay.
    ///
    /// # Errors
    /// Any I/O error; `path` is then unchanged.
    pub fn save_checkpoint(&self, path: &std::path::Path) -> Result<(), Error> {
        crate::checkpoint::save_binary(path, &self.state_with(&self.replay))
    }

    /// Continues from the checkpoint file at `path`, trusting nothing in it: a binary
    /// checkpoint no larger than one of this run can be (or a JSON one of an older
    /// build), whose structure without the replay's rows is this fresh trainer's
    /// ([`crate::checkpoint::same_shape`]), and whose replay and counters
    /// [`Trainer::restore`] checks.
    ///
    /// # Errors
    /// An unreadable checkpoint, or one that is not of this run.
    pub fn restore_file(&mut self, path: &std::path::Path) -> Result<(), Error> {
        use crate::checkpoint as ck;
        let fresh = self.state_with(self.replay.shape());
        let small = ck::binary_len(&fresh)?;
        let mut state: TrainerState = if ck::is_binary(path)? {
            // floats take their four bytes however trained; varints and the rows vary
            ck::read_binary(path, 2 * small + self.replay.max_bytes() + (1 << 20))?
        } else {
            // JSON: a learned float takes at most ~16 characters
            let max = 16 * (small + self.replay.max_bytes()) + (1 << 20);
            let mut json: serde_json::Value = ck::read_json(path, max)?;
            if let Some(learner) = json.get_mut("learner") {
                crate::learner::state::nest_flat_json(learner);
            }
            serde_json::from_value(json).map_err(|e| ck::not_this_runs(path, e))?
        };
        let shape = state.replay.shape();
        let replay = std::mem::replace(&mut state.replay, shape);
        ck::same_shape(path, &fresh, &state)?;
        state.replay = replay;
        self.restore(state).map_err(|e| match e {
            // a plant that fails its reset is the plant's fault, not the file's
            Error::Env(_) => e,
            e => ck::not_this_runs(path, e),
        })
    }

    /// Rows stored in the replay, all streams together.
    pub fn stored(&self) -> usize {
        self.replay.len()
    }

    /// True while the initial collection runs (no updates yet).
    pub fn collecting(&self) -> bool {
        self.replay.len() < self.hyper.initial_collect_steps
    }

    /// Episodes finished during the initial collection, and how many of them met the
    /// plant's success criterion ([`firmware_sim::Success`]).
    pub fn warmup(&self) -> (u64, u64) {
        self.warmup
    }

    /// The plant's specification.
    pub fn spec(&self) -> &firmware_sim::Spec {
        self.eval_env.spec()
    }

    /// Share of rollout steps since the last call that repeated the previous action.
    pub fn take_rollout_repeat_ratio(&mut self) -> f64 {
        let (r, n) = std::mem::take(&mut self.rollout_repeats);
        r as f64 / n.max(1) as f64
    }

    /// The mean of every update's statistics since the last call, and how many updates
    /// they were (`None` when there were none).
    pub fn take_update_stats(&mut self) -> Option<(UpdateStats, u64)> {
        let (sums, n) = std::mem::take(&mut self.stats);
        (n > 0).then(|| {
            let mut mean = UpdateStats::default();
            for (m, s) in mean.fields().into_iter().zip(sums.0) {
                *m = (s / n as f64) as f32;
            }
            (mean, n)
        })
    }

    /// `episodes` greedy episodes on the evaluation seeds every command uses
    /// ([`firmware_sim::FIRST_EVAL_SEED`] on), disjoint from training's.
    ///
    /// # Errors
    /// A failed (bridged) environment.
    pub fn evaluate(&mut self, episodes: usize) -> Result<Evaluation, StepError> {
        self.evaluate_from(firmware_sim::FIRST_EVAL_SEED, episodes)
    }

    /// `episodes` greedy episodes, episode `i` reset with seed `first_seed + i` (the
    /// convention of `firmware-sim run`, so that the two can be compared).
    ///
    /// # Errors
    /// A failed (bridged) environment.
    pub fn evaluate_from(
        &mut self,
        first_seed: u64,
        episodes: usize,
    ) -> Result<Evaluation, StepError> {
        self.evaluate_with(first_seed, episodes, Mode::Greedy)
    }

    /// As [`Trainer::evaluate_from`], choosing actions by `mode` (greedy, or sampled as
    /// in rollout).
    ///
    /// # Errors
    /// A failed (bridged) environment.
    pub fn evaluate_with(
        &mut self,
        first_seed: u64,
        episodes: usize,
        mode: Mode,
    ) -> Result<Evaluation, StepError> {
        let spec = self.eval_env.spec().clone();
        let mut returns = Vec::with_capacity(episodes);
        let mut ticks = Vec::with_capacity(episodes);
        let (mut repeats, mut steps) = (0u64, 0u64);
        for i in 0..episodes {
            let mut episode = Vec::new();
            let mut obs = vec![0.0; spec.obs_dim];
            let mut prev = vec![0.0; spec.act_dim()];
            let seed = first_seed.wrapping_add(i as u64);
            self.eval_env.reset(seed, &mut obs)?;
            finite_obs(&obs, self.frames)?;
            let (mut total, mut left) = (0.0, 0);
            for t in 0.. {
                let repeated = if left == 0 {
                    let choice = self.choose(&obs, &prev, mode);
                    left = choice.hold.max(1);
                    prev = choice.action;
                    !choice.switched
                } else {
                    true // a held frame
                };
                left -= 1;
                episode.push((prev.clone(), repeated));
                let mut next = vec![0.0; spec.obs_dim];
                let step = self.eval_env.step(&prev, &mut next)?;
                finite_obs(&next, self.frames)?;
                finite_reward(step.reward, self.frames)?;
                if t > 0 {
                    repeats += u64::from(repeated);
                    steps += 1;
                }
                total += step.reward;
                obs = next;
                if step.terminated || step.truncated {
                    break;
                }
            }
            returns.push(total);
            ticks.push(episode);
        }
        Ok(Evaluation {
            returns,
            repeat_ratio: repeats as f64 / steps.max(1) as f64,
            ticks,
        })
    }
}

/// The reset seed of episode `k` of environment `env` in run `seed`: distinct for every
/// episode of every stream (`k < 2^40`, `env < 2^23`: the two parts never overlap and
/// leave the top bit alone), and with [`firmware_sim::TRAINING_SEED_BIT`] set, so never an
/// evaluation seed.
fn episode_seed(seed: u64, env: usize, k: u64) -> u64 {
    (seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((env as u64) << 40) ^ k)
        | firmware_sim::TRAINING_SEED_BIT
}

#[cfg(test)]
mod tests {
    use super::episode_seed;

    #[test]
    fn training_seeds_are_distinct_and_never_evaluation_seeds() {
        let mut seen = std::collections::HashSet::new();
        for run in [0, 1, 2, u64::MAX] {
            for env in 0..4 {
                for k in 0..500 {
                    let s = episode_seed(run, env, k);
                    assert!(s >= firmware_sim::TRAINING_SEED_BIT, "{s}");
                    assert!(seen.insert((run, s)), "run {run}: seed {s} twice");
                }
            }
        }
    }
}
