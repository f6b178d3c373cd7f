//! The `taac-train` command as a user runs it: `--help` everywhere, a toy run through
//! train, eval, export, plot and resume, and a one-line error with exit status 2 for each
//! kind of bad input.

use taac_test_support::cli;

use cli::{assert_bad_input, ok, scratch};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn taac_train(args: &[&str]) -> Output {
    cli::run(env!("CARGO_BIN_EXE_taac-train"), args)
}

const TOY: [&str; 10] = [
    "--set",
    "hidden=16,16",
    "--set",
    "mini_batch_size=8",
    "--set",
    "initial_collect_steps=100",
    "--set",
    "eval_interval=150",
    "--set",
    "eval_episodes=1",
];

fn train(out: &Path, method: &str, frames: &str) -> Output {
    let mut args = vec![
        "train",
        "--plant",
        "Pendulum-v1",
        "--method",
        method,
        "--frames",
        frames,
        "--out",
    ];
    args.push(out.to_str().unwrap());
    args.extend_from_slice(&TOY);
    taac_train(&args)
}

#[test]
fn every_subcommand_has_help() {
    for sub in ["train", "eval", "export", "plot", "bench"] {
        let text = ok(&taac_train(&[sub, "--help"]));
        assert!(text.contains("Usage"), "{sub}");
    }
}

#[test]
fn what_the_warm_up_found_is_reported() {
    let dir = scratch("warmup");
    // one random episode of MountainCar each: seed 0's reaches the flag, seed 1's not
    for (seed, said) in [
        (
            "0",
            "1 of 1 episodes met the success criterion (reached the goal)\n",
        ),
        (
            "1",
            "0 of 1 episodes met the success criterion (reached the goal); none did: \
             learning starts without a success in its replay",
        ),
    ] {
        let run = dir.join(seed);
        let mut args = vec![
            "train",
            "--plant",
            "MountainCarContinuous-v0",
            "--seed",
            seed,
            "--frames",
            "1000",
            "--out",
            run.to_str().unwrap(),
        ];
        args.extend_from_slice(&TOY);
        args.extend_from_slice(&["--set", "initial_collect_steps=999"]);
        let text = ok(&taac_train(&args));
        let line = format!("initial collection done at frame 999: {said}");
        assert!(text.contains(&line), "seed {seed}: {text}");
        let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
        let counts = if seed == "0" { "[1,1]" } else { "[1,0]" };
        assert!(
            summary.contains(&format!("\"warmup\":{counts}")),
            "{summary}"
        );
    }
}

