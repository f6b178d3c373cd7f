//! The Gymnasium bridge against Gymnasium itself (round trip, flags, several
//! environments per process and per message) and against children that fail; and
//! Gymnasium's seeded draws as `firmware_sim::gym_random` reproduces them, against numpy
//! and every native Gymnasium plant's reset against the real environment's.
//!
//! The round-trip tests need the bridge's venv (`scripts/setup-gym.sh`); without it they
//! say so and pass, unless `TAAC_REQUIRE_GYM` is set, as CI sets it.

use taac_test_support::cli;
use taac_test_support::skip;

use firmware_sim::bridge::{BridgeError, GymBridge, GymEnv};
use firmware_sim::gym_random::GymRng;
use firmware_sim::{Env, EnvError, Step, Success};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// The bridge's Python, when it has Gymnasium.
fn gym_python() -> Option<String> {
    match firmware_sim::bridge::check() {
        Ok(_) => Some(firmware_sim::bridge::python()),
        Err(e) => {
            skip::skip(&e.to_string(), "TAAC_REQUIRE_GYM");
            None
        }
    }
}

/// What Gymnasium itself gives for `id` reset with `seed` and stepped with `actions`
/// (in the environment's units): the observations after reset and after each step, the
/// rewards and the flags.
fn reference(python: &str, id: &str, seed: u64, actions: &[f32]) -> serde_json::Value {
    let code = format!(
        "import gymnasium as gym, numpy as np, json\n\
         env = gym.make('{id}')\n\
         obs, _ = env.reset(seed={seed})\n\
         out = {{'obs': [obs.astype(np.float32).tolist()], 'rewards': [], 'flags': []}}\n\
         for a in {actions:?}:\n\
         \x20   obs, r, te, tr, _ = env.step(np.array([a], dtype=np.float32))\n\
         \x20   out['obs'].append(obs.astype(np.float32).tolist()); out['rewards'].append(float(r)); out['flags'].append([bool(te), bool(tr)])\n\
         print(json.dumps(out))\n"
    );
    serde_json::from_slice(&python_stdout(python, &code)).unwrap()
}

