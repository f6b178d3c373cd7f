//! What a learner's checkpoint holds. Every learner here learns the same kinds of
//! thing (an actor, the twin critics and their targets, the temperatures, the reward
//! normaliser's statistics and three Adams), so one generic type, [`Learned`], is each
//! one's checkpoint, and moving a learner's parts in and out of it is written once.
//!
//! **Its field order is the binary checkpoint's layout.** postcard writes a struct's
//! fields one after another, without names, lengths or framing, so `Learned<Mlp, [f32; 1],
//! X>` is byte for byte the flat struct of the same fields, and a nested struct (TAAC's
//! two actor networks, SAC's count temperature) the same as its fields written in its
//! place; `()` is no bytes. The layout of `checkpoint::BINARY_VERSION` 1 is therefore
//! kept, and checkpoints of earlier builds resume (`tests/checkpoint_golden.rs` reads
//! files an earlier build wrote). Reordering a field changes it.
//!
//! JSON checkpoints (builds before the binary one) named their fields flat;
//! [`nest_flat_json`] reshapes one to this nesting before it is read.

use crate::error::Error;
use crate::learner::Common;
use crate::learner::critics::{OTHER_SHAPES, TwinCritics};
use crate::learner::temperature::Temperatures;
use crate::nn::{Adam, Mlp};
use crate::normalizer::RewardNormalizer;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// A learner's checkpointed state: its actor `A` (one network, or TAAC's two), its
/// log-temperatures `T` (`[f32; N]`), and what its method adds `X` (`()` if nothing).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Learned<A, T, X> {
    actor: A,
    critics: [Mlp; 2],
    targets: [Mlp; 2],
    log_alpha: T,
    normalizer: Option<RewardNormalizer>,
    actor_opt: Adam,
    critic_opt: Adam,
    alpha_opt: Adam,
    extra: X,
}

/// What every learner has besides its actor, its method's additions and its work
/// space: the twin critics, the temperatures, the reward normaliser and the actor's
/// optimiser. A [`Learned`] is a checkpoint of it with the actor.
#[derive(Clone)]
pub struct Core<const N: usize> {
    /// The twin critics, their targets and optimiser.
    pub critics: TwinCritics,
    /// The entropy temperatures and their optimiser.
    pub alpha: Temperatures<N>,
    /// The reward normaliser.
    pub normalizer: Option<RewardNormalizer>,
    /// The actor's optimiser.
    pub actor_opt: Adam,
}

impl<const N: usize> Core<N> {
    /// A fresh core: `critics` as initialised, every temperature 1 with an Adam over
    /// tensors of `alpha_sizes` (part of the checkpoint: see [`Temperatures`]), a
    /// normaliser if `common` clips rewards, and an Adam over the actor's `nets`.
    pub fn new<'a>(
        common: &Common,
        critics: TwinCritics,
        alpha_sizes: &[usize],
        actor: impl IntoIterator<Item = &'a Mlp>,
    ) -> Self {
        Self {
            critics,
            alpha: Temperatures::new(common.lr, alpha_sizes),
            normalizer: common.reward_clip.map(RewardNormalizer::new),
            actor_opt: Adam::for_mlps(common.lr, actor),
        }
    }

    /// The optimisers' step after an update's gradients: the critics' Adam and their
    /// targets' Polyak average at rate `tau`, the actor's Adam on its networks `actor`
    /// (in the order the optimiser was made with), the temperatures' on `alpha_grads`.
    pub fn step<'a>(
        &mut self,
        tau: f32,
        actor: impl IntoIterator<Item = &'a mut Mlp>,
        alpha_grads: [f32; N],
    ) {
        self.critics.step(tau);
        self.actor_opt.step_mlps(actor);
        self.alpha.step(alpha_grads);
    }
}

impl<A, const N: usize, X> Learned<A, [f32; N], X> {
    /// The state of a learner whose actor is `actor`, whose core is `core` and whose
    /// method adds `extra`.
    pub fn new(actor: A, core: &Core<N>, extra: X) -> Self {
        let (critics, targets, critic_opt) = core.critics.parts();
        Self {
            actor,
            critics,
            targets,
            log_alpha: core.alpha.log,
            normalizer: core.normalizer.clone(),
            actor_opt: core.actor_opt.clone(),
            critic_opt,
            alpha_opt: core.alpha.opt().clone(),
            extra,
        }
    }

