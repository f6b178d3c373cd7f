//! The software-in-the-loop harness: a policy file decided by `taac-infer` exactly as
//! firmware would (the same crate, greedy mode, f32, fixed memory), in lock-step with a
//! plant at the plant's control period, through the sensor, actuator and fault models of
//! [`Conditions`] (ideal by default). A decision that fails (a NaN reading, say) holds the
//! last command, and is counted.

use crate::conditions::{Channel, Conditions};
use crate::env::{Env, EnvError};
use crate::trace::{Trace, TraceRow};
use std::time::Instant;
use taac_infer::{Decider, Mode, Policy};

/// The capacities the harness decides with: any policy the trainer writes fits.
pub type HostDecider<'a> = Decider<'a, 64, 16, 1024>;

/// One decision as the loop uses it.
#[derive(Clone, Debug, PartialEq)]
pub struct Decided {
    /// Acted on the proposal (`b = 1`).
    pub switched: bool,
    /// The critic's value of repeating.
    pub q_repeat: f32,
    /// Its value of switching.
    pub q_switch: f32,
    /// The command in network units, `[-1, 1]`.
    pub action: Vec<f32>,
}

/// What takes a closed loop's decisions: `taac-infer` in this process (software in the
/// loop), or the firmware build on an emulated target ([`crate::pil`]).
pub trait Decide {
    /// Starts an episode.
    ///
    /// # Errors
    /// The decision maker failed (a target that stopped answering).
    fn reset(&mut self) -> Result<(), SilError>;

    /// Decides at `reading`: `Ok(None)` when the policy refuses it (a NaN, say), which the
    /// loop answers by holding the last command.
    ///
    /// # Errors
    /// The decision maker failed.
    fn decide(&mut self, reading: &[f32]) -> Result<Option<Decided>, SilError>;
}

impl Decide for HostDecider<'_> {
    fn reset(&mut self) -> Result<(), SilError> {
        Decider::reset(self);
        Ok(())
    }

    fn decide(&mut self, reading: &[f32]) -> Result<Option<Decided>, SilError> {
        InMode(self, Mode::Greedy).decide(reading)
    }
}

/// `taac-infer` in this process deciding in a given [`Mode`]: greedy, or sampled as in
/// rollout from the decider's seeded generator.
struct InMode<'d, 'a>(&'d mut HostDecider<'a>, Mode);

impl Decide for InMode<'_, '_> {
    fn reset(&mut self) -> Result<(), SilError> {
        self.0.reset();
        Ok(())
    }

    fn decide(&mut self, reading: &[f32]) -> Result<Option<Decided>, SilError> {
        Ok(Decider::decide(self.0, reading, self.1)
            .ok()
            .map(|d| Decided {
                switched: d.switched,
                q_repeat: d.q_repeat,
                q_switch: d.q_switch,
                action: d.net_action().to_vec(),
            }))
    }
}

/// What a closed-loop run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// Return of each episode.
    pub returns: Vec<f64>,
    /// Steps of each episode.
    pub steps: Vec<u32>,
    /// Whether each episode succeeded, by the plant's own criterion.
    pub successes: Vec<bool>,
    /// The plant's criterion, in words.
    pub success_criterion: String,
    /// Share of decisions that repeated the previous action (first step of each episode excluded).
    pub repeat_ratio: f64,
    /// Changes of the applied command per simulated second.
    pub switches_per_second: f64,
    /// Decisions that returned an error and fell back to holding the last action.
    pub fallbacks: u64,
    /// Host nanoseconds per decision (noisy; see `scripts/callgrind.sh` for instructions).
    pub ns_per_decision: f64,
    /// Multiply-adds per decision: the repeatable measure of its work (see
    /// [`Policy::multiply_adds_per_decision`]).
    pub multiply_adds_per_decision: usize,
    /// Bytes of the policy file (its flash footprint).
    pub flash_bytes: usize,
    /// Bytes of decision state (previous action and every scratch buffer) a decider with
    /// exactly this policy's dimensions needs ([`taac_infer::state_bytes`]).
    pub activation_bytes: usize,
}

impl Report {
    /// Mean return.
    pub fn mean_return(&self) -> f64 {
        self.returns.iter().sum::<f64>() / self.returns.len().max(1) as f64
    }

    /// Share of episodes that succeeded.
    pub fn success_rate(&self) -> f64 {
        let wins = self.successes.iter().filter(|&&s| s).count();
        wins as f64 / self.successes.len().max(1) as f64
    }
}

