//! dm_control's `cartpole` (`swingup` and `balance`, smooth reward): one pole on a cart,
//! RK4 at 0.01 s, one physics step per control step, 1000 steps.
//!
//! This is dm_control's dynamics to rounding away from the rail, and MuJoCo's soft rail
//! limit at |x| = 1.8 reproduced from its constraint model (the golden test measures
//! both).

use super::chain::{Body, Chain, SoftLimit, set_state_of, state_of};
use crate::env::{Plant, Rng, Spec, Success, write_obs};
use nalgebra::SVector;
use std::f64::consts::PI;

const DT: f64 = 0.01;
const GEAR: f64 = 10.0;

/// Which dm_control task: the initial state differs, the reward does not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// Start hanging down, swing up and balance.
    Swingup,
    /// Start near upright, keep it there.
    Balance,
}

/// The cart-pole: state `[x, theta, x_dot, theta_dot]`, theta = 0 upright.
#[derive(Clone, Debug)]
pub struct Cartpole {
    task: Task,
    chain: Chain<2>,
    q: SVector<f64, 2>,
    qd: SVector<f64, 2>,
}

impl Cartpole {
    /// The plant for `task`, at rest (call `reset` for the task's initial state).
    pub fn new(task: Task) -> Self {
        // dm_control's cartpole.xml as compiled by MuJoCo: cart 1 kg; pole a capsule of
        // 0.1 kg with its centre of mass 0.5 m up the hinge.
        let chain = Chain {
            bodies: [
                Body {
                    mass: 1.0,
                    inertia: 0.0,
                    com: [0.0, 0.0],
                    next: [0.0, 0.0],
                },
                Body {
                    mass: 0.1,
                    inertia: 0.009_424_592_767_295_598,
                    com: [0.0, 0.5],
                    next: [0.0, 1.0],
                },
            ],
            damping: [5e-4, 2e-6],
            gravity: [0.0, -9.81],
            limit: Some(SoftLimit {
                range: 1.8,
                margin: 0.0,
                timeconst: 0.08,
                dampratio: 1.0,
                solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
                invweight: 0.973_352_054_461_412_7,
            }),
        };
        Self {
            task,
            chain,
            q: SVector::zeros(),
            qd: SVector::zeros(),
        }
    }
}

/// dm_control's `tolerance(x, bounds=(0, 0), margin, sigmoid="gaussian")` with the
/// default value 0.1 at the margin.
fn gaussian_tolerance(x: f64, margin: f64) -> f64 {
    0.1f64.powf((x / margin).powi(2))
}

impl Plant for Cartpole {
    fn spec(&self) -> Spec {
        let (name, description) = match self.task {
            Task::Swingup => (
                "cartpole-swingup",
                "dm_control cartpole swing-up, smooth reward (RK4 and MuJoCo's soft rail limit)",
            ),
            Task::Balance => (
                "cartpole-balance",
                "dm_control cartpole balance, smooth reward (RK4 and MuJoCo's soft rail limit)",
            ),
        };
        Spec {
            name,
            description,
            obs_dim: 5,
            obs_low: vec![f32::NEG_INFINITY; 5],
            obs_high: vec![f32::INFINITY; 5],
            obs_labels: &[
                "cart position (m)",
                "cos(pole angle)",
                "sin(pole angle)",
                "cart velocity (m/s)",
                "pole angular velocity (rad/s)",
            ],
            action_labels: &["cart force (units of 10 N)"],
            action_low: vec![-1.0],
            action_high: vec![1.0],
            max_steps: 1000,
            dt: DT,
            // dm_control defines none; rewards are in [0, 1] per step over 1000 steps.
            success: Success::ReturnAtLeast(800.0),
            reward_threshold: None,
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        match self.task {
            Task::Swingup => {
                let (x, th) = (rng.standard_normal(), rng.standard_normal());
                self.q = SVector::from([0.01 * x, PI + 0.01 * th]);
            }
            Task::Balance => {
                let x = rng.uniform(-0.1, 0.1);
                let th = rng.uniform(-0.034, 0.034);
                self.q = SVector::from([x, th]);
            }
        }
        let (xd, thd) = (rng.standard_normal(), rng.standard_normal());
        self.qd = SVector::from([0.01 * xd, 0.01 * thd]);
    }

    fn step(&mut self, action: &[f32]) -> (f64, bool) {
        let u = f64::from(action.first().copied().unwrap_or(0.0));
        let tau = SVector::from([GEAR * u.clamp(-1.0, 1.0), 0.0]);
        self.chain.rk4(&mut self.q, &mut self.qd, &tau, DT);
        let upright = (self.q[1].cos() + 1.0) / 2.0;
        let centered = (1.0 + gaussian_tolerance(self.q[0], 2.0)) / 2.0;
        let small_control = (4.0 + if u.abs() < 1.0 { 1.0 - u * u } else { 0.0 }) / 5.0;
        let small_velocity = (1.0 + gaussian_tolerance(self.qd[1], 5.0)) / 2.0;
        (upright * centered * small_control * small_velocity, false)
    }

    fn observe(&self, obs: &mut [f32]) {
        let (s, c) = self.q[1].sin_cos();
        let values = [self.q[0], c, s, self.qd[0], self.qd[1]];
        write_obs(obs, values);
    }

    fn state(&self) -> Vec<f64> {
        state_of(&self.q, &self.qd)
    }

    fn set_state(&mut self, state: &[f64]) {
        set_state_of(&mut self.q, &mut self.qd, state);
    }
}
