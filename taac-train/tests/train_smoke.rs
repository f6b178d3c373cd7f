//! The training loop end to end at toy sizes (seconds, not minutes): every method
//! collects, updates and evaluates on a real plant without error. Learning results are
//! measured by the runs in docs/results.md, not here.

use rand::SeedableRng;
use taac_infer::format::Switching;
use taac_infer::format::WeightEncoding;
use taac_train::config::{Hyper, Method};
use taac_train::run::{Learner, Trainer};

fn tiny() -> Hyper {
    let mut h = Hyper::preset("simple-control").unwrap();
    for s in [
        "hidden=16,16",
        "mini_batch_size=8",
        "initial_collect_steps=100",
        "eval_episodes=2",
        "replay_size=1000",
    ] {
        h.set(s).unwrap();
    }
    h
}

#[test]
fn every_method_runs_on_pendulum() {
    for (name, method) in Method::ALL {
        let mut t = Trainer::new("Pendulum-v1", method, tiny(), 3).unwrap();
        while t.frames < 400 {
            t.step().unwrap();
        }
        assert_eq!(t.frames, 400, "{name}");
        // the updates' statistics, for metrics.csv: every update counted once, finite
        // where the method has the quantity and NaN where it has none
        let (stats, n) = t.take_update_stats().unwrap();
        assert_eq!(n, t.updates, "{name}");
        assert!(t.take_update_stats().is_none(), "{name}: taken");
        let s = [
            stats.critic_loss,
            stats.actor_loss,
            stats.alpha,
            stats.entropy,
            stats.q,
        ];
        assert!(s.iter().all(|v| v.is_finite()), "{name}: {stats:?}");
        let second_stage = !matches!(method, Method::Sac | Method::SacEz | Method::SacNrep);
        assert_eq!(
            stats.switch_alpha.is_finite(),
            second_stage,
            "{name}: {stats:?}"
        );
        let eval = t.evaluate(2).unwrap();
        assert_eq!(eval.returns.len(), 2);
        // Pendulum's reward is in [-(pi^2 + 0.1 * 8^2 + 0.001 * 2^2), 0] per step, and 0
        // only upright, at rest, with no torque: 200 steps of it
        let worst = -200.0 * (std::f64::consts::PI.powi(2) + 6.4 + 0.004);
        assert!(
            eval.returns.iter().all(|r| (worst..0.0).contains(r)),
            "{name}: {:?}",
            eval.returns
        );
        assert_ne!(
            eval.returns[0], eval.returns[1],
            "{name}: two episode seeds"
        );
        // greedy evaluation is deterministic: the same episodes give the same returns
        // and ticks, and evaluating changed nothing in the run
        assert_eq!(t.evaluate(2).unwrap(), eval, "{name}");
        assert!((0.0..=1.0).contains(&eval.repeat_ratio));
        match method {
            Method::SacNrep => {
                // holds of 3 frames: 67 rows per 200-frame episode (the last one of 2
                // frames); training starts after row 100, at frame 299, so the rows
                // 101..=134 of the second episode each get their update
                assert_eq!(t.updates, 34, "{name}: one update per stored row");
                // decisions at frames 0, 3, ..., 198: 66 of the 199 frames after the
                // first decide, the others repeat
                assert!(
                    (eval.repeat_ratio - 133.0 / 199.0).abs() < 1e-12,
                    "{eval:?}"
                );
            }
            Method::SacKrep => {
                assert!((34..=300).contains(&t.updates), "{name}: {}", t.updates);
                assert!(eval.repeat_ratio <= 133.0 / 199.0 + 1e-12, "{eval:?}");
            }
            _ => {
                assert_eq!(
                    t.updates, 300,
                    "{name}: one update per step after the initial collection"
                );
                if method.is_sac() {
                    assert_eq!(eval.repeat_ratio, 0.0, "SAC's greedy policy never repeats");
                }
            }
        }
        assert_eq!(
            t.recent_returns.len(),
            2,
            "{name}: two 200-step episodes finished"
        );
    }
}

#[test]
fn uniform_collection_repeats_about_half_the_time_for_taac() {
    let mut t = Trainer::new("MountainCarContinuous-v0", Method::Taac, tiny(), 1).unwrap();
    for _ in 0..100 {
        t.step().unwrap();
    }
    let share = t.take_rollout_repeat_ratio();
    assert!(
        (0.3..0.7).contains(&share),
        "b ~ U{{0, 1}} before training: {share}"
    );
    assert!(matches!(t.learner, Learner::Taac(_)));
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let run = |seed| {
        let mut t = Trainer::new("Pendulum-v1", Method::Taac, tiny(), seed).unwrap();
        while t.frames < 250 {
            t.step().unwrap();
        }
        t.evaluate(1).unwrap().returns[0]
    };
    assert_eq!(run(5), run(5));
}

