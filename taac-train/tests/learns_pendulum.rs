//! A learning claim CI checks: TAAC and SAC learn Pendulum-v1 at a budget CI
//! can afford, and TAAC repeats where SAC cannot.
//!
//! The protocol: 1.5e4 frames of the simple-control preset with `lr=1e-3`,
//! `initial_collect_steps=1000`, (64, 64) networks, mini-batches of 64 and f32 products
//! (the same numbers on every machine of one instruction set), the final greedy
//! evaluation over 10 episodes, seeds 0, 1, 2. Measured on this project's machine
//! (seeds 0 to 4, docs/engineering.md "Testing"):
//!
//! | method | final greedy return, seeds 0..4 | repeat ratio |
//! |---|---|---|
//! | TAAC | -144.1, -139.6, -167.1, -152.7, -109.7 | 0.19 to 0.51 |
//! | SAC | -146.6, -140.8, -167.7, -159.1, -108.5 | 0 |
//!
//! A uniform random policy scores about -1 200 and an untrained network about -1 300
//! (the first evaluation): the bar of -300 per seed is 130 above the worst seed
//! measured and 900 above not learning. TAAC's greedy repeat ratio must be at least 0.1
//! on every seed (SAC's is 0 by construction). About 11 s per TAAC run and 4 s per SAC
//! run here.

use taac_test_support::cli;

const BAR: f64 = -300.0;

fn learn(method: &str, seed: u64) -> (f64, f64) {
    let dir = cli::scratch(&format!("learns-{method}-{seed}"));
    let out = dir.join("run");
    let seed = seed.to_string();
    let result = cli::run(
        env!("CARGO_BIN_EXE_taac-train"),
        &[
            "train",
            "--plant",
            "Pendulum-v1",
            "--method",
            method,
            "--seed",
            &seed,
            "--frames",
            "15000",
            "--set",
            "lr=1e-3",
            "--set",
            "initial_collect_steps=1000",
            "--set",
            "hidden=64,64",
            "--set",
            "mini_batch_size=64",
            "--set",
            "eval_interval=5000",
            "--set",
            "eval_episodes=10",
            "--set",
            "precision=f32",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    cli::ok(&result);
    let summary = taac_train::rundir::read_summary(&out).expect("a finished run");
    std::fs::remove_dir_all(dir).unwrap();
    (summary.final_return, summary.repeat_ratio)
}

#[test]
fn taac_and_sac_learn_pendulum_and_taac_repeats() {
    for seed in 0..3 {
        let (taac, taac_repeat) = learn("taac", seed);
        let (sac, sac_repeat) = learn("sac", seed);
        eprintln!(
            "seed {seed}: TAAC {taac:.1} (repeat {taac_repeat:.2}), SAC {sac:.1} (repeat {sac_repeat:.2})"
        );
        assert!(taac >= BAR, "TAAC seed {seed}: {taac:.1} < {BAR}");
        assert!(sac >= BAR, "SAC seed {seed}: {sac:.1} < {BAR}");
        assert!(
            taac_repeat >= 0.1,
            "TAAC seed {seed} repeats {taac_repeat:.2}"
        );
        assert!(taac_repeat > sac_repeat, "seed {seed}");
    }
}
