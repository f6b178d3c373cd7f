//! The `taac-train` command line.

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use taac_infer::format::WeightEncoding;
use taac_train::bench;
use taac_train::error::Error;
use taac_train::run::Trainer;
use taac_train::rundir::{self, RunArgs};
use taac_train::{export, metrics, session};

#[derive(Parser)]
#[command(
    name = "taac-train",
    version,
    about = "Train TAAC policies and export them for taac-infer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The frame budget of a run when `--frames` is not given.
const DEFAULT_FRAMES: u64 = 100_000;

/// The budget and hyperparameters of a run (of every run, in a sweep).
#[derive(clap::Args)]
struct Budget {
    /// Environment frames to train for, as 100000, 100_000 or 1e5 [default: 1e5; a
    /// resumed run keeps its own].
    #[arg(long, value_parser = frame_count)]
    frames: Option<u64>,
    /// Table 6 preset: simple-control, locomotion, terrain, manipulation.
    #[arg(long, default_value = "simple-control")]
    preset: String,
    /// Override a hyperparameter, e.g. --set lr=3e-4 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Train a method on a built-in plant; writes config.json and metrics.csv into --out.
    Train {
        /// Plant name (see `firmware-sim plants`), e.g. MountainCarContinuous-v0.
        #[arg(long, required_unless_present = "resume")]
        plant: Option<String>,
        /// taac, taac-1td, taac-ntd, sac-nrep, sac-krep, sac-ez, sac-hybrid or sac
        /// (sac-nrep and sac-krep hold actions for N = mini_batch_length - 1 frames or up
        /// to N).
        #[arg(long, default_value = "taac")]
        method: String,
        /// Seed of everything random in the run.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        budget: Budget,
        /// Run directory (must not exist yet, unless resuming).
        #[arg(long)]
        out: std::path::PathBuf,
        /// Continue the run in --out from its last checkpoint, with its stored settings
        /// (a larger --frames extends it).
        #[arg(long)]
        resume: bool,
    },
    /// Evaluate a run's last checkpoint: greedy (or sampled) episodes, returns, repeat ratio.
    Eval {
        #[command(flatten)]
        run: firmware_sim::cli::RunDirs,
        /// Episodes.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Sample actions and switches as in rollout instead of taking the mode.
        #[arg(long)]
        sampled: bool,
        /// Reset seed of the first episode (episode i uses it + i); the default is the
        /// one every command evaluates on (as `train` and `firmware-sim run`), disjoint
        /// from training's. (`--seed` is always a run's seed, as in `train`.)
        #[arg(long = "episode-seed", alias = "seed", value_name = "SEED", default_value_t = firmware_sim::FIRST_EVAL_SEED)]
        seed: u64,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Export a run's last checkpoint (any method) as a taac-infer policy file, after the parity check.
    Export {
        #[command(flatten)]
        run: firmware_sim::cli::RunDirs,
        /// The policy file to write.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Largest action difference (network units, [-1, 1]) the parity check accepts
        /// where the switches agree.
        #[arg(long, default_value_t = export::ACTION_TOLERANCE, value_parser = tolerance)]
        tolerance: f32,
        /// Also write the policy as a C header (`const uint8_t taac_policy[]`), for
        /// firmware with no file system.
        #[arg(long, value_name = "FILE.h")]
        c_array: Option<std::path::PathBuf>,
        /// How to store the weights: f32 (as trained), f16 (half the flash) or int8 (a
        /// quarter, one scale per output channel). The check then holds actions to the
        /// bound that quantisation allows and reports the switches' agreement.
        #[arg(long, default_value = "f32", value_parser = weights)]
        weights: WeightEncoding,
    },
    /// Plot learning curves (greedy eval return and repeat ratio against frames) of runs.
    Plot {
        /// Run directories, one line per method (mean over its seeds).
        #[command(flatten)]
        run: firmware_sim::cli::RunDirs,
        /// The PNG file to write.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Title of the figure (default: the plants of the runs).
        #[arg(long)]
        title: Option<String>,
    },
    /// Run methods x plants x seeds at one budget, several at once; finished runs are
    /// skipped, interrupted ones resumed.
    Sweep {
        /// Methods, comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "taac,taac-1td,taac-ntd,sac"
        )]
        methods: Vec<String>,
        /// Plants, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        plants: Vec<String>,
        /// Seeds, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
        seeds: Vec<u64>,
        #[command(flatten)]
        budget: Budget,
        /// Directory of the sweep: PLANT/METHOD-sSEED/ per run, logs/ for their output.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Runs at once (default: one per two cores, as each run uses two threads).
        #[arg(long)]
        parallel: Option<usize>,
        /// Run nothing here: write DIR/sweep.sbatch, a Slurm array job of one task per run
        /// (each resumes its run from its checkpoint), to submit with `sbatch`.
        #[arg(long, value_name = "DIR")]
        slurm: Option<std::path::PathBuf>,
        /// With --slurm: an `#SBATCH --KEY=VALUE` line, e.g. `time=04:00:00` or
        /// `partition=short` (repeatable; replaces the default of the same key:
        /// job-name, array, cpus-per-task=2, output, requeue).
        #[arg(long = "slurm-option", value_name = "KEY=VALUE", value_parser = slurm_option, requires = "slurm")]
        slurm_options: Vec<(String, String)>,
        /// Run only the N-th run of the plan (from 0, plant by plant, then method, then
        /// seed): what each task of the --slurm script runs.
        #[arg(long, value_name = "N", conflicts_with = "slurm")]
        task: Option<usize>,
    },
    /// Summarise runs: final scores over seeds, n-scores, repeat ratios, learning curves.
    Report {
        /// Run directories, or directories to search for runs (a sweep's, or any).
        #[command(flatten)]
        runs: firmware_sim::cli::RunDirs,
        /// Where report.md and the plots go.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Print the table as JSON too.
        #[arg(long)]
        json: bool,
    },
    /// Time one gradient update on each matrix backend beside the bound from its FLOPs and that backend's peak.
    Bench {
        /// SAC updates to time (the median is reported; TAAC's, 4x larger, a quarter as many).
        #[arg(long, default_value_t = 200)]
        updates: usize,
        /// Print the results as JSON.
        #[arg(long)]
        json: bool,
        /// Measure checkpoints instead: writing, reading and the size of TAAC's
        /// checkpoint at the end of a 1e5-frame run (a full replay) on MountainCar and,
        /// with the Gymnasium venv, LunarLander, beside the JSON format of before.
        #[arg(long)]
        checkpoints: bool,
    },
}

