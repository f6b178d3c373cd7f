//! Train briefly, export, inspect, run in the loop; and bad files rejected with the
//! right error. Toy network sizes so that the whole file runs in seconds.

use taac_test_support::skip;

use firmware_sim::sil::{self, SilError};
use taac_infer::{FormatError, Policy};
use taac_train::config::{Hyper, Method};
use taac_train::run::Trainer;

fn trained(plant: &str) -> (Trainer, Vec<u8>) {
    trained_with(plant, Method::Taac)
}

fn trained_with(plant: &str, method: Method) -> (Trainer, Vec<u8>) {
    let mut h = Hyper::preset("simple-control").unwrap();
    for s in [
        "hidden=32,32",
        "mini_batch_size=16",
        "initial_collect_steps=200",
    ] {
        h.set(s).unwrap();
    }
    let mut t = Trainer::new(plant, method, h, 11).unwrap();
    while t.frames < 600 {
        t.step().unwrap();
    }
    let (bytes, parity) = taac_train::export::export_checked(
        &t.learner,
        plant,
        taac_train::export::FileOptions::F32,
        1000,
        3,
    )
    .unwrap();
    assert!(parity.passed(), "{parity:?}");
    (t, bytes)
}

/// The SIL harness's returns are the trainer's greedy returns (f32 against the
/// trainer's own f32 networks: equal up to summation order).
fn assert_same_returns(sil: &[f64], trainer: &[f64]) {
    assert_eq!(sil.len(), trainer.len());
    for (sil, ours) in sil.iter().zip(trainer) {
        assert!(
            (sil - ours).abs() <= 1e-3 * ours.abs().max(1.0),
            "SIL {sil} vs trainer {ours}"
        );
    }
}

/// Every tick of the loop's episodes is the trainer's: the same number of ticks, the
/// same command (within f32 summation order) and the same decision to repeat or act.
fn assert_same_ticks(traces: &[firmware_sim::trace::Trace], eval: &taac_train::run::Evaluation) {
    assert_eq!(traces.len(), eval.ticks.len());
    for (e, (trace, ticks)) in traces.iter().zip(&eval.ticks).enumerate() {
        assert_eq!(trace.rows.len(), ticks.len(), "episode {e}: ticks");
        for (row, (action, repeated)) in trace.rows.iter().zip(ticks) {
            let step = row.step;
            for (sil, ours) in row.command.iter().zip(action) {
                assert!(
                    (sil - ours).abs() <= 1e-5,
                    "episode {e}, tick {step}: SIL {sil} vs trainer {ours}"
                );
            }
            let switched = row.decision.map(|d| d.0);
            assert_eq!(
                switched,
                Some(!repeated),
                "episode {e}, tick {step}: the decision"
            );
        }
    }
}

#[test]
fn the_loop_reproduces_the_trainers_greedy_returns() {
    let (mut trainer, bytes) = trained("Pendulum-v1");
    let policy = Policy::from_bytes(&bytes).unwrap();
    assert_eq!(policy.model().obs_dim, 3);
    let mut env = firmware_sim::make("Pendulum-v1").unwrap();
    let report = sil::run(&bytes, env.as_mut(), 5, 100).unwrap();
    let eval = trainer.evaluate_from(100, 5).unwrap();
    assert_same_returns(&report.returns, &eval.returns);
    assert!((report.repeat_ratio - eval.repeat_ratio).abs() < 1e-3);
    assert_eq!(report.fallbacks, 0);
    assert_eq!(report.flash_bytes, bytes.len());
    // Pendulum's criterion is a return of at least -200
    for (won, ret) in report.successes.iter().zip(&report.returns) {
        assert_eq!(*won, *ret >= -200.0);
    }

    // the traced run is the same run, tick by tick
    let conditions = firmware_sim::conditions::Conditions::default();
    let (traced, traces) = sil::run_traced(&bytes, env.as_mut(), 5, 100, &conditions).unwrap();
    assert_eq!(traced.returns, report.returns);
    for (trace, (&ret, &steps)) in traces.iter().zip(report.returns.iter().zip(&report.steps)) {
        assert_eq!(trace.rows.len(), steps as usize);
        let sum: f64 = trace.rows.iter().map(|r| r.reward).sum();
        assert!((sum - ret).abs() < 1e-9);
        for r in &trace.rows {
            assert_eq!(r.reading, r.obs, "ideal sensors");
            assert_eq!(r.applied, r.command, "ideal actuators");
            assert!(r.decision.is_some());
        }
    }
    // and the trainer's episodes, action for action and switch for switch
    assert_same_ticks(&traces, &eval);
    let later = || traces.iter().flat_map(|t| &t.rows[1..]);
    let repeats = later().filter(|r| r.decision.is_some_and(|d| !d.0)).count();
    let ratio = repeats as f64 / later().count() as f64;
    assert!((ratio - report.repeat_ratio).abs() < 1e-12);
}

