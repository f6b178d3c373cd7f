//! `taac-train sweep`: methods x plants x seeds at one budget and preset, each run a
//! `taac-train train` child process (so a crash or a bridged plant's failure ends one
//! run, not the sweep), several at once, all under one directory as
//! `ROOT/PLANT/METHOD-sSEED/`, with each run's output in `ROOT/logs/`.
//!
//! Resumable: a run with a `summary.json` for the budget is skipped, a
//! started one (its `config.json` written) is resumed, any other is started afresh.
//!
//! On a cluster, [`slurm_script`] writes the same plan as a Slurm array job: each task is
//! this sweep narrowed to one run (`--task N`), so a pre-empted or failed task that is
//! requeued, or the script submitted again, resumes its run and skips finished ones.

use crate::error::Error;
use crate::rundir::{self, RunArgs};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// What a sweep runs (recorded in its directory by [`crate::progress::record_plan`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Methods, by name.
    pub methods: Vec<String>,
    /// Plants, by name.
    pub plants: Vec<String>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// The frame budget of every run.
    pub frames: u64,
    /// The preset of every run.
    pub preset: String,
    /// Overrides applied to every run.
    pub overrides: Vec<String>,
}

/// Where a run of the sweep stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// `summary.json` shows the whole budget trained.
    Finished,
    /// It has started (its `config.json` exists): `train --resume` continues it.
    Partial,
    /// Nothing usable yet.
    Fresh,
    /// The directory holds a run of other settings, which the sweep leaves alone.
    Other,
}

/// One run of a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// What the run is started with.
    pub args: RunArgs,
    /// Its directory.
    pub dir: PathBuf,
    /// Its log file.
    pub log: PathBuf,
}

impl Plan {
    /// Checks every name before anything runs.
    ///
    /// # Errors
    /// An unknown method or preset, a bad override, an empty list, an unknown plant.
    pub fn validate(&self) -> Result<(), Error> {
        if self.methods.is_empty() || self.plants.is_empty() || self.seeds.is_empty() {
            return Err(Error::Invalid(
                "a sweep needs at least one method, one plant and one seed".into(),
            ));
        }
        for job in self.jobs(Path::new(".")) {
            job.args.resolve()?;
        }
        for plant in &self.plants {
            if !plant.starts_with(firmware_sim::bridge::PREFIX) {
                firmware_sim::make(plant)?;
            }
        }
        Ok(())
    }

    /// Whether `other` names the same runs: the same methods, plants and seeds in any
    /// order (which only orders the jobs, and so their `--task` numbers), the same
    /// budget, preset and overrides (in order, since a later override of a key wins).
    pub fn names_same_runs(&self, other: &Plan) -> bool {
        fn set<T: Ord + Clone>(v: &[T]) -> std::collections::BTreeSet<T> {
            v.iter().cloned().collect()
        }
        set(&self.methods) == set(&other.methods)
            && set(&self.plants) == set(&other.plants)
            && set(&self.seeds) == set(&other.seeds)
            && self.frames == other.frames
            && self.preset == other.preset
            && self.overrides == other.overrides
    }

    /// The runs, plant by plant, then method, then seed.
    pub fn jobs(&self, root: &Path) -> Vec<Job> {
        let mut jobs = Vec::new();
        for plant in &self.plants {
            for method in &self.methods {
                for &seed in &self.seeds {
                    let name = format!("{method}-s{seed}");
                    let plant_dir = plant.replace(':', "_");
                    jobs.push(Job {
                        args: RunArgs {
                            plant: plant.clone(),
                            method: method.clone(),
                            seed,
                            frames: self.frames,
                            preset: self.preset.clone(),
                            overrides: self.overrides.clone(),
                            backend: None,
                            trainer: None,
                            resolved: None,
                        },
                        dir: root.join(&plant_dir).join(&name),
                        log: root.join("logs").join(format!("{plant_dir}-{name}.log")),
                    });
                }
            }
        }
        jobs
    }
}

/// Where the run of `job` stands: only a run of the job's own settings (plant, method,
/// seed, preset and overrides) counts as the job's, finished once its summary covers
/// the budget.
pub fn state(job: &Job) -> State {
    let dir = &job.dir;
    let Ok(found) = rundir::read_args(dir) else {
        return State::Fresh;
    };
    if other_settings(&found, &job.args).is_some() {
        return State::Other;
    }
    match rundir::read_summary(dir) {
        Some(s) if s.frames >= job.args.frames => State::Finished,
        // a run killed before its first checkpoint has its config: --resume restarts it
        _ => State::Partial,
    }
}