/// `bench --checkpoints`: the table (or JSON) of [`bench::checkpoints`], in a scratch
/// directory of its own.
fn bench_checkpoints(json: bool) -> ExitCode {
    let dir = std::env::temp_dir().join(format!("taac-bench-checkpoints-{}", std::process::id()));
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return failed(format!("cannot make {}: {e}", dir.display()));
    }
    let plants = ["MountainCarContinuous-v0", "gym:LunarLanderContinuous-v3"];
    let (costs, errors) = bench::checkpoints(&plants, 100_000, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    if json {
        firmware_sim::say!("{}", bench::checkpoints_json(&costs, &errors));
    } else {
        firmware_sim::say!("{}", bench::checkpoints_markdown(&costs).trim_end());
        for e in &errors {
            firmware_sim::say!("skipped {e}");
        }
    }
    ExitCode::SUCCESS
}

/// A frame count as a user writes one ([`taac_train::config::whole_number`]), at least 1.
fn frame_count(text: &str) -> Result<u64, String> {
    match taac_train::config::whole_number(text) {
        Some(0) => Err("at least 1 frame".into()),
        Some(n) => Ok(n),
        None => Err(format!(
            "'{text}' is not a whole number of frames (write 100000, 100_000 or 1e5)"
        )),
    }
}

/// A one-line error and exit status 2, for bad input.
fn bad_input(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(2)
}

/// A failure that is not the input's fault (an environment's process died): status 1.
fn failed(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::FAILURE
}

