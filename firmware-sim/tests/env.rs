//! The `Env` contract, the same for every plant: seeding, scaling, time limits, errors.

use firmware_sim::{EnvError, make};

#[test]
fn the_same_seed_gives_the_same_episode_and_another_seed_another() {
    for (name, _) in firmware_sim::list() {
        let run = |seed| {
            let mut env = make(name).unwrap();
            let mut obs = vec![0.0f32; env.spec().obs_dim];
            env.reset(seed, &mut obs).unwrap();
            let mut trace = obs.clone();
            for t in 0..20 {
                let a = vec![((t as f32) * 0.37).sin(); env.spec().act_dim()];
                let step = env.step(&a, &mut obs).unwrap();
                trace.extend_from_slice(&obs);
                trace.push(step.reward as f32);
                if step.terminated {
                    break;
                }
            }
            trace
        };
        assert_eq!(run(3), run(3), "{name}");
        assert_ne!(run(3), run(4), "{name}");
    }
}

#[test]
fn bad_actions_and_buffers_are_typed_errors_that_change_nothing() {
    let mut env = make("Pendulum-v1").unwrap();
    let mut obs = [0.0f32; 3];
    assert_eq!(env.step(&[0.0], &mut obs), Err(EnvError::NeedsReset));
    env.reset(1, &mut obs).unwrap();
    let start = obs;
    assert_eq!(
        env.step(&[0.0, 0.0], &mut obs),
        Err(EnvError::ActionLength {
            plant: "Pendulum-v1",
            expected: 1,
            found: 2
        })
    );
    let err = env.step(&[f32::NAN], &mut obs).unwrap_err();
    assert_eq!(err.to_string(), "action element 0 is not finite (NaN)");
    assert!(matches!(
        env.step(&[f32::INFINITY], &mut obs),
        Err(EnvError::NonFiniteAction { .. })
    ));
    let mut short = [0.0f32; 2];
    assert!(matches!(
        env.step(&[0.0], &mut short),
        Err(EnvError::ObsBufferLength {
            expected: 3,
            found: 2,
            ..
        })
    ));
    assert!(matches!(
        env.reset(1, &mut short),
        Err(EnvError::ObsBufferLength { .. })
    ));
    assert_eq!(obs, start, "a refused step must not touch the observation");
    // and the state did not move: the next valid step equals a fresh env's first step
    let mut twin = make("Pendulum-v1").unwrap();
    let mut twin_obs = [0.0f32; 3];
    twin.reset(1, &mut twin_obs).unwrap();
    assert_eq!(env.step(&[0.5], &mut obs), twin.step(&[0.5], &mut twin_obs));
    assert_eq!(obs, twin_obs);
}

#[test]
fn time_limits_truncate_and_then_require_a_reset() {
    for (name, limit) in [
        ("Pendulum-v1", 200),
        ("cartpole-swingup", 1000),
        ("MountainCarContinuous-v0", 999),
    ] {
        let mut env = make(name).unwrap();
        let mut obs = vec![0.0f32; env.spec().obs_dim];
        env.reset(0, &mut obs).unwrap();
        for t in 1..=limit {
            let step = env.step(&[0.0], &mut obs).unwrap();
            assert!(!step.terminated, "{name} step {t}");
            assert_eq!(step.truncated, t == limit, "{name} step {t}");
        }
        assert_eq!(env.step(&[0.0], &mut obs), Err(EnvError::NeedsReset));
    }
}

#[test]
fn actions_in_unit_range_are_scaled_to_the_actuator_and_clipped_outside() {
    // Pendulum's torque is +-2: a = 0.5 is 1 N m. Compare with the same torque applied
    // through the plant directly.
    use firmware_sim::env::{Env, Episode, Plant};
    use firmware_sim::plants::Pendulum;
    let mut env = Episode::new(Pendulum::new());
    let mut obs = [0.0f32; 3];
    env.start_from(&[0.3, 0.1], &mut obs).unwrap();
    env.step(&[0.5], &mut obs).unwrap();
    let mut direct = Pendulum::new();
    direct.set_state(&[0.3, 0.1]);
    direct.step(&[1.0]);
    assert_eq!(env.plant().state(), direct.state());
    // beyond the unit range the action is clipped to the actuator's limit
    env.start_from(&[0.3, 0.1], &mut obs).unwrap();
    env.step(&[7.0], &mut obs).unwrap();
    direct.set_state(&[0.3, 0.1]);
    direct.step(&[2.0]);
    assert_eq!(env.plant().state(), direct.state());
}

#[test]
fn reset_distributions_follow_the_references() {
    // MountainCar: position ~ U(-0.6, -0.4), velocity 0; Pendulum: theta ~ U(-pi, pi)
    let mut env = make("MountainCarContinuous-v0").unwrap();
    let mut obs = [0.0f32; 2];
    let mut lo = f32::MAX;
    let mut hi = f32::MIN;
    for seed in 0..2000 {
        env.reset(seed, &mut obs).unwrap();
        assert_eq!(obs[1], 0.0);
        lo = lo.min(obs[0]);
        hi = hi.max(obs[0]);
    }
    assert!(
        (-0.6..-0.599).contains(&lo) && hi < -0.4 && hi > -0.401,
        "{lo} {hi}"
    );
    let mut env = make("cartpole-swingup").unwrap();
    let mut obs = [0.0f32; 5];
    env.reset(5, &mut obs).unwrap();
    assert!(
        obs[1] < -0.99,
        "swing-up starts hanging down: cos = {}",
        obs[1]
    );
    let mut env = make("cartpole-balance").unwrap();
    env.reset(5, &mut obs).unwrap();
    assert!(obs[1] > 0.99, "balance starts upright: cos = {}", obs[1]);
}