/// Trains `method` briefly and runs three traced episodes of its file in the loop, whose
/// returns and repeat ratio must be the trainer's; returns them with the file's rule.
fn in_the_loop(method: Method) -> (sil::Report, Vec<firmware_sim::trace::Trace>, String) {
    let (mut trainer, bytes) = trained_with("Pendulum-v1", method);
    let policy = Policy::from_bytes(&bytes).unwrap();
    let rule = policy.model().switching.to_string();
    let mut env = firmware_sim::make("Pendulum-v1").unwrap();
    let conditions = firmware_sim::conditions::Conditions::default();
    let (report, traces) = sil::run_traced(&bytes, env.as_mut(), 3, 100, &conditions).unwrap();
    let eval = trainer.evaluate_from(100, 3).unwrap();
    assert_same_returns(&report.returns, &eval.returns);
    assert!((report.repeat_ratio - eval.repeat_ratio).abs() < 1e-12);
    assert_same_ticks(&traces, &eval);
    (report, traces, rule)
}

#[test]
fn a_policy_that_holds_its_actions_runs_in_the_loop_as_in_the_trainer() {
    // SAC-Nrep: the file's rule holds each action 3 ticks; decisions at ticks 0, 3, ...
    let (report, traces, rule) = in_the_loop(Method::SacNrep);
    assert_eq!(rule, "hold 3");
    // 66 of the 199 ticks after the first decide in a 200-tick episode
    assert!((report.repeat_ratio - 133.0 / 199.0).abs() < 1e-12);
    for row in &traces[0].rows {
        let (switched, q0, _) = row.decision.unwrap();
        assert_eq!(switched, row.step % 3 == 0, "tick {}", row.step);
        assert_eq!(q0.is_nan(), row.step % 3 != 0, "held ticks run no network");
    }
}

#[test]
fn a_policy_that_picks_its_holds_runs_in_the_loop_as_in_the_trainer() {
    // SAC-Krep: the file's 3-head critic picks each hold of 1 to 3 ticks
    let (_, traces, rule) = in_the_loop(Method::SacKrep);
    assert_eq!(rule, "count 3");
    let mut since = 0;
    for row in &traces[0].rows {
        let (switched, q0, q1) = row.decision.unwrap();
        assert!(q0.is_nan(), "a count rule values no repeat");
        if switched {
            assert!(q1.is_finite());
            since = 0;
        } else {
            since += 1;
            assert!(since < 3, "a hold of at most 3 ticks (tick {})", row.step);
        }
    }
}

#[test]
fn a_policy_with_a_learned_switch_runs_in_the_loop_as_in_the_trainer() {
    // SAC-Hybrid: the actor's own switch head decides, the critics only report
    let (report, traces, rule) = in_the_loop(Method::SacHybrid);
    assert_eq!(rule, "gate");
    assert!(
        report.repeat_ratio > 0.0,
        "an untrained gate repeats sometimes"
    );
    for row in &traces[0].rows {
        let (_, q0, q1) = row.decision.unwrap();
        assert!(q0.is_finite() && q1.is_finite(), "both values as telemetry");
    }
}

