//! Nothing lost, nothing panics, shown on the binary as a user runs it:
//!
//! - a run killed inside any of its writes, at any stage, resumes to the metrics rows of
//!   a run never interrupted (no frame missing or twice), and finishes with its policy;
//! - two processes never train in one directory;
//! - no mutation of a checkpoint or a configuration makes `train --resume`, `eval` or
//!   `export` panic, hang, or write into the run when it refuses it;
//! - a plant that turns NaN stops the run with a message, and the checkpoint before it
//!   resumes.
//!
//! The kills come from the trainer's fault-injection hook (`TAAC_CRASH_AT=N:STAGE`,
//! `rundir::write_atomically`), which aborts the process at a chosen stage of its N-th
//! write, and from SIGKILL at arbitrary moments.

use taac_test_support::cli;

use proptest::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_taac-train");

/// A small SAC run on Pendulum: four evaluations, so a dozen writes.
const SMALL: [&str; 20] = [
    "--plant",
    "Pendulum-v1",
    "--method",
    "sac",
    "--frames",
    "1000",
    "--set",
    "initial_collect_steps=200",
    "--set",
    "eval_interval=250",
    "--set",
    "eval_episodes=1",
    "--set",
    "hidden=16,16",
    "--set",
    "mini_batch_size=8",
    "--set",
    "replay_size=2000",
    "--set",
    "precision=f32",
];

fn train(out: &Path, env: &[(&str, &str)]) -> Output {
    let mut args = vec!["train"];
    args.extend_from_slice(&SMALL);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    Command::new(BIN)
        .args(&args)
        .envs(env.iter().copied())
        .output()
        .unwrap()
}

fn resume(out: &Path) -> Output {
    cli::run(BIN, &["train", "--resume", "--out", out.to_str().unwrap()])
}

/// `(frame, updates)` of every row of the run's metrics.
fn rows(dir: &Path) -> Vec<(u64, u64)> {
    taac_train::metrics::read(dir)
        .unwrap()
        .iter()
        .map(|r| (r.frame, r.updates))
        .collect()
}

/// The run's `summary.json`, which it must have.
fn summary(dir: &Path) -> taac_train::rundir::Summary {
    taac_train::rundir::read_summary(dir).expect("a readable summary.json")
}

/// The `seconds` of every row of the run's metrics.
fn stamps(dir: &Path) -> Vec<f64> {
    taac_train::metrics::read(dir)
        .unwrap()
        .iter()
        .map(|r| r.seconds)
        .collect()
}

