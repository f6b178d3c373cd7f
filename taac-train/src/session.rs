//! A training run in its directory, from its first frame or from its last checkpoint
//! to its frame budget: what `taac-train train` runs. It locks the directory, writes
//! `config.json` (a new run), evaluates every `eval_interval` frames into `metrics.csv`
//! and the checkpoint (in that order: a kill between the two leaves a row past the
//! checkpoint, which the next resume drops), and ends with `summary.json`. What it
//! finds on the way (a resume's notes, the initial collection, each evaluation) goes to
//! a [`Watch`]; the caller exports the policy.

use crate::error::Error;
use crate::metrics::{self, Row};
use crate::run::Trainer;
use crate::rundir::{
    CHECKPOINT, CONFIG, JSON_CHECKPOINT, METRICS, RunArgs, RunDir, SUMMARY, Summary, checkpoint_in,
    read_args, read_summary,
};
use std::path::Path;

/// Who is told how a run goes: the command line prints it, with a progress bar.
pub trait Watch {
    /// A line for the user: a resume's notes, what the initial collection found.
    fn say(&mut self, line: &str);

    /// The frames done so far, of `budget`.
    fn frames(&mut self, done: u64, budget: u64);

    /// An evaluation's metrics row and the frames per second since the previous one.
    fn evaluated(&mut self, row: &Row, rate: f64, budget: u64);
}

/// How a run ended.
pub enum Outcome {
    /// Trained to its budget; its summary is written.
    Finished {
        /// The trained run, to export from.
        trainer: Box<Trainer>,
        /// What its final evaluation found.
        summary: Summary,
        /// Its directory, still locked.
        dir: RunDir,
        /// Its settings.
        args: RunArgs,
    },
    /// A resumed run that had already reached its budget: nothing was done.
    AlreadyFinished {
        /// The frames it finished at.
        frames: u64,
        /// Its settings.
        args: RunArgs,
        /// Its directory, still locked.
        dir: RunDir,
    },
}

/// Why a run did not end.
#[derive(Debug)]
pub enum Failure {
    /// An argument, a setting or a file of the run refused, or a write that failed.
    Input(Error),
    /// The run in the directory could not be continued: its configuration, checkpoint
    /// or metrics refused (nothing written).
    CannotResume(Error),
    /// A step failed (a bridged plant that died, a non-finite value) at `frame`; the
    /// run resumes from its last checkpoint.
    Stopped {
        /// The frame it stopped at.
        frame: u64,
        /// Why.
        error: crate::error::StepError,
    },
}