#[test]
fn corrupt_files_are_rejected_with_the_right_error() {
    let (_, bytes) = trained("MountainCarContinuous-v0");
    let mut env = firmware_sim::make("MountainCarContinuous-v0").unwrap();
    let run = |b: &[u8], env: &mut dyn firmware_sim::Env| sil::run(b, env, 1, 0);
    assert!(run(&bytes, env.as_mut()).is_ok());
    // truncated
    let cut = &bytes[..bytes.len() / 2];
    assert_eq!(
        run(cut, env.as_mut()).unwrap_err(),
        SilError::Format(FormatError::Truncated)
    );
    // a flipped byte in the weights
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x40;
    assert!(matches!(
        run(&flipped, env.as_mut()),
        Err(SilError::Format(FormatError::Checksum { .. }))
    ));
    // a version this build does not read (the previous one)
    let mut version = bytes.clone();
    version[4] = 1;
    assert_eq!(
        run(&version, env.as_mut()).unwrap_err(),
        SilError::Format(FormatError::UnsupportedVersion { found: 1 })
    );
    // the right file for the wrong plant
    let mut pendulum = firmware_sim::make("Pendulum-v1").unwrap();
    let err = run(&bytes, pendulum.as_mut()).unwrap_err();
    assert!(
        matches!(
            err,
            SilError::Dims {
                plant: "Pendulum-v1",
                policy_obs: 2,
                plant_obs: 3,
                ..
            }
        ),
        "{err}"
    );
    // not a policy at all
    assert!(matches!(
        run(b"hello world", env.as_mut()),
        Err(SilError::Format(FormatError::BadMagic { .. }))
    ));
}

#[test]
fn faults_fall_back_to_holding_the_last_command_and_are_counted() {
    use firmware_sim::conditions::{Conditions, Fault};
    let (_, bytes) = trained("Pendulum-v1");
    let mut env = firmware_sim::make("Pendulum-v1").unwrap();
    let conditions = Conditions {
        noise: 0.01,
        delay: 1,
        faults: vec![
            Fault::parse("nan:10:20").unwrap(),
            Fault::parse("inf:30:35").unwrap(),
            Fault::parse("dropout:40:60").unwrap(),
        ],
        ..Conditions::default()
    };
    let report = sil::run_under(&bytes, env.as_mut(), 3, 0, &conditions).unwrap();
    assert_eq!(
        report.fallbacks,
        3 * (10 + 5),
        "non-finite readings fall back; stale ones do not"
    );
    assert!(report.returns.iter().all(|r| r.is_finite()));
}