#[test]
fn an_exported_policy_decides_as_the_trainer_does() {
    for (plant, method) in [
        ("Pendulum-v1", Method::Taac),
        ("MountainCarContinuous-v0", Method::Taac),
        ("Pendulum-v1", Method::Sac),
        ("MountainCarContinuous-v0", Method::SacEz),
    ] {
        let mut t = Trainer::new(plant, method, tiny(), 2).unwrap();
        while t.frames < 300 {
            t.step().unwrap();
        }
        let (bytes, parity) = taac_train::export::export_checked(
            &t.learner,
            plant,
            taac_train::export::FileOptions::F32,
            1000,
            7,
        )
        .unwrap();
        assert!(parity.decisions >= 1000);
        eprintln!("{plant} {method:?}: {parity:?}");
        assert!(parity.passed(), "{plant} {method:?}: {parity:?}");
        let policy = taac_infer::Policy::from_bytes(&bytes).unwrap();
        assert_eq!(usize::from(policy.model().obs_dim), t.spec().obs_dim);
        let rule = if method.is_sac() {
            Switching::Always
        } else {
            Switching::Critic
        };
        assert_eq!(policy.model().switching, rule);
        if method.is_sac() {
            assert_eq!(
                parity.near_ties + parity.switch_mismatches,
                0,
                "SAC always acts"
            );
        }
    }
}

#[test]
fn held_actions_are_macro_transitions_and_both_held_methods_export() {
    let mut t = Trainer::new("Pendulum-v1", Method::SacNrep, tiny(), 4).unwrap();
    while t.frames < 300 {
        t.step().unwrap();
    }
    let rollout = t.take_rollout_repeat_ratio();
    assert!(
        (rollout - 2.0 / 3.0).abs() < 0.01,
        "two of three frames held: {rollout}"
    );
    let (bytes, parity) = taac_train::export::export_checked(
        &t.learner,
        "Pendulum-v1",
        taac_train::export::FileOptions::F32,
        1000,
        7,
    )
    .unwrap();
    assert!(
        parity.passed() && parity.switch_mismatches == 0,
        "{parity:?}"
    );
    assert!(parity.max_action_diff < 1e-5, "{parity:?}");
    let policy = taac_infer::Policy::from_bytes(&bytes).unwrap();
    assert_eq!(policy.model().switching, Switching::Hold(3));
    // SAC-Krep's counts: anywhere in 1..=3 frames, the rollout sampling them
    let mut t = Trainer::new("Pendulum-v1", Method::SacKrep, tiny(), 4).unwrap();
    while t.frames < 600 {
        t.step().unwrap();
    }
    let rollout = t.take_rollout_repeat_ratio();
    // the count policy at the start of an episode, sampled as the rollout samples it
    let mut actor = t.learner.workspace();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
    let mut counts = [0usize; 4];
    let (obs, prev) = ([1.0f32, 0.0, 0.0], [0.0f32]);
    for _ in 0..3000 {
        let at = taac_train::act::Situation {
            obs: &obs,
            prev: &prev,
            mode: taac_train::act::Mode::Sampled,
        };
        let choice = t.learner.choose(&mut actor, at, &mut rng);
        counts[choice.hold] += 1;
    }
    // near-equal values at first: counts 1, 2 and 3 a third each (5 standard
    // deviations of 3 000 draws: +-0.043), so half the rollout's frames repeat (a hold
    // of k frames repeats k - 1 of them: 3 of the 6 frames of holds of 1, 2 and 3)
    for (k, &n) in counts.iter().enumerate().skip(1) {
        let share = n as f64 / 3000.0;
        assert!((0.29..0.377).contains(&share), "count {k}: {counts:?}");
    }
    assert!(
        (rollout - 0.5).abs() < 0.06,
        "rollout repeat ratio {rollout}"
    );
    // and its file carries the count rule, with the count temperature
    let (bytes, parity) = taac_train::export::export_checked(
        &t.learner,
        "Pendulum-v1",
        taac_train::export::FileOptions::F32,
        1000,
        7,
    )
    .unwrap();
    assert!(parity.passed(), "{parity:?}");
    let policy = taac_infer::Policy::from_bytes(&bytes).unwrap();
    assert_eq!(policy.model().switching, Switching::Count(3));
    let Learner::Sac(sac) = &t.learner else {
        panic!("a SAC learner")
    };
    assert_eq!(policy.model().switch_alpha, sac.repeat_alpha.alphas()[0]);
}