/// The run in `dir` as of its last checkpoint.
fn load_run(dir: &std::path::Path) -> Result<(RunArgs, Trainer), Error> {
    let args = rundir::read_args(dir)?;
    let (method, hyper) = args.resolve()?;
    let mut trainer = Trainer::new(&args.plant, method, hyper, args.seed)?;
    let Some(path) = rundir::checkpoint_in(dir) else {
        return Err(Error::Invalid(format!(
            "{} has no checkpoint yet (resume it to write one)",
            dir.display()
        )));
    };
    trainer.restore_file(&path)?;
    Ok((args, trainer))
}

fn eval(dir: &std::path::Path, episodes: usize, sampled: bool, seed: u64, json: bool) -> ExitCode {
    if episodes == 0 {
        return bad_input("--episodes must be at least 1");
    }
    let (args, mut trainer) = match load_run(dir) {
        Ok(r) => r,
        Err(e) => return bad_input(e),
    };
    let mode = if sampled {
        taac_train::act::Mode::Sampled
    } else {
        taac_train::act::Mode::Greedy
    };
    let e = match trainer.evaluate_with(seed, episodes, mode) {
        Ok(e) => e,
        Err(err) => return failed(format!("evaluation stopped: {err}")),
    };
    if json {
        firmware_sim::say!(
            "{}",
            serde_json::json!({"schema": "taac.eval/1", "plant": args.plant, "method": args.method, "frames": trainer.frames,
                "sampled": sampled, "mean_return": e.mean(), "returns": e.returns, "repeat_ratio": e.repeat_ratio})
        );
    } else {
        firmware_sim::say!(
            "{} on {} at frame {}: {} return {:.2} over {} episodes, repeat ratio {:.3}",
            args.method,
            args.plant,
            trainer.frames,
            if sampled { "sampled" } else { "greedy" },
            e.mean(),
            episodes,
            e.repeat_ratio
        );
    }
    ExitCode::SUCCESS
}

/// A parity tolerance: positive, finite, at most 0.1 (beyond that it checks nothing).
fn tolerance(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(t) if t > 0.0 && t <= 0.1 => Ok(t),
        _ => Err(format!("'{text}' is not a tolerance in (0, 0.1]")),
    }
}

/// `--slurm-option`: `KEY=VALUE`, or a bare `KEY` for a flag.
fn slurm_option(text: &str) -> Result<(String, String), String> {
    let (key, value) = text.split_once('=').unwrap_or((text, ""));
    if key.is_empty() {
        return Err(format!("'{text}' is not KEY=VALUE"));
    }
    Ok((key.to_string(), value.to_string()))
}

/// `--weights`: an encoding's name.
fn weights(text: &str) -> Result<WeightEncoding, String> {
    WeightEncoding::ALL
        .into_iter()
        .find(|w| w.name() == text)
        .ok_or_else(|| format!("'{text}' is not one of f32, f16, int8"))
}

fn export_run(
    dir: &std::path::Path,
    out: &std::path::Path,
    tolerance: f32,
    c_array: Option<&std::path::Path>,
    weights: WeightEncoding,
) -> ExitCode {
    if let Some(name) = run_file(dir, out) {
        return bad_input(format!(
            "--out {} is the run's own {name}; choose another file",
            out.display()
        ));
    }
    match load_run(dir) {
        Ok((args, trainer)) => match export::supported(&trainer.learner) {
            Err(why) => bad_input(format!("cannot export {}: {why}", dir.display())),
            Ok(()) => export_file(
                &trainer,
                &args.plant,
                args.seed,
                out,
                &Checked {
                    tolerance,
                    c_array,
                    weights,
                },
            ),
        },
        Err(e) => bad_input(e),
    }
}

