//! Export of a trained policy as a `taac-infer` file, and the parity check that must
//! pass before the file is written: on observations from real greedy episodes,
//! `taac-infer`'s decision has the same switch as the trainer's own greedy policy (but
//! on near-ties), and actions within `1e-5` of it beyond what f32 rounding in two
//! summation orders and the weights' encoding can explain ([`crate::bound`]). The
//! file's parameters must also be the trainer's, to the encoding's rounding.
//!
//! TAAC policies keep their second stage ([`Switching::Critic`]). SAC policies become
//! files whose rule is [`Switching::Always`]: the actor's previous-action input is
//! given zero weights (its outputs are exactly SAC's) and the critics ride along for
//! the telemetry of `q_repeat` and `q_switch`.

use crate::act::{Mode, Situation};
use crate::bound;
use crate::error::Error;
use crate::learner::repeat::Repeat;
use crate::learner::sac::Sac;
use crate::learner::{Common, Learn as _};
use crate::nn::{Linear, Mlp};
use crate::run::Learner;
use firmware_sim::Spec;
use rand::SeedableRng;
use taac_infer::format::{
    Activation, Actor as InferActor, Critic, Dense, F32Bytes, F32Slice, Floats, MAX_HIDDEN_LAYERS,
    MAX_HOLD_COUNTS, Model, Switching, WeightEncoding, Wiring, encode_quantized, widened,
    widened_bias,
};
use taac_infer::{Decider, Mode as InferMode};

/// The `taac-infer` layout of a layer: row `j` holds the weights into output `j`, which is
/// column `j` of our `inputs x outputs` matrix. `cols` picks a range of outputs.
pub(crate) fn dense(layer: &Linear, cols: std::ops::Range<usize>) -> Dense<Vec<f32>> {
    let weight = cols
        .clone()
        .flat_map(|j| layer.w.col_as_slice(j).to_vec())
        .collect();
    Dense {
        weight,
        bias: layer.b[cols].to_vec(),
    }
}

pub(crate) fn trunk(net: &Mlp) -> heapless::Vec<Dense<Vec<f32>>, MAX_HIDDEN_LAYERS> {
    let hidden = &net.layers[..net.layers.len() - 1];
    let mut out = heapless::Vec::new();
    for layer in hidden {
        // MAX_HIDDEN_LAYERS is checked by the caller (`to_model`)
        let _ = out.push(dense(layer, 0..layer.outputs()));
    }
    out
}

fn critic(m: &Mlp) -> Result<Critic<Vec<f32>>, Error> {
    let out = m
        .layers
        .last()
        .ok_or_else(|| Error::Internal("a critic without layers".into()))?;
    Ok(Critic {
        trunk: trunk(m),
        output: dense(out, 0..out.outputs()),
    })
}

/// What TAAC and SAC files share: dimensions, widths, bounds, the log-std clip, the
/// critics.
pub(crate) fn model(
    c: &Common,
    spec: &Spec,
    actor: InferActor<Vec<f32>>,
    critics: &[Mlp; 2],
) -> Result<Model<Vec<f32>>, Error> {
    fits_depth(c)?;
    let narrow = |v: usize, what: &str| {
        u16::try_from(v).map_err(|_| Error::Unsupported(format!("{what} {v} over 65535")))
    };
    let mut hidden = heapless::Vec::new();
    for &h in &c.hidden {
        let _ = hidden.push(narrow(h, "hidden width")?);
    }
    Ok(Model {
        obs_dim: narrow(c.obs_dim, "observation dimension")?,
        act_dim: narrow(c.act_dim, "action dimension")?,
        hidden,
        activation: Activation::Relu,
        obs_norm: None,
        action_low: spec.action_low.clone(),
        action_high: spec.action_high.clone(),
        log_std_min: c.log_std_range.0,
        log_std_max: c.log_std_range.1,
        actor,
        critic: critic(&critics[0])?,
        critic2: Some(critic(&critics[1])?),
        switch_alpha: 1.0,
        advantage_clip: false,
        switching: Switching::Always,
    })
}

