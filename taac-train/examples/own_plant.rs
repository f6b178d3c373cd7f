//! Train on a plant of your own: a DC-motor position servo, written here as a user would
//! write it in their own crate (its physics in its own units: volts, amperes, radians),
//! trained with TAAC, exported after the parity check, and run in the loop with sensor
//! noise, encoder quantisation and an actuator delay, all in one program.
//!
//!     cargo run --release -p taac-train --example own_plant -- [FRAMES]
//!
//! FRAMES defaults to 30 000 (a few minutes here); CI runs it with a small budget to
//! show the path works end to end, and the printed returns say how far it learned.
//!
//! The pieces a user supplies: a type implementing [`firmware_sim::Plant`] (its spec,
//! reset, step, observation), wrapped in [`firmware_sim::Episode`] to become an `Env`;
//! then [`Trainer::with_envs`] instead of a registry name, and
//! [`taac_train::export::export_checked_on`] to export against the same plant.

use firmware_sim::conditions::Conditions;
use firmware_sim::env::Rng;
use firmware_sim::{Env, Episode, Plant, Spec, Success};
use rand_distr::{Distribution, Uniform};
use taac_train::config::{Hyper, Method};
use taac_train::run::Trainer;

/// A permanent-magnet DC motor driving an inertia, commanded in volts, with a current
/// limit (the driver's) and a 1 024-line encoder: the task is to hold the shaft at a
/// target angle drawn at each reset.
#[derive(Clone, Debug, Default)]
struct Servo {
    /// Shaft angle (rad), speed (rad/s), winding current (A).
    theta: f64,
    omega: f64,
    current: f64,
    /// The target angle (rad).
    target: f64,
}

/// Supply voltage: the command's full range is +-12 V.
const VOLTS: f64 = 12.0;
/// Winding resistance (ohm) and inductance (H).
const R: f64 = 2.0;
const L: f64 = 0.005;
/// Torque and back-EMF constant (N m / A = V s / rad).
const K: f64 = 0.05;
/// Rotor plus load inertia (kg m^2) and viscous friction (N m s).
const J: f64 = 2e-3;
const B: f64 = 1e-3;
/// The driver limits the current to +-2 A.
const I_MAX: f64 = 2.0;
/// Control period (s), with 10 Euler substeps for the electrical dynamics.
const DT: f64 = 0.01;
const SUBSTEPS: u32 = 10;
/// Encoder: 1 024 lines, read in quadrature (4 096 counts per turn).
const COUNTS: f64 = 4096.0;