/// How the run `found` differs from what `want` asks for, if it does (the budget, the
/// backend and the trainer aside).
fn other_settings(found: &RunArgs, want: &RunArgs) -> Option<String> {
    let fields = [
        ("plant", found.plant.clone(), want.plant.clone()),
        ("method", found.method.clone(), want.method.clone()),
        ("seed", found.seed.to_string(), want.seed.to_string()),
        ("preset", found.preset.clone(), want.preset.clone()),
        (
            "overrides",
            found.overrides.join(" "),
            want.overrides.join(" "),
        ),
    ];
    fields
        .into_iter()
        .find(|(_, f, w)| f != w)
        .map(|(name, f, w)| format!("its {name} is '{f}', the sweep's '{w}'"))
}

/// How one run of a sweep ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The run.
    pub job: Job,
    /// `None` when it finished (now or before), else what went wrong (its message).
    pub error: Option<String>,
    /// Whether it had finished before this sweep started.
    pub skipped: bool,
}

/// The command line of `taac-train train` for `job` in state `state`.
fn train_args(job: &Job, state: State) -> Vec<String> {
    let out = job.dir.display().to_string();
    let frames = job.args.frames.to_string();
    if state == State::Partial {
        return ["train", "--resume", "--out", &out, "--frames", &frames]
            .map(String::from)
            .to_vec();
    }
    let mut args: Vec<String> = [
        "train",
        "--plant",
        &job.args.plant,
        "--method",
        &job.args.method,
        "--seed",
        &job.args.seed.to_string(),
        "--frames",
        &frames,
        "--preset",
        &job.args.preset,
        "--out",
        &out,
    ]
    .map(String::from)
    .to_vec();
    for o in &job.args.overrides {
        args.extend(["--set".to_string(), o.clone()]);
    }
    args
}

/// Runs `job` with the `taac-train` program `exe`.
fn run_one(exe: &Path, job: &Job) -> Result<(), Error> {
    let state = state(job);
    if state == State::Other {
        let why = rundir::read_args(&job.dir)
            .ok()
            .and_then(|found| other_settings(&found, &job.args))
            .unwrap_or_default();
        return Err(Error::Invalid(format!(
            "{} holds a run of other settings ({why}); the sweep leaves it alone: move it, or sweep into another --out",
            job.dir.display()
        )));
    }
    if state == State::Fresh && job.dir.exists() {
        // started but stopped before its first checkpoint: nothing to keep
        std::fs::remove_dir_all(&job.dir)
            .map_err(|e| Error::io(format!("cannot clear {}", job.dir.display()), e))?;
    }
    if let Some(parent) = job.dir.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|e| Error::io(format!("cannot create {}", parent.display()), e))?;
    }
    let cannot_log = |e| Error::io(format!("cannot write {}", job.log.display()), e);
    let log = std::fs::File::create(&job.log).map_err(cannot_log)?;
    let err = log.try_clone().map_err(cannot_log)?;
    let status = Command::new(exe)
        .args(train_args(job, state))
        .stdout(log)
        .stderr(err)
        .status()
        .map_err(|e| Error::io(format!("cannot start {}", exe.display()), e))?;
    if status.success() {
        Ok(())
    } else {
        let text = std::fs::read_to_string(&job.log).unwrap_or_default();
        let last = text
            .lines()
            .rev()
            .find(|l| l.starts_with("error"))
            .unwrap_or("no error line");
        Err(Error::RunFailed(format!(
            "{status}: {last} (log: {})",
            job.log.display()
        )))
    }
}