/// Why a policy cannot be run on a plant.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SilError {
    /// The file is not a valid policy.
    #[error("bad policy file: {0}")]
    Format(#[from] taac_infer::FormatError),
    /// The policy's dimensions differ from the plant's.
    #[error(
        "the policy observes {policy_obs} and acts on {policy_act} values; {plant} observes {plant_obs} and takes {plant_act}"
    )]
    Dims {
        /// The plant.
        plant: &'static str,
        /// Policy observation dimension.
        policy_obs: usize,
        /// Policy action dimension.
        policy_act: usize,
        /// Plant observation dimension.
        plant_obs: usize,
        /// Plant action dimension.
        plant_act: usize,
    },
    /// The policy's actuator bounds differ from the plant's.
    #[error("the policy's actuator bounds differ from {plant}'s")]
    Bounds {
        /// The plant.
        plant: &'static str,
    },
    /// A sensor, actuator or fault setting out of its range ([`Conditions::validate`]).
    #[error("{0}")]
    Conditions(String),
    /// The target of a processor-in-the-loop run failed.
    #[error("the target failed: {0}")]
    Target(String),
    /// The environment failed (a bridged one's process died or hung).
    #[error("the plant failed: {0}")]
    Env(#[from] EnvError),
}

/// Checks that `policy` fits the plant of `env`.
///
/// # Errors
/// [`SilError::Dims`] or [`SilError::Bounds`].
pub fn check_fit(policy: &Policy<'_>, env: &dyn Env) -> Result<(), SilError> {
    let spec = env.spec();
    let m = policy.model();
    let (po, pa) = (usize::from(m.obs_dim), usize::from(m.act_dim));
    if po != spec.obs_dim || pa != spec.act_dim() {
        return Err(SilError::Dims {
            plant: spec.name,
            policy_obs: po,
            policy_act: pa,
            plant_obs: spec.obs_dim,
            plant_act: spec.act_dim(),
        });
    }
    let lo: Vec<f32> = m.action_low.iter().collect();
    let hi: Vec<f32> = m.action_high.iter().collect();
    if lo != spec.action_low || hi != spec.action_high {
        return Err(SilError::Bounds { plant: spec.name });
    }
    Ok(())
}

/// Runs `episodes` greedy episodes of the policy in `bytes` on `env` under ideal
/// conditions, episode `i` reset with seed `seed + i`.
///
/// # Errors
/// A bad file, a policy that does not fit the plant, or a (bridged) plant that failed.
pub fn run(
    bytes: &[u8],
    env: &mut dyn Env,
    episodes: usize,
    seed: u64,
) -> Result<Report, SilError> {
    run_under(bytes, env, episodes, seed, &Conditions::default())
}

/// As [`run`], with the sensor, actuator and fault models of `conditions`.
///
/// # Errors
/// A bad file, a policy that does not fit the plant, or a (bridged) plant that failed.
pub fn run_under(
    bytes: &[u8],
    env: &mut dyn Env,
    episodes: usize,
    seed: u64,
    conditions: &Conditions,
) -> Result<Report, SilError> {
    run_in_mode(bytes, env, episodes, seed, conditions, Mode::Greedy, None)
}

/// As [`run_under`], also recording every tick of every episode.
///
/// # Errors
/// A bad file, a policy that does not fit the plant, or a (bridged) plant that failed.
pub fn run_traced(
    bytes: &[u8],
    env: &mut dyn Env,
    episodes: usize,
    seed: u64,
    conditions: &Conditions,
) -> Result<(Report, Vec<Trace>), SilError> {
    let mut traces = Vec::with_capacity(episodes);
    let traced = Some(&mut traces);
    let report = run_in_mode(bytes, env, episodes, seed, conditions, Mode::Greedy, traced)?;
    Ok((report, traces))
}

/// As [`run_traced`] (with `traces`) or [`run_under`] (without), the policy deciding in
/// `mode`: [`Mode::Sampled`] draws actions and switches as in rollout, from a generator
/// seeded with `seed`.
///
/// # Errors
/// A bad file, a policy that does not fit the plant, or a (bridged) plant that failed.
pub fn run_in_mode(
    bytes: &[u8],
    env: &mut dyn Env,
    episodes: usize,
    seed: u64,
    conditions: &Conditions,
    mode: Mode,
    traces: Option<&mut Vec<Trace>>,
) -> Result<Report, SilError> {
    let policy = Policy::from_bytes(bytes)?;
    let mut decider = HostDecider::new(policy, seed)?;
    let mut deciding = InMode(&mut decider, mode);
    closed_loop_with(
        bytes,
        env,
        episodes,
        seed,
        conditions,
        &mut deciding,
        traces,
    )
}

