//! The environment interface shared by the trainer, the SIL harness and the Gymnasium
//! bridge: explicit seeding, actions in `[-1, 1]^A`, termination and truncation apart.
//!
//! A [`Plant`] is the physics and task of one system in its own units. [`Episode`] wraps a
//! plant into an [`Env`]: it validates and scales actions, counts steps against the time
//! limit, and refuses to step a finished episode, so every plant gets the same contract.

/// The random generator plants draw their initial states from: Gymnasium's, so that a
/// native plant's seeded reset starts where the reference's does.
pub type Rng = crate::gym_random::GymRng;

/// The reset seed of the first evaluation episode in every command (`taac-train train`'s
/// evaluations, `taac-train eval`, `firmware-sim run`): episode `i` starts from seed
/// `FIRST_EVAL_SEED + i`, so the same policy scores the same episodes everywhere.
pub const FIRST_EVAL_SEED: u64 = 0;

/// Set in every training episode's reset seed and in no evaluation seed below 2^63, so
/// that evaluation never replays an episode the policy trained on.
pub const TRAINING_SEED_BIT: u64 = 1 << 63;

/// What a plant is, for users and for the code that drives it.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// Registry name, the id of the reference this plant reproduces.
    pub name: &'static str,
    /// One line on what it is and how closely it matches its reference.
    pub description: &'static str,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Declared observation bounds (may be infinite).
    pub obs_low: Vec<f32>,
    /// Declared observation bounds (may be infinite).
    pub obs_high: Vec<f32>,
    /// What each observation channel is, in order, `name (unit)` where the reference
    /// states a unit; empty where unknown (a bridged plant). Written into policy files.
    pub obs_labels: &'static [&'static str],
    /// What each action channel is, as [`Spec::obs_labels`].
    pub action_labels: &'static [&'static str],
    /// Actuator bounds, in the plant's units; `-1` and `+1` map here.
    pub action_low: Vec<f32>,
    /// Actuator bounds, in the plant's units.
    pub action_high: Vec<f32>,
    /// Steps after which an episode is truncated.
    pub max_steps: u32,
    /// Simulated seconds per step (the control period).
    pub dt: f64,
    /// What counts as a successful episode on this plant.
    pub success: Success,
    /// The return at which the reference registers the task as solved (Gymnasium's
    /// `reward_threshold`), if it has one; reports give the first frame reaching it.
    pub reward_threshold: Option<f64>,
}

/// A plant's own criterion of a successful episode, judged when the episode ends.
///
/// The Gymnasium tasks that end on success or failure are judged by how they end; the
/// tasks that always run to the time limit are judged by their return.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Success {
    /// The episode terminated: the plant reached its goal (MountainCarContinuous' flag).
    ReachedGoal,
    /// The episode ran to the time limit without terminating: the plant never left its
    /// healthy region (the MuJoCo inverted pendulums).
    Survived,
    /// The return reached this value (plants without terminal states).
    ReturnAtLeast(f64),
    /// The plant defines no criterion (a bridged environment without a reward threshold);
    /// no episode counts as a success.
    Unspecified,
}

impl Success {
    /// Whether an episode that ended with these flags and this return succeeded.
    pub fn judge(self, terminated: bool, total_return: f64) -> bool {
        match self {
            Success::ReachedGoal => terminated,
            Success::Survived => !terminated,
            Success::ReturnAtLeast(threshold) => total_return >= threshold,
            Success::Unspecified => false,
        }
    }
}

impl std::fmt::Display for Success {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Success::ReachedGoal => f.write_str("reached the goal"),
            Success::Survived => f.write_str("ran to the time limit without failing"),
            Success::ReturnAtLeast(t) => write!(f, "return >= {t}"),
            Success::Unspecified => f.write_str("none defined"),
        }
    }
}

impl Spec {
    /// Action dimension.
    pub fn act_dim(&self) -> usize {
        self.action_low.len()
    }
}

/// The result of one step besides the observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// Reward for the transition.
    pub reward: f64,
    /// The plant reached a terminal state: do not bootstrap past it.
    pub terminated: bool,
    /// The time limit ended the episode: bootstrap from the final observation.
    pub truncated: bool,
}

