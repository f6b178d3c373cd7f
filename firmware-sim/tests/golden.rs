//! Replays trajectories recorded from the reference Python packages
//! (`golden/record.py`: Gymnasium 1.4.0, NumPy 2.4.6, MuJoCo 4.0.1, dm_control 1.0.52)
//! and checks each plant against them: bit for bit where the plant claims it, within a
//! stated tolerance elsewhere. Run with `--nocapture` for the measured deviations.

use firmware_sim::env::{Env, Episode, Plant};
use firmware_sim::plants::{
    Cartpole, InvertedDoublePendulum, InvertedPendulum, MountainCar, Pendulum, Task,
};
use serde_json::Value;

struct Recorded {
    init: Vec<f64>,
    reset_obs: Vec<f64>,
    actions: Vec<Vec<f64>>,
    obs: Vec<Vec<f64>>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    state: Vec<Vec<f64>>,
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn load(name: &str) -> Vec<Recorded> {
    let path = format!("{}/tests/data/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let root: Value = serde_json::from_str(&text).unwrap();
    let rows = |e: &Value, k: &str| {
        e[k].as_array()
            .unwrap()
            .iter()
            .map(floats)
            .collect::<Vec<_>>()
    };
    let flags = |e: &Value, k: &str| {
        e[k].as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_bool().unwrap())
            .collect()
    };
    root["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| Recorded {
            init: floats(&e["init"]),
            reset_obs: floats(&e["reset_obs"]),
            actions: rows(e, "actions"),
            obs: rows(e, "obs"),
            rewards: floats(&e["rewards"]),
            terminated: flags(e, "terminated"),
            truncated: flags(e, "truncated"),
            state: rows(e, "state"),
        })
        .collect()
}