/// Runs every job of `plan` under `root` (or only job `task`, counted from 0 in
/// [`Plan::jobs`] order, as a Slurm array task does), `parallel` at a time, with the
/// `taac-train` program `exe`; `report` is called as each run starts and ends.
///
/// # Errors
/// The root or log directory cannot be created, or `task` is not a job of the plan.
/// Runs that fail are reported in their [`Outcome`], and the others go on.
pub fn run(
    plan: &Plan,
    root: &Path,
    parallel: usize,
    task: Option<usize>,
    exe: &Path,
    report: &(dyn Fn(&str) + Sync),
) -> Result<Vec<Outcome>, Error> {
    let jobs = plan.jobs(root);
    let total = jobs.len();
    if let Some(t) = task.filter(|&t| t >= total) {
        return Err(Error::Invalid(format!(
            "--task {t} is not a run of this sweep (it has {total}: 0 to {})",
            total - 1
        )));
    }
    let logs = root.join("logs");
    std::fs::create_dir_all(&logs)
        .map_err(|e| Error::io(format!("cannot create {}", logs.display()), e))?;
    crate::progress::record_plan(root, plan)?;
    let queue = Mutex::new(
        jobs.into_iter()
            .enumerate()
            .filter(|(i, _)| task.is_none_or(|t| t == *i))
            .collect::<VecDeque<_>>(),
    );
    let outcomes = Mutex::new(Vec::with_capacity(total));
    std::thread::scope(|scope| {
        for _ in 0..parallel.max(1) {
            scope.spawn(|| {
                loop {
                    let next = queue
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .pop_front();
                    let Some((i, job)) = next else { break };
                    let name = format!(
                        "[{}/{total}] {} {} seed {}",
                        i + 1,
                        job.args.plant,
                        job.args.method,
                        job.args.seed
                    );
                    let state = state(&job);
                    let skipped = state == State::Finished;
                    let error = if skipped {
                        report(&format!("{name}: finished before, skipped"));
                        None
                    } else {
                        // said here, not only in the run's log, so that a user watching a
                        // requeued sweep sees that its work was kept
                        let how = match rundir::checkpoint_in(&job.dir) {
                            Some(_) if state == State::Partial => "resumed from its checkpoint",
                            _ => "started",
                        };
                        report(&format!("{name}: {how}"));
                        let result = run_one(exe, &job).err().map(|e| e.to_string());
                        match &result {
                            None => report(&format!("{name}: finished")),
                            Some(e) => report(&format!("{name}: FAILED {e}")),
                        }
                        result
                    };
                    outcomes
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push(Outcome {
                            job,
                            error,
                            skipped,
                        });
                }
            });
        }
    });
    Ok(outcomes
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner))
}

/// What `sweep --slurm` writes besides the plan: where the runs go, the program that
/// runs them, and `#SBATCH` options the user adds or overrides.
#[derive(Clone, Debug, PartialEq)]
pub struct Slurm {
    /// The sweep's directory, absolute (the tasks may start anywhere).
    pub root: PathBuf,
    /// The `taac-train` program, absolute.
    pub exe: PathBuf,
    /// `KEY=VALUE` pairs, each written as `#SBATCH --KEY=VALUE`; a key given here
    /// replaces the default of the same name.
    pub options: Vec<(String, String)>,
}

/// Cores per task: a run trains its two critic replicas on two threads.
pub const SLURM_CPUS_PER_TASK: usize = 2;

/// The `sbatch` script of `plan`: one array task per run, each the same `sweep` command
/// narrowed to its run by `--task $SLURM_ARRAY_TASK_ID`, so that a task resumes its run
/// from the last checkpoint when it is requeued (pre-empted, failed, or the script
/// submitted again) and does nothing once the run is finished.
///
/// # Errors
/// An option that is not `KEY=VALUE` with a key of letters, digits and `-`, or a sweep
/// directory whose path has whitespace.
pub fn slurm_script(plan: &Plan, slurm: &Slurm) -> Result<String, Error> {
    if slurm
        .root
        .display()
        .to_string()
        .contains(char::is_whitespace)
    {
        return Err(Error::Invalid(format!(
            "--out {}: a sweep for Slurm needs a path without spaces (the #SBATCH --output line cannot carry one)",
            slurm.root.display()
        )));
    }
    let n = plan.jobs(&slurm.root).len();
    let logs = slurm.root.join("logs");
    let mut options: Vec<(String, String)> = vec![
        ("job-name".into(), "taac-sweep".into()),
        ("array".into(), format!("0-{}", n.saturating_sub(1))),
        ("cpus-per-task".into(), SLURM_CPUS_PER_TASK.to_string()),
        (
            "output".into(),
            logs.join("slurm-%A_%a.out").display().to_string(),
        ),
        ("requeue".into(), String::new()),
    ];
    for (key, value) in &slurm.options {
        if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '-') {
            return Err(Error::Invalid(format!(
                "--slurm-option '{key}={value}': the key must be an sbatch option's name (letters, digits, -)"
            )));
        }
        match options.iter_mut().find(|(k, _)| k == key) {
            Some(slot) => slot.1.clone_from(value),
            None => options.push((key.clone(), value.clone())),
        }
    }
    let mut args: Vec<String> = vec![
        slurm.exe.display().to_string(),
        "sweep".into(),
        "--methods".into(),
        plan.methods.join(","),
        "--plants".into(),
        plan.plants.join(","),
        "--seeds".into(),
        plan.seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(","),
        "--frames".into(),
        plan.frames.to_string(),
        "--preset".into(),
        plan.preset.clone(),
    ];
    for o in &plan.overrides {
        args.extend(["--set".to_string(), o.clone()]);
    }
    args.extend(["--out".to_string(), slurm.root.display().to_string()]);
    let mut script = String::from("#!/bin/bash\n");
    script.push_str(&format!(
        "# taac-train sweep: {n} runs, one array task each; submit with `sbatch {}`.\n\
         # A task resumes its run from the last checkpoint; a finished run is skipped.\n",
        slurm.root.join("sweep.sbatch").display()
    ));
    for (key, value) in &options {
        if value.is_empty() {
            script.push_str(&format!("#SBATCH --{key}\n"));
        } else {
            script.push_str(&format!("#SBATCH --{key}={value}\n"));
        }
    }
    script.push_str("set -euo pipefail\nexec");
    for a in &args {
        script.push(' ');
        script.push_str(&shell_quote(a));
    }
    script.push_str(" --task \"$SLURM_ARRAY_TASK_ID\"\n");
    Ok(script)
}