/// The format's TAAC-shaped actor (`[s, proj(a_prev)] -> (mu, log-std)`, `O + O`
/// inputs) for an actor on `[s]` (SAC), or on `[s, a_prev]` with `carry_prev` (SAC-Hybrid),
/// whose first `2A` outputs are `(mu, raw log-std)`: its first layer's rows padded with
/// zeros to `O + O` inputs, and a projection that gives `a_prev` no weight (its outputs
/// are then exactly the actor's on `[s]`) or, with `carry_prev`, copies it into the
/// first `A` of its `O` outputs, which meet the first layer's `a_prev` columns.
/// With `carry_prev`, `A <= O` ([`fits_projection`]).
pub(crate) fn flat_actor(
    net: &Mlp,
    c: &Common,
    carry_prev: bool,
) -> Result<InferActor<Vec<f32>>, Error> {
    let (o, a) = (c.obs_dim, c.act_dim);
    let inputs = if carry_prev { o + a } else { o };
    let heads = net
        .layers
        .last()
        .ok_or_else(|| Error::Internal("an actor without layers".into()))?;
    let mut trunk = trunk(net);
    if let Some(first) = trunk.first_mut() {
        first.weight = first
            .weight
            .chunks(inputs)
            .flat_map(|row| {
                row.iter()
                    .copied()
                    .chain(std::iter::repeat_n(0.0, 2 * o - inputs))
            })
            .collect();
    }
    let mut weight = vec![0.0; o * a];
    if carry_prev {
        for k in 0..a {
            weight[k * a + k] = 1.0;
        }
    }
    Ok(InferActor {
        prev_projection: Dense {
            weight,
            bias: vec![0.0; o],
        },
        trunk,
        mean: dense(heads, 0..a),
        log_std: dense(heads, a..2 * a),
    })
}

/// More hidden layers than the format holds.
fn fits_depth(c: &Common) -> Result<(), Error> {
    if c.hidden.len() > MAX_HIDDEN_LAYERS {
        return Err(Error::Unsupported(format!(
            "{} hidden layers; the policy format holds {MAX_HIDDEN_LAYERS}",
            c.hidden.len()
        )));
    }
    Ok(())
}

/// A SAC-family learner's rule and the temperature its file carries.
pub(crate) fn sac_rule(s: &Sac) -> Result<(Switching<Vec<f32>>, f32), Error> {
    Ok(match s.config.repeat {
        Repeat::Never => (Switching::Always, 1.0),
        Repeat::Fixed(n) => (
            Switching::Hold(u8::try_from(n).map_err(|_| {
                Error::Unsupported(format!("a hold of {n} ticks; the format holds 255"))
            })?),
            1.0,
        ),
        Repeat::Learned(n) => match u8::try_from(n) {
            Ok(k) if n <= MAX_HOLD_COUNTS => (Switching::Count(k), s.repeat_alpha.alphas()[0]),
            _ => {
                return Err(Error::Unsupported(format!(
                    "a choice among {n} hold counts; the format holds {MAX_HOLD_COUNTS}"
                )));
            }
        },
    })
}

/// A SAC-Hybrid learner whose action is longer than its observation.
pub(crate) fn fits_projection(c: &Common) -> Result<(), Error> {
    if c.obs_dim < c.act_dim {
        return Err(Error::Unsupported(SHORT_OBSERVATION.into()));
    }
    Ok(())
}

const SHORT_OBSERVATION: &str = "this SAC-Hybrid policy's action is longer than its \
     observation, and the policy format carries a_prev into the actor through a projection \
     to the observation's length; evaluate it with `taac-train eval`";

