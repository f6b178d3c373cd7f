//! What a run directory holds besides its checkpoint and metrics: `config.json` (what
//! the run was started with, so `--resume` and `eval` can rebuild it) and, once it has
//! finished, `summary.json` (its final evaluation and speed). Also finding runs under a
//! directory, for `report`.

use crate::config::{Hyper, Method};
use crate::error::Error;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// What the run was started with ([`RunArgs`]).
pub const CONFIG: &str = "config.json";
/// Everything to resume from ([`crate::run::TrainerState`], binary: [`crate::checkpoint`]),
/// rewritten at every evaluation.
pub const CHECKPOINT: &str = "checkpoint.bin";
/// The checkpoint as builds before the binary format wrote it (JSON): resumed from
/// where no [`CHECKPOINT`] exists, and removed once one is written.
pub const JSON_CHECKPOINT: &str = "checkpoint.json";
/// One row per evaluation ([`crate::metrics::Row`]).
pub const METRICS: &str = "metrics.csv";
/// The final evaluation ([`Summary`]): present once the run has finished.
pub const SUMMARY: &str = "summary.json";
/// The exported policy, written when the run finishes.
pub const POLICY: &str = "policy.taac";
/// Held locked by the process training in the directory (its pid inside, for messages).
pub const LOCK: &str = "run.lock";
/// The run's own files, which nothing else may overwrite.
pub const OWN_FILES: [&str; 6] = [CONFIG, CHECKPOINT, JSON_CHECKPOINT, METRICS, SUMMARY, LOCK];

/// The checkpoint the run in `dir` resumes from, if it has one: the binary one, else an
/// older build's JSON one.
pub fn checkpoint_in(dir: &Path) -> Option<PathBuf> {
    [CHECKPOINT, JSON_CHECKPOINT]
        .iter()
        .map(|name| dir.join(name))
        .find(|path| path.exists())
}

/// Writes `bytes` to `path` so that neither a kill nor a power cut leaves a torn file:
/// into a temporary file of this writer's own in the same directory, flushed to the
/// disk, renamed over `path`, and the directory flushed so the rename itself is
/// durable. A reader sees the old file or the new one, never a mixture.
///
/// The temporary name (`.NAME.PID.N.tmp`) is unique to the process and the call, so
/// concurrent writers never write into each other's file; [`RunDir`] removes those
/// left behind by a killed writer.
///
/// # Errors
/// [`Error::Io`] naming `path`; the temporary file is removed on failure, and `path`
/// is unchanged.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed) + 1;
    crash_point(call, Stage::Before);
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path.file_name().map_or_else(
        || std::borrow::Cow::Borrowed("file"),
        |n| n.to_string_lossy(),
    );
    let tmp = dir.join(format!(
        ".{name}.{}.{}{TEMP_SUFFIX}",
        std::process::id(),
        call
    ));
    let result = (|| -> std::io::Result<()> {
        let mut file = File::options().write(true).create_new(true).open(&tmp)?;
        let (first, second) = bytes.split_at(bytes.len() / 2);
        file.write_all(first)?;
        crash_point(call, Stage::Half);
        file.write_all(second)?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)?;
        crash_point(call, Stage::Renamed);
        // the rename is durable once the directory is; a directory that cannot be
        // opened for syncing (some file systems) still had the rename done
        if let Ok(d) = File::open(dir) {
            d.sync_all()?;
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| Error::io(format!("cannot write {}", path.display()), e))
}

/// Where inside a write [`crash_point`] can stop the process.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// Before anything is written.
    Before,
    /// Half of the temporary file written.
    Half,
    /// Renamed into place, the directory not yet synced.
    Renamed,
}

/// Fault injection for the durability tests: with `TAAC_CRASH_AT=N:STAGE` in the
/// environment (STAGE `before`, `half` or `renamed`), the process aborts at that stage of
/// its `N`-th [`write_atomically`] (counted from 1), as a kill or a power cut would stop
/// it. Unset, this costs one read of a cached variable per write.
fn crash_point(call: u64, stage: Stage) {
    static AT: std::sync::OnceLock<Option<(u64, Stage)>> = std::sync::OnceLock::new();
    let at = AT.get_or_init(|| {
        let spec = std::env::var("TAAC_CRASH_AT").ok()?;
        let (n, stage) = spec.split_once(':')?;
        let stage = match stage {
            "before" => Stage::Before,
            "half" => Stage::Half,
            "renamed" => Stage::Renamed,
            _ => return None,
        };
        Some((n.parse().ok()?, stage))
    });
    if *at == Some((call, stage)) {
        std::process::abort();
    }
}

