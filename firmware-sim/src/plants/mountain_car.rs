//! `MountainCarContinuous-v0`, bit for bit against Gymnasium 1.4.0 under NumPy 2.
//!
//! Gymnasium keeps the reset state in f64 and every later state in f32, and NumPy 2's
//! promotion rules decide per operation whether f32 or f64 arithmetic is used. This port
//! follows those rules operation by operation (see `step`); a plain f64 or f32 port
//! drifts by about 1e-5 in position over an episode.

use crate::env::{Plant, Rng, Spec, Success, write_obs};

const POWER: f64 = 0.0015;
const MAX_SPEED: f64 = 0.07;
const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const GOAL_POSITION: f64 = 0.45;

/// The car on the hill: state `[position, velocity]`.
#[derive(Clone, Debug, Default)]
pub struct MountainCar {
    position: f64,
    velocity: f64,
    /// True right after reset, when the state is still f64 in the reference.
    fresh: bool,
}

impl MountainCar {
    /// A car at rest at the bottom of the valley (call `reset` for a random start).
    pub fn new() -> Self {
        Self {
            position: -0.5,
            velocity: 0.0,
            fresh: true,
        }
    }
}

/// `a + b` in the precision the reference would use for a state in f32 or f64.
fn add(fresh: bool, a: f64, b: f64) -> f64 {
    if fresh {
        a + b
    } else {
        f64::from(a as f32 + b as f32)
    }
}

impl Plant for MountainCar {
    fn spec(&self) -> Spec {
        Spec {
            name: "MountainCarContinuous-v0",
            description: "underpowered car must rock up a hill (Gymnasium 1.4.0, bit-exact)",
            obs_dim: 2,
            obs_low: vec![-1.2, -0.07],
            obs_high: vec![0.6, 0.07],
            obs_labels: &["car position", "car velocity"],
            action_labels: &["push force"],
            action_low: vec![-1.0],
            action_high: vec![1.0],
            max_steps: 999,
            dt: 1.0,
            success: Success::ReachedGoal,
            reward_threshold: Some(90.0),
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        self.position = rng.uniform(-0.6, -0.4);
        self.velocity = 0.0;
        self.fresh = true;
    }

    fn step(&mut self, action: &[f32]) -> (f64, bool) {
        let a = action.first().copied().unwrap_or(0.0);
        let fresh = self.fresh;
        // cos(3 * position): the product is f32 once the state is f32.
        let angle = if fresh {
            3.0 * self.position
        } else {
            f64::from(3.0f32 * self.position as f32)
        };
        let hill = 0.0025 * angle.cos();
        // min(max(a, -1.0), 1.0) yields the Python float +-1.0 when it clips, and the
        // f32 action otherwise; that decides whether the increment is f64 or f32.
        let increment = if (-1.0..=1.0).contains(&a) {
            f64::from(a * POWER as f32 - hill as f32)
        } else {
            a.signum() as f64 * POWER - hill
        };
        let mut velocity = add(fresh, self.velocity, increment);
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        let mut position = add(fresh, self.position, velocity);
        position = position.clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        let terminated = if fresh {
            position >= GOAL_POSITION && velocity >= 0.0
        } else {
            position as f32 >= GOAL_POSITION as f32 && velocity >= 0.0
        };
        let bonus = if terminated { 100.0 } else { 0.0 };
        let reward = bonus - f64::from(a) * f64::from(a) * 0.1;
        self.position = f64::from(position as f32);
        self.velocity = f64::from(velocity as f32);
        self.fresh = false;
        (reward, terminated)
    }

    fn observe(&self, obs: &mut [f32]) {
        write_obs(obs, [self.position, self.velocity]);
    }

    fn state(&self) -> Vec<f64> {
        vec![self.position, self.velocity]
    }

    fn set_state(&mut self, state: &[f64]) {
        if let [p, v] = *state {
            self.position = p;
            self.velocity = v;
            self.fresh = true;
        }
    }
}