/// The name of the run directory `dir`'s own file that `out` would overwrite (the
/// run's policy file excepted, which export is meant to write), if any.
fn run_file(dir: &std::path::Path, out: &std::path::Path) -> Option<&'static str> {
    let (Ok(dir), Some(parent), Some(name)) = (dir.canonicalize(), out.parent(), out.file_name())
    else {
        return None;
    };
    // an --out with no directory part is in the current directory
    let parent = if parent.as_os_str().is_empty() {
        std::path::Path::new(".")
    } else {
        parent
    };
    let same_dir = parent.canonicalize().is_ok_and(|p| p == dir);
    rundir::OWN_FILES
        .into_iter()
        .find(|own| same_dir && name == *own)
}

/// How `export_file` writes and checks a file.
struct Checked<'a> {
    /// The check's action tolerance beyond the quantisation bound.
    tolerance: f32,
    /// A C header to write besides.
    c_array: Option<&'a std::path::Path>,
    /// The weights' encoding.
    weights: WeightEncoding,
}

/// Exports `trainer`'s networks to `path` after the parity check on `plant`, and says so;
/// with `c_array`, also writes the same bytes as a C header there. A narrow file gets a
/// reminder to run it in the loop: its bound is rigorous but loose, and switch decisions
/// near a tie may go the other way (int8 lost two fifths of a Hopper policy's return in
/// the loop with the check passed, docs/microcontroller.md).
fn export_file(
    trainer: &Trainer,
    plant: &str,
    seed: u64,
    path: &std::path::Path,
    how: &Checked<'_>,
) -> ExitCode {
    let (tolerance, c_array) = (how.tolerance, how.c_array);
    let file = export::FileOptions {
        weights: how.weights,
        method: trainer.method.name(),
    };
    match export::export_checked(&trainer.learner, plant, file, 1000, seed) {
        Ok((bytes, parity)) if parity.passed_within(tolerance) => {
            if let Err(e) = rundir::write_atomically(path, &bytes) {
                return bad_input(e);
            }
            let quantised = if how.weights == WeightEncoding::F32 {
                String::new()
            } else {
                format!(
                    "; {w} weights: switches agree on {:.1} %, actions within their bound (at most {:.1e})\n\
                     {w} weights may change what the policy does where the check allows: run the file in the loop (firmware-sim run --policy {} --plant {plant}) before you flash it",
                    100.0 * parity.switch_agreement(),
                    parity.max_action_bound,
                    path.display(),
                    w = how.weights,
                )
            };
            firmware_sim::say!(
                "exported {} ({} bytes); taac-infer agrees on {} decisions (max action difference {:.1e}, {} near-ties){quantised}",
                path.display(),
                bytes.len(),
                parity.decisions,
                parity.max_action_diff,
                parity.near_ties
            );
            if let Some(header) = c_array {
                let text = firmware_sim::policy_file::c_array(&bytes, "taac_policy");
                if let Err(e) = rundir::write_atomically(header, text.as_bytes()) {
                    return bad_input(e);
                }
                firmware_sim::say!(
                    "wrote {} (taac_policy, {} bytes)",
                    header.display(),
                    bytes.len()
                );
            }
            ExitCode::SUCCESS
        }
        Ok((_, parity)) => failed(format!(
            "parity check failed, no policy written: {}",
            parity.failure(tolerance)
        )),
        Err(e) => failed(format!("export failed: {e}")),
    }
}

/// Draws the learning curves of `runs` into `out`: one line per method (per method and
/// plant, when the runs are of several plants), the mean over its seeds in a band.
fn plot(runs: &[std::path::PathBuf], out: &std::path::Path, title: Option<&str>) -> ExitCode {
    let mut curves = Vec::with_capacity(runs.len());
    let mut plants: Vec<String> = Vec::new();
    for dir in runs {
        let args = match rundir::read_args(dir) {
            Ok(a) => a,
            Err(e) => return bad_input(e),
        };
        let rows = match metrics::read(dir) {
            Ok(r) if r.is_empty() => {
                return bad_input(format!("{} has no evaluations yet", dir.display()));
            }
            Ok(r) => r,
            Err(e) => return bad_input(e),
        };
        if !plants.contains(&args.plant) {
            plants.push(args.plant.clone());
        }
        curves.push((args, rows));
    }
    let curves: Vec<(String, Vec<metrics::Row>)> = curves
        .into_iter()
        .map(|(args, rows)| match plants.len() {
            1 => (args.method, rows),
            _ => (format!("{} on {}", args.method, args.plant), rows),
        })
        .collect();
    let title = title.map_or_else(|| plants.join(", "), str::to_owned);
    if let Err(e) = metrics::plot(&curves, &title, out) {
        return bad_input(e);
    }
    firmware_sim::say!("wrote {} ({} runs)", out.display(), curves.len());
    ExitCode::SUCCESS
}