    /// Puts this state's core into `core` and hands back its actor and extra for the
    /// learner to place, if the actor `fits` and the critics have the core's shapes;
    /// otherwise changes nothing.
    ///
    /// # Errors
    /// Networks of other shapes than the learner's (a checkpoint of another run).
    pub fn restore(
        self,
        fits: impl FnOnce(&A) -> bool,
        core: &mut Core<N>,
    ) -> Result<(A, X), Error> {
        // every field by name: one added to the state must be restored, or this fails to build
        let Self {
            actor,
            critics,
            targets,
            log_alpha,
            normalizer,
            actor_opt,
            critic_opt,
            alpha_opt,
            extra,
        } = self;
        if !fits(&actor) {
            return Err(Error::BadFile(OTHER_SHAPES.into()));
        }
        core.critics.restore(critics, targets, critic_opt)?;
        core.alpha.restore(log_alpha, alpha_opt);
        (core.normalizer, core.actor_opt) = (normalizer, actor_opt);
        Ok((actor, extra))
    }
}

/// Reshapes the learner's state in a JSON checkpoint (`learner` of a `TrainerState`,
/// `{"Taac": {...}}` and the like), which builds before the binary checkpoint wrote flat,
/// to [`Learned`]'s nesting: TAAC's `projection` and `trunk` into `actor`, SAC's scalar
/// `log_alpha` into a list of one and its count temperature (`log_alpha_repeat`,
/// `repeat_alpha_opt`, absent before SAC-Krep: then 0 and none) into `extra`, and an
/// empty `extra` for the others. A state of any other shape is left for the reader to
/// refuse.
pub fn nest_flat_json(learner: &mut Value) {
    let Some(variants) = learner.as_object_mut() else {
        return;
    };
    for (method, state) in variants.iter_mut() {
        let Some(fields) = state.as_object_mut() else {
            continue;
        };
        let extra = match method.as_str() {
            "Taac" => {
                let (Some(projection), Some(trunk)) =
                    (fields.remove("projection"), fields.remove("trunk"))
                else {
                    continue;
                };
                let actor = serde_json::json!({ "projection": projection, "trunk": trunk });
                fields.insert("actor".into(), actor);
                Value::Null
            }
            "Sac" => {
                if let Some(scalar @ Value::Number(_)) = fields.remove("log_alpha") {
                    fields.insert("log_alpha".into(), Value::Array(vec![scalar]));
                }
                let log = fields.remove("log_alpha_repeat").unwrap_or(0.into());
                let opt = fields.remove("repeat_alpha_opt").unwrap_or(Value::Null);
                serde_json::json!({ "log_alpha": [log], "opt": opt })
            }
            _ => Value::Null,
        };
        fields.entry("extra").or_insert(extra);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::Init;
    use rand::SeedableRng;

    #[derive(Clone, Debug, Serialize, Deserialize)]
    struct Pair {
        projection: Mlp,
        trunk: Mlp,
    }

    /// A small learner's actor and core, different for each seed, its temperatures and
    /// normaliser moved off their initial values.
    fn learner(seed: u64) -> (Pair, Core<2>) {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let init = Init::Uniform { limit: 0.5 };
        let pair = Pair {
            projection: Mlp::new(1, &[], 2, init, init, &mut rng),
            trunk: Mlp::new(4, &[3], 2, init, init, &mut rng),
        };
        let common = Common {
            obs_dim: 2,
            act_dim: 1,
            hidden: vec![4],
            lr: 1e-3,
            gamma: 0.99,
            tau: 0.005,
            log_std_range: (-5.0, 2.0),
            target_entropy: -1.0,
            reward_clip: Some(10.0),
        };
        let critics = TwinCritics::new(3, &common.hidden, 1, common.lr, &mut rng);
        let mut core = Core::new(&common, critics, &[1, 1], [&pair.projection, &pair.trunk]);
        core.alpha.step([0.5, -2.0 * seed as f32]);
        if let Some(n) = core.normalizer.as_mut() {
            n.update(&[seed as f32, 2.0]);
        }
        (pair, core)
    }

    fn bytes(value: &impl Serialize) -> Vec<u8> {
        postcard::to_allocvec(value).unwrap()
    }

    #[test]
    fn restoring_puts_back_the_whole_core_or_nothing() {
        let (pair, core) = learner(1);
        let saved = Learned::new(pair, &core, 7u8);
        let (other_pair, mut other) = learner(2);
        let before = bytes(&Learned::new(other_pair, &other, 7u8));
        // an actor that does not fit: nothing changes
        let err = saved.clone().restore(|_| false, &mut other).unwrap_err();
        assert!(matches!(err, Error::BadFile(_)), "{err:?}");
        let (pair_again, _) = learner(2);
        assert_eq!(bytes(&Learned::new(pair_again, &other, 7u8)), before);
        let (actor, extra) = saved.clone().restore(|_| true, &mut other).unwrap();
        assert_eq!(extra, 7);
        assert_eq!(bytes(&Learned::new(actor, &other, extra)), bytes(&saved));
    }
}