/// Largest deviations seen, and over how many steps.
#[derive(Default, Debug)]
struct Deviation {
    obs: f64,
    reward: f64,
    state: f64,
    steps: usize,
    flags_differ: usize,
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// How a recorded episode is replayed.
#[derive(Clone, Copy, PartialEq)]
enum Replay {
    /// From the initial state, the recorded actions only: any difference compounds.
    /// Right for plants that claim bit-exactness.
    OpenLoop,
    /// From the reference's state before every step: the model's error per step, which
    /// is what can be compared for unstable plants (an open-loop replay of a balancing
    /// controller's actions amplifies 1e-16 differences exponentially).
    OneStep,
}

/// Replays every episode on a fresh plant (`state_len` elements of the recorded state are
/// the plant's state) until `stop` says the reference entered a regime the plant does not
/// model; returns the deviations before that point.
/// Replays `name`'s recording on the plant `make` builds and returns the largest
/// deviations, asserting that exactly `steps` steps were compared (so that a replay
/// which stops early, or a recording that lost episodes, cannot pass by comparing
/// little).
fn replay<P: Plant>(
    name: &str,
    make: impl Fn() -> P,
    state_len: usize,
    mode: Replay,
    stop: impl Fn(&[f64]) -> bool,
    steps: usize,
) -> Deviation {
    let mut dev = Deviation::default();
    for ep in load(name) {
        let mut plant = make();
        plant.set_state(&ep.init[..state_len]);
        let mut obs = vec![0.0f32; plant.spec().obs_dim];
        plant.observe(&mut obs);
        let obs64: Vec<f64> = obs.iter().map(|v| f64::from(*v)).collect();
        dev.obs = dev.obs.max(max_diff(&obs64, &ep.reset_obs));
        for t in 0..ep.actions.len() {
            if mode == Replay::OneStep && t > 0 {
                plant.set_state(&ep.state[t - 1][..state_len]);
            }
            let action: Vec<f32> = ep.actions[t].iter().map(|a| *a as f32).collect();
            let (reward, terminated) = plant.step(&action);
            plant.observe(&mut obs);
            let obs64: Vec<f64> = obs.iter().map(|v| f64::from(*v)).collect();
            dev.obs = dev.obs.max(max_diff(&obs64, &ep.obs[t]));
            dev.reward = dev.reward.max((reward - ep.rewards[t]).abs());
            dev.state = dev
                .state
                .max(max_diff(&plant.state(), &ep.state[t][..state_len]));
            dev.flags_differ += usize::from(terminated != ep.terminated[t]);
            dev.steps += 1;
            if stop(&ep.state[t]) {
                break;
            }
        }
    }
    println!(
        "{name} ({}): {dev:?}",
        if mode == Replay::OneStep {
            "one step"
        } else {
            "open loop"
        }
    );
    assert_eq!(dev.steps, steps, "{name}: steps compared");
    dev
}

fn never(_: &[f64]) -> bool {
    false
}

#[test]
fn mountain_car_is_bit_exact() {
    let dev = replay(
        "MountainCarContinuous-v0",
        MountainCar::new,
        2,
        Replay::OpenLoop,
        never,
        4102,
    );
    assert_eq!(
        (dev.obs, dev.reward, dev.state, dev.flags_differ),
        (0.0, 0.0, 0.0, 0)
    );
}

#[test]
fn pendulum_is_bit_exact_in_observations() {
    let dev = replay(
        "Pendulum-v1",
        Pendulum::new,
        2,
        Replay::OpenLoop,
        never,
        1000,
    );
    assert_eq!((dev.obs, dev.state, dev.flags_differ), (0.0, 0.0, 0));
    // NumPy's f32 u**2 is not always the correctly rounded u*u: an ulp of the reward
    assert!(dev.reward <= 4e-15, "{}", dev.reward);
}

/// The time limit and the terminal flag through the `Env` contract: same observations,
/// and `terminated` / `truncated` exactly where Gymnasium's TimeLimit puts them.
#[test]
fn episode_flags_match_gymnasium() {
    for ep in load("MountainCarContinuous-v0") {
        let mut env = Episode::new(MountainCar::new());
        let mut obs = [0.0f32; 2];
        env.start_from(&ep.init, &mut obs).unwrap();
        for t in 0..ep.actions.len() {
            // Normalised actions are clipped to [-1, 1]; so does the plant, so the
            // dynamics agree even where the recorded action was outside.
            // (A clipped action takes the plant's f32 path rather than the reference's f64
            // one, an ulp apart: positions agree closely, not bit for bit.)
            let step = env.step(&[ep.actions[t][0] as f32], &mut obs).unwrap();
            assert!((f64::from(obs[0]) - ep.obs[t][0]).abs() < 1e-4, "step {t}");
            assert_eq!(
                (step.terminated, step.truncated),
                (ep.terminated[t], ep.truncated[t]),
                "step {t}"
            );
        }
        assert!(
            env.step(&[0.0], &mut obs).is_err(),
            "a finished episode must be reset"
        );
    }
}

#[test]
fn cartpole_matches_dm_control() {
    for (name, task) in [
        ("cartpole-swingup", Task::Swingup),
        ("cartpole-balance", Task::Balance),
    ] {
        let make = || Cartpole::new(task);
        let (short, long) = if task == Task::Swingup {
            (418, 3000)
        } else {
            (669, 2000)
        };
        let dev = replay(name, make, 4, Replay::OneStep, |s| s[0].abs() > 1.7, short);
        assert!(
            dev.state < 1e-12 && dev.obs < 1e-6 && dev.reward < 1e-12,
            "{name}: {dev:?}"
        );
        // at the rail, MuJoCo's soft limit is reproduced to a few parts per million
        let dev = replay(name, make, 4, Replay::OneStep, never, long);
        assert!(
            dev.state < 1e-5 && dev.obs < 1e-5 && dev.reward < 1e-6,
            "{name}: {dev:?}"
        );
        // not chaotic under these pushes until the rail: open loop holds there too
        let dev = replay(name, make, 4, Replay::OpenLoop, |s| s[0].abs() > 1.7, short);
        assert!(dev.state < 1e-6, "{name}: {dev:?}");
    }
}

#[test]
fn cartpole_soft_rail_limit_is_exercised() {
    // seed 2 of the swing-up recording drives the cart into the rail at |x| = 1.8
    let beyond = load("cartpole-swingup")[2]
        .state
        .iter()
        .filter(|s| s[0].abs() > 1.8)
        .count();
    assert!(
        beyond > 10,
        "the recording should press the cart into the limit ({beyond} steps)"
    );
}

#[test]
fn inverted_pendulum_matches_mujoco() {
    // The hinge's +-90 degree limit is not modelled: the recording's last episode runs
    // past termination until the pole reaches it, so stop comparing just before.
    let hinge_free = |s: &[f64]| s[1].abs() > 1.4;
    let dev = replay(
        "InvertedPendulum-v5",
        InvertedPendulum::new,
        4,
        Replay::OneStep,
        hinge_free,
        915,
    );
    assert!(
        dev.state < 1e-12 && dev.obs < 1e-6 && dev.flags_differ == 0,
        "{dev:?}"
    );
}

#[test]
fn inverted_double_pendulum_matches_mujoco() {
    let dev = replay(
        "InvertedDoublePendulum-v5",
        InvertedDoublePendulum::new,
        6,
        Replay::OneStep,
        never,
        101,
    );
    assert!(
        dev.state < 1e-12 && dev.obs < 1e-6 && dev.reward < 1e-9 && dev.flags_differ == 0,
        "{dev:?}"
    );
}