#[test]
fn the_hybrid_switch_starts_near_a_coin_toss_and_exports_as_a_gate() {
    let mut t = Trainer::new("Pendulum-v1", Method::SacHybrid, tiny(), 5).unwrap();
    while t.frames < 600 {
        t.step().unwrap();
    }
    // logits near 0 at initialisation: about half the rollout steps repeat
    let rollout = t.take_rollout_repeat_ratio();
    assert!((0.35..0.65).contains(&rollout), "{rollout}");
    let Learner::Hybrid(hybrid) = &t.learner else {
        panic!("a SAC-Hybrid learner")
    };
    // its file decides as the trainer does: the same switches, actions within 1e-5
    let (bytes, parity) = taac_train::export::export_checked(
        &t.learner,
        "Pendulum-v1",
        taac_train::export::FileOptions::F32,
        1000,
        7,
    )
    .unwrap();
    assert!(parity.passed(), "{parity:?}");
    let policy = taac_infer::Policy::from_bytes(&bytes).unwrap();
    assert!(matches!(policy.model().switching, Switching::Gate(_)));
    assert_eq!(policy.model().switch_alpha, hybrid.core.alpha.alphas()[1]);
    // an action longer than the observation cannot ride in the projection
    let mut config = hybrid.config.clone();
    (config.common.obs_dim, config.common.act_dim) = (1, 2);
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
    let short = Learner::Hybrid(Box::new(taac_train::learner::hybrid::Hybrid::new(
        config, &mut rng,
    )));
    let why = taac_train::export::supported(&short).unwrap_err();
    assert!(
        matches!(&why, taac_train::error::Error::Unsupported(m) if m.contains("longer than its observation")),
        "{why}"
    );
}

#[test]
fn sac_ez_explores_from_the_end_of_the_collection_as_its_schedule_says() {
    // a collection as long as the annealing, as in simple-control (1e4 frames each):
    // 1 000 frames, then epsilon from 1 to 0.01 over the next 1 000
    let mut h = tiny();
    h.set("initial_collect_steps=1000").unwrap();
    h.set("ez_epsilon_frames=1000").unwrap();
    let mut t = Trainer::new("Pendulum-v1", Method::SacEz, h, 4).unwrap();
    let window = |t: &mut Trainer, until: u64| {
        t.take_rollout_repeat_ratio();
        while t.frames < until {
            t.step().unwrap();
        }
        t.take_rollout_repeat_ratio()
    };
    window(&mut t, 1000);
    // epsilon 1 to 0.8: nearly every step is in an option of zeta(2) length (mean about
    // 4 frames at Pendulum's 200-frame cap), so about 3 steps in 4 continue one (fewer
    // where an episode's end cuts an option short); a schedule already at its floor
    // gives 0 here
    let early = window(&mut t, 1200);
    // epsilon at its 0.01 floor: SAC's own policy, which switches at every step, acts
    // almost always (about 3 % of steps continue an option; a window of 4 000 frames,
    // since one long option of the heavy tail alone moves a short one by 0.05)
    window(&mut t, 2000);
    let late = window(&mut t, 6000);
    assert!(
        early > 0.4,
        "rollout repeat ratio {early} with epsilon near 1"
    );
    assert!(
        late < 0.12,
        "rollout repeat ratio {late} with epsilon at 0.01"
    );
    // the policy's own steps never repeat: SAC (without EZ) shows the floor
    let mut sac = Trainer::new("Pendulum-v1", Method::Sac, tiny(), 4).unwrap();
    window(&mut sac, 200);
    assert_eq!(window(&mut sac, 400), 0.0);
}

/// A TAAC-family run of `method` on Pendulum, trained 300 frames.
fn taac_run(method: Method, seed: u64) -> Trainer {
    let mut t = Trainer::new("Pendulum-v1", method, tiny(), seed).unwrap();
    while t.frames < 300 {
        t.step().unwrap();
    }
    t
}

