//! The payload of a policy file: dimensions, normalisation, bounds and the networks.
//!
//! The types are generic over the tensor representation `T`, so that one definition
//! serves both directions: the trainer fills a `Model<F32Slice>` and encodes it, the
//! target decodes a `Model<F32Bytes>` that borrows the file. Field order here *is* the
//! byte order in the file (postcard is not self-describing); any change to these types
//! must bump [`super::FORMAT_VERSION`], which the golden-file test enforces.

use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Most hidden layers a trunk may have (the paper uses at most three).
pub const MAX_HIDDEN_LAYERS: usize = 4;

/// Most hold counts a [`Switching::Count`] critic may value: the decider keeps their
/// values in fixed memory (the paper's SAC-Krep uses N = 3 to 5).
pub const MAX_HOLD_COUNTS: usize = 16;

/// Activation of the hidden layers (the heads and outputs are always linear).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum Activation {
    /// `max(x, 0)`; what TAAC and SAC use.
    Relu = 0,
    /// `tanh(x)`.
    Tanh = 1,
}

/// How the second stage chooses between the previous action and the proposal. Encoded
/// as postcard's variant index (0 to 4), then `Hold`'s or `Count`'s number or `Gate`'s
/// layer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Switching<T> {
    /// TAAC: compare the critic's values of both (closed-form beta).
    Critic,
    /// Always act on the proposal (a SAC policy). The critic's two values are still
    /// computed and reported, as telemetry.
    Always,
    /// Act on the proposal, then hold it open-loop: one decision per this many ticks, at
    /// least 1 (a SAC-Nrep policy; version 3). The held ticks run no network and report
    /// NaN critic values.
    Hold(u8),
    /// Act on the proposal, then hold it for a learned number of ticks `k` in `1..=n`
    /// (a SAC-Krep policy; version 4). The critics have `n` outputs, `Q_k(s, a_hat)`
    /// for holding `k` ticks, and the min over the replicas is taken per count; greedy
    /// takes the best `k` (a tie goes to the shorter hold), sampled draws `k` with
    /// probability proportional to `exp(Q_k / switch_alpha)`. `n` is at most
    /// [`MAX_HOLD_COUNTS`]; the held ticks run no network, as with `Hold`.
    Count(u8),
    /// A learned switch (a SAC-Hybrid policy; version 4): this layer is a third head of
    /// the actor, two logits `(l_repeat, l_switch)` from its last hidden layer, and the
    /// proposal is taken when `l_switch > l_repeat` (greedy; a tie repeats) or with
    /// probability `sigmoid(l_switch - l_repeat)` (sampled). The critics take
    /// `[s, a_prev, a_hat]` and give `(Q(b = 0), Q(b = 1))`, reported as telemetry only.
    Gate(Dense<T>),
}

impl<T> Switching<T> {
    /// The first format version with this rule: a file of an older version that holds it
    /// is malformed ([`crate::error::Field::SwitchingVersion`]).
    pub fn since_version(&self) -> u16 {
        match self {
            Switching::Critic | Switching::Always => 2,
            Switching::Hold(_) => 3,
            Switching::Count(_) | Switching::Gate(_) => 4,
        }
    }

    /// Outputs of each critic: `n` for `Count(n)`, two for `Gate`, else one value.
    pub fn critic_outputs(&self) -> usize {
        match self {
            Switching::Count(n) => usize::from(*n),
            Switching::Gate(_) => 2,
            _ => 1,
        }
    }

    /// Inputs of each critic: `[s, a]`, or `[s, a_prev, a_hat]` for `Gate`.
    pub fn critic_inputs(&self, obs_dim: usize, act_dim: usize) -> usize {
        match self {
            Switching::Gate(_) => obs_dim + 2 * act_dim,
            _ => obs_dim + act_dim,
        }
    }
}

/// The rule in a few words, for inspection tools: `critic`, `always`, `hold N`, `count N`
/// or `gate` (without the gate's weights).
impl<T> core::fmt::Display for Switching<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Switching::Critic => f.write_str("critic"),
            Switching::Always => f.write_str("always"),
            Switching::Hold(n) => write!(f, "hold {n}"),
            Switching::Count(n) => write!(f, "count {n}"),
            Switching::Gate(_) => f.write_str("gate"),
        }
    }
}

/// A fully connected layer `y = W x + b`, `W` row-major `[outputs][inputs]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dense<T> {
    /// Weights, `outputs * inputs` values, row `j` holds the weights into output `j`.
    pub weight: T,
    /// Biases, `outputs` values.
    pub bias: T,
}

/// Observation normalisation `(s - mean) / std`, applied before both networks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsNorm<T> {
    /// Per-dimension mean, `obs_dim` values.
    pub mean: T,
    /// Per-dimension standard deviation, `obs_dim` values, each `> 0`.
    pub std: T,
}

/// The actor `pi(a_hat | s, a_prev)`: `a_prev` is projected to `obs_dim` values and
/// concatenated after `s`; the trunk's last hidden layer feeds two linear heads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Actor<T> {
    /// `obs_dim x act_dim` projection of the previous action, no activation.
    pub prev_projection: Dense<T>,
    /// Hidden layers; the first takes `2 * obs_dim` inputs `[s, proj(a_prev)]`.
    pub trunk: Vec<Dense<T>, MAX_HIDDEN_LAYERS>,
    /// Mean of the pre-squash Gaussian, `act_dim` outputs.
    pub mean: Dense<T>,
    /// Log standard deviation, `act_dim` outputs, clipped to the file's range.
    pub log_std: Dense<T>,
}