#[test]
fn narrow_files_export_smaller_and_say_to_run_them_in_the_loop() {
    let dir = scratch("narrow");
    let run = dir.join("run");
    ok(&train(&run, "taac", "300"));
    // each narrower file is smaller (on these 16-wide toy networks the header, the
    // normalisers and the per-row scales weigh more than on real ones)
    let mut wider = std::fs::read(run.join("policy.taac")).unwrap().len() + 1;
    for weights in ["f32", "f16", "int8"] {
        let file = dir.join(format!("{weights}.taac"));
        let text = ok(&taac_train(&[
            "export",
            "--run",
            run.to_str().unwrap(),
            "--out",
            file.to_str().unwrap(),
            "--weights",
            weights,
        ]));
        let bytes = std::fs::read(&file).unwrap().len();
        assert!(
            bytes < wider,
            "{weights}: {bytes} bytes, the wider file {wider}"
        );
        wider = bytes;
        let reminder = format!(
            "run the file in the loop (firmware-sim run --policy {} --plant Pendulum-v1) before you flash it",
            file.display()
        );
        let narrow = weights != "f32";
        assert_eq!(
            text.contains("switches agree on"),
            narrow,
            "{weights}: {text}"
        );
        assert_eq!(text.contains(&reminder), narrow, "{weights}: {text}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn held_and_learned_switch_runs_export() {
    let dir = scratch("held");
    // SAC-Nrep exports: its file holds each action 3 ticks
    let nrep = dir.join("nrep");
    let text = ok(&train(&nrep, "sac-nrep", "300"));
    assert!(text.contains("exported"), "{text}");
    let eval = ok(&taac_train(&[
        "eval",
        "--run",
        nrep.to_str().unwrap(),
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(&eval).unwrap();
    let repeat = v["repeat_ratio"].as_f64().unwrap();
    assert!((repeat - 133.0 / 199.0).abs() < 1e-9, "{v}");
    // SAC-Krep's learned counts and SAC-Hybrid's learned switch export too (format
    // version 4's count and gate rules), and `export` rewrites them on demand
    for method in ["sac-krep", "sac-hybrid"] {
        let run = dir.join(method);
        let text = ok(&train(&run, method, "300"));
        assert!(text.contains("exported"), "{method}: {text}");
        let file = dir.join(format!("{method}.taac"));
        let header = dir.join(format!("{method}.h"));
        let out = taac_train(&[
            "export",
            "--run",
            run.to_str().unwrap(),
            "--out",
            file.to_str().unwrap(),
            "--c-array",
            header.to_str().unwrap(),
        ]);
        ok(&out);
        let bytes = std::fs::read(&file).unwrap();
        assert_eq!(bytes, std::fs::read(run.join("policy.taac")).unwrap());
        // and the same bytes as a C array
        let text = std::fs::read_to_string(&header).unwrap();
        assert_eq!(text.matches("0x").count(), bytes.len(), "{method}");
        assert!(text.contains("static const uint8_t taac_policy["));
    }
    // a choice among 17 counts is more than the format holds: the run still finishes,
    // without a file, and says why; `export` refuses it in one line with status 2
    let wide = dir.join("wide");
    let mut args = vec!["train", "--plant", "Pendulum-v1", "--method", "sac-krep"];
    args.extend(["--frames", "300", "--set", "mini_batch_length=18", "--out"]);
    args.push(wide.to_str().unwrap());
    args.extend_from_slice(&TOY);
    let text = ok(&taac_train(&args));
    assert!(
        text.contains("no policy file: a choice among 17 hold counts; the format holds 16"),
        "{text}"
    );
    let file = dir.join("wide.taac");
    let out = taac_train(&[
        "export",
        "--run",
        wide.to_str().unwrap(),
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!file.exists());
}

#[test]
fn a_toy_run_trains_evaluates_exports_plots_and_resumes() {
    let dir = scratch("run");
    let run = dir.join("run");
    let text = ok(&train(&run, "taac", "300"));
    assert!(text.contains("exported"), "{text}");
    // 100 frames of collection finish no 200-frame Pendulum episode: nothing to warn of
    assert!(
        text.contains(
            "initial collection done at frame 100: 0 of 0 episodes met the success \
             criterion (return >= -200)\n"
        ),
        "{text}"
    );
    for file in [
        "config.json",
        "metrics.csv",
        "checkpoint.bin",
        "policy.taac",
    ] {
        assert!(run.join(file).exists(), "{file}");
    }
    let rows = taac_train::metrics::read(&run).unwrap();
    assert_eq!(rows.iter().map(|r| r.frame).collect::<Vec<_>>(), [150, 300]);

    let eval = ok(&taac_train(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--episodes",
        "2",
        "--json",
    ]));
    let eval: serde_json::Value = serde_json::from_str(&eval).unwrap();
    assert_eq!(eval["frames"], 300);
    assert_eq!(eval["returns"].as_array().unwrap().len(), 2);
    // the directory as the argument, and the episode seed by either name, say the same
    let r = run.to_str().unwrap();
    let same = [
        &["eval", r, "--episodes", "2", "--json"][..],
        &[
            "eval",
            r,
            "--episodes",
            "2",
            "--episode-seed",
            "0",
            "--json",
        ],
        &["eval", r, "--episodes", "2", "--seed", "0", "--json"],
    ];
    for args in same {
        let again: serde_json::Value = serde_json::from_str(&ok(&taac_train(args))).unwrap();
        assert_eq!(again, eval, "{args:?}");
    }
    assert_bad_input(&taac_train(&["eval", r, r]), "takes one run directory");
    assert_bad_input(
        &taac_train(&["eval", "--episodes", "2"]),
        "the following required arguments were not provided",
    );

    let file = dir.join("exported.taac");
    ok(&taac_train(&[
        "export",
        "--run",
        run.to_str().unwrap(),
        "--out",
        file.to_str().unwrap(),
    ]));
    assert_eq!(
        std::fs::read(&file).unwrap(),
        std::fs::read(run.join("policy.taac")).unwrap(),
        "the same checkpoint exports the same bytes"
    );

    // a SAC run exports too, under the always-act rule
    let sac = dir.join("sac");
    let text = ok(&train(&sac, "sac", "200"));
    assert!(text.contains("exported"), "{text}");
    let bytes = std::fs::read(sac.join("policy.taac")).unwrap();
    let policy = taac_infer::Policy::from_bytes(&bytes).unwrap();
    assert_eq!(
        policy.model().switching,
        taac_infer::format::Switching::Always
    );

    let png = dir.join("curves.png");
    ok(&taac_train(&[
        "plot",
        "--run",
        run.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");

    // a larger budget on --resume extends the run
    let resumed = ok(&taac_train(&[
        "train",
        "--resume",
        "--out",
        run.to_str().unwrap(),
        "--frames",
        "450",
    ]));
    assert!(resumed.contains("resuming"), "{resumed}");
    let rows = taac_train::metrics::read(&run).unwrap();
    assert_eq!(rows.last().unwrap().frame, 450);
    // resuming a finished run without a larger budget changes nothing (it used to train
    // on toward --frames's default and rewrite every file)
    let files = [
        "config.json",
        "metrics.csv",
        "summary.json",
        "checkpoint.bin",
        "policy.taac",
    ];
    let before: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(run.join(f)).unwrap())
        .collect();
    for extra in [&[][..], &["--frames", "450"][..], &["--frames", "300"][..]] {
        let mut args = vec!["train", "--resume", "--out", run.to_str().unwrap()];
        args.extend_from_slice(extra);
        let said = ok(&taac_train(&args));
        assert!(
            said.contains("finished at 450 frames; nothing to do"),
            "{said}"
        );
    }
    // nor can export write over the run's own files
    for own in [
        "checkpoint.bin",
        "config.json",
        "metrics.csv",
        "summary.json",
    ] {
        let target = run.join(own);
        let (r, t) = (run.to_str().unwrap(), target.to_str().unwrap());
        assert_bad_input(
            &taac_train(&["export", "--run", r, "--out", t]),
            &format!("the run's own {own}"),
        );
    }
    let after: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(run.join(f)).unwrap())
        .collect();
    assert!(before == after, "a finished run's files were rewritten");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_input_is_one_line_and_exit_status_2() {
    let dir = scratch("bad");
    let out = dir.join("never");
    let o = out.to_str().unwrap();
    let train_with = |extra: &[&str]| {
        let mut args = vec!["train", "--plant", "Pendulum-v1", "--out", o];
        args.extend_from_slice(extra);
        taac_train(&args)
    };
    assert_bad_input(
        &taac_train(&["train", "--plant", "Segway-v9", "--out", o]),
        "Segway-v9",
    );
    assert_bad_input(&train_with(&["--method", "ppo"]), "ppo");
    assert_bad_input(&train_with(&["--preset", "racing"]), "racing");
    assert_bad_input(&train_with(&["--set", "warp=9"]), "warp");
    assert_bad_input(&train_with(&["--set", "lr=fast"]), "lr");
    assert_bad_input(&train_with(&["--set", "gamma"]), "gamma");
    // values out of range, alone or together, before any work
    for (set, needle) in [
        ("tau=-1", "tau"),
        ("tau=2", "tau"),
        ("tau=nan", "tau"),
        ("entropy_delta=nan", "entropy_delta"),
        ("reward_clip=-1", "reward_clip"),
        (
            "log_std_max=-25",
            "log_std_min (-20) must be below log_std_max (-25)",
        ),
    ] {
        assert_bad_input(&train_with(&["--set", set]), needle);
    }
    assert_bad_input(&train_with(&["--frames", "0"]), "--frames");
    assert_bad_input(
        &train_with(&["--frames", "18446744073709551615"]),
        "the frame budget must be between 1 and 10000000000",
    );
    assert!(!out.exists(), "nothing is written for a bad command");
    // a sweep's task out of range, a Slurm option without --slurm, and a bad option key
    let sweep = |extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "--plants",
            "Pendulum-v1",
            "--methods",
            "taac",
            "--seeds",
            "0",
            "--out",
            o,
        ];
        args.extend_from_slice(extra);
        taac_train(&args)
    };
    assert_bad_input(
        &sweep(&["--task", "7"]),
        "--task 7 is not a run of this sweep (it has 1: 0 to 0)",
    );
    assert_bad_input(
        &sweep(&["--slurm-option", "time=1:00:00"]),
        "required arguments were not provided",
    );
    let script_dir = dir.join("slurm");
    assert_bad_input(
        &sweep(&[
            "--slurm",
            script_dir.to_str().unwrap(),
            "--slurm-option",
            "a b=1",
        ]),
        "sbatch option",
    );
    assert!(!script_dir.join("sweep.sbatch").exists());
    let out_slurm = sweep(&[
        "--slurm",
        script_dir.to_str().unwrap(),
        "--slurm-option",
        "partition=short",
    ]);
    assert!(out_slurm.status.success(), "{out_slurm:?}");
    let script = std::fs::read_to_string(script_dir.join("sweep.sbatch")).unwrap();
    assert!(
        script.contains("#SBATCH --array=0-0\n#SBATCH --cpus-per-task=2"),
        "{script}"
    );
    assert!(script.contains("#SBATCH --partition=short\n"), "{script}");
    std::fs::remove_dir_all(&out).unwrap();
    let missing = dir.join("missing");
    let m = missing.to_str().unwrap();
    assert_bad_input(&taac_train(&["eval", "--run", m]), "missing");
    assert_bad_input(&taac_train(&["export", "--run", m, "--out", o]), "missing");
    assert_bad_input(&taac_train(&["plot", "--run", m, "--out", o]), "missing");
    assert_bad_input(
        &taac_train(&["train", "--resume", "--out", m]),
        "holds no run (no config.json)",
    );
    // a run directory whose checkpoint is corrupt
    let broken = dir.join("broken");
    ok(&train(&broken, "sac", "200"));
    std::fs::write(broken.join("checkpoint.bin"), b"TAACCKPT cut short").unwrap();
    let b = broken.to_str().unwrap();
    assert_bad_input(
        &taac_train(&["export", "--run", b, "--out", o]),
        "checkpoint",
    );
    assert_bad_input(&taac_train(&["eval", "--run", b]), "checkpoint");
    let run = dir.join("fine");
    ok(&train(&run, "sac", "200"));
    let r = run.to_str().unwrap();
    for bad in ["0", "2", "NaN", "inf", "-1e-5"] {
        assert_bad_input(
            &taac_train(&[
                "export",
                "--run",
                r,
                "--out",
                o,
                &format!("--tolerance={bad}"),
            ]),
            "not a tolerance",
        );
    }
    ok(&taac_train(&[
        "export",
        "--run",
        r,
        "--out",
        o,
        "--tolerance",
        "1e-4",
    ]));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_run_whose_bridged_plant_dies_stops_cleanly_and_resumes() {
    let dir = scratch("crash");
    let run = dir.join("run");
    let train = |python: PathBuf, extra: &[&str]| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_taac-train"));
        cmd.env("TAAC_GYM_PYTHON", &python)
            .args(["train", "--out", run.to_str().unwrap(), "--frames", "400"])
            .args(extra);
        cmd.output().unwrap()
    };
    // the training stream's child dies after 300 requests (about frame 272)
    let mut args = vec!["--plant", "gym:Fake-v0"];
    args.extend_from_slice(&TOY);
    args.extend_from_slice(&["--set", "eval_interval=50"]);
    let out = train(cli::misbehaving_python("crash", 300), &args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("segmentation fault"), "{stderr}");
    assert!(
        stderr.contains("resume from the checkpoint at frame 250"),
        "{stderr}"
    );
    // resumed with a healthy child, the run finishes
    let text = ok(&train(cli::misbehaving_python("none", 0), &["--resume"]));
    assert!(text.contains("resuming"), "{text}");
    let rows = taac_train::metrics::read(&run).unwrap();
    assert_eq!(rows.last().unwrap().frame, 400);
    std::fs::remove_dir_all(dir).unwrap();
}

/// `sweep` of TAAC and SAC on Pendulum-v1 for 300 frames of the toy settings, over
/// `seeds`, into `root`.
fn toy_sweep<'a>(root: &'a Path, seeds: &'a str) -> Vec<&'a str> {
    let mut args = vec![
        "sweep",
        "--methods",
        "taac,sac",
        "--plants",
        "Pendulum-v1",
        "--seeds",
        seeds,
        "--frames",
        "300",
        "--out",
        root.to_str().unwrap(),
    ];
    args.extend_from_slice(&TOY);
    args
}

/// What `scripts/keep-runs.sh args` prints, which must succeed.
fn keep_runs(args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new("bash")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scripts/keep-runs.sh"
        ))
        .args(args)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn an_unfinished_run_is_kept_with_its_checkpoint_and_resumed_from_it() {
    let dir = scratch("keep-unfinished");
    let root = dir.join("sweep");
    let args = toy_sweep(&root, "0");
    ok(&taac_train(&args));
    // taac-s0 as a kill between its last checkpoint and its summary leaves it
    let run = root.join("Pendulum-v1/taac-s0");
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let checkpoint = std::fs::read(run.join("checkpoint.bin")).unwrap();
    let records = dir.join("records");
    let plain = keep_runs(&[root.as_os_str(), records.as_os_str()]);
    assert!(plain.contains("1 finished run(s) copied"), "{plain}");
    assert!(!records.join("Pendulum-v1/taac-s0").exists(), "{plain}");
    let kept = keep_runs(&[
        "--unfinished".as_ref(),
        root.as_os_str(),
        records.as_os_str(),
    ]);
    assert!(
        kept.contains("kept Pendulum-v1/taac-s0 unfinished"),
        "{kept}"
    );
    assert!(kept.contains("1 unfinished run(s) carried"), "{kept}");
    let record = records.join("Pendulum-v1/taac-s0");
    assert!(record.join("checkpoint.bin.zst").is_file());
    assert!(record.join("metrics.csv").is_file() && record.join("config.json").is_file());
    assert!(!record.join("checkpoint.bin").exists() && !record.join("summary.json").exists());
    // back on a fresh machine: the checkpoint comes back byte for byte, and the sweep
    // resumes the run from it instead of starting it afresh
    let fresh = dir.join("fresh");
    let back = keep_runs(&[records.as_os_str(), fresh.as_os_str()]);
    assert!(back.contains("unpacked Pendulum-v1/taac-s0"), "{back}");
    let unpacked = fresh.join("Pendulum-v1/taac-s0");
    assert_eq!(
        std::fs::read(unpacked.join("checkpoint.bin")).unwrap(),
        checkpoint
    );
    let mut again = args.clone();
    let at = again.iter().position(|a| *a == "--out").unwrap() + 1;
    again[at] = fresh.to_str().unwrap();
    let text = ok(&taac_train(&again));
    assert!(text.contains("resumed from its checkpoint"), "{text}");
    assert!(
        text.contains("2 runs, 1 finished before, 0 failed"),
        "{text}"
    );
    // a second put-back leaves the run alone: it has finished, with its own checkpoint
    let back = keep_runs(&[records.as_os_str(), fresh.as_os_str()]);
    assert!(!back.contains("unpacked"), "{back}");
    // finished now: keeping it replaces the compressed checkpoint with the record
    let done = keep_runs(&[
        "--unfinished".as_ref(),
        fresh.as_os_str(),
        records.as_os_str(),
    ]);
    assert!(done.contains("kept Pendulum-v1/taac-s0\n"), "{done}");
    assert!(!done.contains("unfinished run(s) carried"), "{done}");
    assert!(record.join("summary.json").is_file());
    assert!(!record.join("checkpoint.bin.zst").exists());
}

#[test]
fn a_sweep_runs_resumes_and_reports() {
    let dir = scratch("sweep");
    let root = dir.join("sweep");
    let mut args = toy_sweep(&root, "0,1");
    args.extend(["--parallel", "2"]);
    let text = ok(&taac_train(&args));
    assert!(
        text.contains("4 runs, 0 finished before, 0 failed"),
        "{text}"
    );
    for run in ["taac-s0", "taac-s1", "sac-s0", "sac-s1"] {
        assert!(
            root.join("Pendulum-v1")
                .join(run)
                .join("summary.json")
                .is_file(),
            "{run}"
        );
    }
    // a second sweep over the same directory has nothing left to do
    let text = ok(&taac_train(&args));
    assert!(
        text.contains("4 runs, 4 finished before, 0 failed"),
        "{text}"
    );
    // the runs' records kept elsewhere (scripts/keep-runs.sh), then put back into a fresh
    // sweep directory: the sweep skips all four and the report reads the records alone
    let records = dir.join("records");
    let keep = |from: &Path, to: &Path| keep_runs(&[from.as_os_str(), to.as_os_str()]);
    let kept = keep(&root, &records);
    assert!(kept.contains("4 finished run(s) copied"), "{kept}");
    assert!(kept.contains("kept sweep.json"), "{kept}");
    let kept = keep(&root, &records);
    assert!(kept.contains("0 finished run(s) copied"), "{kept}");
    assert!(!kept.contains("sweep.json"), "{kept}");
    assert!(!records.join("Pendulum-v1/taac-s0/checkpoint.bin").exists());
    let fresh = dir.join("fresh");
    keep(&records, &fresh);
    let mut again = args.clone();
    let at = again.iter().position(|a| *a == "--out").unwrap() + 1;
    again[at] = fresh.to_str().unwrap();
    let text = ok(&taac_train(&again));
    assert!(
        text.contains("4 runs, 4 finished before, 0 failed"),
        "{text}"
    );
    // the same sweep with its methods and seeds listed in another order is the same
    // plan: the plan file is left as it was, and keeping it back adds no plan
    let plans = std::fs::read(fresh.join("sweep.json")).unwrap();
    let mut reordered = again.clone();
    for (list, other) in [("taac,sac", "sac,taac"), ("0,1", "1,0")] {
        let at = reordered.iter().position(|a| *a == list).unwrap();
        reordered[at] = other;
    }
    let text = ok(&taac_train(&reordered));
    assert!(
        text.contains("4 runs, 4 finished before, 0 failed"),
        "{text}"
    );
    assert_eq!(std::fs::read(fresh.join("sweep.json")).unwrap(), plans);
    let mut by_hand: serde_json::Value = serde_json::from_slice(&plans).unwrap();
    by_hand["plans"][0]["methods"] = serde_json::json!(["sac", "taac"]);
    std::fs::write(fresh.join("sweep.json"), by_hand.to_string()).unwrap();
    let kept = keep(&fresh, &records);
    assert!(!kept.contains("added"), "{kept}");
    let text = ok(&taac_train(&[
        "report",
        records.to_str().unwrap(),
        "--out",
        dir.join("records-report").to_str().unwrap(),
    ]));
    assert!(text.contains("taac") && text.contains("sac"), "{text}");
    assert!(text.contains("4 of 4 runs finished"), "{text}");
    // a wider plan swept into the runs' tree (seed 2 as well: recorded, nothing run)
    // joins the kept plan file, and the records' report counts the runs it adds
    let mut wider = args.clone();
    let at = wider.iter().position(|a| *a == "0,1").unwrap();
    wider[at] = "0,1,2";
    let scripts = dir.join("slurm");
    wider.extend(["--slurm", scripts.to_str().unwrap()]);
    ok(&taac_train(&wider));
    let kept = keep(&root, &records);
    assert!(kept.contains("added 1 plan(s)"), "{kept}");
    let text = ok(&taac_train(&[
        "report",
        records.to_str().unwrap(),
        "--out",
        dir.join("records-report").to_str().unwrap(),
    ]));
    assert!(
        text.contains("4 of 6 runs finished, 2 not started"),
        "{text}"
    );

    let out = dir.join("report");
    let json = ok(&taac_train(&[
        "report",
        root.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]));
    let report: serde_json::Value = serde_json::from_str(json.lines().next().unwrap()).unwrap();
    assert_eq!(report["schema"], "taac.report/1");
    let rows = report["lines"].as_array().unwrap();
    assert_eq!(rows[0]["plant"], "Pendulum-v1");
    assert!(rows[0]["mean_return"].is_number());
    assert_eq!(rows.len(), 2, "taac and sac on one task");
    assert_eq!(rows[0]["method"], "taac");
    assert_eq!(rows[0]["seeds"], serde_json::json!([0, 1]));
    assert!(
        rows.iter().any(|r| r["n_score"] == 1.0),
        "the best method scores 1"
    );
    for file in ["report.md", "Pendulum-v1.png", "n-score.png"] {
        assert!(out.join(file).is_file(), "{file}");
    }
    assert_bad_input(
        &taac_train(&[
            "sweep",
            "--methods",
            "ppo",
            "--plants",
            "Pendulum-v1",
            "--out",
            "x",
        ]),
        "ppo",
    );
    assert_bad_input(
        &taac_train(&[
            "report",
            dir.join("nothing").to_str().unwrap(),
            "--out",
            "x",
        ]),
        "no run",
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn precision_is_chosen_recorded_and_refused_where_the_machine_lacks_it() {
    let dir = scratch("precision");
    let amx = taac_train::nn::amx::Amx::get().is_some();
    let vectors = taac_train::nn::amx::Bf16Vector::get().is_some();
    for (has, unit, require) in [
        (amx, "AMX", "TAAC_REQUIRE_AMX"),
        (vectors, "AVX-512 BF16", "TAAC_REQUIRE_BF16"),
    ] {
        if !has {
            assert!(
                std::env::var_os(require).is_none(),
                "{require} is set but this machine has no {unit}"
            );
            eprintln!("precision: no {unit} here");
        }
    }
    // bf16 on the tiles, else on the vectors, else refused; auto on the tiles or f32
    let bf16 = if amx {
        Some("bf16-amx")
    } else {
        vectors.then_some("bf16-avx512")
    };
    let cases = [
        ("f32", Some("f32-faer")),
        ("auto", Some(if amx { "bf16-amx" } else { "f32-faer" })),
        ("bf16", bf16),
    ];
    for (precision, backend) in cases {
        let out = dir.join(precision);
        let set = format!("precision={precision}");
        // layers wide enough (64) and a batch tall enough (32 rows) for the tiles
        let run = taac_train(&[
            "train",
            "--plant",
            "Pendulum-v1",
            "--frames",
            "300",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "hidden=64,64",
            "--set",
            "mini_batch_size=32",
            "--set",
            "initial_collect_steps=100",
            "--set",
            "eval_interval=300",
            "--set",
            "eval_episodes=1",
            "--set",
            &set,
        ]);
        let Some(backend) = backend else {
            assert_bad_input(&run, "precision=bf16 needs AMX-BF16");
            assert!(!out.exists(), "a refused run leaves no directory");
            continue;
        };
        let text = ok(&run);
        // export's parity check runs the f32 forward pass against taac-infer
        assert!(text.contains("taac-infer agrees"), "{text}");
        let config = std::fs::read_to_string(out.join("config.json")).unwrap();
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        let recorded = format!("\"backend\":\"{backend}\"");
        assert!(config.contains(&recorded), "{precision}: {config}");
        assert!(summary.contains(&recorded), "{precision}: {summary}");
    }
    assert_bad_input(
        &taac_train(&[
            "train",
            "--plant",
            "Pendulum-v1",
            "--out",
            dir.join("x").to_str().unwrap(),
            "--set",
            "precision=fp8",
        ]),
        "unknown precision 'fp8' (known: f32, bf16, auto)",
    );
}

#[test]
fn a_closed_standard_output_does_not_stop_a_run() {
    // `taac-train train ... | head -1`: the reader goes away before the first line
    let dir = scratch("pipe");
    let out = dir.join("run");
    let mut args = vec![
        "train",
        "--plant",
        "Pendulum-v1",
        "--frames",
        "300",
        "--out",
    ];
    args.push(out.to_str().unwrap());
    args.extend_from_slice(&TOY);
    let done = cli::run_with_closed_stdout(env!("CARGO_BIN_EXE_taac-train"), &args);
    assert!(
        done.status.success(),
        "status {:?}: {}",
        done.status,
        String::from_utf8_lossy(&done.stderr)
    );
    assert!(out.join("summary.json").is_file(), "the run finished");
    assert!(out.join("policy.taac").is_file(), "and exported");
    // and eval into a closed pipe ends normally too
    let eval = ["eval", "--run", out.to_str().unwrap(), "--episodes", "1"];
    let done = cli::run_with_closed_stdout(env!("CARGO_BIN_EXE_taac-train"), &eval);
    assert!(done.status.success(), "eval: status {:?}", done.status);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn every_set_key_refuses_nan_and_overflow_before_any_work() {
    let dir = scratch("set-keys");
    let out = dir.join("run");
    let o = out.to_str().unwrap();
    // NaN and a number past f32's range are invalid for every key (a count does not
    // parse them, a real has a range that excludes them)
    for key in taac_train::config::Hyper::KEYS {
        for value in ["nan", "1e400"] {
            let set = format!("{key}={value}");
            let result =
                taac_train(&["train", "--plant", "Pendulum-v1", "--set", &set, "--out", o]);
            assert_bad_input(&result, key);
            assert!(!out.exists(), "{set}: nothing is written");
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_report_of_a_sweep_in_progress_names_the_runs_to_come() {
    let dir = scratch("sweep-progress");
    let root = dir.join("sweep");
    let args = toy_sweep(&root, "0");
    // the plan is recorded before anything runs (here by --slurm, which runs nothing)
    let mut slurm = args.clone();
    let scripts = dir.join("slurm");
    slurm.extend(["--slurm", scripts.to_str().unwrap()]);
    ok(&taac_train(&slurm));
    assert!(root.join("sweep.json").is_file());
    let mut first = args.clone();
    first.extend(["--task", "0"]);
    ok(&taac_train(&first));
    let out = dir.join("report");
    let report = |extra: &[&str]| {
        let mut a = vec![
            "report",
            root.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        ok(&taac_train(&a))
    };
    let text = report(&[]);
    assert!(
        text.contains("1 of 2 runs finished, 1 not started"),
        "{text}"
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("**A partial report.**"), "{md}");
    assert!(md.contains("| Pendulum-v1 | sac (seed 0) |"), "{md}");
    let json: serde_json::Value =
        serde_json::from_str(report(&["--json"]).lines().next().unwrap()).unwrap();
    let sweep = &json["sweeps"][0];
    assert_eq!((&sweep["runs"], &sweep["finished"]), (&2.into(), &1.into()));
    assert_eq!(
        sweep["not_started"],
        serde_json::json!([{"plant": "Pendulum-v1", "method": "sac", "seed": 0}])
    );
    // the rest, and the report is whole
    ok(&taac_train(&args));
    assert!(report(&[]).contains("2 of 2 runs finished"));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("All 2 runs of the sweep"), "{md}");
    // a damaged plan file is named, and the report refuses rather than guess
    std::fs::write(root.join("sweep.json"), "{\"schema\": ").unwrap();
    assert_bad_input(
        &taac_train(&[
            "report",
            root.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]),
        "sweep.json is not a sweep plan file",
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_sweep_reports_a_failing_run_and_finishes_the_others() {
    let dir = scratch("sweep-fail");
    let root = dir.join("sweep");
    let r = root.to_str().unwrap();
    // the child dies after 200 requests (past the checkpoint at frame 150)
    let crash = cli::misbehaving_python("crash", 200);
    let sweep = |python: &Path| {
        let mut args = vec![
            "sweep",
            "--methods",
            "sac",
            "--plants",
            "Pendulum-v1,gym:Fake-v0",
            "--seeds",
            "0",
            "--frames",
            "300",
            "--parallel",
            "1",
            "--out",
            r,
        ];
        args.extend_from_slice(&TOY);
        Command::new(env!("CARGO_BIN_EXE_taac-train"))
            .args(&args)
            .env("TAAC_GYM_PYTHON", python)
            .output()
            .unwrap()
    };
    let out = sweep(&crash);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("[1/2] Pendulum-v1 sac seed 0: finished"),
        "{stdout}"
    );
    assert!(
        stdout.contains("[2/2] gym:Fake-v0 sac seed 0: started"),
        "{stdout}"
    );
    assert!(
        stdout.contains("[2/2] gym:Fake-v0 sac seed 0: FAILED")
            && stdout.contains("segmentation fault"),
        "{stdout}"
    );
    assert!(
        stdout.contains("2 runs, 0 finished before, 1 failed"),
        "{stdout}"
    );
    // again, with a plant that behaves: the finished run is skipped, the failed resumed
    let out = sweep(&cli::misbehaving_python("none", 0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("Pendulum-v1 sac seed 0: finished before, skipped"),
        "{stdout}"
    );
    assert!(
        stdout.contains("gym:Fake-v0 sac seed 0: resumed from its checkpoint"),
        "{stdout}"
    );
    assert!(
        stdout.contains("2 runs, 1 finished before, 0 failed"),
        "{stdout}"
    );
    // and with other settings, neither is taken for the sweep's
    let mut args = vec![
        "sweep",
        "--methods",
        "sac",
        "--plants",
        "Pendulum-v1",
        "--seeds",
        "0",
        "--frames",
        "300",
        "--out",
        r,
    ];
    args.extend_from_slice(&TOY);
    args.extend_from_slice(&["--set", "lr=3e-4"]);
    let out = taac_train(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("holds a run of other settings"), "{stdout}");
    std::fs::remove_dir_all(dir).unwrap();
}
