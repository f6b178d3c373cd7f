//! The `firmware-sim` command as a user runs it: every subcommand's `--help`, the
//! reports and traces, and a one-line error with exit status 2 for each kind of bad input.

use taac_test_support::cli;
#[path = "../../taac-infer/tests/common/mod.rs"]
mod common;

use cli::{assert_bad_input, scratch};
use std::path::{Path, PathBuf};
use std::process::Output;

fn firmware_sim(args: &[&str]) -> Output {
    cli::run(env!("CARGO_BIN_EXE_firmware-sim"), args)
}

/// A random policy with MountainCarContinuous' dimensions and actuator bounds.
fn mcc_policy(dir: &Path) -> PathBuf {
    common::mcc_file(dir, 16, 5)
}

#[test]
fn every_subcommand_has_help() {
    for sub in [
        &["--help"][..],
        &["plants", "--help"],
        &["inspect", "--help"],
        &["run", "--help"],
    ] {
        let out = firmware_sim(sub);
        assert!(out.status.success(), "{sub:?}");
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

#[test]
fn plants_and_inspect_print_json() {
    let out = firmware_sim(&["plants", "--json"]);
    let plants: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(plants["schema"], "taac.plants/1");
    let mcc = plants["plants"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "MountainCarContinuous-v0")
        .expect("MountainCar is listed");
    // what a firmware wires: dimensions, labels, ranges, period, time limit, success
    assert_eq!(
        (mcc["obs_dim"].clone(), mcc["act_dim"].clone()),
        (2.into(), 1.into())
    );
    assert_eq!(
        mcc["obs_labels"],
        serde_json::json!(["car position", "car velocity"])
    );
    assert_eq!(
        (mcc["dt"].clone(), mcc["max_steps"].clone()),
        (1.0.into(), 999.into())
    );
    assert_eq!(mcc["success"], "reached the goal");
    assert_eq!(mcc["action_low"], serde_json::json!([-1.0]));

    let dir = scratch("inspect");
    let policy = mcc_policy(&dir);
    let out = firmware_sim(&["inspect", policy.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["obs_dim"], 2);
    assert_eq!(info["format_version"], taac_infer::format::FORMAT_VERSION);
    assert_eq!(info["switching"], "critic");
    assert_eq!(info["hidden"], serde_json::json!([16, 16]));
    assert_eq!(info["bytes"], std::fs::metadata(&policy).unwrap().len());
    assert_eq!(info["schema"], "taac.inspect/1");
    // the file as --policy, as run takes it, says the same; both at once is refused
    let flag = firmware_sim(&["inspect", "--policy", policy.to_str().unwrap(), "--json"]);
    assert_eq!(flag.stdout, out.stdout);
    let both = firmware_sim(&["inspect", "--policy", "a.taac", "b.taac"]);
    assert_eq!(both.status.code(), Some(2));
    assert_eq!(
        info["decider_capacities"],
        serde_json::json!({"obs": 2, "act": 1, "hidden": 16})
    );
    std::fs::remove_dir_all(dir).unwrap();

    // a version-5 file that says what it was trained on: the summary says it too, with
    // each channel's label and range and the capacities a firmware must compile in
    let golden = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../taac-infer/tests/data/tiny-int8-v5.taac"
    );
    let out = firmware_sim(&["inspect", golden]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for expected in [
        "policy format version 5, 252 bytes",
        "plant tiny, method taac, control period 0.05 s",
        "networks: int8 weights, hidden (2) relu",
        "position (m)",
        "[-1.2, 0.6]",
        "velocity (m/s)",
        "[-inf, inf]",
        "force (N)",
        "Decider<'_, 2, 1, 2>: 192 bytes of decision state",
        "static mut DECIDER: Decider<'static, 2, 1, 2> = Decider::unbound()",
        "TAAC_PIL_CAPACITIES=2,1,2",
    ] {
        assert!(text.contains(expected), "{expected:?} not in:\n{text}");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&firmware_sim(&["inspect", golden, "--json"]).stdout).unwrap();
    assert_eq!(json["weights"], "int8");
    assert_eq!(json["observations"][1]["label"], "velocity (m/s)");
    assert_eq!(json["observations"][1]["high"], serde_json::Value::Null);
}

#[test]
fn run_reports_and_writes_a_trace_per_episode() {
    let dir = scratch("run");
    let policy = mcc_policy(&dir);
    let traces = dir.join("traces");
    let out = firmware_sim(&[
        "run",
        "--policy",
        policy.to_str().unwrap(),
        "--plant",
        "MountainCarContinuous-v0",
        "--episodes",
        "2",
        "--fault",
        "nan:5:8",
        "--trace",
        traces.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["fallbacks"], 2 * 3);
    assert_eq!(report["conditions"], "fault NaN 5..8");
    assert_eq!(report["mode"], "greedy");
    assert_eq!(report["success_criterion"], "reached the goal");
    assert!(report["multiply_adds_per_decision"].as_u64().unwrap() > 0);
    for (i, steps) in report["steps"].as_array().unwrap().iter().enumerate() {
        let csv = std::fs::read_to_string(traces.join(format!("episode-{i:03}.csv"))).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines.len() as u64,
            steps.as_u64().unwrap() + 1,
            "a header and a line per tick"
        );
        assert!(lines[0].starts_with(
            "step,time (s),obs_0 car position,obs_1 car velocity,reading_0 car position,\
                 reading_1 car velocity,command_0 push force,applied_0 push force,switched"
        ));
        // ticks 5, 6 and 7 read NaN and fell back: no decision, fallback flagged
        let tick5: Vec<&str> = lines[6].split(',').collect();
        assert_eq!(tick5[4..6], ["NaN", "NaN"], "the readings");
        assert_eq!(tick5[8..12], ["", "", "", "1"], "no decision; fallback");
        let png = std::fs::read(traces.join(format!("episode-{i:03}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn run_echoes_its_conditions_and_samples_when_asked() {
    let dir = scratch("sampled");
    let policy = mcc_policy(&dir);
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--policy",
            policy.to_str().unwrap(),
            "--plant",
            "MountainCarContinuous-v0",
            "--episodes",
            "2",
        ];
        args.extend_from_slice(extra);
        cli::ok(&firmware_sim(&args))
    };
    let greedy = run(&["--sensor-noise", "0.1", "--act-delay", "1"]);
    assert!(
        greedy.contains("2 greedy episodes from seed 0\nconditions         noise sd 0.1 (seed 0), command delayed 1 ticks\n"),
        "{greedy}"
    );
    let json = |extra: &[&str]| -> serde_json::Value {
        let mut args = extra.to_vec();
        args.push("--json");
        serde_json::from_str(&run(&args)).unwrap()
    };
    let (a, b) = (json(&["--sampled"]), json(&["--sampled"]));
    assert_eq!(a["mode"], "sampled");
    assert_eq!(
        a["conditions"],
        "ideal (no sensor, actuator or fault model)"
    );
    assert_eq!(a["returns"], b["returns"], "sampling is seeded");
    assert_ne!(
        a["returns"],
        json(&[])["returns"],
        "and differs from greedy"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_input_is_one_line_and_exit_status_2() {
    let dir = scratch("bad");
    let policy = mcc_policy(&dir);
    let p = policy.to_str().unwrap();
    let mcc = "MountainCarContinuous-v0";
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "--policy", p, "--plant", mcc];
        args.extend_from_slice(extra);
        firmware_sim(&args)
    };
    assert_bad_input(&run(&["--fault", "melt:1:2"]), "melt");
    assert_bad_input(&run(&["--episodes", "0"]), "--episodes");
    assert_bad_input(&run(&["--sampled", "--pil", "/no/elf"]), "--sampled");
    assert_bad_input(&run(&["--deadline"]), "--deadline");
    assert_bad_input(&run(&["--period", "0.02"]), "--pil");
    assert_bad_input(&run(&["--pil", "/no/elf", "--clock-hz", "0"]), "--clock-hz");
    assert_bad_input(&run(&["--pil", "/no/elf", "--period", "-1"]), "--period");
    // a file that does not say its control period cannot be held to it
    assert_bad_input(
        &run(&["--pil", "/no/elf", "--deadline"]),
        "--period SECONDS",
    );
    assert_bad_input(&run(&["--sensor-bits", "40"]), "--sensor-bits");
    // a value clap itself refuses: still one line
    assert_bad_input(&run(&["--episodes", "many"]), "many");
    assert_bad_input(
        &firmware_sim(&["run", "--policy", p, "--plant", "Segway-v9"]),
        "Segway-v9",
    );
    assert_bad_input(
        &firmware_sim(&["run", "--policy", p, "--plant", "Pendulum-v1"]),
        "observes",
    );
    assert_bad_input(
        &firmware_sim(&["inspect", "/no/such/file.taac"]),
        "cannot read",
    );
    // a file of the previous format version says what to do about it
    let v1 = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../taac-infer/tests/data/tiny-v1.taac"
    );
    assert_bad_input(&firmware_sim(&["inspect", v1]), "re-export the run");
    let mut bytes = std::fs::read(&policy).unwrap();
    bytes.truncate(bytes.len() - 9);
    let cut = dir.join("cut.taac");
    std::fs::write(&cut, &bytes).unwrap();
    assert_bad_input(
        &firmware_sim(&["inspect", cut.to_str().unwrap()]),
        "cut.taac",
    );
    let blocked = dir.join("file");
    std::fs::write(&blocked, b"").unwrap();
    assert_bad_input(
        &run(&["--trace", blocked.join("sub").to_str().unwrap()]),
        "cannot create",
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn every_sensor_actuator_and_fault_flag_refuses_its_invalid_values() {
    let dir = scratch("flags");
    let policy = mcc_policy(&dir);
    let p = policy.to_str().unwrap();
    let cases: [(&str, &[&str]); 11] = [
        ("--sensor-bits", &["0", "25", "-1", "x"]),
        ("--sensor-range", &["0", "-1", "nan", "inf"]),
        ("--sensor-noise", &["-1", "nan", "inf"]),
        ("--sensor-bias", &["nan", "inf", "-inf"]),
        ("--sample-hold", &["0", "-1"]),
        ("--act-saturation", &["0", "-1", "nan", "inf"]),
        ("--act-rate", &["0", "-0.5", "nan"]),
        ("--act-delay", &["100001", "-1"]),
        ("--noise-seed", &["-1", "x"]),
        ("--episodes", &["0", "-1"]),
        ("--seed", &["-1", "1.5"]),
    ];
    for (flag, values) in cases {
        for value in values {
            // `-1` also works as a separate word; `-inf` only joined to its flag
            let given = format!("{flag}={value}");
            let out = firmware_sim(&[
                "run",
                "--policy",
                p,
                "--plant",
                "MountainCarContinuous-v0",
                &given,
            ]);
            assert_bad_input(&out, flag.trim_start_matches('-'));
        }
    }
    for (spec, needle) in [
        ("melt:1:2", "unknown fault"),
        ("nan:5:5", "END must be after START"),
        ("nan:x:5", "not a tick count"),
        ("range:1:2", "needs a value"),
        ("range:1:2:nan", "must be finite"),
        ("authority:1:2:1.5", "in [0, 1]"),
        ("stuck:1:2:3", "too many fields"),
        ("dropout:1", "KIND:START:END"),
    ] {
        let out = firmware_sim(&[
            "run",
            "--policy",
            p,
            "--plant",
            "MountainCarContinuous-v0",
            "--fault",
            spec,
        ]);
        assert_bad_input(&out, needle);
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_closed_standard_output_ends_a_command_normally() {
    // `firmware-sim inspect FILE | head -0` and `run ... | head -0`: no panic
    let dir = scratch("pipe");
    let policy = mcc_policy(&dir);
    let p = policy.to_str().unwrap();
    let commands: [&[&str]; 3] = [
        &["inspect", p],
        &["inspect", p, "--json"],
        &[
            "run",
            "--policy",
            p,
            "--plant",
            "MountainCarContinuous-v0",
            "--episodes",
            "1",
        ],
    ];
    for args in commands {
        let done = cli::run_with_closed_stdout(env!("CARGO_BIN_EXE_firmware-sim"), args);
        assert!(
            done.status.success(),
            "{args:?}: status {:?}: {}",
            done.status,
            String::from_utf8_lossy(&done.stderr)
        );
    }
}

#[test]
fn c_array_writes_the_file_byte_for_byte() {
    let dir = scratch("c-array");
    let policy = mcc_policy(&dir);
    let header = dir.join("policy.h");
    let out = firmware_sim(&[
        "c-array",
        policy.to_str().unwrap(),
        "--out",
        header.to_str().unwrap(),
        "--name",
        "mcc_policy",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&header).unwrap();
    let bytes: Vec<u8> = text
        .split("0x")
        .skip(1)
        .map(|h| u8::from_str_radix(&h[..2], 16).unwrap())
        .collect();
    assert_eq!(bytes, std::fs::read(&policy).unwrap());
    assert!(text.contains(&format!(
        "static const size_t mcc_policy_LEN = {};",
        bytes.len()
    )));
    assert_bad_input(
        &firmware_sim(&[
            "c-array",
            policy.to_str().unwrap(),
            "--out",
            "x.h",
            "--name",
            "9lives",
        ]),
        "not a C identifier",
    );
    std::fs::remove_dir_all(dir).unwrap();
}
