//! `Pendulum-v1`, bit for bit against Gymnasium 1.4.0 under NumPy 2 (observations; the
//! reward to within an ulp, as NumPy's f32 `u**2` is not always the rounded `u * u`).

use crate::env::{Plant, Rng, Spec, Success, write_obs};
use std::f64::consts::PI;

const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f32 = 2.0;
const DT: f64 = 0.05;
/// `3 g / (2 l)` with g = 10, l = 1.
const GRAVITY_TERM: f64 = 15.0;

/// The inverted pendulum swing-up: state `[theta, theta_dot]`, theta = 0 upright.
#[derive(Clone, Debug, Default)]
pub struct Pendulum {
    theta: f64,
    theta_dot: f64,
}

impl Pendulum {
    /// A pendulum hanging at rest (call `reset` for a random start).
    pub fn new() -> Self {
        Self {
            theta: PI,
            theta_dot: 0.0,
        }
    }
}

/// `((x + pi) mod 2 pi) - pi` with NumPy's floor-mod.
fn angle_normalize(x: f64) -> f64 {
    let m = 2.0 * PI;
    let mut r = (x + PI) % m;
    if r != 0.0 && r < 0.0 {
        r += m;
    }
    r - PI
}

impl Plant for Pendulum {
    fn spec(&self) -> Spec {
        Spec {
            name: "Pendulum-v1",
            description: "torque-limited pendulum swing-up and hold (Gymnasium 1.4.0, bit-exact)",
            obs_dim: 3,
            obs_low: vec![-1.0, -1.0, -8.0],
            obs_labels: &["cos(theta)", "sin(theta)", "angular velocity (rad/s)"],
            action_labels: &["torque (N m)"],
            obs_high: vec![1.0, 1.0, 8.0],
            action_low: vec![-MAX_TORQUE],
            action_high: vec![MAX_TORQUE],
            max_steps: 200,
            dt: DT,
            // Gymnasium registers no threshold; -200 is the level usually called solved.
            success: Success::ReturnAtLeast(-200.0),
            reward_threshold: None,
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        // Gymnasium: `np_random.uniform(low=-high, high=high)`, high = [pi, 1].
        self.theta = rng.uniform(-PI, PI);
        self.theta_dot = rng.uniform(-1.0, 1.0);
    }

    fn step(&mut self, action: &[f32]) -> (f64, bool) {
        let u = action
            .first()
            .copied()
            .unwrap_or(0.0)
            .clamp(-MAX_TORQUE, MAX_TORQUE);
        let (th, thd) = (self.theta, self.theta_dot);
        // f32 where the reference multiplies the f32 torque by a Python float
        let control_cost = f64::from(0.001f32 * (u * u));
        let cost = angle_normalize(th).powi(2) + 0.1 * (thd * thd) + control_cost;
        let torque_term = f64::from(3.0f32 * u);
        let new_thd =
            (thd + (GRAVITY_TERM * th.sin() + torque_term) * DT).clamp(-MAX_SPEED, MAX_SPEED);
        self.theta = th + new_thd * DT;
        self.theta_dot = new_thd;
        (-cost, false)
    }

    fn observe(&self, obs: &mut [f32]) {
        let values = [self.theta.cos(), self.theta.sin(), self.theta_dot];
        write_obs(obs, values);
    }

    fn state(&self) -> Vec<f64> {
        vec![self.theta, self.theta_dot]
    }

    fn set_state(&mut self, state: &[f64]) {
        if let [th, thd] = *state {
            self.theta = th;
            self.theta_dot = thd;
        }
    }
}