#[test]
fn an_interrupted_run_resumes_from_its_checkpoint() {
    let mut h = Hyper::preset("simple-control").unwrap();
    for s in [
        "hidden=16,16",
        "mini_batch_size=8",
        "initial_collect_steps=100",
    ] {
        h.set(s).unwrap();
    }
    let mut t = Trainer::new("Pendulum-v1", Method::Taac, h.clone(), 4).unwrap();
    while t.frames < 300 {
        t.step().unwrap();
    }
    let dir = std::env::temp_dir().join(format!("taac-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.bin");
    t.save_checkpoint(&path).unwrap();
    let mut resumed = Trainer::new("Pendulum-v1", Method::Taac, h.clone(), 4).unwrap();
    resumed.restore_file(&path).unwrap();
    assert_eq!((resumed.frames, resumed.updates), (t.frames, t.updates));
    // the same networks: the same greedy evaluation
    assert_eq!(
        resumed.evaluate_from(9, 2).unwrap(),
        t.evaluate_from(9, 2).unwrap()
    );
    // an older build's JSON checkpoint, whose learner's fields were flat, whose replay
    // columns held every slot (zeros included) and, older still, no frames column,
    // resumes to the same run
    let mut legacy = serde_json::to_value(t.state()).unwrap();
    let learner = legacy["learner"]["Taac"].as_object_mut().unwrap();
    let actor = learner.remove("actor").unwrap();
    learner.remove("extra");
    for net in ["projection", "trunk"] {
        learner.insert(net.into(), actor[net].clone());
    }
    let capacity = legacy["replay"]["capacity"].as_u64().unwrap() as usize;
    for stream in legacy["replay"]["streams"].as_array_mut().unwrap() {
        for (column, width) in [
            ("obs", 3),
            ("next_obs", 3),
            ("prev_action", 1),
            ("action", 1),
            ("reward", 1),
            ("flags", 1),
        ] {
            let values = stream[column].as_array_mut().unwrap();
            values.resize(capacity * width, serde_json::json!(0));
        }
        stream.as_object_mut().unwrap().remove("frames");
    }
    let json = dir.join("checkpoint.json");
    taac_train::checkpoint::save(&json, &legacy).unwrap();
    let binary = std::fs::metadata(&path).unwrap().len();
    let text = std::fs::metadata(&json).unwrap().len();
    assert!(
        10 * binary < text,
        "binary {binary} B, JSON of every slot {text} B"
    );
    let mut from_json = Trainer::new("Pendulum-v1", Method::Taac, h.clone(), 4).unwrap();
    from_json.restore_file(&json).unwrap();
    assert_eq!(
        from_json.evaluate_from(9, 2).unwrap(),
        t.evaluate_from(9, 2).unwrap()
    );
    // the two go on alike: their next checkpoints are the same bytes
    while resumed.frames < 400 {
        resumed.step().unwrap();
        from_json.step().unwrap();
    }
    assert_eq!(resumed.updates, t.updates + 100);
    let (a, b) = (dir.join("a.bin"), dir.join("b.bin"));
    resumed.save_checkpoint(&a).unwrap();
    from_json.save_checkpoint(&b).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // a checkpoint of another method is refused, and so is a damaged one
    let mut sac = Trainer::new("Pendulum-v1", Method::Sac, h.clone(), 4).unwrap();
    let err = sac.restore_file(&path).unwrap_err();
    assert!(
        matches!(err, taac_train::error::Error::BadFile(_)),
        "{err:?}"
    );
    let err = err.to_string();
    assert!(
        err.ends_with("checkpoint.learner has `Taac`, which this run's has not"),
        "{err}"
    );
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[100] ^= 4;
    std::fs::write(&path, &bytes).unwrap();
    let mut fresh = Trainer::new("Pendulum-v1", Method::Taac, h, 4).unwrap();
    let err = fresh.restore_file(&path).unwrap_err().to_string();
    assert!(err.ends_with("its CRC does not match (corrupted)"), "{err}");
    std::fs::write(&json, b"{ not json").unwrap();
    let err = fresh.restore_file(&json).unwrap_err().to_string();
    assert!(err.contains("is not a checkpoint of this run"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bridged_gymnasium_plant_trains_exports_and_runs_in_the_loop() {
    if let Err(e) = firmware_sim::bridge::check() {
        skip::skip(&e.to_string(), "TAAC_REQUIRE_GYM");
        return;
    }
    let plant = "gym:Pendulum-v1";
    let (mut trainer, bytes) = trained(plant);
    let mut env = firmware_sim::make(plant).unwrap();
    let report = sil::run(&bytes, env.as_mut(), 2, 50).unwrap();
    let eval = trainer.evaluate_from(50, 2).unwrap();
    assert_same_returns(&report.returns, &eval.returns);
    assert_eq!(report.steps, [200, 200]);
    assert_eq!(report.success_criterion, "none defined");
}