/// Whether `learner` can be written as a policy file, checked before its run ends so that
/// a run the format cannot hold still finishes (without a file) rather than failing.
///
/// # Errors
/// Why not: more hidden layers than the format holds, a SAC-Nrep hold over 255 ticks, a
/// SAC-Krep choice among more than [`MAX_HOLD_COUNTS`] counts, or a SAC-Hybrid action
/// longer than its observation.
pub fn supported(learner: &Learner) -> Result<(), Error> {
    fits_depth(learner.common())?;
    crate::each_learner!(learner, l => l.exportable())
}

/// The file contents for `learner` on a plant with `spec`.
///
/// # Errors
/// More hidden layers than the format holds.
pub fn to_model(learner: &Learner, spec: &Spec) -> Result<Model<Vec<f32>>, Error> {
    crate::each_learner!(learner, l => l.export_model(spec))
}

/// What the parity check saw.
#[derive(Clone, Debug, PartialEq)]
pub struct Parity {
    /// How the file stores its weights.
    pub weights: WeightEncoding,
    /// Observations compared.
    pub decisions: usize,
    /// Largest action difference, in network units, where both took the same branch.
    pub max_action_diff: f32,
    /// Largest excess of an action difference over its bound ([`crate::bound`]: what the
    /// weights' encoding and f32 rounding in two summation orders allow at that
    /// decision): what the tolerance is held against.
    pub max_over_bound: f32,
    /// Largest bound on an action seen.
    pub max_action_bound: f32,
    /// Weights of the file further from the trainer's than their encoding rounds
    /// ([`bound::weights_off`]): a file of other networks.
    pub weights_off: usize,
    /// Decisions whose switch differed although the two values were clearly apart.
    pub switch_mismatches: usize,
    /// Decisions whose switch differed on a near-tie, `|q1 - q0| <= TIE * (1 + |q0|)`
    /// plus twice the values' quantisation bound: the two implementations sum in
    /// different orders (and a quantised file's values move within their bound), so a
    /// tie can break either way.
    pub near_ties: usize,
}

/// Relative width of a near-tie between the values of repeating and switching.
pub const TIE: f32 = 1e-5;

/// The default bound on action differences, in network units `[-1, 1]`.
pub const ACTION_TOLERANCE: f32 = 1e-5;

impl Parity {
    /// The check's verdict: the same switch wherever the values are clearly apart, and
    /// actions within [`ACTION_TOLERANCE`] wherever the switch agrees.
    pub fn passed(&self) -> bool {
        self.passed_within(ACTION_TOLERANCE)
    }

    /// The verdict with actions within `tolerance` (for networks whose activations are
    /// large enough that f32 rounding in two summation orders exceeds the default).
    pub fn passed_within(&self, tolerance: f32) -> bool {
        self.weights_off == 0 && self.switch_mismatches == 0 && self.max_over_bound <= tolerance
    }

    /// The share of decisions whose switch agreed (near-ties that broke the other way
    /// count as disagreements here).
    pub fn switch_agreement(&self) -> f64 {
        let differed = self.switch_mismatches + self.near_ties;
        1.0 - differed as f64 / self.decisions.max(1) as f64
    }

    /// Why the check failed at `tolerance`, in a sentence.
    pub fn failure(&self, tolerance: f32) -> String {
        if self.weights_off > 0 {
            format!(
                "{} of the file's weights differ from the trainer's by more than storing them \
                 as {} rounds: it holds other networks",
                self.weights_off, self.weights
            )
        } else if self.switch_mismatches > 0 {
            format!(
                "taac-infer switched differently from the trainer on {} of {} decisions where \
                 the values were clearly apart",
                self.switch_mismatches, self.decisions
            )
        } else {
            format!(
                "the largest action difference over {} decisions is {:.2e} beyond its \
                 quantisation bound ({} weights), above the tolerance {tolerance:.0e} (the \
                 switches all agree: if that is f32 rounding, export with a larger --tolerance)",
                self.decisions, self.max_over_bound, self.weights
            )
        }
    }
}

