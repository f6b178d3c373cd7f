//! Gymnasium's MuJoCo cart-poles, `InvertedPendulum-v5` and `InvertedDoublePendulum-v5`,
//! as contact-free planar chains (see [`super::chain`]) with MuJoCo's RK4.
//!
//! Masses, inertias, centres of mass and the slider's soft limit are those MuJoCo 4.0.1
//! compiles from Gymnasium's XML files. Not modelled: InvertedPendulum's hinge limit of
//! +-90 degrees, never reached before the episode ends at 0.2 rad. The golden tests
//! measure what is left.

use super::chain::{Body, Chain, SoftLimit, set_state_of, state_of};
use crate::env::{Plant, Rng, Spec, Success, write_obs};
use nalgebra::SVector;

/// A capsule pole of Gymnasium's XML, 0.6 m long.
fn pole(mass: f64, inertia: f64, com_x: f64) -> Body {
    Body {
        mass,
        inertia,
        com: [com_x, 0.3],
        next: [0.0, 0.6],
    }
}

const CART: Body = Body {
    mass: 10.471_975_511_965_98,
    inertia: 0.0,
    com: [0.0, 0.0],
    next: [0.0, 0.0],
};

/// The slider's limit at |x| = 1 with MuJoCo's default solver parameters; the time
/// constant is floored at twice the physics timestep, as MuJoCo does.
fn slider_limit(margin: f64, timestep: f64, invweight: f64) -> SoftLimit {
    SoftLimit {
        range: 1.0,
        margin,
        timeconst: 0.02f64.max(2.0 * timestep),
        dampratio: 1.0,
        solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
        invweight,
    }
}

fn uniform(rng: &mut Rng, scale: f64) -> f64 {
    rng.uniform(-scale, scale)
}

/// `InvertedPendulum-v5`: state `[x, theta, x_dot, theta_dot]`.
#[derive(Clone, Debug)]
pub struct InvertedPendulum {
    chain: Chain<2>,
    q: SVector<f64, 2>,
    qd: SVector<f64, 2>,
}

impl InvertedPendulum {
    /// At rest, upright (call `reset` for Gymnasium's initial noise).
    pub fn new() -> Self {
        Self {
            chain: Chain {
                bodies: [
                    CART,
                    pole(5.018_591_641_363_306, 0.188_749_766_873_088_45, 0.0005),
                ],
                damping: [1.0, 1.0],
                gravity: [0.0, -9.81],
                limit: Some(slider_limit(0.0, 0.02, 0.083_674_338_058_595_87)),
            },
            q: SVector::zeros(),
            qd: SVector::zeros(),
        }
    }
}