/// A run that an environment's failure interrupted: say where it can resume from.
fn stopped(out: &std::path::Path, frame: u64, err: &taac_train::error::StepError) -> ExitCode {
    let resume = match metrics::read(out)
        .ok()
        .and_then(|rows| rows.last().copied())
    {
        Some(row) => format!(
            "resume from the checkpoint at frame {} with: taac-train train --resume --out {}",
            row.frame,
            out.display()
        ),
        None => "no checkpoint was written yet".into(),
    };
    failed(format!(
        "training stopped at frame {frame}: {err}; {resume}"
    ))
}

/// Writes `dir/sweep.sbatch` for `plan` with runs under `out` (see
/// [`taac_train::sweep::slurm_script`]).
fn slurm_script(
    plan: &taac_train::sweep::Plan,
    out: &std::path::Path,
    dir: &std::path::Path,
    options: Vec<(String, String)>,
) -> ExitCode {
    if let Err(e) = plan.validate() {
        return bad_input(e);
    }
    let absolute = |p: &std::path::Path| -> Result<std::path::PathBuf, Error> {
        std::fs::create_dir_all(p)
            .map_err(|e| Error::io(format!("cannot create {}", p.display()), e))?;
        p.canonicalize()
            .map_err(|e| Error::io(format!("cannot resolve {}", p.display()), e))
    };
    let (root, dir) = match (absolute(out), absolute(dir)) {
        (Ok(r), Ok(d)) => (r, d),
        (Err(e), _) | (_, Err(e)) => return bad_input(e),
    };
    let exe = match std::env::current_exe().and_then(|p| p.canonicalize()) {
        Ok(p) => p,
        Err(e) => return failed(format!("cannot find this program: {e}")),
    };
    let slurm = taac_train::sweep::Slurm { root, exe, options };
    let script = match taac_train::sweep::slurm_script(plan, &slurm) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    // Slurm opens each task's output file there before the task runs
    let logs = slurm.root.join("logs");
    if let Err(e) = std::fs::create_dir_all(&logs) {
        return bad_input(format!("cannot create {}: {e}", logs.display()));
    }
    if let Err(e) = taac_train::progress::record_plan(&slurm.root, plan) {
        return bad_input(e);
    }
    let path = dir.join("sweep.sbatch");
    if let Err(e) = rundir::write_atomically(&path, script.as_bytes()) {
        return bad_input(e);
    }
    let runs = plan.jobs(&slurm.root).len();
    firmware_sim::say!(
        "wrote {} ({runs} array tasks, one per run, under {}); submit with: sbatch {}\nthen, when they are done: taac-train report {} --out {}/report",
        path.display(),
        slurm.root.display(),
        path.display(),
        slurm.root.display(),
        slurm.root.display()
    );
    ExitCode::SUCCESS
}

fn sweep(
    plan: &taac_train::sweep::Plan,
    out: &std::path::Path,
    parallel: Option<usize>,
    task: Option<usize>,
) -> ExitCode {
    if let Err(e) = plan.validate() {
        return bad_input(e);
    }
    let exe = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => return failed(format!("cannot find this program: {e}")),
    };
    let parallel = parallel.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, |n| (n.get() / 2).max(1))
    });
    if parallel == 0 {
        return bad_input("--parallel must be at least 1");
    }
    let start = std::time::Instant::now();
    let print = |line: &str| firmware_sim::say!("{:>7.0} s  {line}", start.elapsed().as_secs_f64());
    let outcomes = match taac_train::sweep::run(plan, out, parallel, task, &exe, &print) {
        Ok(o) => o,
        Err(e) => return bad_input(e),
    };
    let failures = outcomes.iter().filter(|o| o.error.is_some()).count();
    let skipped = outcomes.iter().filter(|o| o.skipped).count();
    firmware_sim::say!(
        "sweep {}: {} runs, {} finished before, {} failed; summarise with: taac-train report {} --out {}/report",
        out.display(),
        outcomes.len(),
        skipped,
        failures,
        out.display(),
        out.display()
    );
    if failures > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

