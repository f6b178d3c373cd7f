//! What the command-line tests of `firmware-sim` and `taac-train` share, included by
//! `#[path]` (each binary's tests must live in its own package to reach the binary).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the program `bin` with `args`.
pub fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A fresh scratch directory for test `name` of this process.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("taac-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Exit status 2 and a single `error: ...` line that mentions `needle`.
pub fn assert_bad_input(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(stderr.contains(needle), "{stderr} should mention {needle}");
}

/// The standard output of a run that must succeed.
pub fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// An executable that runs the Python file `script` with the system's `python3`, to
/// stand in for the bridge's interpreter; written into `dir`.
pub fn python_stand_in(dir: &Path, script: &Path) -> PathBuf {
    let name = script.file_stem().unwrap().to_string_lossy().into_owned();
    let path = dir.join(format!("{name}.sh"));
    std::fs::write(
        &path,
        format!("#!/bin/sh\nexec python3 {}\n", script.display()),
    )
    .unwrap();
    Command::new("chmod").arg("+x").arg(&path).status().unwrap();
    path
}

/// Runs `bin` with `args` and the read end of its standard output closed at once, as
/// when the reader of `| head` has gone (stderr captured).
pub fn run_with_closed_stdout(bin: &str, args: &[&str]) -> Output {
    let mut child = Command::new(bin)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    drop(child.stdout.take());
    child.wait_with_output().expect("the binary ends")
}