/// What `code` printed, run by `python`, which must succeed.
fn python_stdout(python: &str, code: &str) -> Vec<u8> {
    let out = Command::new(python).args(["-c", code]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

fn f32s(v: &serde_json::Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

#[test]
fn steps_match_gymnasium_itself() {
    let Some(python) = gym_python() else { return };
    // Pendulum's torque bound is 2: the bridge scales actions in [-1, 1] to it
    let net = [0.5f32, -1.0, 0.25, 1.0, 0.0];
    let plant: Vec<f32> = net.iter().map(|a| 2.0 * a).collect();
    let want = reference(&python, "Pendulum-v1", 7, &plant);
    let mut env = firmware_sim::make("gym:Pendulum-v1").unwrap();
    let spec = env.spec().clone();
    assert_eq!(spec.name, "gym:Pendulum-v1");
    assert_eq!((spec.obs_dim, spec.act_dim(), spec.max_steps), (3, 1, 200));
    assert_eq!(
        (spec.action_low[0], spec.action_high[0], spec.dt),
        (-2.0, 2.0, 0.05)
    );
    assert_eq!(spec.success, Success::Unspecified);
    let mut obs = [0.0f32; 3];
    env.reset(7, &mut obs).unwrap();
    assert_eq!(obs.to_vec(), f32s(&want["obs"][0]), "reset(seed=7)");
    for (t, a) in net.iter().enumerate() {
        let step = env.step(&[*a], &mut obs).unwrap();
        assert_eq!(obs.to_vec(), f32s(&want["obs"][t + 1]), "step {t}");
        assert_eq!(
            step.reward,
            want["rewards"][t].as_f64().unwrap(),
            "reward {t}"
        );
        assert!(!step.terminated && !step.truncated);
    }
    // LunarLander (Box2D) and its reward threshold
    let lander = GymEnv::new("LunarLanderContinuous-v3").unwrap();
    assert_eq!((lander.spec().obs_dim, lander.spec().act_dim()), (8, 2));
    assert_eq!(lander.spec().success, Success::ReturnAtLeast(200.0));
}

#[test]
fn termination_and_truncation_arrive_apart_and_end_the_episode() {
    if gym_python().is_none() {
        return;
    }
    let mut env = GymEnv::new("Pendulum-v1").unwrap();
    let mut obs = [0.0f32; 3];
    assert_eq!(env.step(&[0.0], &mut obs), Err(EnvError::NeedsReset));
    env.reset(1, &mut obs).unwrap();
    let mut last = None;
    for t in 0..200 {
        let step = env.step(&[0.1], &mut obs).unwrap();
        assert!(!step.terminated);
        assert_eq!(step.truncated, t == 199, "truncated at the time limit only");
        last = Some(step);
    }
    assert!(last.unwrap().truncated);
    assert_eq!(env.step(&[0.0], &mut obs), Err(EnvError::NeedsReset));
    assert!(matches!(
        env.step(&[f32::NAN], &mut obs),
        Err(EnvError::NonFiniteAction { index: 0, .. })
    ));

    // full push on the inverted pendulum: it falls, terminated and not truncated
    let mut env = GymEnv::new("InvertedPendulum-v5").unwrap();
    let mut obs = [0.0f32; 4];
    env.reset(0, &mut obs).unwrap();
    let mut steps = 0;
    let end = loop {
        let step = env.step(&[1.0], &mut obs).unwrap();
        steps += 1;
        if step.terminated || step.truncated {
            break step;
        }
    };
    assert!(
        end.terminated && !end.truncated && steps < 100,
        "{steps} steps"
    );
    env.reset(0, &mut obs).unwrap();
    assert!(
        env.step(&[0.0], &mut obs).is_ok(),
        "a reset starts a new episode"
    );
}

#[test]
fn several_environments_share_a_process_and_a_message() {
    if gym_python().is_none() {
        return;
    }
    let (mut bridge, spec) = GymBridge::spawn("Pendulum-v1", 3).unwrap();
    assert_eq!(bridge.count(), 3);
    let mut obs = vec![0.0f32; 9];
    for k in 0..3 {
        bridge
            .reset(k, 10 + k as u64, &mut obs[3 * k..3 * k + 3])
            .unwrap();
    }
    let first = obs.clone();
    let none = Step {
        reward: 0.0,
        terminated: false,
        truncated: false,
    };
    let mut steps = [none; 3];
    bridge
        .step_many(
            &[(0, &[1.0]), (1, &[-1.0]), (2, &[0.5])],
            &mut obs,
            &mut steps,
        )
        .unwrap();
    // each instance is its own episode: the same as a lone environment with that seed
    let mut alone = GymEnv::handles(GymBridge::spawn("Pendulum-v1", 1).unwrap().0, &spec);
    let mut one = [0.0f32; 3];
    alone[0].reset(11, &mut one).unwrap();
    assert_eq!(one, first[3..6]);
    let step = alone[0].step(&[-0.5], &mut one).unwrap();
    assert_eq!(one, obs[3..6], "action -0.5 is -1.0 in Pendulum's units");
    assert_eq!(step, steps[1]);
    // make_many gives handles on one child, each its own episode
    let mut envs = firmware_sim::make_many("gym:Pendulum-v1", 2).unwrap();
    for (k, env) in envs.iter_mut().enumerate() {
        env.reset(10 + k as u64, &mut one).unwrap();
        assert_eq!(one, first[3 * k..3 * k + 3]);
    }
    // buffers of the wrong size are refused before anything is sent
    let err = bridge
        .step_many(&[(0, &[1.0, 2.0])], &mut obs, &mut steps)
        .unwrap_err();
    assert!(matches!(err, BridgeError::Protocol { .. }), "{err}");
    let err = bridge
        .step_many(&[(0, &[1.0]), (1, &[1.0])], &mut obs[..3], &mut steps)
        .unwrap_err();
    assert!(matches!(err, BridgeError::Protocol { .. }), "{err}");
    // an index out of range is Python's error, and the bridge goes on
    let err = bridge.reset(7, 0, &mut obs[..3]).unwrap_err();
    assert!(matches!(err, BridgeError::Remote { .. }), "{err}");
    bridge.reset(0, 10, &mut obs[..3]).unwrap();
    assert_eq!(obs[..3], first[..3]);
}

/// The environment `module:id` from a Python module in `dir` (relative to the repository),
/// served by a bridge whose interpreter has `dir` on its PYTHONPATH.
fn module_env(dir: &str, id: &str, scratch: &str) -> (GymEnv, firmware_sim::Spec) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(dir);
    // the module must be importable by the bridge's Python: PYTHONPATH names its folder
    // (set by a wrapper for the child alone, as the tests of this binary share the process
    // environment)
    let path = match std::env::var_os("PYTHONPATH") {
        Some(p) => format!("{}:{}", dir.display(), p.to_string_lossy()),
        None => dir.display().to_string(),
    };
    let python = firmware_sim::bridge::python();
    let wrapper = cli::scratch(scratch).join("python");
    std::fs::write(
        &wrapper,
        format!("#!/bin/sh\nPYTHONPATH='{path}' exec '{python}' \"$@\"\n"),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755)).unwrap();
    let (bridge, spec) =
        GymBridge::spawn_with(wrapper.to_str().unwrap(), Duration::from_secs(60), id, 1).unwrap();
    (GymEnv::handles(bridge, &spec).pop().unwrap(), spec)
}

/// A plant written in Python by the user, as `gym:module:EnvId`: Gymnasium imports the
/// module (which registers the id), and the bridge serves it like any other.
#[test]
fn a_python_plant_of_ones_own_runs_as_module_and_id() {
    if gym_python().is_none() {
        return;
    }
    let (mut env, spec) = module_env(
        "firmware-sim/tests/bridge",
        "own_env:Integrator-v0",
        "own-env",
    );
    assert_eq!(spec.name, "gym:own_env:Integrator-v0");
    assert_eq!((spec.obs_dim, spec.max_steps, spec.dt), (1, 50, 0.1));
    assert_eq!(
        (spec.action_low.clone(), spec.action_high.clone()),
        (vec![-2.0], vec![2.0])
    );
    let mut obs = [0.0f32];
    env.reset(3, &mut obs).unwrap();
    let x0 = obs[0];
    assert!((-1.0..=1.0).contains(&x0));
    // +1 in network units is the action space's top, u = 2: x moves by dt * 2 = 0.2
    let step = env.step(&[1.0], &mut obs).unwrap();
    assert!((obs[0] - (x0 + 0.2)).abs() < 1e-6, "{x0} -> {}", obs[0]);
    assert!((step.reward + f64::from(obs[0]).powi(2)).abs() < 1e-6);
}

/// `scripts/plants/pendulum_offset.py` (docs/comparison/README.md, "SAC-Krep's repeat
/// ratio and the reward normaliser") is the native Pendulum-v1 with every reward raised
/// by 16.2736044, the largest cost: the same starts and states, step for step.
#[test]
fn the_raised_pendulum_is_pendulum_with_every_reward_raised() {
    if gym_python().is_none() {
        return;
    }
    let (mut raised, spec) = module_env(
        "scripts/plants",
        "pendulum_offset:PendulumPositive-v1",
        "pendulum-offset",
    );
    assert_eq!((spec.obs_dim, spec.max_steps, spec.dt), (3, 200, 0.05));
    let mut native = firmware_sim::registry::make("Pendulum-v1").unwrap();
    let (mut a, mut b) = ([0.0f32; 3], [0.0f32; 3]);
    for seed in [0, 7] {
        raised.reset(seed, &mut a).unwrap();
        native.reset(seed, &mut b).unwrap();
        for t in 0..200 {
            let u = [(t as f32 * 0.37).sin()];
            let (r, n) = (
                raised.step(&u, &mut a).unwrap(),
                native.step(&u, &mut b).unwrap(),
            );
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    (x - y).abs() < 1e-5,
                    "seed {seed} step {t}: {a:?} against {b:?}"
                );
            }
            let lift = r.reward - n.reward;
            assert!(
                (lift - 16.273_604_4).abs() < 1e-4,
                "seed {seed} step {t}: {lift}"
            );
        }
    }
}