fn report(runs: &[std::path::PathBuf], out: &std::path::Path, json: bool) -> ExitCode {
    use taac_train::report;
    let records = match report::collect(runs) {
        Ok(r) if r.is_empty() => return bad_input("no run has an evaluation yet"),
        Ok(r) => r,
        Err(e) => return bad_input(e),
    };
    // each sweep's plan file, read before anything is said of the runs
    let mut progress = Vec::new();
    for root in runs {
        match taac_train::progress::sweeps_under(root) {
            Ok(sweeps) => progress.extend(sweeps),
            Err(e) => return bad_input(e),
        }
    }
    let (records, notes) = report::count_once(records);
    let (records, apart) = report::set_apart(records);
    for note in notes.iter().chain(&apart) {
        eprintln!("note: {note}");
    }
    for warning in report::few_updates(&records) {
        eprintln!("warning: {warning}");
    }
    let tasks = match report::build(&records, &report::plant_info) {
        Ok(t) => t,
        Err(e) => return failed(e),
    };
    let dirs: Vec<String> = runs.iter().map(|r| r.display().to_string()).collect();
    let command = format!(
        "taac-train report {} --out {}",
        dirs.join(" "),
        out.display()
    );
    let path = match report::write(&tasks, &progress, &command, out) {
        Ok(p) => p,
        Err(e) => return bad_input(e),
    };
    if json {
        let rows: Vec<_> = tasks
            .iter()
            .flat_map(|t| {
                t.lines.iter().map(move |l| {
                    let running: Vec<u64> = l.seeds.iter().zip(&l.running)
                        .filter_map(|(seed, r)| r.map(|_| *seed)).collect();
                    serde_json::json!({"plant": t.plant, "method": l.method, "seeds": l.seeds,
                        "running_seeds": running,
                        "mean_return": l.mean, "std_return": l.std, "n_score": l.n_score,
                        "repeat_ratio": l.repeat_ratio,
                        "late_repeat_ratio": l.late_repeat_ratio.is_finite().then_some(l.late_repeat_ratio),
                        "first_frames": l.first_frames,
                        "frames_per_second": l.frames_per_second.is_finite().then_some(l.frames_per_second)})
                })
            })
            .collect();
        let sweeps: Vec<_> = progress.iter().map(|(root, p)| p.json(root)).collect();
        firmware_sim::say!(
            "{}",
            serde_json::json!({"schema": "taac.report/1", "report": path.display().to_string(),
                "lines": rows, "sweeps": sweeps})
        );
    } else {
        for (root, p) in &progress {
            firmware_sim::say!("sweep {}: {}", root.display(), p.line());
        }
        for t in &tasks {
            for l in &t.lines {
                let running = l.running.iter().flatten().count();
                let running = if running > 0 {
                    format!(" ({running} running)")
                } else {
                    String::new()
                };
                firmware_sim::say!(
                    "{:28} {:10} {} seeds{running}  final {:9.2} ± {:7.2}  n-score {:5.2}  repeat {:.2}",
                    t.plant,
                    l.method,
                    l.seeds.len(),
                    l.mean,
                    l.std,
                    l.n_score,
                    l.repeat_ratio
                );
            }
        }
        firmware_sim::say!("wrote {}", path.display());
    }
    ExitCode::SUCCESS
}

