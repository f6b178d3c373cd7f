//! Checkpoints written by an earlier build still resume (docs/training.md promises it):
//! the binary checkpoints in `tests/golden/checkpoint-v1/` (see its README) read into
//! this build's state and write back to the same bytes, and resume a run of the
//! settings they were made with.

use std::path::{Path, PathBuf};
use taac_train::checkpoint::{read_binary, save_binary};
use taac_train::config::{Hyper, Method};
use taac_train::run::{Trainer, TrainerState};

/// The settings the golden runs were made with (the README's command).
fn settings() -> Hyper {
    let mut h = Hyper::preset("simple-control").unwrap();
    for s in [
        "hidden=8,8",
        "mini_batch_size=8",
        "initial_collect_steps=100",
        "eval_episodes=1",
        "eval_interval=300",
        "replay_size=1000",
    ] {
        h.set(s).unwrap();
    }
    h
}

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/golden/checkpoint-v1/{name}.bin"))
}

#[test]
fn version_1_checkpoints_read_write_back_byte_for_byte_and_resume() {
    let dir = std::env::temp_dir().join(format!("taac-golden-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, method) in [
        ("taac", Method::Taac),
        ("sac-krep", Method::SacKrep),
        ("sac-hybrid", Method::SacHybrid),
    ] {
        let path = golden(name);
        let state: TrainerState = read_binary(&path, 1 << 20).unwrap();
        let again = dir.join(format!("{name}.bin"));
        save_binary(&again, &state).unwrap();
        assert!(
            std::fs::read(&again).unwrap() == std::fs::read(&path).unwrap(),
            "{name}: this build writes the state it read back to other bytes"
        );
        let mut t = Trainer::new("Pendulum-v1", method, settings(), 5).unwrap();
        t.restore_file(&path).unwrap();
        assert_eq!(t.frames, 300, "{name}");
        while t.frames < 320 {
            t.step().unwrap();
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