/// Why a reset or step was refused. Nothing changes when one is returned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// The action has the wrong number of elements.
    #[error("action has {found} elements, {plant} takes {expected}")]
    ActionLength {
        /// The plant.
        plant: &'static str,
        /// Its action dimension.
        expected: usize,
        /// Elements given.
        found: usize,
    },
    /// An action element is NaN or infinite.
    #[error("action element {index} is not finite ({value})")]
    NonFiniteAction {
        /// Index of the first offending element.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// The observation buffer has the wrong length.
    #[error("observation buffer has {found} elements, {plant} observes {expected}")]
    ObsBufferLength {
        /// The plant.
        plant: &'static str,
        /// Its observation dimension.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// `step` before the first `reset`, or after the episode ended.
    #[error("the episode is over (or never started): call reset first")]
    NeedsReset,
    /// A bridged environment's process failed (see [`crate::bridge::BridgeError`]).
    #[error("{0}")]
    Bridge(String),
}

/// An environment: seeded resets and steps with actions in `[-1, 1]^A`.
pub trait Env: Send {
    /// What this environment is.
    fn spec(&self) -> &Spec;

    /// Starts an episode whose initial state depends only on `seed`; writes the first
    /// observation into `obs`. A native plant draws the initial state Gymnasium's
    /// `reset(seed=seed)` draws (see [`crate::gym_random`]).
    ///
    /// # Errors
    /// [`EnvError::ObsBufferLength`].
    fn reset(&mut self, seed: u64, obs: &mut [f32]) -> Result<(), EnvError>;

    /// Applies `action` (each element in `[-1, 1]`; values outside are clipped) for one
    /// control period; writes the next observation into `obs`.
    ///
    /// # Errors
    /// A wrong-length or non-finite action, a wrong-length buffer, or a finished episode.
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError>;
}

/// Writes `values` into `obs` as f32, the observation type of every plant.
pub fn write_obs(obs: &mut [f32], values: impl IntoIterator<Item = f64>) {
    for (o, v) in obs.iter_mut().zip(values) {
        *o = v as f32;
    }
}

/// The physics and task of one system, in its own units.
pub trait Plant: Send {
    /// What this plant is.
    fn spec(&self) -> Spec;
    /// Draws an initial state, with the draws (kind and order) of the reference's reset.
    fn reset(&mut self, rng: &mut Rng);
    /// Applies `action`, in the plant's units, exactly as the reference does (including
    /// its own clipping); returns the reward and whether the state is terminal.
    fn step(&mut self, action: &[f32]) -> (f64, bool);
    /// Writes the current observation.
    fn observe(&self, obs: &mut [f32]);
    /// The physical state, in the order the plant documents (for tests and traces).
    fn state(&self) -> Vec<f64>;
    /// Sets the physical state, in the order of [`Plant::state`] (for golden tests).
    fn set_state(&mut self, state: &[f64]);
}

/// The checks every [`Env::step`] makes before anything changes: the action's length and
/// finiteness, the observation buffer's length.
///
/// # Errors
/// [`EnvError::ActionLength`], [`EnvError::NonFiniteAction`], [`EnvError::ObsBufferLength`].
pub fn check_step(spec: &Spec, action: &[f32], obs: &[f32]) -> Result<(), EnvError> {
    if action.len() != spec.act_dim() {
        return Err(EnvError::ActionLength {
            plant: spec.name,
            expected: spec.act_dim(),
            found: action.len(),
        });
    }
    if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EnvError::NonFiniteAction { index, value });
    }
    if obs.len() != spec.obs_dim {
        return Err(EnvError::ObsBufferLength {
            plant: spec.name,
            expected: spec.obs_dim,
            found: obs.len(),
        });
    }
    Ok(())
}

/// `action` in `[-1, 1]` (clipped) in the plant's units: `mid + half * a`, in f64.
pub fn scale_action(spec: &Spec, action: &[f32], out: &mut [f32]) {
    let bounds = spec.action_low.iter().zip(&spec.action_high);
    for ((o, &a), (&lo, &hi)) in out.iter_mut().zip(action).zip(bounds) {
        let (lo, hi) = (f64::from(lo), f64::from(hi));
        let (mid, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
        *o = (mid + half * f64::from(a.clamp(-1.0, 1.0))) as f32;
    }
}

/// A plant driven through the [`Env`] contract.
pub struct Episode<P> {
    plant: P,
    spec: Spec,
    action: Vec<f32>,
    steps: u32,
    running: bool,
}

impl<P: Plant> Episode<P> {
    /// Wraps `plant`.
    pub fn new(plant: P) -> Self {
        let spec = plant.spec();
        let action = vec![0.0; spec.act_dim()];
        Self {
            plant,
            spec,
            action,
            steps: 0,
            running: false,
        }
    }

    /// The wrapped plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Starts an episode from a given physical state (in [`Plant::state`] order) rather
    /// than a seeded draw: for replaying recorded trajectories and scripted scenarios.
    ///
    /// # Errors
    /// [`EnvError::ObsBufferLength`].
    pub fn start_from(&mut self, state: &[f64], obs: &mut [f32]) -> Result<(), EnvError> {
        self.check_obs(obs)?;
        self.plant.set_state(state);
        self.plant.observe(obs);
        self.steps = 0;
        self.running = true;
        Ok(())
    }

    fn check_obs(&self, obs: &[f32]) -> Result<(), EnvError> {
        if obs.len() == self.spec.obs_dim {
            Ok(())
        } else {
            Err(EnvError::ObsBufferLength {
                plant: self.spec.name,
                expected: self.spec.obs_dim,
                found: obs.len(),
            })
        }
    }
}

impl<P: Plant> Env for Episode<P> {
    fn spec(&self) -> &Spec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) -> Result<(), EnvError> {
        self.check_obs(obs)?;
        self.plant.reset(&mut Rng::new(seed));
        self.plant.observe(obs);
        self.steps = 0;
        self.running = true;
        Ok(())
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError> {
        check_step(&self.spec, action, obs)?;
        if !self.running {
            return Err(EnvError::NeedsReset);
        }
        scale_action(&self.spec, action, &mut self.action);
        let (reward, terminated) = self.plant.step(&self.action);
        self.plant.observe(obs);
        self.steps += 1;
        let truncated = !terminated && self.steps >= self.spec.max_steps;
        self.running = !(terminated || truncated);
        Ok(Step {
            reward,
            terminated,
            truncated,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::Success;

    #[test]
    fn success_criteria_judge_how_an_episode_ended() {
        assert!(Success::ReachedGoal.judge(true, -5.0));
        assert!(!Success::ReachedGoal.judge(false, 50.0));
        assert!(Success::Survived.judge(false, 3.0));
        assert!(!Success::Survived.judge(true, 999.0));
        assert!(Success::ReturnAtLeast(-200.0).judge(false, -200.0));
        assert!(!Success::ReturnAtLeast(-200.0).judge(false, -200.1));
        assert_eq!(Success::ReturnAtLeast(800.0).to_string(), "return >= 800");
    }
}