/// The command line's [`session::Watch`]: a progress bar on a terminal, and without
/// one (a sweep's log, nohup, CI) a plain line per evaluation.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl session::Watch for Progress {
    fn say(&mut self, line: &str) {
        match &self.bar {
            Some(bar) => bar.suspend(|| firmware_sim::say!("{line}")),
            None => firmware_sim::say!("{line}"),
        }
    }

    fn frames(&mut self, done: u64, budget: u64) {
        let bar = self.bar.get_or_insert_with(|| {
            let bar = indicatif::ProgressBar::new(budget);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} frames, {elapsed_precise} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        bar.set_position(done);
    }

    fn evaluated(&mut self, row: &metrics::Row, rate: f64, budget: u64) {
        let progress = progress_line(row, rate, budget);
        match &self.bar {
            Some(bar) if !bar.is_hidden() => bar.set_message(progress),
            _ => firmware_sim::say!("{progress}"),
        }
    }
}

/// `train`: a fresh run into `out`, or with `resume` the run there continued; `frames`
/// is `--frames` as given (a resumed run keeps its own budget unless it is given).
fn train(args: RunArgs, frames: Option<u64>, out: &std::path::Path, resume: bool) -> ExitCode {
    let mut progress = Progress { bar: None };
    let outcome = session::train(args, frames, out, resume, &mut progress);
    if let Some(bar) = &progress.bar {
        bar.finish();
    }
    match outcome {
        Ok(session::Outcome::AlreadyFinished { frames, args, dir }) => {
            firmware_sim::say!(
                "{} finished at {frames} frames; nothing to do (a larger --frames extends it)",
                out.display()
            );
            if dir.file(rundir::POLICY).exists() {
                ExitCode::SUCCESS
            } else {
                // a kill between the summary and the export
                export_finished(&dir, &args)
            }
        }
        Ok(session::Outcome::Finished {
            trainer,
            summary,
            dir,
            args,
        }) => {
            firmware_sim::say!(
                "{} on {}, seed {}: greedy return {:.2} over {} episodes, repeat ratio {:.3}, {} frames in {:.0} s",
                args.method,
                args.plant,
                args.seed,
                summary.final_return,
                summary.final_returns.len(),
                summary.repeat_ratio,
                summary.frames,
                summary.seconds
            );
            export_policy(&trainer, &args.plant, args.seed, &dir)
        }
        Err(session::Failure::Input(e)) => bad_input(e),
        Err(session::Failure::CannotResume(e)) => bad_input(format!("cannot resume: {e}")),
        Err(session::Failure::Stopped { frame, error }) => stopped(out, frame, &error),
    }
}

/// Writes the run's `policy.taac` where its method exports (else says why not).
fn export_policy(trainer: &Trainer, plant: &str, seed: u64, dir: &rundir::RunDir) -> ExitCode {
    if let Err(why) = export::supported(&trainer.learner) {
        firmware_sim::say!("no policy file: {why}");
        return ExitCode::SUCCESS;
    }
    export_file(
        trainer,
        plant,
        seed,
        &dir.file(rundir::POLICY),
        &Checked {
            tolerance: export::ACTION_TOLERANCE,
            c_array: None,
            weights: WeightEncoding::F32,
        },
    )
}

/// Exports a finished run that has no policy file (its process was killed between the
/// summary and the export).
fn export_finished(dir: &rundir::RunDir, args: &RunArgs) -> ExitCode {
    match load_run(dir.path()) {
        Ok((_, trainer)) => {
            firmware_sim::say!("its policy file is missing; exporting it");
            export_policy(&trainer, &args.plant, args.seed, dir)
        }
        Err(e) => bad_input(e),
    }
}

/// One evaluation's progress: where the run is, how fast it went since the previous
/// evaluation, when it will end at that rate, and what the evaluation found.
fn progress_line(row: &metrics::Row, rate: f64, budget: u64) -> String {
    let left = budget.saturating_sub(row.frame) as f64 / rate.max(1e-9);
    format!(
        "frame {} of {budget} at {:.1} s: {rate:.0} frames/s recently, about {} left; recent return {:.1}, greedy eval {:.1}, repeat {:.2}",
        row.frame,
        row.seconds,
        duration(left),
        row.train_return,
        row.eval_return,
        row.eval_repeat_ratio
    )
}