/// Brings a killed run to its end as a user would: `--resume`, or, when the kill came
/// before its configuration was written (the directory holds no run), the same `train`.
fn finish(dir: &Path) {
    let out = if dir.join("config.json").exists() {
        resume(dir)
    } else {
        train(dir, &[])
    };
    assert!(
        out.status.success(),
        "{} did not finish: {}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn assert_complete(dir: &Path, want: &[(u64, u64)], case: &str) {
    assert_eq!(rows(dir), want, "{case}: the rows of an uninterrupted run");
    let summary = summary(dir);
    // a resumed run's time stamps run on across its sessions, never back (but for the
    // rounding of metrics.csv, which writes them to 0.1 s)
    let mut stamps = stamps(dir);
    stamps.push(summary.seconds);
    assert!(
        stamps.windows(2).all(|w| w[0] <= w[1] + 0.05),
        "{case}: seconds go back: {stamps:?}"
    );
    let rate = summary.frames as f64 / summary.seconds;
    assert!(
        (summary.frames_per_second - rate).abs() <= 1e-9 * rate,
        "{case}: frames per second {} against {rate}",
        summary.frames_per_second
    );
    let policy = std::fs::read(dir.join("policy.taac")).unwrap();
    assert!(
        taac_infer::Policy::from_bytes(&policy).is_ok(),
        "{case}: policy"
    );
    let strays: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(
        strays.is_empty(),
        "{case}: temporary files left: {strays:?}"
    );
}

#[test]
fn a_run_killed_inside_any_write_resumes_to_the_rows_of_an_uninterrupted_run() {
    let root = cli::scratch("kill-writes");
    let reference = root.join("reference");
    assert!(train(&reference, &[]).status.success());
    let want = rows(&reference);
    assert_eq!(want.len(), 4);
    let mut writes = 0;
    'writes: for n in 1.. {
        for stage in ["before", "half", "renamed"] {
            let dir = root.join(format!("w{n}-{stage}"));
            let spec = format!("{n}:{stage}");
            let out = train(&dir, &[("TAAC_CRASH_AT", &spec)]);
            if out.status.success() {
                // the run makes fewer than n writes: every one has been tried
                writes = n - 1;
                break 'writes;
            }
            assert_eq!(out.status.code(), None, "{spec}: killed by the abort");
            finish(&dir);
            assert_complete(&dir, &want, &spec);
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
    // config, metrics header, metrics and checkpoint at 4 evaluations, summary, policy
    assert_eq!(writes, 12, "the writes of a run");
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn a_run_killed_at_any_moment_resumes_to_the_rows_of_an_uninterrupted_run() {
    let root = cli::scratch("kill-anywhere");
    let reference = root.join("reference");
    assert!(train(&reference, &[]).status.success());
    let want = rows(&reference);
    // kills spread over the run's life, several per run, whatever the timing
    for (k, delays) in [[40u64, 90, 150], [250, 120, 60], [10, 400, 30]]
        .iter()
        .enumerate()
    {
        let dir = root.join(format!("k{k}"));
        let mut args = vec!["train"];
        args.extend_from_slice(&SMALL);
        args.extend_from_slice(&["--out", dir.to_str().unwrap()]);
        for (i, &ms) in delays.iter().enumerate() {
            let mut cmd = Command::new(BIN);
            if i == 0 {
                cmd.args(&args);
            } else if dir.join("config.json").exists() {
                cmd.args(["train", "--resume", "--out", dir.to_str().unwrap()]);
            } else {
                cmd.args(&args);
            }
            let mut child = cmd
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(Duration::from_millis(ms));
            let _ = child.kill();
            let _ = child.wait();
        }
        finish(&dir);
        assert_complete(&dir, &want, &format!("kills after {delays:?} ms"));
    }
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn a_resumed_run_counts_the_seconds_of_its_earlier_sessions() {
    let root = cli::scratch("seconds");
    let dir = root.join("run");
    // killed just after its second checkpoint: two rows kept
    let out = train(&dir, &[("TAAC_CRASH_AT", "6:renamed")]);
    assert_eq!(out.status.code(), None, "killed by the abort");
    assert_eq!(rows(&dir).len(), 2);
    // as if those two evaluations had taken 1000 s more (a real session's length)
    let mut text = format!("{}\n", taac_train::metrics::HEADER);
    for mut row in taac_train::metrics::read(&dir).unwrap() {
        row.seconds += 1000.0;
        text.push_str(&row.to_line());
    }
    std::fs::write(dir.join("metrics.csv"), text).unwrap();
    finish(&dir);
    let seconds = stamps(&dir);
    assert_eq!(seconds.len(), 4);
    assert!(
        seconds[2] >= seconds[1] && seconds[3] >= seconds[2],
        "the resumed session's stamps run on from 1000 s: {seconds:?}"
    );
    let summary = summary(&dir);
    assert!(summary.seconds >= 1000.0, "summary: {} s", summary.seconds);
    assert!(
        summary.frames_per_second <= 1.0,
        "its 1000 frames over 1000 s and more: {} frames/s",
        summary.frames_per_second
    );
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn two_processes_never_train_in_one_directory() {
    let root = cli::scratch("lock");
    let dir = root.join("run");
    let d = dir.to_str().unwrap();
    let mut args = vec!["train"];
    args.extend_from_slice(&SMALL);
    args[6] = "200000";
    args.extend_from_slice(&["--out", d]);
    let mut first = Command::new(BIN)
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !dir.join("config.json").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the first run starts"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let second = cli::run(BIN, &args);
    cli::assert_bad_input(&second, "is in use by another taac-train (pid");
    cli::assert_bad_input(&resume(&dir), "is in use by another taac-train");
    // the lock dies with its process, however it ends: a resume then gets past it (and
    // is stopped by the fault hook at its first write, before it trains)
    first.kill().unwrap();
    first.wait().unwrap();
    let after = Command::new(BIN)
        .args(["train", "--resume", "--out", d])
        .env("TAAC_CRASH_AT", "1:before")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&after.stderr);
    assert!(!stderr.contains("in use"), "{stderr}");
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn a_plant_that_turns_nan_stops_the_run_and_its_last_checkpoint_resumes() {
    let root = cli::scratch("nan-plant");
    for mode in ["nan-obs", "nan-reward"] {
        let dir = root.join(mode);
        let d = dir.to_str().unwrap();
        // NaN from the 700th step the child serves, after two checkpoints
        let python = cli::misbehaving_python(mode, 700);
        let mut args = vec!["train"];
        args.extend_from_slice(&SMALL);
        args[2] = "gym:Fake-v0";
        args.extend_from_slice(&["--out", d]);
        let out = Command::new(BIN)
            .args(&args)
            .env("TAAC_GYM_PYTHON", &python)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{mode}: {stderr}");
        let what = if mode == "nan-obs" {
            "non-finite observation"
        } else {
            "non-finite reward"
        };
        assert!(
            stderr.contains("training stopped at frame") && stderr.contains(what),
            "{mode}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        // the checkpoint on disk is the last good one, and the run goes on from it
        // with a plant that behaves
        let healthy = cli::misbehaving_python("none", 0);
        let out = Command::new(BIN)
            .args(["train", "--resume", "--out", d])
            .env("TAAC_GYM_PYTHON", &healthy)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{mode}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("resuming"), "{stdout}");
        assert_eq!(rows(&dir).len(), 4, "{mode}");
    }
    std::fs::remove_dir_all(root).unwrap();
}

/// A TAAC run stopped after two of its evaluations: the directory the mutations start
/// from.
fn template() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = cli::scratch("mutation-template").join("run");
        let mut args = vec!["train"];
        args.extend_from_slice(&SMALL);
        args[4] = "taac";
        args[6] = "500";
        args.extend_from_slice(&["--out", dir.to_str().unwrap()]);
        let out = cli::run(BIN, &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        // without its summary it is a run to resume, not a finished one
        std::fs::remove_file(dir.join("summary.json")).unwrap();
        std::fs::remove_file(dir.join("policy.taac")).unwrap();
        dir
    })
}

/// Every file of `dir` but the lock, by name.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
        .filter(|(n, _)| n != "run.lock")
        .map(|(n, p)| (n, std::fs::read(p).unwrap()))
        .collect()
}

/// Runs `args` with a deadline; its output, or a panic if it hangs.
fn bounded(args: &[&str]) -> Output {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("{args:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

/// Places in a JSON document, each a list of keys and indices; long arrays contribute
/// their ends only, so that the sample is of the structure, not of the replay's rows.
fn places(
    v: &serde_json::Value,
    at: &mut Vec<serde_json::Value>,
    out: &mut Vec<Vec<serde_json::Value>>,
) {
    out.push(at.clone());
    match v {
        serde_json::Value::Object(o) => {
            for (k, x) in o {
                at.push(k.clone().into());
                places(x, at, out);
                at.pop();
            }
        }
        serde_json::Value::Array(a) => {
            let n = a.len();
            for i in (0..n).filter(|&i| i < 2 || i + 1 == n) {
                at.push(i.into());
                places(&a[i], at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(v: &'a mut serde_json::Value, at: &[serde_json::Value]) -> &'a mut serde_json::Value {
    at.iter().fold(v, |v, k| match k {
        serde_json::Value::String(k) => &mut v[k.as_str()],
        _ => &mut v[k.as_u64().unwrap() as usize],
    })
}

/// One mutation of a file's text: `kind` picks what, `pick` where, `value` with what.
fn mutate(text: &[u8], kind: u8, pick: usize, value: u8) -> Vec<u8> {
    if kind >= 5 {
        // bytes: a truncation or a flipped byte
        let at = pick % text.len();
        let mut t = text.to_vec();
        if kind == 5 {
            t.truncate(at);
        } else {
            t[at] ^= 1 << (value % 8);
        }
        return t;
    }
    let mut doc: serde_json::Value = serde_json::from_slice(text).unwrap();
    let mut all = Vec::new();
    places(&doc, &mut Vec::new(), &mut all);
    let at = all[pick % all.len()].clone();
    let replacements = [
        serde_json::json!(-1),
        serde_json::json!(0),
        serde_json::json!(1e30),
        serde_json::json!(1e300),
        serde_json::json!(0.5),
        serde_json::json!(u64::MAX),
        serde_json::json!("x"),
        serde_json::Value::Null,
        serde_json::json!([]),
        serde_json::json!({}),
    ];
    match kind {
        0 | 1 => {
            *node(&mut doc, &at) = replacements[usize::from(value) % replacements.len()].clone()
        }
        2 => {
            // remove it from its parent
            if let Some((last, parent)) = at.split_last() {
                match node(&mut doc, parent) {
                    serde_json::Value::Object(o) => {
                        o.remove(last.as_str().unwrap_or_default());
                    }
                    serde_json::Value::Array(a) => {
                        a.remove(last.as_u64().unwrap_or(0) as usize);
                    }
                    _ => {}
                }
            }
        }
        3 => match node(&mut doc, &at) {
            serde_json::Value::Array(a) => a.push(a.last().cloned().unwrap_or_default()),
            serde_json::Value::Object(o) => {
                o.insert("zz".into(), serde_json::json!(1));
            }
            other => *other = serde_json::json!([other.clone()]),
        },
        _ => {
            // a number nudged: still valid JSON of the same shape
            if let Some(x) = node(&mut doc, &at).as_f64() {
                *node(&mut doc, &at) = serde_json::json!(x * -3.0 + f64::from(value));
            }
        }
    }
    serde_json::to_vec(&doc).unwrap()
}

/// One mutation of a binary checkpoint: `kind` picks what, `pick` where, `value` with
/// what. Most reseal the file (its payload length and CRC made right again), so that the
/// damage reaches the decoder and the checks behind it rather than stopping at the CRC.
fn mutate_binary(bytes: &[u8], kind: u8, pick: usize, value: u8) -> Vec<u8> {
    const HEADER: usize = 20;
    let mut t = bytes.to_vec();
    let payload = HEADER..t.len() - 4;
    let at = payload.start + pick % payload.len();
    match kind {
        0 => {
            t.truncate(pick % bytes.len());
            return t;
        }
        1 => {
            t[pick % bytes.len()] ^= 1 << (value % 8);
            return t;
        }
        2 => t[at] ^= 1 << (value % 8),
        3 => {
            // a word of ones, a NaN or a huge length where a float or a length was
            let word: [u8; 4] = match value % 3 {
                0 => [0xff; 4],
                1 => 0x7fc0_0000u32.to_le_bytes(),
                _ => [0xff, 0xff, 0xff, 0x0f],
            };
            let end = (at + 4).min(payload.end);
            t[at..end].copy_from_slice(&word[..end - at]);
        }
        4 => {
            let end = (at + 1 + usize::from(value)).min(payload.end);
            t.drain(at..end);
        }
        5 => {
            let extra = vec![value; 1 + pick % 9];
            t.splice(at..at, extra);
        }
        _ => {
            // the header: another version, magic or declared length
            t[pick % HEADER] ^= 1 << (value % 8);
        }
    }
    let body = t.len() - 4;
    if kind != 6 {
        let len = (body - HEADER) as u64;
        t[12..HEADER].copy_from_slice(&len.to_le_bytes());
    }
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&t[..body]);
    t[body..].copy_from_slice(&crc.to_le_bytes());
    t
}

proptest! {
    // a fixed seed, so that CI runs the same 200 mutations every time (a random one
    // found the unbounded budget of an edited config.json once, now refused); set
    // PROPTEST_CASES higher to explore more
    #![proptest_config(ProptestConfig {
        cases: 200,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261215),
        ..ProptestConfig::default()
    })]

    #[test]
    fn no_mutation_of_a_checkpoint_or_config_panics_hangs_or_writes(
        in_config in proptest::bool::weighted(0.3),
        kind in 0u8..7,
        pick in any::<usize>(),
        value in any::<u8>(),
    ) {
        let template = template();
        let case = cli::scratch(&format!("mutation-{in_config}-{kind}-{pick}-{value}"));
        let dir = case.join("run");
        std::fs::create_dir_all(&dir).unwrap();
        for (name, bytes) in snapshot(template) {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
        let file = dir.join(if in_config { "config.json" } else { "checkpoint.bin" });
        let text = std::fs::read(&file).unwrap();
        let mutated = if in_config {
            mutate(&text, kind, pick, value)
        } else {
            mutate_binary(&text, kind, pick, value)
        };
        std::fs::write(&file, mutated).unwrap();
        let d = dir.to_str().unwrap();
        let policy = case.join("p.taac");
        for args in [
            vec!["train", "--resume", "--out", d, "--frames", "750"],
            vec!["eval", "--run", d, "--episodes", "1"],
            vec!["export", "--run", d, "--out", policy.to_str().unwrap()],
        ] {
            let before = snapshot(&dir);
            let out = bounded(&args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            prop_assert!(!stderr.contains("panicked"), "{:?}: {}", args, stderr);
            prop_assert!(
                matches!(out.status.code(), Some(0..=2)),
                "{:?}: status {:?}: {}", args, out.status, stderr
            );
            if out.status.code() == Some(2) {
                prop_assert!(snapshot(&dir) == before, "{:?} refused it but wrote: {}", args, stderr);
            }
        }
        std::fs::remove_dir_all(case).unwrap();
    }
}