/// One critic replica `Q(s, a)`, input `[s, a]` with `a` in `[-1, 1]^act_dim`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Critic<T> {
    /// Hidden layers; the first takes `obs_dim + act_dim` inputs.
    pub trunk: Vec<Dense<T>, MAX_HIDDEN_LAYERS>,
    /// Output layer: one value, or one per hold count under [`Switching::Count`].
    pub output: Dense<T>,
}

/// Everything a target needs to take the two-stage decision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Model<T> {
    /// Observation dimension.
    pub obs_dim: u16,
    /// Action dimension.
    pub act_dim: u16,
    /// Hidden layer widths, shared by the actor and the critics.
    pub hidden: Vec<u16, MAX_HIDDEN_LAYERS>,
    /// Hidden-layer activation.
    pub activation: Activation,
    /// Optional observation normalisation.
    pub obs_norm: Option<ObsNorm<T>>,
    /// Actuator lower bounds, `act_dim` values; `-1` in network space maps here.
    pub action_low: T,
    /// Actuator upper bounds, `act_dim` values; `+1` in network space maps here.
    pub action_high: T,
    /// Lower clip of the actor's log-std (used by sampled decisions).
    pub log_std_min: f32,
    /// Upper clip of the actor's log-std.
    pub log_std_max: f32,
    /// The actor.
    pub actor: Actor<T>,
    /// The first critic replica.
    pub critic: Critic<T>,
    /// The second replica; when present every value is the min of the two.
    pub critic2: Option<Critic<T>>,
    /// alpha', the temperature of the sampled switch `sigmoid((q1 - q0) / alpha')`.
    pub switch_alpha: f32,
    /// Clip the advantage `q1 - q0` to `[0, inf)` before the sampled switch
    /// (TAAC's Locomotion setting). The greedy switch is the same either way.
    pub advantage_clip: bool,
    /// The second stage's rule (format version 2).
    pub switching: Switching<T>,
}

impl<T> Model<T> {
    /// The critic replicas in order, one or two.
    pub fn critics(&self) -> impl Iterator<Item = &Critic<T>> {
        core::iter::once(&self.critic).chain(self.critic2.as_ref())
    }

    /// Number of hidden layers.
    pub fn depth(&self) -> usize {
        self.hidden.len()
    }
}

impl<T> Dense<T> {
    /// The same layer with each tensor converted by `f`.
    pub fn map<'s, U>(&'s self, f: &impl Fn(&'s T) -> U) -> Dense<U> {
        Dense {
            weight: f(&self.weight),
            bias: f(&self.bias),
        }
    }
}

fn map_layers<'s, T, U>(
    layers: &'s [Dense<T>],
    f: &impl Fn(&'s Dense<T>) -> Dense<U>,
) -> Vec<Dense<U>, MAX_HIDDEN_LAYERS> {
    let mut out = Vec::new();
    for layer in layers {
        // Cannot overflow: `layers` comes from a list of the same capacity.
        let _ = out.push(f(layer));
    }
    out
}

impl<T> Critic<T> {
    /// The same critic with each layer converted by `f`.
    pub fn map_dense<'s, U>(&'s self, f: &impl Fn(&'s Dense<T>) -> Dense<U>) -> Critic<U> {
        Critic {
            trunk: map_layers(&self.trunk, f),
            output: f(&self.output),
        }
    }
}

impl<T> Model<T> {
    /// The same model with each tensor converted by `f`; for example an owned
    /// `Model<Vec<f32>>` viewed as the `Model<F32Slice>` that [`super::encode`] takes:
    /// `model.map(&|v| F32Slice(v))`.
    pub fn map<'s, U>(&'s self, f: &impl Fn(&'s T) -> U) -> Model<U> {
        self.map_dense(&|d| d.map(f), f)
    }

    /// The same model with each layer converted by `layer` and every other tensor
    /// (normalisation, bounds) by `other`: what a conversion needs that treats weight
    /// matrices apart, such as quantisation.
    pub fn map_dense<'s, U>(
        &'s self,
        layer: &impl Fn(&'s Dense<T>) -> Dense<U>,
        other: &impl Fn(&'s T) -> U,
    ) -> Model<U> {
        Model {
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            hidden: self.hidden.clone(),
            activation: self.activation,
            obs_norm: self.obs_norm.as_ref().map(|n| ObsNorm {
                mean: other(&n.mean),
                std: other(&n.std),
            }),
            action_low: other(&self.action_low),
            action_high: other(&self.action_high),
            log_std_min: self.log_std_min,
            log_std_max: self.log_std_max,
            actor: Actor {
                prev_projection: layer(&self.actor.prev_projection),
                trunk: map_layers(&self.actor.trunk, layer),
                mean: layer(&self.actor.mean),
                log_std: layer(&self.actor.log_std),
            },
            critic: self.critic.map_dense(layer),
            critic2: self.critic2.as_ref().map(|c| c.map_dense(layer)),
            switch_alpha: self.switch_alpha,
            advantage_clip: self.advantage_clip,
            switching: match &self.switching {
                Switching::Critic => Switching::Critic,
                Switching::Always => Switching::Always,
                Switching::Hold(n) => Switching::Hold(*n),
                Switching::Count(n) => Switching::Count(*n),
                Switching::Gate(g) => Switching::Gate(layer(g)),
            },
        }
    }
}