/// Seconds as `1 h 02 min`, `12 min 05 s` or `42 s`.
fn duration(seconds: f64) -> String {
    let s = seconds.round().max(0.0) as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, s) => format!("{s} s"),
        (0, m, s) => format!("{m} min {s:02} s"),
        (h, m, _) => format!("{h} h {m:02} min"),
    }
}

fn main() -> ExitCode {
    let cli: Cli = match firmware_sim::cli::parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match cli.command {
        Command::Train {
            plant,
            method,
            seed,
            budget,
            out,
            resume,
        } => {
            let args = RunArgs {
                plant: plant.unwrap_or_default(),
                method,
                seed,
                frames: budget.frames.unwrap_or(DEFAULT_FRAMES),
                preset: budget.preset,
                overrides: budget.set,
                backend: None,
                trainer: None,
                resolved: None,
            };
            train(args, budget.frames, &out, resume)
        }
        Command::Eval {
            run,
            episodes,
            sampled,
            seed,
            json,
        } => match run.single() {
            Ok(dir) => eval(&dir, episodes, sampled, seed, json),
            Err(e) => bad_input(e),
        },
        Command::Export {
            run,
            out,
            tolerance,
            c_array,
            weights,
        } => match run.single() {
            Ok(dir) => export_run(&dir, &out, tolerance, c_array.as_deref(), weights),
            Err(e) => bad_input(e),
        },
        Command::Plot { run, out, title } => plot(&run.paths(), &out, title.as_deref()),
        Command::Sweep {
            methods,
            plants,
            seeds,
            budget,
            out,
            parallel,
            slurm,
            slurm_options,
            task,
        } => {
            let plan = taac_train::sweep::Plan {
                methods,
                plants,
                seeds,
                frames: budget.frames.unwrap_or(DEFAULT_FRAMES),
                preset: budget.preset,
                overrides: budget.set,
            };
            match slurm {
                Some(dir) => slurm_script(&plan, &out, &dir, slurm_options),
                None => sweep(&plan, &out, parallel, task),
            }
        }
        Command::Report { runs, out, json } => report(&runs.paths(), &out, json),
        Command::Bench {
            checkpoints: true,
            json,
            ..
        } => bench_checkpoints(json),
        Command::Bench { updates, json, .. } => {
            if updates == 0 {
                eprintln!("error: --updates must be at least 1");
                return ExitCode::from(2);
            }
            let measured = bench::measure(updates);
            if json {
                firmware_sim::say!("{}", bench::json(&measured));
            } else {
                firmware_sim::say!("{}", bench::markdown(&measured).trim_end());
            }
            ExitCode::SUCCESS
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_as_a_person_would_say_them() {
        assert_eq!(duration(42.4), "42 s");
        assert_eq!(duration(725.0), "12 min 05 s");
        assert_eq!(duration(3720.0), "1 h 02 min");
        assert_eq!(duration(-3.0), "0 s");
        let row = metrics::Row {
            frame: 25_000,
            updates: 15_000,
            seconds: 412.0,
            train_return: -3.5,
            eval_return: 91.25,
            eval_repeat_ratio: 0.8,
            rollout_repeat_ratio: 0.7,
            learning: None,
        };
        assert_eq!(
            progress_line(&row, 50.0, 100_000),
            "frame 25000 of 100000 at 412.0 s: 50 frames/s recently, about 25 min 00 s left; recent return -3.5, greedy eval 91.2, repeat 0.80"
        );
    }

    #[test]
    fn frame_counts_are_read_as_the_docs_write_them() {
        assert_eq!(frame_count("100000"), Ok(100_000));
        assert_eq!(frame_count("100_000"), Ok(100_000));
        assert_eq!(frame_count("1e5"), Ok(100_000));
        assert_eq!(frame_count("2.5e4"), Ok(25_000));
        assert_eq!(frame_count("1E3"), Ok(1000));
        for bad in ["0", "1.5", "-1e3", "1e-3", "many", "1e30", "inf", "NaN", ""] {
            assert!(frame_count(bad).is_err(), "{bad}");
        }
    }
}