#[test]
fn the_parity_check_fails_on_any_difference_between_file_and_networks() {
    let plant = "Pendulum-v1";
    let check = |t: &Trainer, bytes: &[u8]| {
        taac_train::export::check_parity(&t.learner, bytes, plant, 1000, 7).unwrap()
    };
    // both ablations export, and their files pass
    let one = taac_run(Method::Taac1td, 11);
    let many = taac_run(Method::TaacNtd, 12);
    let mut files = Vec::new();
    for t in [&one, &many] {
        let (bytes, parity) = taac_train::export::export_checked(
            &t.learner,
            plant,
            taac_train::export::FileOptions::F32,
            1000,
            7,
        )
        .unwrap();
        assert!(parity.passed(), "{:?}: {parity:?}", t.method);
        assert_eq!(
            check(t, &bytes),
            parity,
            "the check of the written file is the export's"
        );
        files.push(bytes);
    }
    // one run's file against the other run's networks (TAAC-1td's and TAAC-Ntd's
    // swapped): fails both ways
    assert!(!check(&one, &files[1]).passed());
    assert!(!check(&many, &files[0]).passed());
    // one weight of the file moved by 1e-3 (the file re-encoded, so re-sealed): fails
    let spec = one.spec().clone();
    let mut model = taac_train::export::to_model(&one.learner, &spec).unwrap();
    model.actor.mean.weight[0] += 1e-3;
    let view = model.map(&|v: &Vec<f32>| taac_infer::format::F32Slice(v));
    let unknown = |w| taac_infer::format::Wiring::unknown(w);
    let moved = taac_infer::format::encode_to_vec(&view, &unknown(WeightEncoding::F32)).unwrap();
    let parity = check(&one, &moved);
    assert!(!parity.passed(), "a moved weight: {parity:?}");
    // f16 and int8 files of the same networks pass within their quantisation bound, and
    // an int8 file with that weight moved by 1e-3 fails: the bound is not slack enough to
    // hide it
    for w in [WeightEncoding::F16, WeightEncoding::Int8] {
        let file = taac_train::export::FileOptions {
            weights: w,
            method: "taac-1td",
        };
        let (bytes, parity) =
            taac_train::export::export_checked(&one.learner, "Pendulum-v1", file, 1000, 7).unwrap();
        assert!(parity.passed(), "{w}: {parity:?}");
        assert!(
            parity.max_action_bound > 0.0 && parity.switch_agreement() > 0.9,
            "{w}: {parity:?}"
        );
        assert_eq!(taac_infer::Policy::from_bytes(&bytes).unwrap().weights(), w);
    }
    let moved =
        taac_infer::format::encode_quantized(&view, &unknown(WeightEncoding::Int8)).unwrap();
    let parity = check(&one, &moved);
    assert!(!parity.passed(), "a moved weight in int8: {parity:?}");
    // one bias of the trainer's actor moved after the export: fails
    let mut changed = taac_run(Method::Taac1td, 11);
    let Learner::Taac(taac) = &mut changed.learner else {
        panic!("a TAAC learner")
    };
    taac.actor.layers[0].b[0] += 1e-3;
    let parity = check(&changed, &files[0]);
    assert!(!parity.passed(), "a moved bias: {parity:?}");
}

/// Builds before the binary checkpoint wrote a learner's state as flat JSON: SAC's
/// `log_alpha` a number and its count temperature as `log_alpha_repeat` and
/// `repeat_alpha_opt` beside it, SAC-Hybrid's without an `extra` (TAAC's two actor
/// networks are flattened in the end-to-end resume test). Such a checkpoint resumes to
/// the same run as the binary checkpoint saved with it.
#[test]
fn a_flat_json_checkpoint_of_an_older_build_resumes_for_the_sac_family() {
    let dir = std::env::temp_dir().join(format!("taac-flat-json-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (method, variant) in [(Method::SacKrep, "Sac"), (Method::SacHybrid, "Hybrid")] {
        let mut t = Trainer::new("Pendulum-v1", method, tiny(), 5).unwrap();
        while t.frames < 300 {
            t.step().unwrap();
        }
        let mut json = serde_json::to_value(t.state()).unwrap();
        let state = json["learner"][variant].as_object_mut().unwrap();
        let extra = state.remove("extra").unwrap();
        if variant == "Sac" {
            let log_alpha = state["log_alpha"][0].clone();
            state.insert("log_alpha".into(), log_alpha);
            state.insert("log_alpha_repeat".into(), extra["log_alpha"][0].clone());
            state.insert("repeat_alpha_opt".into(), extra["opt"].clone());
        }
        let (binary, flat) = (dir.join("checkpoint.bin"), dir.join("checkpoint.json"));
        t.save_checkpoint(&binary).unwrap();
        taac_train::checkpoint::save(&flat, &json).unwrap();
        // resumed from either file, the run's next checkpoint is the same bytes
        let next = [&binary, &flat].map(|file| {
            let mut resumed = Trainer::new("Pendulum-v1", method, tiny(), 5).unwrap();
            resumed.restore_file(file).unwrap();
            let again = file.with_extension("again");
            resumed.save_checkpoint(&again).unwrap();
            std::fs::read(&again).unwrap()
        });
        assert!(next[0] == next[1], "{variant}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
