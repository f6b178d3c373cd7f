//! A policy trained with bf16 products (AMX tiles, or AVX-512 BF16 vectors) exports the f32 master weights, and the
//! trainer's own evaluation runs the f32 forward pass the file runs: the loop gives the
//! trainer's returns and repeat ratio. Its own process (a test binary of its own),
//! since a process trains in one precision.

use taac_test_support::skip;

use firmware_sim::sil;
use taac_train::config::{Hyper, Method};
use taac_train::nn::gemm::{Backend, Precision};
use taac_train::run::Trainer;

#[test]
fn a_bf16_run_exports_and_runs_in_the_loop_as_the_trainer_evaluates_it() {
    let Ok(backend) = Backend::resolve(Precision::Bf16) else {
        skip::skip(
            "no bf16 unit (AMX tiles or AVX-512 BF16) on this machine",
            "TAAC_REQUIRE_BF16",
        );
        return;
    };
    let mut h = Hyper::preset("simple-control").unwrap();
    // wide enough layers and a tall enough batch (16 segments of 4 rows) for the tiles
    for s in [
        "hidden=64,64",
        "mini_batch_size=16",
        "initial_collect_steps=200",
        "precision=bf16",
    ] {
        h.set(s).unwrap();
    }
    for method in [Method::Taac, Method::Sac] {
        let mut t = Trainer::new("Pendulum-v1", method, h.clone(), 5).unwrap();
        assert_eq!(t.backend, backend);
        while t.frames < 700 {
            t.step().unwrap();
        }
        let (bytes, parity) = taac_train::export::export_checked(
            &t.learner,
            "Pendulum-v1",
            taac_train::export::FileOptions::F32,
            1000,
            3,
        )
        .unwrap();
        assert!(parity.passed(), "{method:?}: {parity:?}");
        let mut env = firmware_sim::make("Pendulum-v1").unwrap();
        let report = sil::run(&bytes, env.as_mut(), 4, 100).unwrap();
        let eval = t.evaluate_from(100, 4).unwrap();
        for (sil, ours) in report.returns.iter().zip(&eval.returns) {
            assert!(
                (sil - ours).abs() <= 1e-3 * ours.abs().max(1.0),
                "{method:?}: SIL {sil} vs trainer {ours}"
            );
        }
        // the trainer's networks sum in faer's order and the file's in the plain loop's
        // (taac-infer's kernels), so a near-tie between the two values can fall either
        // way: at most two of the ~800 switches may differ (bf16-rounded weights in the
        // file would move many more, and the returns above)
        assert!(
            (report.repeat_ratio - eval.repeat_ratio).abs() < 3e-3,
            "{method:?}: repeat ratio SIL {} vs trainer {}",
            report.repeat_ratio,
            eval.repeat_ratio
        );
    }
}
