//! The deployed two-stage decision: the actor proposes `a_hat`, the critic compares
//! keeping the previous action with switching to the proposal, and the switch `b` picks.
//! The file's [`Switching`] rule can replace the second stage with a comparison method's
//! (always act, hold for a fixed or a learned count, or the actor's own switch head).

use crate::error::{DecideError, Dim, FormatError};
use crate::format::{F32Bytes, MAX_HOLD_COUNTS, Model, Policy, Switching};
use crate::forward::{Input, Net, critic_pair, linear, mlp, prefix, prefix_mut};
use crate::math;
use crate::rng::Rng;

/// How the actor's proposal and the switch are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Mode {
    /// Evaluation mode: `a_hat = tanh(mu)` and `b = (q1 > q0)` (a tie repeats); the
    /// other rules take their best count or the gate's larger logit.
    #[default]
    Greedy,
    /// Rollout mode: `a_hat = tanh(mu + std * eps)`, `eps ~ N(0, I)`, and
    /// `b ~ Bernoulli(sigmoid((q1 - q0) / alpha'))`, from the core's seeded generator;
    /// the other rules draw their count or their gate the same way (see [`Switching`]).
    Sampled,
}

/// What one tick decided, with the terms it was decided from (for telemetry).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision<const ACT: usize> {
    action: [f32; ACT],
    net_action: [f32; ACT],
    len: usize,
    /// `Q(s, a_prev)`: the value of repeating (min over replicas). NaN on a held tick
    /// and under [`Switching::Count`], which values no repeat.
    pub q_repeat: f32,
    /// `Q(s, a_hat)`: the value of switching to the proposal (min over replicas); under
    /// [`Switching::Count`], the chosen hold count's value. NaN on a held tick.
    pub q_switch: f32,
    /// The switch `b`: true means the proposal was taken, false that `a_prev` was repeated.
    pub switched: bool,
}

impl<const ACT: usize> Decision<ACT> {
    /// The command, in actuator units (scaled from `[-1, 1]` to the file's bounds).
    pub fn action(&self) -> &[f32] {
        self.action.get(..self.len).unwrap_or(&self.action)
    }

    /// The same command in network units, `[-1, 1]`; this becomes the next `a_prev`.
    pub fn net_action(&self) -> &[f32] {
        self.net_action.get(..self.len).unwrap_or(&self.net_action)
    }
}

/// Activation memory, sized by the compile-time capacities.
#[derive(Clone, Debug)]
struct Scratch<const OBS: usize, const ACT: usize, const HID: usize> {
    obs: [f32; OBS],
    projection: [f32; OBS],
    hidden: [[f32; HID]; 2],
    mean: [f32; ACT],
    log_std: [f32; ACT],
    proposal: [f32; ACT],
    /// [`Switching::Count`]: the values of the hold counts, min over replicas, and one
    /// replica's; [`Switching::Gate`]: one replica's two values.
    counts: [[f32; MAX_HOLD_COUNTS]; 2],
    /// [`Switching::Gate`]: the switch logits `(l_repeat, l_switch)`.
    logits: [f32; 2],
    /// [`Switching::Gate`]: the critics' action input `[a_prev, a_hat]`.
    actions: [[f32; ACT]; 2],
}

impl<const OBS: usize, const ACT: usize, const HID: usize> Scratch<OBS, ACT, HID> {
    /// All zeros.
    const ZERO: Self = Self {
        obs: [0.0; OBS],
        projection: [0.0; OBS],
        hidden: [[0.0; HID]; 2],
        mean: [0.0; ACT],
        log_std: [0.0; ACT],
        proposal: [0.0; ACT],
        counts: [[0.0; MAX_HOLD_COUNTS]; 2],
        logits: [0.0; 2],
        actions: [[0.0; ACT]; 2],
    };
}