/// How temporary files of [`write_atomically`] end.
const TEMP_SUFFIX: &str = ".tmp";

/// A run directory held by this process: while it lives no other `taac-train` can
/// train in the same directory (an advisory lock on [`LOCK`], released by the system
/// when the process ends, however it ends).
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    _lock: File,
}

impl RunDir {
    /// A new run directory at `path`: created (with its parents) if missing, or taken
    /// if it exists and holds no run yet (nothing but an earlier lock file and
    /// temporary files, which a start killed before its first write leaves).
    ///
    /// # Errors
    /// The directory holds a run (resume it instead), is in use, or cannot be created.
    pub fn create(path: &Path) -> Result<Self, Error> {
        std::fs::create_dir_all(path)
            .map_err(|e| Error::io(format!("cannot create {}", path.display()), e))?;
        let dir = Self::lock(path)?;
        let held: Vec<String> = std::fs::read_dir(path)
            .map_err(|e| Error::io(format!("cannot read {}", path.display()), e))?
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != LOCK && !is_temp(n))
            .collect();
        if !held.is_empty() {
            let what = if held.iter().any(|n| n == CONFIG) {
                "holds a run; pass --resume to continue it, or choose a new --out"
            } else {
                "exists and is not empty; choose a new --out"
            };
            return Err(Error::Invalid(format!("{} {what}", path.display())));
        }
        Ok(dir)
    }

    /// The run directory at `path`, to continue, evaluate or export its run.
    ///
    /// # Errors
    /// No run there (no [`CONFIG`]), or another process is training in it.
    pub fn open(path: &Path) -> Result<Self, Error> {
        if !path.join(CONFIG).is_file() {
            return Err(Error::Invalid(format!(
                "{} holds no run (no {CONFIG}); start one with train --out",
                path.display()
            )));
        }
        Self::lock(path)
    }

    fn lock(path: &Path) -> Result<Self, Error> {
        let lock_path = path.join(LOCK);
        let mut file = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| Error::io(format!("cannot open {}", lock_path.display()), e))?;
        if let Err(e) = file.try_lock() {
            let holder = std::fs::read_to_string(&lock_path).unwrap_or_default();
            return Err(match e {
                std::fs::TryLockError::WouldBlock => Error::Locked(format!(
                    "{} is in use by another taac-train (pid {}); wait for it to finish or stop it",
                    path.display(),
                    holder.trim()
                )),
                std::fs::TryLockError::Error(e) => {
                    Error::io(format!("cannot lock {}", lock_path.display()), e)
                }
            });
        }
        // who holds it, for the message above; the lock, not this text, is what counts
        let _ = file
            .set_len(0)
            .and_then(|()| writeln!(file, "{}", std::process::id()));
        let dir = Self {
            path: path.to_path_buf(),
            _lock: file,
        };
        dir.remove_temps();
        Ok(dir)
    }

    /// Removes temporary files that killed writers left: ours, and the one name
    /// (`checkpoint.tmp`) of the versions before each writer had its own.
    fn remove_temps(&self) {
        let Ok(entries) = std::fs::read_dir(&self.path) else {
            return;
        };
        for entry in entries.filter_map(Result::ok) {
            let name = entry.file_name().to_string_lossy().into_owned();
            if is_temp(&name) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path of one of its files ([`CONFIG`], [`CHECKPOINT`], ...).
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Writes one of its files with [`write_atomically`].
    ///
    /// # Errors
    /// The I/O error, naming the file.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<(), Error> {
        write_atomically(&self.file(name), bytes)
    }
}

/// Whether `name` is a temporary file of [`write_atomically`] or of older versions.
fn is_temp(name: &str) -> bool {
    (name.starts_with('.') && name.ends_with(TEMP_SUFFIX))
        || OWN_FILES
            .iter()
            .any(|own| Path::new(own).with_extension("tmp") == Path::new(name))
}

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
    /// Every hyperparameter the preset and overrides resolved to when the run started,
    /// for a reader of the run (the preset and overrides above are what a resume
    /// rebuilds it from); absent in runs of before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolved: Option<Hyper>,
}