/// What a policy file holds besides the networks: how its weights are stored, and the
/// method that trained it (the plant's side comes from its [`Spec`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FileOptions<'a> {
    /// The weights' encoding.
    pub weights: WeightEncoding,
    /// The method's name, as `train --method` spells it.
    pub method: &'a str,
}

impl FileOptions<'static> {
    /// f32 weights, method not named.
    pub const F32: Self = Self {
        weights: WeightEncoding::F32,
        method: "",
    };
}

/// Encodes `learner` and runs greedy episodes on `plant` until at least `decisions`
/// observations have been decided by both the trainer and `taac-infer`.
///
/// # Errors
/// An unknown plant, or a model the format refuses.
pub fn export_checked(
    learner: &Learner,
    plant: &str,
    file: FileOptions<'_>,
    decisions: usize,
    seed: u64,
) -> Result<(Vec<u8>, Parity), Error> {
    let mut env = firmware_sim::make(plant)?;
    export_checked_on(learner, env.as_mut(), file, decisions, seed)
}

/// As [`export_checked`], on an environment of the caller's own.
///
/// # Errors
/// A model the format refuses, or a failed environment.
pub fn export_checked_on(
    learner: &Learner,
    env: &mut dyn firmware_sim::Env,
    file: FileOptions<'_>,
    decisions: usize,
    seed: u64,
) -> Result<(Vec<u8>, Parity), Error> {
    let spec = env.spec().clone();
    let model = to_model(learner, &spec)?;
    let bytes = encode(&model, &spec, file)?;
    let parity = compare(learner, &bytes, env, decisions, seed)?;
    Ok((bytes, parity))
}

/// The file of `model` trained on `spec`'s plant, its weights as `file` says.
fn encode(model: &Model<Vec<f32>>, spec: &Spec, file: FileOptions<'_>) -> Result<Vec<u8>, Error> {
    let lines = |labels: &[&str], n: usize| {
        if labels.len() == n {
            labels.join("\n")
        } else {
            String::new()
        }
    };
    let observations = lines(spec.obs_labels, spec.obs_dim);
    let actions = lines(spec.action_labels, spec.act_dim());
    let ranged = spec.obs_low.len() == spec.obs_dim && spec.obs_high.len() == spec.obs_dim;
    let range = |v: &[f32]| if ranged { v.to_vec() } else { Vec::new() };
    let (low, high) = (range(&spec.obs_low), range(&spec.obs_high));
    let wiring = Wiring {
        weights: file.weights,
        plant: spec.name,
        method: file.method,
        control_period: spec.dt as f32,
        observations: &observations,
        observation_low: F32Slice(&low),
        observation_high: F32Slice(&high),
        actions: &actions,
    };
    encode_quantized(&model.map(&|v: &Vec<f32>| F32Slice(v)), &wiring).map_err(|e| {
        let why = e.to_string();
        if file.weights == WeightEncoding::F16 && why.contains("not finite") {
            Error::Unsupported(format!(
                "{why}: a weight is beyond f16's range (65504); export as f32 or int8"
            ))
        } else {
            Error::Format(e)
        }
    })
}

/// The parity check of a policy file `bytes` against `learner`'s networks on `plant`,
/// as [`export_checked`] runs it on the file it encodes: for checking a file that was
/// written before (or changed since) against the run it came from.
///
/// # Errors
/// An unknown plant, or bytes `taac-infer` refuses.
pub fn check_parity(
    learner: &Learner,
    bytes: &[u8],
    plant: &str,
    decisions: usize,
    seed: u64,
) -> Result<Parity, Error> {
    let mut env = firmware_sim::make(plant)?;
    compare(learner, bytes, env.as_mut(), decisions, seed)
}