/// Bytes of decision state (the previous action and every scratch buffer) of a
/// [`Decider`] whose capacities are exactly `obs_dim`, `act_dim` and `hidden` (the widest
/// hidden layer): the activation RAM a firmware sized to its file needs, beside the
/// policy's bytes (read in place) and a few scalars.
pub const fn state_bytes(obs_dim: usize, act_dim: usize, hidden: usize) -> usize {
    // prev, then Scratch field by field: obs, projection, hidden x 2, mean, log_std,
    // proposal, counts 2 x MAX_HOLD_COUNTS, logits 2, actions 2 x ACT
    let floats =
        act_dim + 2 * obs_dim + 2 * hidden + 3 * act_dim + 2 * MAX_HOLD_COUNTS + 2 + 2 * act_dim;
    floats * core::mem::size_of::<f32>()
}

/// A policy with its decision state: the previous action, the PRNG and fixed scratch.
///
/// `OBS`, `ACT` and `HID` are capacities: a file whose observation dimension, action
/// dimension or any hidden width exceeds them is refused with
/// [`FormatError::OverCapacity`]. Nothing is allocated; the size of this struct is all the
/// RAM a decision uses besides a few scalars on the stack.
#[derive(Clone, Debug)]
pub struct Decider<'a, const OBS: usize, const ACT: usize, const HID: usize> {
    policy: Policy<'a>,
    prev: [f32; ACT],
    /// Ticks the last action is still held for ([`Switching::Hold`], [`Switching::Count`]).
    held: u8,
    rng: Rng,
    scratch: Scratch<OBS, ACT, HID>,
}

impl<'a, const OBS: usize, const ACT: usize, const HID: usize> Decider<'a, OBS, ACT, HID> {
    /// Binds a decoded policy to fresh state (`a_prev = 0`) and a seeded generator.
    ///
    /// # Errors
    /// [`FormatError::OverCapacity`] when a dimension of the policy exceeds `OBS`, `ACT`
    /// or `HID`.
    pub fn new(policy: Policy<'a>, seed: u64) -> Result<Self, FormatError> {
        let mut decider = Self::unbound();
        decider.bind_policy(policy, seed)?;
        Ok(decider)
    }

    /// A decider with no policy, to be bound in place by [`Decider::bind`]: a constant,
    /// so a firmware's `static` of it lives in `.bss` and no copy of it is ever built on
    /// the stack (a [`Decider::new`] returned by value is, and moved). It refuses to
    /// decide ([`DecideError::Unbound`]) until bound.
    pub const fn unbound() -> Self {
        Self {
            policy: Policy::EMPTY,
            prev: [0.0; ACT],
            held: 0,
            rng: Rng::UNSEEDED,
            scratch: Scratch::ZERO,
        }
    }

    /// Decodes `bytes` ([`Policy::from_bytes`]) and binds it to this decider in place,
    /// with fresh state (`a_prev = 0`) and a generator seeded `seed`; the policy it held
    /// before, if any, is let go.
    ///
    /// # Errors
    /// Any [`FormatError`] of decoding, or [`FormatError::OverCapacity`]; the decider is
    /// then unchanged.
    pub fn bind(&mut self, bytes: &'a [u8], seed: u64) -> Result<(), FormatError> {
        self.bind_policy(Policy::from_bytes(bytes)?, seed)
    }

    /// Whether a policy is bound (always, except for an [`Decider::unbound`] one).
    pub fn is_bound(&self) -> bool {
        self.policy.file_len() > 0
    }

    /// Binds a decoded policy in place (see [`Decider::bind`]).
    fn bind_policy(&mut self, policy: Policy<'a>, seed: u64) -> Result<(), FormatError> {
        let m = policy.model();
        fits(Dim::Obs, m.obs_dim, OBS)?;
        fits(Dim::Act, m.act_dim, ACT)?;
        for (i, &h) in m.hidden.iter().enumerate() {
            fits(Dim::Hidden(i as u8), h, HID)?;
        }
        self.policy = policy;
        self.prev = [0.0; ACT];
        self.held = 0;
        self.rng = Rng::new(seed);
        Ok(())
    }

    /// Decodes `bytes` ([`Policy::from_bytes`]) and binds it ([`Decider::new`]).
    ///
    /// # Errors
    /// Any [`FormatError`] of either step.
    pub fn from_bytes(bytes: &'a [u8], seed: u64) -> Result<Self, FormatError> {
        Self::new(Policy::from_bytes(bytes)?, seed)
    }