fn stand_in(script: &str) -> PathBuf {
    let dir = cli::scratch(&format!("stand-in-{script}"));
    let target = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/bridge")
        .join(script);
    cli::python_stand_in(&dir, &target)
}

/// The handshake deadline of the tests whose children fail or misbehave. Generous: what
/// they test comes back before any deadline, so a long one costs nothing, while a short
/// one fails whenever a loaded machine starts the interpreter slowly (2 s did, niced
/// beside two training runs).
const STAND_IN_DEADLINE: Duration = Duration::from_secs(30);

#[test]
fn failing_children_are_reported_not_waited_for() {
    // no interpreter
    let err = GymBridge::spawn_with("/no/such/python", STAND_IN_DEADLINE, "Pendulum-v1", 1)
        .err()
        .unwrap();
    assert!(matches!(err, BridgeError::Spawn { .. }), "{err}");
    assert!(err.to_string().contains("setup-gym.sh"), "{err}");

    // a child that dies on its first request: the message carries its last words,
    // and every later call fails the same way at once
    let crash = cli::misbehaving_python("crash", 0);
    let (bridge, spec) =
        GymBridge::spawn_with(crash.to_str().unwrap(), STAND_IN_DEADLINE, "Fake-v0", 1).unwrap();
    let mut env = GymEnv::handles(bridge, &spec).pop().unwrap();
    let mut obs = [0.0f32];
    let err = env.reset(0, &mut obs).unwrap_err();
    let EnvError::Bridge(message) = &err else {
        panic!("{err:?}")
    };
    assert!(message.contains("exited"), "{message}");
    assert!(message.contains("segmentation fault"), "{message}");
    let start = Instant::now();
    assert_eq!(env.reset(0, &mut obs).unwrap_err(), err);
    assert!(start.elapsed() < Duration::from_millis(500));

    // a child that never answers: stopped at the deadline
    let hang = stand_in("hang.py");
    let start = Instant::now();
    let err = GymBridge::spawn_with(hang.to_str().unwrap(), Duration::from_secs(1), "Fake-v0", 1)
        .err()
        .unwrap();
    assert!(
        matches!(err, BridgeError::Timeout { seconds: 1, .. }),
        "{err}"
    );
    assert!(start.elapsed() < Duration::from_secs(5));

    // Python without Gymnasium, or an id Gymnasium does not know
    if let Some(python) = gym_python() {
        let err = GymBridge::spawn_with(&python, STAND_IN_DEADLINE, "NoSuchEnv-v0", 1)
            .err()
            .unwrap();
        assert!(
            matches!(&err, BridgeError::Remote { message, .. } if message.contains("NoSuchEnv")),
            "{err}"
        );
    }
    let bare = Command::new("python3")
        .args(["-c", "import gymnasium"])
        .output()
        .is_ok_and(|o| !o.status.success());
    if bare {
        let err = GymBridge::spawn_with("python3", STAND_IN_DEADLINE, "Pendulum-v1", 1)
            .err()
            .unwrap();
        let text = err.to_string();
        assert!(
            text.contains("cannot import") && text.contains("setup-gym.sh"),
            "{text}"
        );
    }
}