impl Plant for Servo {
    fn spec(&self) -> Spec {
        Spec {
            name: "dc-servo",
            description: "a DC-motor position servo (the own_plant example)",
            obs_dim: 3,
            obs_low: vec![-100.0, -12.0, -1.0],
            obs_high: vec![100.0, 12.0, 1.0],
            obs_labels: &[
                "position error (rad, encoder)",
                "speed (10 rad/s)",
                "current (2 A)",
            ],
            action_labels: &["motor voltage (V)"],
            action_low: vec![-VOLTS as f32],
            action_high: vec![VOLTS as f32],
            max_steps: 200,
            dt: DT,
            // settled: a move of a radian or two costs some tens in its first ticks
            success: Success::ReturnAtLeast(-75.0),
            reward_threshold: None,
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        *self = Servo {
            target: Uniform::new(-2.0, 2.0).map_or(0.0, |u| u.sample(rng)),
            ..Servo::default()
        };
    }

    fn step(&mut self, action: &[f32]) -> (f64, bool) {
        let volts = f64::from(action[0]).clamp(-VOLTS, VOLTS);
        let h = DT / f64::from(SUBSTEPS);
        for _ in 0..SUBSTEPS {
            let di = (volts - R * self.current - K * self.omega) / L;
            self.current = (self.current + h * di).clamp(-I_MAX, I_MAX);
            let domega = (K * self.current - B * self.omega) / J;
            self.omega += h * domega;
            self.theta += h * self.omega;
        }
        let error = self.theta - self.target;
        // position error, a little speed and a little effort
        let reward =
            -(error * error) - 1e-4 * self.omega * self.omega - 1e-3 * (volts / VOLTS).powi(2);
        (reward, false)
    }

    fn observe(&self, obs: &mut [f32]) {
        // what the encoder reads: the angle to its count
        let counted =
            (self.theta * COUNTS / std::f64::consts::TAU).round() * std::f64::consts::TAU / COUNTS;
        // in the network's range: radians, tens of rad/s, amperes over the limit
        obs[0] = (counted - self.target) as f32;
        obs[1] = (self.omega / 10.0) as f32;
        obs[2] = (self.current / I_MAX) as f32;
    }

    fn state(&self) -> Vec<f64> {
        vec![self.theta, self.omega, self.current, self.target]
    }

    fn set_state(&mut self, state: &[f64]) {
        if let [theta, omega, current, target] = *state {
            *self = Servo {
                theta,
                omega,
                current,
                target,
            };
        }
    }
}

fn servo() -> Box<dyn Env> {
    Box::new(Episode::new(Servo::default()))
}

fn main() {
    let frames: u64 = match std::env::args().nth(1).map(|a| a.parse()) {
        None => 30_000,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("usage: own_plant [FRAMES > 0]");
            std::process::exit(2);
        }
    };
    let mut hyper = Hyper::preset("simple-control").expect("a preset");
    for set in [
        "lr=1e-3",
        "hidden=64,64",
        "mini_batch_size=64",
        "precision=f32",
    ] {
        hyper.set(set).expect("a valid override");
    }
    hyper.initial_collect_steps = (frames / 10).clamp(100, 2_000) as usize;
    let mut trainer =
        Trainer::with_envs("dc-servo", vec![servo()], servo(), Method::Taac, hyper, 0)
            .expect("a servo run");
    let before = trainer.evaluate(5).expect("the plant evaluates").mean();
    while trainer.frames < frames {
        trainer.step().expect("the plant steps");
    }
    let after = trainer.evaluate(5).expect("the plant evaluates");
    println!(
        "dc-servo, TAAC, {frames} frames: greedy return {before:.1} untrained -> {:.1} (repeat ratio {:.2})",
        after.mean(),
        after.repeat_ratio
    );

    let mut env = servo();
    let f32_file = taac_train::export::FileOptions {
        weights: taac_infer::format::WeightEncoding::F32,
        method: "taac",
    };
    let (bytes, parity) =
        taac_train::export::export_checked_on(&trainer.learner, env.as_mut(), f32_file, 1000, 1)
            .expect("the policy exports");
    assert!(parity.passed(), "parity: {parity:?}");
    println!(
        "exported {} bytes; taac-infer agrees on {} decisions (max action difference {:.1e})",
        bytes.len(),
        parity.decisions,
        parity.max_action_diff
    );

    // the same networks with int8 weights: a quarter of the weights' flash, checked
    // against the trainer within the bound that quantisation allows
    let int8_file = taac_train::export::FileOptions {
        weights: taac_infer::format::WeightEncoding::Int8,
        ..f32_file
    };
    let (small, parity) =
        taac_train::export::export_checked_on(&trainer.learner, env.as_mut(), int8_file, 1000, 1)
            .expect("the int8 policy exports");
    assert!(parity.passed(), "int8 parity: {parity:?}");
    println!(
        "int8: {} bytes; switches agree on {:.1} % of {} decisions",
        small.len(),
        100.0 * parity.switch_agreement(),
        parity.decisions
    );

    // in the loop as firmware runs it: 0.2 % sensor noise, a 1 024-line encoder already
    // in the plant, and one tick of actuator delay
    for (what, conditions) in [
        ("ideal", Conditions::default()),
        (
            "noise 0.01, 1-tick delay",
            Conditions {
                noise: 0.01,
                delay: 1,
                seed: 3,
                ..Conditions::default()
            },
        ),
    ] {
        let report = firmware_sim::sil::run_under(&bytes, env.as_mut(), 5, 100, &conditions)
            .expect("the loop runs");
        println!(
            "in the loop, {what}: mean return {:.1}, success rate {:.1} ({}), repeat ratio {:.2}, fallbacks {}",
            report.mean_return(),
            report.success_rate(),
            report.success_criterion,
            report.repeat_ratio,
            report.fallbacks
        );
    }
}