    /// The policy this decider runs.
    pub fn policy(&self) -> &Policy<'a> {
        &self.policy
    }

    /// Starts a new episode: `a_prev` becomes the zero vector and a hold ends. The
    /// generator runs on.
    pub fn reset(&mut self) {
        self.prev = [0.0; ACT];
        self.held = 0;
    }

    /// Restarts the generator's stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = Rng::new(seed);
    }

    /// Overrides the previous action (network units `[-1, 1]`), for when the action that
    /// was really applied differs from the last decision: a fallback, an actuator that
    /// saturated, or a host keeping the decider in step with another implementation.
    /// A hold in progress goes on (holding the new action).
    ///
    /// # Errors
    /// A wrong length, or a value that is not finite or outside `[-1, 1]`; the state is
    /// then unchanged.
    pub fn set_prev_action(&mut self, action: &[f32]) -> Result<(), DecideError> {
        let m = self.policy.model();
        if action.len() != usize::from(m.act_dim) {
            return Err(DecideError::ActionLength {
                expected: m.act_dim,
                found: u32::try_from(action.len()).unwrap_or(u32::MAX),
            });
        }
        if let Some(index) = action
            .iter()
            .position(|a| !(a.is_finite() && (-1.0..=1.0).contains(a)))
        {
            return Err(DecideError::InvalidAction {
                index: index as u16,
            });
        }
        for (p, &a) in self.prev.iter_mut().zip(action) {
            *p = a;
        }
        Ok(())
    }

    /// The previous executed action, in network units `[-1, 1]`.
    pub fn prev_action(&self) -> &[f32] {
        let n = usize::from(self.policy.model().act_dim);
        self.prev.get(..n).unwrap_or(&self.prev)
    }

    /// Takes one decision for observation `obs` and makes its action the new `a_prev`.
    ///
    /// # Errors
    /// A wrong-length or non-finite observation, or networks that overflow on an extreme
    /// one. On any error the state (previous action and generator) is unchanged.
    pub fn decide(&mut self, obs: &[f32], mode: Mode) -> Result<Decision<ACT>, DecideError> {
        if !self.is_bound() {
            return Err(DecideError::Unbound);
        }
        self.check_reading(obs)?;
        let (_, n_act) = self.dims();
        if self.held > 0 {
            // a held tick: the last action again, no network run
            self.held -= 1;
            return Ok(self.decision(prefix(&self.prev, n_act), f32::NAN, f32::NAN, false));
        }
        // Every draw comes from a copy of the generator, kept only if the decision is.
        let mut rng = self.rng.clone();
        self.propose(obs, mode, &mut rng);
        let choice = match self.policy.model().switching {
            Switching::Count(n) => self.count_rule(n, mode, &mut rng)?,
            _ => self.switch_rule(mode, &mut rng)?,
        };
        Ok(self.commit(choice, rng))
    }

    /// The networks' activation and weight encoding, as the forward pass takes them.
    fn net(&self) -> Net {
        Net {
            activation: self.policy.model().activation,
            weights: self.policy.weights(),
        }
    }

    /// Observation and action dimensions of the policy.
    fn dims(&self) -> (usize, usize) {
        let m = self.policy.model();
        (usize::from(m.obs_dim), usize::from(m.act_dim))
    }

    /// A reading of the policy's length with only finite values.
    fn check_reading(&self, obs: &[f32]) -> Result<(), DecideError> {
        let m = self.policy.model();
        if obs.len() != usize::from(m.obs_dim) {
            return Err(DecideError::ObservationLength {
                expected: m.obs_dim,
                found: u32::try_from(obs.len()).unwrap_or(u32::MAX),
            });
        }
        match obs.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(DecideError::NonFiniteObservation {
                index: index as u16,
            }),
            None => Ok(()),
        }
    }

    /// Stage 1, the actor: normalises `obs` into the scratch, runs the trunk on it and
    /// the projected previous action, and leaves `a_hat` (the mean, or a draw, through
    /// tanh) in the scratch's proposal and the switch head's logits (a gated file).
    fn propose(&mut self, obs: &[f32], mode: Mode, rng: &mut Rng) {
        let (net, (n_obs, n_act)) = (self.net(), self.dims());
        let m = self.policy.model();
        let sc = &mut self.scratch;
        let s = prefix_mut(&mut sc.obs, n_obs);
        normalise(m, obs, s);
        let prev = prefix(&self.prev, n_act);
        let proj = prefix_mut(&mut sc.projection, n_obs);
        linear(
            net,
            &m.actor.prev_projection,
            Input::concat(prev, &[]),
            proj,
        );
        let mean = prefix_mut(&mut sc.mean, n_act);
        let log_std = prefix_mut(&mut sc.log_std, n_act);
        let logits = &mut sc.logits;
        let [h0, h1] = &mut sc.hidden;
        let bufs: [&mut [f32]; 2] = [h0, h1];
        let (trunk, x) = (&m.actor.trunk, Input::concat(s, proj));
        match &m.switching {
            Switching::Gate(gate) => mlp(
                net,
                trunk,
                x,
                bufs,
                [
                    (&m.actor.mean, mean),
                    (&m.actor.log_std, log_std),
                    (gate, logits),
                ],
            ),
            _ => mlp(
                net,
                trunk,
                x,
                bufs,
                [(&m.actor.mean, mean), (&m.actor.log_std, log_std)],
            ),
        }
        let proposal = prefix_mut(&mut sc.proposal, n_act);
        for ((p, &mu), &ls) in proposal.iter_mut().zip(mean.iter()).zip(log_std.iter()) {
            let z = match mode {
                Mode::Greedy => mu,
                Mode::Sampled => {
                    // max/min rather than clamp: clamp asserts min <= max (a panic branch), which
                    // validation has already guaranteed.
                    let std = math::exp(ls.max(m.log_std_min).min(m.log_std_max));
                    mu + std * rng.normal()
                }
            };
            *p = math::tanh(z);
        }
    }

    /// Stage 2 under the count rule: the critic's value of each hold of the proposal
    /// (min over replicas); the best (or a draw) says for how many further ticks.
    fn count_rule(&mut self, n: u8, mode: Mode, rng: &mut Rng) -> Result<Choice, DecideError> {
        let (net, (n_obs, n_act)) = (self.net(), self.dims());
        let m = self.policy.model();
        let sc = &mut self.scratch;
        let (s, proposal) = (prefix(&sc.obs, n_obs), prefix(&sc.proposal, n_act));
        // validation bounds n by MAX_HOLD_COUNTS
        let n = usize::from(n).min(MAX_HOLD_COUNTS);
        let x = Input::concat(s, proposal);
        let best = min_heads(net, m, x, n, &mut sc.hidden, &mut sc.counts);
        let Some(best) = best.filter(|_| proposal.iter().all(|p| p.is_finite())) else {
            return Err(DecideError::NumericOverflow);
        };
        let k = match mode {
            Mode::Greedy => greedy_count(best),
            Mode::Sampled => sampled_count(best, m.switch_alpha, rng.uniform()),
        };
        Ok(Choice {
            switched: true,
            q_repeat: f32::NAN,
            q_switch: best.get(k).copied().unwrap_or(f32::NAN),
            // k < n <= MAX_HOLD_COUNTS <= 255: the k further ticks are held
            hold: u8::try_from(k).unwrap_or(u8::MAX),
        })
    }

    /// Stage 2 under the other rules: the values of repeating and of switching (the
    /// critics' min over replicas, or the gate's critic heads), then the rule's choice
    /// between them (always act; the better, or a draw, of the two; the gate's logits).
    fn switch_rule(&mut self, mode: Mode, rng: &mut Rng) -> Result<Choice, DecideError> {
        let (net, (n_obs, n_act)) = (self.net(), self.dims());
        let m = self.policy.model();
        let sc = &mut self.scratch;
        let (s, proposal) = (prefix(&sc.obs, n_obs), prefix(&sc.proposal, n_act));
        let prev = prefix(&self.prev, n_act);
        let (mut q0, mut q1) = (f32::INFINITY, f32::INFINITY);
        let mut finite = proposal.iter().all(|p| p.is_finite());
        if matches!(m.switching, Switching::Gate(_)) {
            // the critics read [s, a_prev, a_hat] and give (Q(b = 0), Q(b = 1))
            let both = sc.actions.as_flattened_mut();
            for (d, &v) in both.iter_mut().zip(prev.iter().chain(proposal.iter())) {
                *d = v;
            }
            let x = Input::concat(s, prefix(both, 2 * n_act));
            match min_heads(net, m, x, 2, &mut sc.hidden, &mut sc.counts) {
                Some(q) => (q0, q1) = (value(q, 0), value(q, 1)),
                None => finite = false,
            }
            finite &= sc.logits.iter().all(|l| l.is_finite());
        } else {
            for critic in m.critics() {
                let [h0, h1] = &mut sc.hidden;
                let (c0, c1) = critic_pair(net, critic, s, prev, proposal, [h0, h1]);
                // Checked per replica: the min would hide one replica's overflow.
                finite &= c0.is_finite() && c1.is_finite();
                q0 = q0.min(c0);
                q1 = q1.min(c1);
            }
        }
        if !finite {
            return Err(DecideError::NumericOverflow);
        }
        let [l_repeat, l_switch] = sc.logits;
        let switched = match (&m.switching, mode) {
            (Switching::Always | Switching::Hold(_) | Switching::Count(_), _) => true,
            (Switching::Gate(_), Mode::Greedy) => l_switch > l_repeat,
            (Switching::Gate(_), Mode::Sampled) => {
                rng.uniform() < math::sigmoid(l_switch - l_repeat)
            }
            (Switching::Critic, Mode::Greedy) => q1 > q0,
            (Switching::Critic, Mode::Sampled) => {
                let mut advantage = q1 - q0;
                if m.advantage_clip {
                    advantage = advantage.max(0.0);
                }
                rng.uniform() < math::sigmoid(advantage / m.switch_alpha)
            }
        };
        Ok(Choice {
            switched,
            q_repeat: q0,
            q_switch: q1,
            // a hold rule holds every action it takes for its further ticks
            hold: match m.switching {
                Switching::Hold(n) => n.saturating_sub(1),
                _ => 0,
            },
        })
    }

    /// Makes `choice` the decider's state: the action it takes (the proposal, or the
    /// previous action again) becomes `a_prev`, its hold starts, and the generator that
    /// drew it is kept.
    fn commit(&mut self, choice: Choice, rng: Rng) -> Decision<ACT> {
        let (_, n_act) = self.dims();
        let chosen = if choice.switched {
            prefix(&self.scratch.proposal, n_act)
        } else {
            prefix(&self.prev, n_act)
        };
        let mut net = [0.0; ACT];
        for (d, &c) in net.iter_mut().zip(chosen) {
            *d = c;
        }
        let decision = self.decision(&net, choice.q_repeat, choice.q_switch, choice.switched);
        self.prev = decision.net_action;
        self.held = choice.hold;
        self.rng = rng;
        decision
    }

    /// The decision to act on `chosen` (network units), scaled to the file's bounds.
    fn decision(&self, chosen: &[f32], q0: f32, q1: f32, switched: bool) -> Decision<ACT> {
        let m = self.policy.model();
        let mut decision = Decision {
            action: [0.0; ACT],
            net_action: [0.0; ACT],
            len: usize::from(m.act_dim).min(ACT),
            q_repeat: q0,
            q_switch: q1,
            switched,
        };
        for (d, &c) in decision.net_action.iter_mut().zip(chosen) {
            *d = c;
        }
        let bounds = m.action_low.iter().zip(m.action_high.iter());
        for ((out, &a), (lo, hi)) in decision.action.iter_mut().zip(chosen).zip(bounds) {
            *out = (lo + (a + 1.0) * 0.5 * (hi - lo)).max(lo).min(hi);
        }
        decision
    }
}