/// Trains the run in `out`: a new one of `args` (the directory must not exist yet), or
/// with `resume` the run there continued with its stored settings, `frames` (if given
/// and larger) extending its budget.
///
/// # Errors
/// [`Failure::Input`] for anything refused, [`Failure::Stopped`] when a step failed.
pub fn train(
    args: RunArgs,
    frames: Option<u64>,
    out: &Path,
    resume: bool,
    watch: &mut dyn Watch,
) -> Result<Outcome, Failure> {
    // the directory is locked before anything in it is read or written, and stays
    // locked until this process ends
    let mut held = if resume {
        Some(RunDir::open(out).map_err(Failure::Input)?)
    } else {
        None
    };
    let args = if held.is_some() {
        let stored = read_args(out).map_err(Failure::CannotResume)?;
        // a resumed run keeps its configuration; only the frame budget may change, and
        // only when asked
        let budget = frames.map_or(stored.frames, |f| f.max(stored.frames));
        if let Some(done) = read_summary(out).filter(|s| s.frames >= budget)
            && let Some(dir) = held.take()
        {
            return Ok(Outcome::AlreadyFinished {
                frames: done.frames,
                args: stored,
                dir,
            });
        }
        RunArgs {
            frames: budget,
            ..stored
        }
    } else {
        args
    };
    let (method, hyper) = args.resolve().map_err(Failure::Input)?;
    let mut trainer =
        Trainer::new(&args.plant, method, hyper.clone(), args.seed).map_err(Failure::Input)?;
    // a new run's directory is made once its settings and plant have been checked
    let dir = held
        .map_or_else(|| RunDir::create(out), Ok)
        .map_err(Failure::Input)?;
    let mut rows: Vec<Row> = Vec::new();
    // a directory killed before its first checkpoint starts again from its config
    if let Some(checkpoint) = checkpoint_in(out).filter(|_| resume) {
        trainer
            .restore_file(&checkpoint)
            .map_err(Failure::CannotResume)?;
        rows = match metrics::read(out) {
            Ok(r) => r,
            Err(_) if !dir.file(METRICS).exists() => Vec::new(),
            Err(e) => return Err(Failure::CannotResume(e)),
        };
        watch.say(&format!(
            "resuming {} at frame {}",
            out.display(),
            trainer.frames
        ));
        let now = trainer.backend.name();
        if let Some(before) = args.backend.as_deref().filter(|b| *b != now) {
            watch.say(&format!(
                "note: this run's updates ran on {before} until now; they continue on {now}"
            ));
        }
        let this = crate::rundir::trainer();
        let started = args.trainer.as_deref().unwrap_or("a trainer of numerics 1");
        if started != this {
            watch.say(&format!(
                "note: this run was started by {started}; it continues on {this}"
            ));
        }
    } else if resume {
        watch.say(&format!(
            "{} has no checkpoint yet (its first was interrupted); starting it again",
            out.display()
        ));
    } else {
        let args = RunArgs {
            backend: Some(trainer.backend.name().into()),
            trainer: Some(crate::rundir::trainer()),
            resolved: Some(hyper.clone()),
            ..args.clone()
        };
        crate::checkpoint::save(&dir.file(CONFIG), &args).map_err(Failure::Input)?;
    }
    // rows past the checkpoint are from a session killed between the two writes: the
    // resumed run evaluates those frames again
    let kept = rows.iter().filter(|r| r.frame <= trainer.frames).count();
    if kept < rows.len() {
        watch.say(&format!(
            "note: dropping {} metrics row(s) past the checkpoint at frame {} (written just before an interruption)",
            rows.len() - kept,
            trainer.frames
        ));
    }
    let csv = |rows: &[Row]| -> String {
        let mut text = format!("{}\n", metrics::HEADER);
        rows.iter().for_each(|r| text.push_str(&r.to_line()));
        text
    };
    // a resume that fails before its first evaluation writes nothing
    if kept < rows.len() || !dir.file(METRICS).exists() {
        dir.write(METRICS, csv(&rows[..kept]).as_bytes())
            .map_err(Failure::Input)?;
    }
    rows.truncate(kept);
    // time stamps run on from the last kept row, so a run's seconds are those of every
    // session that made it (less the work past its last checkpoint, which is done again)
    let seconds_before = rows.last().map_or(0.0, |r| r.seconds);
    let frames = args.frames;
    let start = std::time::Instant::now();
    let seconds = || seconds_before + start.elapsed().as_secs_f64();
    // the rate since the last evaluation, not since the start: the initial collection
    // runs at tens of thousands of frames per second, training at tens to hundreds
    let mut last = (start, trainer.frames);
    let interval = hyper.eval_interval as u64;
    let mut next_eval = (trainer.frames / interval + 1) * interval;
    let mut collecting = trainer.collecting();
    while trainer.frames < frames {
        trainer.step().map_err(|error| stopped(&trainer, error))?;
        if collecting && !trainer.collecting() {
            collecting = false;
            watch.say(&warmup_line(&trainer));
        }
        watch.frames(trainer.frames, frames);
        if trainer.frames >= next_eval || trainer.frames >= frames {
            next_eval += hyper.eval_interval as u64;
            let eval = evaluate(&mut trainer, hyper.eval_episodes)?;
            let recent = trainer.recent_returns.iter().sum::<f64>()
                / trainer.recent_returns.len().max(1) as f64;
            let rollout = trainer.take_rollout_repeat_ratio();
            let now = std::time::Instant::now();
            let interval = (now - last.0).as_secs_f64().max(1e-9);
            let rate = (trainer.frames - last.1) as f64 / interval;
            last = (now, trainer.frames);
            let learning = trainer
                .take_update_stats()
                .map(|(stats, n)| metrics::Learning {
                    stats,
                    updates_per_second: n as f64 / interval,
                });
            let row = Row {
                frame: trainer.frames,
                updates: trainer.updates,
                seconds: seconds(),
                train_return: recent,
                eval_return: eval.mean(),
                eval_repeat_ratio: eval.repeat_ratio,
                rollout_repeat_ratio: rollout,
                learning,
            };
            rows.push(row);
            watch.evaluated(&row, rate, frames);
            // metrics first: a kill between the two leaves a row past the checkpoint,
            // which the resume drops (the other order would lose the row)
            dir.write(METRICS, csv(&rows).as_bytes())
                .map_err(Failure::Input)?;
            trainer
                .save_checkpoint(&dir.file(CHECKPOINT))
                .map_err(Failure::Input)?;
            // an older build's JSON checkpoint is superseded (gone already, mostly)
            let _ = std::fs::remove_file(dir.file(JSON_CHECKPOINT));
        }
    }
    let eval = evaluate(&mut trainer, hyper.eval_episodes)?;
    let seconds = seconds();
    let summary = Summary {
        frames: trainer.frames,
        final_return: eval.mean(),
        final_returns: eval.returns.clone(),
        repeat_ratio: eval.repeat_ratio,
        seconds,
        frames_per_second: trainer.frames as f64 / seconds.max(1e-9),
        warmup: trainer.warmup(),
        backend: Some(trainer.backend.name().into()),
    };
    crate::checkpoint::save(&dir.file(SUMMARY), &summary).map_err(Failure::Input)?;
    Ok(Outcome::Finished {
        trainer: Box::new(trainer),
        summary,
        dir,
        args,
    })
}

/// A failed step of `trainer`, at its frame.
fn stopped(trainer: &Trainer, error: crate::error::StepError) -> Failure {
    Failure::Stopped {
        frame: trainer.frames,
        error,
    }
}

/// `episodes` greedy evaluation episodes of `trainer`.
fn evaluate(trainer: &mut Trainer, episodes: usize) -> Result<crate::run::Evaluation, Failure> {
    trainer
        .evaluate(episodes)
        .map_err(|error| stopped(trainer, error))
}

/// What the initial collection found: the episodes that met the plant's success
/// criterion, and on a goal task a warning when none did (then the learner starts without
/// ever having seen the goal; on MountainCar that is when TAAC fails, docs/results.md
/// "Learning results").
pub fn warmup_line(trainer: &Trainer) -> String {
    let (episodes, successes) = trainer.warmup();
    let criterion = trainer.spec().success;
    let mut line = format!(
        "initial collection done at frame {}: {successes} of {episodes} episodes met the success criterion ({criterion})",
        trainer.frames
    );
    // only where the criterion is the sparse goal itself: no random episode is expected
    // to score a solved return, but on a goal task the replay then holds no goal at all
    if successes == 0 && episodes > 0 && criterion == firmware_sim::Success::ReachedGoal {
        line.push_str(
            "; none did: learning starts without a success in its replay and must find one \
             by exploring",
        );
    }
    line
}
