//! A PIL target that misbehaves is the target's error, named as such, never a panic or
//! a plant's fault: a stand-in for QEMU (`TAAC_QEMU`) speaks the protocol of
//! `firmware-sim/src/pil.rs` and then answers a decision wrongly, or dies saying why.

#[path = "../../taac-infer/tests/common/mod.rs"]
mod common;
use taac_test_support::cli::{python_stand_in, scratch};

/// The protocol's start (R, P, S) done right, then every `D` answered per `FAKE_PIL`.
const FAKE: &str = r#"
import os, struct, sys
mode = os.environ["FAKE_PIL"]
i, o = sys.stdin.buffer, sys.stdout.buffer
def take(n):
    b = i.read(n)
    if len(b) < n:
        sys.exit(0)
    return b
o.write(b"R"); o.flush()
assert take(1) == b"P"
(n,) = struct.unpack("<I", take(4)); take(n)
o.write(b"\0"); o.flush()
assert take(1) == b"S"; take(8)
o.write(b"\0"); o.flush()
while True:
    r = take(1)
    if r == b"E":
        o.write(b"\0")
    elif r == b"D":
        take(1); (k,) = struct.unpack("<B", take(1)); take(4 * k)
        if mode == "die":
            sys.stderr.write("qemu: fatal: Lockup: can't escalate 3 to HardFault\n")
            sys.stderr.flush()
            sys.exit(1)
        values = [0.5, 0.5, 0.5] if mode == "three" else [float("nan")]
        o.write(b"\0\1" + struct.pack("<ffIB", 1.0, 2.0, 10, len(values)))
        o.write(struct.pack("<%df" % len(values), *values))
    elif r == b"M":
        o.write(struct.pack("<I", 1024))
    else:
        sys.exit(0)
    o.flush()
"#;

#[test]
fn a_target_that_answers_wrongly_or_dies_is_named_and_nothing_panics() {
    let dir = scratch("pil-faults");
    let script = dir.join("fake_pil.py");
    std::fs::write(&script, FAKE).unwrap();
    let qemu = python_stand_in(&dir, &script);
    let policy = common::mcc_file(&dir, 8, 2);
    for (mode, says) in [
        (
            "three",
            "answered tick 0 with 3 action values; the policy acts on 1",
        ),
        ("nan", "answered tick 0 with a non-finite action value"),
        ("die", "QEMU said: qemu: fatal: Lockup"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
            .args(["run", "--policy", policy.to_str().unwrap()])
            .args(["--plant", "MountainCarContinuous-v0", "--episodes", "1"])
            .args(["--pil", "/the/firmware.elf"])
            .env("TAAC_QEMU", &qemu)
            .env("FAKE_PIL", mode)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{mode}: {err}");
        assert!(
            err.contains("the target /the/firmware.elf"),
            "{mode}: {err}"
        );
        assert!(err.contains(says), "{mode}: {err}");
        assert!(!err.contains("panicked"), "{mode}: {err}");
        assert!(
            !err.contains("MountainCar"),
            "{mode}: blamed on the plant: {err}"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}