/// What stage 2 chose: act on the proposal or repeat, the two values it was chosen
/// from, and for how many further ticks the action holds.
#[derive(Clone, Copy)]
struct Choice {
    switched: bool,
    q_repeat: f32,
    q_switch: f32,
    hold: u8,
}

/// The critics' `n` outputs at `x`, min over the replicas, in the first of `bufs`
/// (the second holds one replica's); `None` when any replica's output is not finite
/// (checked per replica, as the min would hide one replica's overflow).
fn min_heads<'b, const HID: usize>(
    net: Net,
    m: &Model<F32Bytes<'_>>,
    x: Input<'_>,
    n: usize,
    hidden: &mut [[f32; HID]; 2],
    bufs: &'b mut [[f32; MAX_HOLD_COUNTS]; 2],
) -> Option<&'b [f32]> {
    let [best, one] = bufs;
    let (best, one) = (prefix_mut(best, n), prefix_mut(one, n));
    best.fill(f32::INFINITY);
    for critic in m.critics() {
        let [h0, h1] = &mut *hidden;
        mlp(
            net,
            &critic.trunk,
            x,
            [h0, h1],
            [(&critic.output, &mut *one)],
        );
        if !one.iter().all(|q| q.is_finite()) {
            return None;
        }
        for (b, &q) in best.iter_mut().zip(one.iter()) {
            *b = b.min(q);
        }
    }
    Some(best)
}