/// The closed loop of [`run_traced`] with the decisions made by `decider` (which must run
/// the policy `bytes`): the harness of both SIL and PIL runs.
///
/// # Errors
/// A bad file, a policy that does not fit the plant, a plant or a decision maker that
/// failed.
pub fn closed_loop_with(
    bytes: &[u8],
    env: &mut dyn Env,
    episodes: usize,
    seed: u64,
    conditions: &Conditions,
    decider: &mut dyn Decide,
    mut traces: Option<&mut Vec<Trace>>,
) -> Result<Report, SilError> {
    conditions.validate().map_err(SilError::Conditions)?;
    let policy = Policy::from_bytes(bytes)?;
    check_fit(&policy, env)?;
    let (o, a, _) = policy.capacities();
    let activation_bytes = policy.state_bytes();
    let multiply_adds_per_decision = policy.multiply_adds_per_decision();
    let spec = env.spec().clone();
    let mut report = Report {
        returns: Vec::with_capacity(episodes),
        steps: Vec::with_capacity(episodes),
        successes: Vec::with_capacity(episodes),
        success_criterion: spec.success.to_string(),
        repeat_ratio: 0.0,
        switches_per_second: 0.0,
        fallbacks: 0,
        ns_per_decision: 0.0,
        multiply_adds_per_decision,
        flash_bytes: bytes.len(),
        activation_bytes,
    };
    let (mut repeats, mut decisions, mut changes, mut ticks) = (0u64, 0u64, 0u64, 0u64);
    let mut decide_time = 0.0;
    let mut obs = vec![0.0f32; o];
    for i in 0..episodes {
        let episode_seed = seed.wrapping_add(i as u64);
        env.reset(episode_seed, &mut obs)?;
        decider.reset()?;
        let mut channel = Channel::new(conditions, i as u64, o, a);
        let mut command = vec![0.0f32; a];
        let mut trace = traces.as_ref().map(|_| Trace {
            faults: conditions.faults.iter().map(|w| (w.start, w.end)).collect(),
            ..Trace::new(&spec, episode_seed)
        });
        let (mut total, mut steps) = (0.0, 0u32);
        let terminated = loop {
            let reading = channel.sense(steps, &obs);
            let start = Instant::now();
            let decision = decider.decide(reading)?;
            decide_time += start.elapsed().as_secs_f64();
            let outcome = match decision {
                Some(d) => {
                    if steps > 0 {
                        repeats += u64::from(!d.switched);
                        decisions += 1;
                    }
                    if d.action.len() != command.len() {
                        return Err(SilError::Target(format!(
                            "a decision of {} action values; the policy acts on {}",
                            d.action.len(),
                            command.len()
                        )));
                    }
                    if d.action != command {
                        changes += 1;
                    }
                    command.copy_from_slice(&d.action);
                    Some((d.switched, d.q_repeat, d.q_switch))
                }
                // the documented fallback: hold the last command
                None => {
                    report.fallbacks += 1;
                    None
                }
            };
            let row = trace.as_ref().map(|_| TraceRow {
                step: steps,
                obs: obs.clone(),
                reading: reading.to_vec(),
                command: command.clone(),
                applied: Vec::new(),
                decision: outcome,
                reward: 0.0,
            });
            let applied = channel.actuate(steps, &command);
            let step = env.step(applied, &mut obs)?;
            if let (Some(trace), Some(mut row)) = (trace.as_mut(), row) {
                row.applied = applied.to_vec();
                row.reward = step.reward;
                trace.rows.push(row);
            }
            total += step.reward;
            steps += 1;
            ticks += 1;
            if step.terminated || step.truncated {
                break step.terminated;
            }
        };
        report.returns.push(total);
        report.steps.push(steps);
        report.successes.push(spec.success.judge(terminated, total));
        if let (Some(traces), Some(trace)) = (traces.as_mut(), trace) {
            traces.push(trace);
        }
    }
    report.repeat_ratio = repeats as f64 / decisions.max(1) as f64;
    report.switches_per_second = changes as f64 / (ticks.max(1) as f64 * spec.dt);
    report.ns_per_decision = decide_time * 1e9 / ticks.max(1) as f64;
    Ok(report)
}