/// `s` as one word for a POSIX shell.
fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./,=:+@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slurm_script_runs_one_task_per_run_with_the_same_plan() {
        let slurm = Slurm {
            root: PathBuf::from("/shared/runs/it's"),
            exe: PathBuf::from("/opt/taac/taac-train"),
            options: vec![
                ("time".into(), "04:00:00".into()),
                ("cpus-per-task".into(), "4".into()),
            ],
        };
        let script = slurm_script(&plan(), &slurm).unwrap();
        let n = plan().jobs(Path::new("/")).len();
        assert!(script.starts_with("#!/bin/bash\n"), "{script}");
        for line in [
            format!("#SBATCH --array=0-{}", n - 1),
            "#SBATCH --cpus-per-task=4".into(),
            "#SBATCH --time=04:00:00".into(),
            "#SBATCH --requeue".into(),
            "#SBATCH --output=/shared/runs/it's/logs/slurm-%A_%a.out".into(),
        ] {
            assert!(script.lines().any(|l| l == line), "{line} not in\n{script}");
        }
        assert_eq!(script.matches("--cpus-per-task").count(), 1, "{script}");
        let exec = script.lines().last().unwrap();
        assert!(
            exec.starts_with("exec /opt/taac/taac-train sweep --methods "),
            "{exec}"
        );
        assert!(exec.contains("--out '/shared/runs/it'\\''s'"), "{exec}");
        assert!(exec.ends_with("--task \"$SLURM_ARRAY_TASK_ID\""), "{exec}");
        let bad = Slurm {
            options: vec![("time; rm -rf /".into(), "1".into())],
            ..slurm.clone()
        };
        assert!(
            slurm_script(&plan(), &bad)
                .unwrap_err()
                .to_string()
                .contains("sbatch option")
        );
        let spaced = Slurm {
            root: PathBuf::from("/shared/my runs"),
            ..slurm
        };
        assert!(
            slurm_script(&plan(), &spaced)
                .unwrap_err()
                .to_string()
                .contains("without spaces")
        );
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
    }

    fn plan() -> Plan {
        Plan {
            methods: vec!["taac".into(), "sac".into()],
            plants: vec!["Pendulum-v1".into(), "gym:LunarLanderContinuous-v3".into()],
            seeds: vec![0, 1],
            frames: 500,
            preset: "simple-control".into(),
            overrides: vec!["lr=1e-3".into()],
        }
    }

    #[test]
    fn plans_of_the_same_runs_in_another_order_are_the_same_and_others_are_not() {
        let p = plan();
        let mut q = plan();
        q.methods.reverse();
        q.plants.reverse();
        q.seeds = vec![1, 0, 1];
        assert!(p.names_same_runs(&q) && q.names_same_runs(&p));
        let changed: [fn(&mut Plan); 6] = [
            |q| q.methods.push("sac-ez".into()),
            |q| q.plants.truncate(1),
            |q| q.seeds.push(2),
            |q| q.frames += 1,
            |q| q.preset = "locomotion".into(),
            |q| q.overrides.push("lr=3e-4".into()),
        ];
        for change in changed {
            let mut q = plan();
            change(&mut q);
            assert!(!p.names_same_runs(&q), "{q:?}");
        }
        // overrides apply in order (a later one of a key wins), so their order counts
        let (mut a, mut b) = (plan(), plan());
        a.overrides = vec!["lr=1e-3".into(), "lr=3e-4".into()];
        b.overrides = vec!["lr=3e-4".into(), "lr=1e-3".into()];
        assert!(!a.names_same_runs(&b));
    }

    #[test]
    fn jobs_cover_the_product_with_one_directory_each() {
        let jobs = plan().jobs(Path::new("/s"));
        assert_eq!(jobs.len(), 8);
        assert_eq!(jobs[0].dir, Path::new("/s/Pendulum-v1/taac-s0"));
        assert_eq!(
            jobs[7].dir,
            Path::new("/s/gym_LunarLanderContinuous-v3/sac-s1")
        );
        assert_eq!(
            jobs[7].log,
            Path::new("/s/logs/gym_LunarLanderContinuous-v3-sac-s1.log")
        );
        let args = train_args(&jobs[1], State::Fresh);
        assert_eq!(args[..3], ["train", "--plant", "Pendulum-v1"]);
        assert_eq!(args[args.len() - 2..], ["--set", "lr=1e-3"]);
        let args = train_args(&jobs[1], State::Partial);
        assert_eq!(args[..2], ["train", "--resume"]);
    }

    #[test]
    fn only_a_run_of_the_same_settings_is_skipped_or_resumed() {
        let root = std::env::temp_dir().join(format!("taac-sweep-state-{}", std::process::id()));
        let job = plan().jobs(&root).remove(0);
        assert_eq!(state(&job), State::Fresh);
        std::fs::create_dir_all(&job.dir).unwrap();
        let write_config = |args: &RunArgs| {
            crate::checkpoint::save(&job.dir.join(rundir::CONFIG), args).unwrap();
        };
        write_config(&RunArgs {
            backend: Some("bf16-amx".into()),
            trainer: Some(rundir::trainer()),
            ..job.args.clone()
        });
        assert_eq!(state(&job), State::Partial, "started, not finished");
        let summary = rundir::Summary {
            frames: 500,
            final_return: -150.0,
            final_returns: vec![-150.0],
            repeat_ratio: 0.3,
            seconds: 1.0,
            frames_per_second: 500.0,
            warmup: (1, 0),
            backend: None,
        };
        crate::checkpoint::save(&job.dir.join(rundir::SUMMARY), &summary).unwrap();
        assert_eq!(state(&job), State::Finished);
        let longer = Job {
            args: RunArgs {
                frames: 600,
                ..job.args.clone()
            },
            ..job.clone()
        };
        assert_eq!(state(&longer), State::Partial, "a larger budget extends it");
        // the same directory with other overrides, seed or preset is not this job's
        for other in [
            RunArgs {
                overrides: vec!["lr=3e-4".into()],
                ..job.args.clone()
            },
            RunArgs {
                seed: 9,
                ..job.args.clone()
            },
            RunArgs {
                preset: "locomotion".into(),
                ..job.args.clone()
            },
        ] {
            write_config(&other);
            assert_eq!(state(&job), State::Other, "{other:?}");
        }
        let err = run_one(Path::new("/no/such/taac-train"), &job)
            .unwrap_err()
            .to_string();
        assert!(err.contains("holds a run of other settings (its preset is 'locomotion', the sweep's 'simple-control')"), "{err}");
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn bad_plans_are_refused_before_anything_runs() {
        assert!(plan().validate().is_ok(), "gym names are checked when run");
        let mut p = plan();
        p.methods.push("ppo".into());
        assert!(p.validate().unwrap_err().to_string().contains("ppo"));
        let mut p = plan();
        p.plants.push("Segway-v9".into());
        assert!(p.validate().unwrap_err().to_string().contains("Segway-v9"));
        let mut p = plan();
        p.overrides.push("warp=9".into());
        assert!(p.validate().unwrap_err().to_string().contains("warp"));
        let mut p = plan();
        p.seeds.clear();
        assert!(p.validate().is_err());
    }
}