impl Default for InvertedPendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl Plant for InvertedPendulum {
    fn spec(&self) -> Spec {
        Spec {
            name: "InvertedPendulum-v5",
            description: "MuJoCo cart-pole balance (Gymnasium 1.4.0 model, analytic RK4)",
            obs_dim: 4,
            obs_low: vec![f32::NEG_INFINITY; 4],
            obs_high: vec![f32::INFINITY; 4],
            obs_labels: &[
                "cart position (m)",
                "pole angle (rad)",
                "cart velocity (m/s)",
                "pole angular velocity (rad/s)",
            ],
            action_labels: &["cart force (units of 100 N)"],
            action_low: vec![-3.0],
            action_high: vec![3.0],
            max_steps: 1000,
            dt: 0.04,
            success: Success::Survived,
            reward_threshold: Some(950.0),
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        self.q = SVector::from([uniform(rng, 0.01), uniform(rng, 0.01)]);
        self.qd = SVector::from([uniform(rng, 0.01), uniform(rng, 0.01)]);
    }

    fn step(&mut self, action: &[f32]) -> (f64, bool) {
        let u = f64::from(action.first().copied().unwrap_or(0.0)).clamp(-3.0, 3.0);
        let tau = SVector::from([100.0 * u, 0.0]);
        for _ in 0..2 {
            self.chain.rk4(&mut self.q, &mut self.qd, &tau, 0.02);
        }
        let finite = self.q.iter().chain(self.qd.iter()).all(|v| v.is_finite());
        let terminated = !finite || self.q[1].abs() > 0.2;
        (if terminated { 0.0 } else { 1.0 }, terminated)
    }

    fn observe(&self, obs: &mut [f32]) {
        let values = [self.q[0], self.q[1], self.qd[0], self.qd[1]];
        write_obs(obs, values);
    }

    fn state(&self) -> Vec<f64> {
        state_of(&self.q, &self.qd)
    }

    fn set_state(&mut self, state: &[f64]) {
        set_state_of(&mut self.q, &mut self.qd, state);
    }
}

/// `InvertedDoublePendulum-v5`: state `[x, theta_1, theta_2, x_dot, theta_1_dot, theta_2_dot]`.
#[derive(Clone, Debug)]
pub struct InvertedDoublePendulum {
    chain: Chain<3>,
    q: SVector<f64, 3>,
    qd: SVector<f64, 3>,
    /// The slider limit's force as last observed (MuJoCo's `qfrc_constraint[0]`).
    constraint: f64,
}

impl InvertedDoublePendulum {
    /// At rest, upright (call `reset` for Gymnasium's initial noise).
    pub fn new() -> Self {
        let link = pole(4.198_738_581_522_758_5, 0.154_970_669_750_162_35, 0.0);
        Self {
            chain: Chain {
                bodies: [CART, link, link],
                damping: [0.05; 3],
                gravity: [1e-5, -9.81],
                limit: Some(slider_limit(0.01, 0.01, 0.084_672_619_187_696_75)),
            },
            q: SVector::zeros(),
            qd: SVector::zeros(),
            constraint: 0.0,
        }
    }
}

impl Default for InvertedDoublePendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl Plant for InvertedDoublePendulum {
    fn spec(&self) -> Spec {
        Spec {
            name: "InvertedDoublePendulum-v5",
            description: "MuJoCo double pendulum on a cart (Gymnasium 1.4.0 model, analytic RK4)",
            obs_dim: 9,
            obs_low: vec![f32::NEG_INFINITY; 9],
            obs_high: vec![f32::INFINITY; 9],
            obs_labels: &[
                "cart position (m)",
                "sin(pole 1 angle)",
                "sin(pole 2 angle)",
                "cos(pole 1 angle)",
                "cos(pole 2 angle)",
                "cart velocity (m/s, clipped to 10)",
                "pole 1 angular velocity (rad/s, clipped to 10)",
                "pole 2 angular velocity (rad/s, clipped to 10)",
                "slider constraint force (clipped to 10)",
            ],
            action_labels: &["cart force (units of 500 N)"],
            action_low: vec![-1.0],
            action_high: vec![1.0],
            max_steps: 1000,
            dt: 0.05,
            success: Success::Survived,
            reward_threshold: Some(9100.0),
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        self.constraint = 0.0;
        self.q = SVector::from([uniform(rng, 0.1), uniform(rng, 0.1), uniform(rng, 0.1)]);
        let mut normal = || rng.standard_normal();
        self.qd = SVector::from([normal() * 0.1, normal() * 0.1, normal() * 0.1]);
    }

    fn step(&mut self, action: &[f32]) -> (f64, bool) {
        let u = f64::from(action.first().copied().unwrap_or(0.0)).clamp(-1.0, 1.0);
        let tau = SVector::from([500.0 * u, 0.0, 0.0]);
        // Gymnasium reads the tip from MuJoCo's site positions and the constraint force,
        // which RK4 leaves at its last stage rather than at the final state.
        let mut stage = None;
        for _ in 0..5 {
            stage = Some(self.chain.rk4(&mut self.q, &mut self.qd, &tau, 0.01));
        }
        let (tip_state, constraint) = stage.map_or((self.q, 0.0), |s| (s.q, s.constraint));
        self.constraint = constraint;
        let [x, y] = self.chain.point(&tip_state, 2, [0.0, 0.6]);
        let terminated = y <= 1.0;
        let distance = 0.01 * x * x + (y - 2.0) * (y - 2.0);
        let velocity = 1e-3 * self.qd[1] * self.qd[1] + 5e-3 * self.qd[2] * self.qd[2];
        let alive = if terminated { 0.0 } else { 10.0 };
        (alive - distance - velocity, terminated)
    }

    fn observe(&self, obs: &mut [f32]) {
        let (q, v) = (&self.q, &self.qd);
        let values = [
            q[0],
            q[1].sin(),
            q[2].sin(),
            q[1].cos(),
            q[2].cos(),
            v[0].clamp(-10.0, 10.0),
            v[1].clamp(-10.0, 10.0),
            v[2].clamp(-10.0, 10.0),
            self.constraint.clamp(-10.0, 10.0),
        ];
        write_obs(obs, values);
    }

    fn state(&self) -> Vec<f64> {
        state_of(&self.q, &self.qd)
    }

    fn set_state(&mut self, state: &[f64]) {
        set_state_of(&mut self.q, &mut self.qd, state);
        self.constraint = 0.0;
    }
}