#[test]
fn handshakes_that_describe_no_sane_environment_are_refused() {
    for (mode, needle) in [
        ("huge-handshake", "4294967295 bytes announced"),
        ("bad-bounds", "low < high"),
        ("bad-dt", "dt (0) must be positive"),
    ] {
        let python = cli::misbehaving_python(mode, 0);
        let err = GymBridge::spawn_with(python.to_str().unwrap(), STAND_IN_DEADLINE, "Fake-v0", 1)
            .err()
            .unwrap();
        assert!(
            matches!(&err, BridgeError::Protocol { reason, .. } if reason.contains(needle)),
            "{mode}: {err}"
        );
    }
    let python = cli::misbehaving_python("none", 0);
    let (_, spec) =
        GymBridge::spawn_with(python.to_str().unwrap(), STAND_IN_DEADLINE, "Fake-v0", 1).unwrap();
    assert_eq!((spec.obs_dim, spec.max_steps), (1, 10));
}

/// Seeds that exercise one- and two-word entropy, and the top of the range (where
/// training's episode seeds lie).
const SEEDS: [u64; 7] = [
    0,
    1,
    123,
    4_294_967_295,
    (1 << 32) + 5,
    (1 << 63) + 7,
    u64::MAX,
];

/// What `code` printed, one value per line.
fn python_lines(python: &str, code: &str) -> Vec<String> {
    String::from_utf8(python_stdout(python, code))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// numpy's draws for `seed` through Gymnasium's own seeding: `raw` random_raw values,
/// then `n` each of random(), uniform(-0.6, -0.4) and standard_normal(), all as the
/// hexadecimal bits of u64 / f64.
fn numpy_draws(python: &str, seed: u64, raw: usize, n: usize) -> Vec<u64> {
    let code = format!(
        "import numpy as np\n\
         from gymnasium.utils import seeding\n\
         def g():\n\
         \x20   return seeding.np_random({seed})[0]\n\
         for v in g().bit_generator.random_raw({raw}): print(int(v))\n\
         for v in g().random({n}).view(np.uint64): print(int(v))\n\
         for v in g().uniform(-0.6, -0.4, {n}).view(np.uint64): print(int(v))\n\
         for v in g().standard_normal({n}).view(np.uint64): print(int(v))\n"
    );
    python_lines(python, &code)
        .iter()
        .map(|l| l.parse().unwrap())
        .collect()
}

#[test]
fn draws_equal_numpys_bit_for_bit() {
    let Some(python) = gym_python() else { return };
    // Enough normals that the rare paths (the wedges, ~0.7 %, and the tail beyond r,
    // ~0.03 %) are taken many times.
    for (seed, n) in SEEDS
        .iter()
        .map(|&s| (s, if s == 0 { 200_000 } else { 2_000 }))
    {
        let want = numpy_draws(&python, seed, 64, n);
        let mut got = Vec::with_capacity(want.len());
        let mut rng = GymRng::new(seed);
        got.extend((0..64).map(|_| rng.next_u64()));
        let mut rng = GymRng::new(seed);
        got.extend((0..n).map(|_| rng.next_f64().to_bits()));
        let mut rng = GymRng::new(seed);
        got.extend((0..n).map(|_| rng.uniform(-0.6, -0.4).to_bits()));
        let mut rng = GymRng::new(seed);
        got.extend((0..n).map(|_| rng.standard_normal().to_bits()));
        assert_eq!(got.len(), want.len());
        if let Some(i) = got.iter().zip(&want).position(|(a, b)| a != b) {
            panic!(
                "seed {seed}: draw {i} differs: {:#x} against numpy's {:#x}",
                got[i], want[i]
            );
        }
    }
}

#[test]
fn native_resets_start_where_gymnasiums_do() {
    let Some(python) = gym_python() else { return };
    for id in [
        "Pendulum-v1",
        "MountainCarContinuous-v0",
        "InvertedPendulum-v5",
        "InvertedDoublePendulum-v5",
    ] {
        let code = format!(
            "import gymnasium as gym, numpy as np\n\
             env = gym.make('{id}')\n\
             for s in {SEEDS:?}:\n\
             \x20   obs, _ = env.reset(seed=s)\n\
             \x20   print(' '.join(str(int(v)) for v in obs.astype(np.float32).view(np.uint32)))\n"
        );
        let want = python_lines(&python, &code);
        let mut env = firmware_sim::make(id).unwrap();
        let mut obs = vec![0.0f32; env.spec().obs_dim];
        for (seed, line) in SEEDS.iter().zip(&want) {
            env.reset(*seed, &mut obs).unwrap();
            let got: Vec<String> = obs.iter().map(|v| v.to_bits().to_string()).collect();
            assert_eq!(
                got.join(" "),
                *line,
                "{id} reset(seed={seed}): native {obs:?}"
            );
        }
    }
}