/// `values[i]`, or NaN past the end (never panics).
fn value(values: &[f32], i: usize) -> f32 {
    values.get(i).copied().unwrap_or(f32::NAN)
}

/// Index of the best count's value (the first, i.e. the shortest hold, on a tie).
fn greedy_count(values: &[f32]) -> usize {
    let mut best = 0;
    for (k, &v) in values.iter().enumerate() {
        if values.get(best).is_some_and(|&b| v > b) {
            best = k;
        }
    }
    best
}

/// The index `k` drawn with probability proportional to `exp(values[k] / alpha)`, by
/// inverting the cumulative sum at `u` in `[0, 1)`; the largest value is subtracted
/// first, so no term overflows.
fn sampled_count(values: &[f32], alpha: f32, u: f32) -> usize {
    let top = values.iter().fold(f32::NEG_INFINITY, |a, &v| a.max(v));
    let weight = |v: f32| math::exp((v - top) / alpha);
    let total: f32 = values.iter().map(|&v| weight(v)).sum();
    let mut acc = 0.0;
    for (k, &v) in values.iter().enumerate() {
        acc += weight(v);
        if u * total < acc {
            return k;
        }
    }
    values.len().saturating_sub(1)
}

/// `s = (obs - mean) / std`, or a copy when the file has no normalisation.
fn normalise(m: &Model<F32Bytes<'_>>, obs: &[f32], s: &mut [f32]) {
    match &m.obs_norm {
        Some(norm) => {
            let stats = norm.mean.iter().zip(norm.std.iter());
            for ((s, &o), (mu, sd)) in s.iter_mut().zip(obs).zip(stats) {
                *s = (o - mu) / sd;
            }
        }
        None => {
            for (s, &o) in s.iter_mut().zip(obs) {
                *s = o;
            }
        }
    }
}

fn fits(dim: Dim, found: u16, capacity: usize) -> Result<(), FormatError> {
    if usize::from(found) > capacity {
        return Err(FormatError::OverCapacity {
            dim,
            capacity: u32::try_from(capacity).unwrap_or(u32::MAX),
            found: u32::from(found),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_bytes_is_the_size_of_the_state_it_counts() {
        // the previous action and the scratch, for exact capacities
        fn actual<const O: usize, const A: usize, const H: usize>() -> usize {
            core::mem::size_of::<[f32; A]>() + core::mem::size_of::<Scratch<O, A, H>>()
        }
        assert_eq!(state_bytes(2, 1, 2), actual::<2, 1, 2>());
        assert_eq!(state_bytes(11, 3, 256), actual::<11, 3, 256>());
        assert_eq!(state_bytes(64, 16, 1024), actual::<64, 16, 1024>());
    }
}