/// The version of what a run computes: bumped with every change that makes a run of the
/// same settings and seed train differently, so that records of one comparison can be
/// told to come from one trainer. 1: everything before it was recorded; 2: the bias
/// gradients' summation order (16 running sums), SAC-EZ's schedule from the end of the
/// collection, and the bf16 backend; 3: native plants' resets draw as Gymnasium's
/// (`firmware_sim::gym_random`), training episodes' seeds have the top bit set and every
/// evaluation runs on seeds 0, 1, ... (`firmware_sim::FIRST_EVAL_SEED`).
pub const NUMERICS: u32 = 3;

/// This build's trainer as `config.json` records it: the crate's version and
/// [`NUMERICS`].
pub fn trainer() -> String {
    format!(
        "taac-train {}, numerics {NUMERICS}",
        env!("CARGO_PKG_VERSION")
    )
}

/// The largest frame budget a run takes: far beyond any experiment (1e10 frames is
/// years of training here), so that a mistyped or edited budget is refused instead of
/// training for ever.
pub const MAX_FRAMES: u64 = 10_000_000_000;

impl RunArgs {
    /// The method and hyperparameters these arguments name.
    ///
    /// # Errors
    /// An unknown method, preset or key, or a bad value.
    pub fn resolve(&self) -> Result<(Method, Hyper), Error> {
        if !(1..=MAX_FRAMES).contains(&self.frames) {
            return Err(Error::Invalid(format!(
                "the frame budget must be between 1 and {MAX_FRAMES}, not {}",
                self.frames
            )));
        }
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
    /// Wall-clock seconds of training, summed over the sessions of a resumed run (work
    /// lost past a checkpoint to an interruption is not counted; records made before
    /// the sum count the last session alone).
    pub seconds: f64,
    /// Environment frames per wall-clock second, updates included: `frames / seconds`.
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
pub fn read_args(dir: &Path) -> Result<RunArgs, Error> {
    crate::checkpoint::load(&dir.join(CONFIG))
}

/// `summary.json` of the run in `dir`, if it has finished.
pub fn read_summary(dir: &Path) -> Option<Summary> {
    crate::checkpoint::load(&dir.join(SUMMARY)).ok()
}

/// Every run directory (one holding `config.json`) at or under `root`, sorted.
pub fn find_runs(root: &Path) -> Vec<PathBuf> {
    find_dirs_with(root, CONFIG)
}

/// Every directory at or under `root` that holds a file `name`, sorted, without looking
/// inside run directories (a run holds nothing else of interest).
pub fn find_dirs_with(root: &Path, name: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join(name).is_file() {
            found.push(dir.clone());
        }
        if dir.join(CONFIG).is_file() {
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
            resolved: None,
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
        // a budget no run could reach (an edited config.json) is refused, not trained
        let endless = RunArgs {
            frames: u64::MAX,
            ..args.clone()
        };
        let err = endless.resolve().unwrap_err().to_string();
        assert!(err.contains("frame budget"), "{err}");
        assert!(read_summary(&found[0]).is_none());
        std::fs::remove_dir_all(root).unwrap();
    }

    /// `hold_rewards` is left out of the serialised `Hyper` (checkpoints keep format 1's
    /// layout), so a resume has only the overrides to take it from: a per-frame run
    /// written to and read back from `config.json` resolves per-frame again, and one
    /// without the override resolves to `whole`.
    #[test]
    fn hold_rewards_come_back_from_the_overrides_of_config_json() {
        use crate::config::HoldRewards;
        let dir = std::env::temp_dir().join(format!("taac-holds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut args = RunArgs {
            plant: "Pendulum-v1".into(),
            method: "sac-krep".into(),
            seed: 0,
            frames: 100,
            preset: "simple-control".into(),
            overrides: vec!["hold_rewards=per-frame".into()],
            backend: None,
            trainer: Some(trainer()),
            resolved: None,
        };
        let (_, hyper) = args.resolve().unwrap();
        assert_eq!(hyper.hold_rewards, HoldRewards::PerFrame);
        args.resolved = Some(hyper);
        crate::checkpoint::save(&dir.join(CONFIG), &args).unwrap();
        let text = std::fs::read_to_string(dir.join(CONFIG)).unwrap();
        let resolved = text.split("\"resolved\"").nth(1).unwrap();
        assert!(
            !resolved.contains("hold_rewards"),
            "not in the resolved table: {text}"
        );
        let back = read_args(&dir).unwrap();
        assert_eq!(
            back.resolve().unwrap().1.hold_rewards,
            HoldRewards::PerFrame
        );
        let plain = RunArgs {
            overrides: Vec::new(),
            ..back
        };
        assert_eq!(plain.resolve().unwrap().1.hold_rewards, HoldRewards::Whole);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
