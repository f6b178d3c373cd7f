//! Processor in the loop against software in the loop: the firmware build of
//! `firmware-m4` (its `pil` binary, under QEMU) must run the same episodes as
//! `taac-infer` on the host, tick for tick and bit for bit (IEEE f32 on both, no fused
//! multiply-add, the same libm code), faults and fallbacks included.
//!
//! Needs the firmware built (`firmware-m4/README.md`) and named by `TAAC_PIL_ELF`; CI
//! builds it and sets `TAAC_REQUIRE_PIL`, without which a missing ELF is a visible skip.

#[path = "../../taac-infer/tests/common/mod.rs"]
mod common;
use taac_test_support::skip;

use firmware_sim::conditions::{Conditions, Fault};
use firmware_sim::pil::Target;
use firmware_sim::sil;

#[test]
fn the_target_decides_every_tick_as_the_host_does() {
    let Some(elf) = std::env::var_os("TAAC_PIL_ELF") else {
        skip::skip("TAAC_PIL_ELF names no PIL firmware", "TAAC_REQUIRE_PIL");
        return;
    };
    // a (64, 64) policy with MountainCar's dimensions and bounds
    let mut model = common::random(&common::Shape::mcc(64), 9);
    (model.action_low, model.action_high) = (vec![-1.0], vec![1.0]);
    let bytes = common::bytes(&model);
    for conditions in [
        Conditions::default(),
        Conditions {
            faults: vec![
                Fault::parse("nan:5:9").unwrap(),
                Fault::parse("stuck:20:40").unwrap(),
            ],
            noise: 0.01,
            ..Conditions::default()
        },
    ] {
        let mut env = firmware_sim::make("MountainCarContinuous-v0").unwrap();
        let (host, host_traces) = sil::run_traced(&bytes, env.as_mut(), 2, 7, &conditions).unwrap();
        let mut target = Target::start(std::path::Path::new(&elf), &bytes, 7).unwrap();
        let mut traces = Vec::new();
        let report = sil::closed_loop_with(
            &bytes,
            env.as_mut(),
            2,
            7,
            &conditions,
            &mut target,
            Some(&mut traces),
        )
        .unwrap();
        assert_eq!(report.returns, host.returns, "{conditions:?}");
        assert_eq!(report.fallbacks, host.fallbacks);
        // compared as printed: every value exactly (f32 prints the shortest text that
        // reads back to the same bits), and the NaN readings of the fault equal too
        for (e, (ours, theirs)) in traces.iter().zip(&host_traces).enumerate() {
            assert_eq!(ours.rows.len(), theirs.rows.len(), "episode {e}: ticks");
            for (a, b) in ours.rows.iter().zip(&theirs.rows) {
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "episode {e}");
            }
        }
        if !conditions.faults.is_empty() {
            assert!(
                report.fallbacks >= 4,
                "the NaN readings were refused on the target"
            );
        }
        let instructions = target.instructions_per_decision();
        assert!(
            instructions > 10_000.0,
            "{instructions} instructions per decision"
        );
        // the decision's frames (and the decider's construction) on the target's
        // stack: more than nothing, and inside a small part's RAM
        let stack = target.stack_bytes().unwrap();
        assert!((256..128 * 1024).contains(&stack), "{stack} bytes of stack");
    }
}

/// `run --pil` reports each decision's cost against the control period at a clock, and
/// `--deadline` fails (exit 1) naming the first decision over it.
#[test]
fn run_holds_the_target_to_its_control_period() {
    let Some(elf) = std::env::var_os("TAAC_PIL_ELF") else {
        skip::skip("TAAC_PIL_ELF names no PIL firmware", "TAAC_REQUIRE_PIL");
        return;
    };
    let elf = elf.to_str().unwrap().to_string();
    let dir = taac_test_support::cli::scratch("pil-deadline");
    let policy = common::mcc_file(&dir, 16, 3);
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--policy",
            policy.to_str().unwrap(),
            "--plant",
            "MountainCarContinuous-v0",
            "--episodes",
            "1",
            "--pil",
            &elf,
            "--period",
            "0.02",
        ];
        args.extend_from_slice(extra);
        taac_test_support::cli::run(env!("CARGO_BIN_EXE_firmware-sim"), &args)
    };
    // at 64 MHz a (16, 16) decision takes a small share of 20 ms
    let out = run(&["--deadline", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (mean, max) = (&report["period_share_mean"], &report["period_share_max"]);
    let (mean, max) = (mean.as_f64().unwrap(), max.as_f64().unwrap());
    assert!(0.0 < mean && mean <= max && max < 0.1, "{mean} {max}");
    let most = report["target_instructions_max"].as_f64().unwrap();
    assert_eq!(max, most / (64e6 * 0.02));
    // at 1 kHz a period holds 20 instructions: the first decision is already late
    let out = run(&["--deadline", "--clock-hz", "1e3"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("episode 0 tick 0") && err.contains("--deadline"),
        "{err}"
    );
    // without --deadline the same run is reported, not failed
    let out = run(&["--clock-hz", "1e3"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("real time"));
    std::fs::remove_dir_all(dir).unwrap();
}
