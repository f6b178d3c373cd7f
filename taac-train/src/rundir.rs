//! What a run directory holds besides its checkpoint and metrics: `config.json` (what
//! the run was started with, so `--resume` and `eval` can rebuild it) and, once it has
//! finished, `summary.json` (its final evaluation and speed). Also finding runs under a
//! directory, for `report`.

use crate::config::{Hyper, Method};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a run was started with; `config.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunArgs {
    /// The plant.
    pub plant: String,
    /// The method's name.
    pub method: String,
    /// The run's seed.
    pub seed: u64,
    /// The frame budget.
    pub frames: u64,
    /// The Table 6 preset.
    pub preset: String,
    /// `key=value` overrides of the preset, in order.
    pub overrides: Vec<String>,
    /// The matrix backend the run started on ([`crate::nn::gemm::Backend::name`]);
    /// absent in runs of before it was recorded, all of which ran on f32.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backend: Option<String>,
    /// The trainer that started the run ([`trainer`]); absent in runs of before it was
    /// recorded (numerics 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trainer: Option<String>,
}

/// The version of what a run computes: bumped with every change that makes a run of the
/// same settings and seed train differently, so that records of one comparison can be
/// told to come from one trainer. 1: everything before it was recorded; 2: the bias
/// gradients' summation order (16 running sums), SAC-EZ's schedule from the end of the
/// collection, and the bf16 backend.
pub const NUMERICS: u32 = 2;

/// This build's trainer as `config.json` records it: the crate's version and
/// [`NUMERICS`].
pub fn trainer() -> String {
    format!(
        "taac-train {}, numerics {NUMERICS}",
        env!("CARGO_PKG_VERSION")
    )
}

impl RunArgs {
    /// The method and hyperparameters these arguments name.
    ///
    /// # Errors
    /// An unknown method, preset or key, or a bad value.
    pub fn resolve(&self) -> Result<(Method, Hyper), String> {
        let method = Method::parse(&self.method)?;
        let mut hyper = Hyper::preset(&self.preset)?;
        // SAC-EZ anneals epsilon over the first tenth of the run's frames
        hyper.ez_epsilon_frames = usize::try_from(self.frames / 10).unwrap_or(usize::MAX);
        for s in &self.overrides {
            hyper.set(s)?;
        }
        hyper.validate()?;
        Ok((method, hyper))
    }
}

/// A finished run's final evaluation; `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Frames trained.
    pub frames: u64,
    /// Mean greedy return of the final evaluation.
    pub final_return: f64,
    /// Its episodes' returns.
    pub final_returns: Vec<f64>,
    /// Its repeat ratio.
    pub repeat_ratio: f64,
    /// Wall-clock seconds of training (of the last session, when resumed).
    pub seconds: f64,
    /// Environment frames per wall-clock second, updates included.
    pub frames_per_second: f64,
    /// Episodes finished during the initial collection, and how many of them met the
    /// plant's success criterion (absent in runs of before).
    #[serde(default)]
    pub warmup: (u64, u64),
    /// The matrix backend of the run's (last session's) updates; absent in runs of
    /// before it was recorded, all of which ran on f32.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backend: Option<String>,
}

/// `config.json` of the run in `dir`.
///
/// # Errors
/// A missing or unreadable file.
pub fn read_args(dir: &Path) -> Result<RunArgs, String> {
    crate::checkpoint::load(&dir.join("config.json"))
}

/// `summary.json` of the run in `dir`, if it has finished.
pub fn read_summary(dir: &Path) -> Option<Summary> {
    crate::checkpoint::load(&dir.join("summary.json")).ok()
}

/// Every run directory (one holding `config.json`) at or under `root`, sorted.
pub fn find_runs(root: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("config.json").is_file() {
            found.push(dir);
            continue;
        }
        if let Ok(entries) = std::fs::read_dir(&dir) {
            stack.extend(
                entries
                    .filter_map(Result::ok)
                    .map(|e| e.path())
                    .filter(|p| p.is_dir()),
            );
        }
    }
    found.sort();
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_are_found_at_any_depth_and_args_resolve() {
        let root = std::env::temp_dir().join(format!("taac-rundir-{}", std::process::id()));
        let args = RunArgs {
            plant: "Pendulum-v1".into(),
            method: "sac".into(),
            seed: 2,
            frames: 100,
            preset: "simple-control".into(),
            overrides: vec!["lr=1e-3".into()],
            backend: Some("f32-faer".into()),
            trainer: Some(trainer()),
        };
        for dir in ["a/sac-2", "b/c/taac-0", "d"] {
            let dir = root.join(dir);
            std::fs::create_dir_all(&dir).unwrap();
            crate::checkpoint::save(&dir.join("config.json"), &args).unwrap();
        }
        std::fs::create_dir_all(root.join("e/empty")).unwrap();
        let found = find_runs(&root);
        assert_eq!(found.len(), 3);
        assert_eq!(read_args(&found[0]).unwrap(), args);
        let (method, hyper) = args.resolve().unwrap();
        assert_eq!((method, hyper.lr), (Method::Sac, 1e-3));
        assert_eq!(hyper.ez_epsilon_frames, 10, "a tenth of the 100 frames");
        let set = RunArgs {
            overrides: vec!["ez_epsilon_frames=7".into()],
            ..args.clone()
        };
        assert_eq!(set.resolve().unwrap().1.ez_epsilon_frames, 7);
        assert!(read_summary(&found[0]).is_none());
        std::fs::remove_dir_all(root).unwrap();
    }
}