/// Decides greedy episodes with both the trainer's networks and the encoded `bytes`.
fn compare(
    learner: &Learner,
    bytes: &[u8],
    env: &mut dyn firmware_sim::Env,
    decisions: usize,
    seed: u64,
) -> Result<Parity, Error> {
    let spec = env.spec().clone();
    let mut decider = Decider::<64, 16, 1024>::from_bytes(bytes, seed)?;
    let weights = decider.policy().weights();
    // the f32 networks and the file's, widened, for the quantisation bound
    let wide = to_model(learner, &spec)?;
    let narrow = decider.policy().model().map_dense(
        &|d: &Dense<F32Bytes<'_>>| Dense {
            weight: widened(
                d.weight.as_bytes(),
                weights,
                weights.biases_in(d.bias.byte_len()),
            ),
            bias: widened_bias(d.bias.as_bytes(), weights),
        },
        &|t: &F32Bytes<'_>| t.iter().collect(),
    );
    let mut actor = learner.workspace();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut parity = Parity {
        weights,
        decisions: 0,
        max_action_diff: 0.0,
        max_over_bound: 0.0,
        max_action_bound: 0.0,
        weights_off: bound::weights_off(&wide, &narrow, weights),
        switch_mismatches: 0,
        near_ties: 0,
    };
    let (o, a) = (spec.obs_dim, spec.act_dim());
    for episode in 0.. {
        let mut obs = vec![0.0; o];
        env.reset(seed.wrapping_add(episode), &mut obs)?;
        decider.reset();
        let mut prev = vec![0.0; a];
        let mut held = 0; // ticks the trainer's last decision still holds for (SAC-Nrep)
        loop {
            let ours = if held > 0 {
                held -= 1;
                crate::act::Choice {
                    action: prev.clone(),
                    switched: false,
                    values: None,
                    hold: 1,
                    proposal: None,
                }
            } else {
                let at = Situation {
                    obs: &obs,
                    prev: &prev,
                    mode: Mode::Greedy,
                };
                let choice = learner.choose(&mut actor, at, &mut rng);
                held = choice.hold.saturating_sub(1);
                choice
            };
            let bound = bound::at(&wide, &narrow, &normalised(&wide, &obs), &as_f64(&prev));
            let theirs = decider.decide(&obs, InferMode::Greedy)?;
            parity.decisions += 1;
            let action_bound = bound.action as f32;
            parity.max_action_bound = parity.max_action_bound.max(action_bound);
            if ours.switched == theirs.switched {
                for (x, y) in ours.action.iter().zip(theirs.net_action()) {
                    let diff = (x - y).abs();
                    parity.max_action_diff = parity.max_action_diff.max(diff);
                    parity.max_over_bound = parity.max_over_bound.max(diff - action_bound);
                }
            } else {
                let (q0, q1) = ours.values.unwrap_or((0.0, f32::INFINITY));
                let tie = TIE * (1.0 + q0.abs()) + 2.0 * bound.value as f32;
                if (q1 - q0).abs() <= tie {
                    parity.near_ties += 1;
                } else {
                    parity.switch_mismatches += 1;
                }
            }
            // each decision from the same previous action: keep the decider on the
            // trainer's trajectory (after a disagreement, and within a quantised file's
            // bound)
            decider.set_prev_action(&ours.action)?;
            let step = env.step(&ours.action, &mut obs)?;
            prev = ours.action;
            if parity.decisions >= decisions
                && (step.terminated || step.truncated || parity.decisions >= 10 * decisions)
            {
                return Ok(parity);
            }
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    unreachable!("the episode loop only ends by returning")
}

/// An observation normalised as `model` does it, in f64.
fn normalised(model: &Model<Vec<f32>>, obs: &[f32]) -> Vec<f64> {
    match &model.obs_norm {
        Some(n) => obs
            .iter()
            .zip(n.mean.iter().zip(&n.std))
            .map(|(&o, (&m, &s))| (f64::from(o) - f64::from(m)) / f64::from(s))
            .collect(),
        None => as_f64(obs),
    }
}

fn as_f64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| f64::from(x)).collect()
}
