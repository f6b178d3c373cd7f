//! What the command-line tests of `firmware-sim` and `taac-train` share.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs the program `bin` with `args`.
pub fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A fresh scratch directory for test `name` of this process, numbered per call. Tests
/// of one binary run as threads of one process, so two that ask for the same name at
/// once (through a helper such as [`misbehaving_python`]) must still get two
/// directories, or one removes and rewrites the other's files while it uses them (CI
/// once saw "Permission denied" from exactly that).
pub fn scratch(name: &str) -> PathBuf {
    static CALLS: AtomicUsize = AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("taac-cli-{name}-{}-{call}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Exit status 2 and one `error: ...` line that mentions `needle` (followed, for an
/// argument clap refuses, by clap's own usage lines, which are kept whole).
pub fn assert_bad_input(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    let mut lines = stderr.trim_end().lines();
    let first = lines.next().unwrap_or_default();
    assert!(first.starts_with("error: "), "{stderr}");
    assert!(first.contains(needle), "{stderr} should mention {needle}");
    let clap = ["", "Usage:", "For more information", "  tip:", "  "];
    assert!(
        lines.all(|l| clap.iter().any(|c| l.starts_with(c))),
        "one line of ours, then only clap's: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// A stand-in bridge interpreter that runs `firmware-sim/tests/bridge/misbehave.py` in
/// `mode` from step `after` on (see that file); written into a scratch directory of its
/// own.
pub fn misbehaving_python(mode: &str, after: u32) -> PathBuf {
    let dir = scratch(&format!("misbehave-{mode}-{after}"));
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../firmware-sim/tests/bridge/misbehave.py");
    let path = dir.join("python.sh");
    std::fs::write(
        &path,
        format!(
            "#!/bin/sh\nFAKE_MODE={mode} FAKE_AFTER={after} exec python3 {}\n",
            script.display()
        ),
    )
    .unwrap();
    Command::new("chmod").arg("+x").arg(&path).status().unwrap();
    path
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Two tests running at once that ask for the same stand-in get two files, so that
    /// neither rewrites the other's while it starts.
    #[test]
    fn the_same_stand_in_asked_twice_is_two_files() {
        let first = misbehaving_python("none", 0);
        let second = misbehaving_python("none", 0);
        assert_ne!(first.parent(), second.parent());
        for path in [&first, &second] {
            let mode = std::os::unix::fs::PermissionsExt::mode(
                &std::fs::metadata(path).unwrap().permissions(),
            );
            assert_eq!(mode & 0o111, 0o111, "{} is executable", path.display());
            std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
        }
    }
}
