//! `taac-train report`: the runs found under some directories (a sweep's, or any),
//! grouped by plant and method: final greedy scores (mean and standard deviation over
//! seeds), n-scores per task and per category, repeat ratios, speed, and learning
//! curves, written as a Markdown page with PNG plots.
//!
//! n-score (docs/algorithm.md section 13): `(score - random) / (best - random)` per task, with
//! `random` the mean return of a uniform random policy over [`RANDOM_EPISODES`] seeded
//! episodes and `best` the best mean final score of any method in the report.

use crate::error::Error;
use crate::metrics::{OverSeeds, Row, first_frame_at_least, mean, over_seeds, read, std_dev};
use crate::progress::{PLAN_FILE, Progress, by_plant};
use crate::rundir::{RunArgs, Summary, find_runs, read_args, read_summary};
use firmware_sim::plot::{Panel, Series, line_panels};
use rand::{RngExt, SeedableRng};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Episodes of the random policy behind each task's n-score floor.
pub const RANDOM_EPISODES: usize = 10;

/// The mean of `v`, `NaN` (unknown, not 0) when it is empty.
fn mean_or_nan(v: &[f64]) -> f64 {
    if v.is_empty() { f64::NAN } else { mean(v) }
}

/// `x` to `digits` decimals, or "-" where it is unknown (`NaN`): a table cell says
/// "not yet measured", not `NaN`.
fn or_dash(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "-".into()
    }
}

/// One run as found on disk.
#[derive(Clone, Debug)]
pub struct Record {
    /// Its directory.
    pub dir: PathBuf,
    /// What it was started with.
    pub args: RunArgs,
    /// Its evaluations.
    pub rows: Vec<Row>,
    /// Its final evaluation, once finished.
    pub summary: Option<Summary>,
}

impl Record {
    /// Final greedy score: the final evaluation's, else the last row's.
    pub fn final_return(&self) -> f64 {
        self.summary.as_ref().map_or_else(
            || self.rows.last().map_or(f64::NAN, |r| r.eval_return),
            |s| s.final_return,
        )
    }

    /// Repeat ratio of the final (or last) greedy evaluation.
    pub fn repeat_ratio(&self) -> f64 {
        self.summary.as_ref().map_or_else(
            || self.rows.last().map_or(f64::NAN, |r| r.eval_repeat_ratio),
            |s| s.repeat_ratio,
        )
    }

    /// Mean greedy repeat ratio of the evaluations in the second half of the frame
    /// budget (`NaN` before any): one evaluation's ratio swings between evaluations
    /// (InvertedDoublePendulum's TAAC runs: 0.01 to 0.40), so the paper's figure is held
    /// against this as well as against the final one.
    pub fn late_repeat_ratio(&self) -> f64 {
        let late: Vec<f64> = self
            .rows
            .iter()
            .filter(|r| 2 * r.frame > self.args.frames && r.eval_repeat_ratio.is_finite())
            .map(|r| r.eval_repeat_ratio)
            .collect();
        mean_or_nan(&late)
    }

    /// Frames per wall-clock second: the summary's, else the last evaluation's frame
    /// over its time stamp (summed over sessions; in records made before the sum, a
    /// resumed run's stamp counts its last session alone, so its rate reads high).
    pub fn frames_per_second(&self) -> Option<f64> {
        match (&self.summary, self.rows.last()) {
            (Some(s), _) => Some(s.frames_per_second),
            (None, Some(r)) if r.seconds > 0.0 => Some(r.frame as f64 / r.seconds),
            _ => None,
        }
    }

    /// Frames trained so far.
    pub fn frames(&self) -> u64 {
        self.rows.last().map_or(0, |r| r.frame)
    }
}

/// Every run with at least one evaluation at or under `roots`.
///
/// # Errors
/// A root that holds no run, or a run whose files are unreadable.
pub fn collect(roots: &[PathBuf]) -> Result<Vec<Record>, Error> {
    let mut records = Vec::new();
    for root in roots {
        let dirs = find_runs(root);
        if dirs.is_empty() {
            return Err(Error::Invalid(format!(
                "no run directory (with config.json) under {}",
                root.display()
            )));
        }
        // a run that has not evaluated yet has no metrics.csv: nothing to report
        for dir in dirs.into_iter().filter(|d| d.join("metrics.csv").is_file()) {
            let args = read_args(&dir)?;
            let rows = read(&dir)?;
            if rows.is_empty() {
                continue;
            }
            let summary = read_summary(&dir);
            records.push(Record {
                dir,
                args,
                rows,
                summary,
            });
        }
    }
    Ok(records)
}

/// `records` with each run counted once: runs started with the same arguments (plant,
/// method, seed, budget, preset, overrides), such as a copy of a run under two roots,
/// would otherwise count as two seeds. The kept one is the first finished one, else the
/// one furthest along (the first on a tie); each dropped one is named in the returned
/// lines.
pub fn count_once(records: Vec<Record>) -> (Vec<Record>, Vec<String>) {
    let mut kept: Vec<Record> = Vec::with_capacity(records.len());
    let mut notes = Vec::new();
    for record in records {
        let Some(i) = kept.iter().position(|k| k.args == record.args) else {
            kept.push(record);
            continue;
        };
        let better = match (&kept[i].summary, &record.summary) {
            (None, Some(_)) => true,
            (Some(_), None) => false,
            _ => record.frames() > kept[i].frames(),
        };
        let dropped = if better {
            std::mem::replace(&mut kept[i], record)
        } else {
            record
        };
        notes.push(format!(
            "{} repeats {} (same plant, method, seed, budget and settings): counted once",
            dropped.dir.display(),
            kept[i].dir.display()
        ));
    }
    (kept, notes)
}

/// The settings that make runs of one method on one plant comparable as seeds: the
/// preset, the overrides, the frame budget, and the trainer and backend that made them
/// (one comparison comes from one trainer version and one precision).
type Setting = (String, Vec<String>, u64, Option<String>, Option<String>);

/// A plant and a method.
type TaskMethod = (String, String);

fn settings(args: &RunArgs) -> Setting {
    (
        args.preset.clone(),
        args.overrides.clone(),
        args.frames,
        args.trainer.clone(),
        args.backend.clone(),
    )
}

fn describe(args: &RunArgs) -> String {
    let overrides = if args.overrides.is_empty() {
        "no overrides".to_string()
    } else {
        format!("overrides {}", args.overrides.join(" "))
    };
    let made_by = match (&args.trainer, &args.backend) {
        (None, None) => String::new(),
        (trainer, backend) => format!(
            " by {} on {}",
            trainer.as_deref().unwrap_or("an unrecorded trainer"),
            backend.as_deref().unwrap_or("an unrecorded backend")
        ),
    };
    format!(
        "preset {}, {overrides}, {} frames{made_by}",
        args.preset, args.frames
    )
}

/// `records` with only runs of one setting per plant and method: the setting with the
/// most runs (on a tie, the larger budget, then the first found) is the method's line,
/// and every run of another setting is set apart and named in the returned lines, so
/// that seeds of different experiments are never averaged together.
pub fn set_apart(records: Vec<Record>) -> (Vec<Record>, Vec<String>) {
    let mut count: BTreeMap<(TaskMethod, Setting), usize> = BTreeMap::new();
    for r in &records {
        let key = (
            (r.args.plant.clone(), r.args.method.clone()),
            settings(&r.args),
        );
        *count.entry(key).or_default() += 1;
    }
    let mut chosen: BTreeMap<TaskMethod, (Setting, usize)> = BTreeMap::new();
    for ((task, setting), n) in count {
        let better = chosen
            .get(&task)
            .is_none_or(|(s, m)| (n, setting.2) > (*m, s.2));
        if better {
            chosen.insert(task, (setting, n));
        }
    }
    let mut kept = Vec::with_capacity(records.len());
    let mut notes = Vec::new();
    for r in records {
        let task = (r.args.plant.clone(), r.args.method.clone());
        let Some((setting, n)) = chosen.get(&task) else {
            continue;
        };
        if settings(&r.args) == *setting {
            kept.push(r);
        } else {
            notes.push(format!(
                "{} set apart: {} on {} with {}, where the {n} run(s) reported have {}",
                r.dir.display(),
                r.args.method,
                r.args.plant,
                describe(&r.args),
                describe(&RunArgs {
                    preset: setting.0.clone(),
                    overrides: setting.1.clone(),
                    frames: setting.2,
                    trainer: setting.3.clone(),
                    backend: setting.4.clone(),
                    ..r.args.clone()
                })
            ));
        }
    }
    (kept, notes)
}

/// Fewer gradient updates than this and a run's score says little about its method.
pub const FEW_UPDATES: u64 = 1_000;

/// Warnings for runs that barely trained: their last evaluation came after fewer than
/// [`FEW_UPDATES`] updates (the initial collection used up most of the budget).
pub fn few_updates(records: &[Record]) -> Vec<String> {
    records
        .iter()
        .filter_map(|r| {
            let updates = r.rows.last().map_or(0, |row| row.updates);
            (updates < FEW_UPDATES).then(|| {
                format!(
                    "{} made only {updates} gradient update(s) in {} frames (its initial collection is {}): its score says little about {}",
                    r.dir.display(),
                    r.frames(),
                    r.args
                        .resolved
                        .as_ref()
                        .map_or_else(|| "set by its preset".into(), |h| format!("{} frames", h.initial_collect_steps)),
                    r.args.method
                )
            })
        })
        .collect()
}

/// What a report needs to know of a plant besides the runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantInfo {
    /// Mean return of the uniform random policy ([`random_return`]).
    pub random: f64,
    /// The reference's solved threshold, if any.
    pub threshold: Option<f64>,
}

/// [`PlantInfo`] of `plant`, measured.
///
/// # Errors
/// An unknown plant, or a bridged one that fails.
pub fn plant_info(plant: &str) -> Result<PlantInfo, Error> {
    let mut env = firmware_sim::make(plant)?;
    Ok(PlantInfo {
        threshold: env.spec().reward_threshold,
        random: random_return(env.as_mut(), RANDOM_EPISODES)?,
    })
}

/// Mean return of actions drawn uniformly from `[-1, 1]^A` on `env`, episodes reset
/// with seeds `0..episodes`.
///
/// # Errors
/// A bridged environment that fails.
pub fn random_return(env: &mut dyn firmware_sim::Env, episodes: usize) -> Result<f64, Error> {
    let spec = env.spec().clone();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0x5eed);
    let (mut obs, mut action) = (vec![0.0; spec.obs_dim], vec![0.0; spec.act_dim()]);
    let mut total = 0.0;
    for seed in 0..episodes as u64 {
        env.reset(seed, &mut obs)?;
        loop {
            action
                .iter_mut()
                .for_each(|a| *a = rng.random_range(-1.0..=1.0));
            let step = env.step(&action, &mut obs)?;
            total += step.reward;
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    Ok(total / episodes.max(1) as f64)
}

/// One method on one task.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// The method.
    pub method: String,
    /// Seeds found.
    pub seeds: Vec<u64>,
    /// Per seed, `None` once finished, else the frames trained so far: a run still
    /// going (or stopped short) counts with its last evaluation, marked as such.
    pub running: Vec<Option<u64>>,
    /// Frames trained by the least advanced seed (below the budget while runs go on).
    pub frames: u64,
    /// Mean final score over seeds.
    pub mean: f64,
    /// Standard deviation over seeds (n - 1 in the denominator; 0 for one seed).
    pub std: f64,
    /// Mean repeat ratio over seeds.
    pub repeat_ratio: f64,
    /// Mean over seeds of [`Record::late_repeat_ratio`].
    pub late_repeat_ratio: f64,
    /// n-score of the mean final score.
    pub n_score: f64,
    /// Mean frames per second over seeds (`NaN` when unknown).
    pub frames_per_second: f64,
    /// Per seed, the first evaluation frame whose return reached the task's threshold.
    pub first_frames: Vec<Option<u64>>,
    /// Per seed, the final score.
    pub finals: Vec<f64>,
    /// Per seed, the initial collection's episodes and how many met the plant's
    /// success criterion (`None` before a run finishes, or from a build that did not
    /// count them).
    pub warmups: Vec<Option<(u64, u64)>>,
    /// The learning curve (greedy eval return) over seeds: its mean and band at the
    /// frames every seed has, and the seeds that went further, each on its own (a
    /// finished seed beside ones still training shows its whole run).
    pub curve: OverSeeds,
}

/// One task (plant) of the report.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// The plant.
    pub plant: String,
    /// Its category: the runs' preset.
    pub category: String,
    /// The random policy's mean return.
    pub random: f64,
    /// The best mean final score of any method.
    pub best: f64,
    /// The reference's solved threshold, if any.
    pub threshold: Option<f64>,
    /// The methods, in the order of [`crate::config::Method::ALL`] then by name.
    pub lines: Vec<Line>,
}

impl Task {
    /// `score` as an n-score of this task.
    pub fn normalise(&self, score: f64) -> f64 {
        let span = self.best - self.random;
        if span.abs() < 1e-12 {
            return 0.0;
        }
        (score - self.random) / span
    }
}

/// For each key of the first group, the mean over all groups of their value at that
/// key, where every group has one (runs at shared frames, tasks of shared methods).
fn common_means<G, K>(
    groups: &[G],
    keys: impl Fn(&G) -> Vec<K>,
    value: impl Fn(&G, &K) -> Option<f64>,
) -> Vec<(K, f64)> {
    let Some(first) = groups.first() else {
        return Vec::new();
    };
    keys(first)
        .into_iter()
        .filter_map(|k| {
            let values: Option<Vec<f64>> = groups.iter().map(|g| value(g, &k)).collect();
            values.map(|v| (k, mean(&v)))
        })
        .collect()
}

fn method_rank(name: &str) -> usize {
    crate::config::Method::ALL
        .iter()
        .position(|(n, _)| *n == name)
        .unwrap_or(usize::MAX)
}

/// Groups `records` into tasks and methods; `random` gives each plant's random-policy
/// return.
///
/// # Errors
/// What `random` returns.
pub fn build(
    records: &[Record],
    info: &dyn Fn(&str) -> Result<PlantInfo, Error>,
) -> Result<Vec<Task>, Error> {
    let mut by_task: BTreeMap<&str, BTreeMap<&str, Vec<&Record>>> = BTreeMap::new();
    for r in records {
        by_task
            .entry(&r.args.plant)
            .or_default()
            .entry(&r.args.method)
            .or_default()
            .push(r);
    }
    let mut tasks = Vec::new();
    for (plant, methods) in by_task {
        let PlantInfo { random, threshold } = info(plant)?;
        let mut lines: Vec<Line> = methods
            .into_iter()
            .map(|(method, mut runs)| {
                runs.sort_by_key(|r| r.args.seed);
                let finals: Vec<f64> = runs.iter().map(|r| r.final_return()).collect();
                let speeds: Vec<f64> = runs.iter().filter_map(|r| r.frames_per_second()).collect();
                let over_runs =
                    |of: fn(&Record) -> f64| mean(&runs.iter().map(|r| of(r)).collect::<Vec<_>>());
                let curves: Vec<&[Row]> = runs.iter().map(|r| r.rows.as_slice()).collect();
                Line {
                    method: method.to_string(),
                    seeds: runs.iter().map(|r| r.args.seed).collect(),
                    running: runs
                        .iter()
                        .map(|r| r.summary.is_none().then(|| r.frames()))
                        .collect(),
                    frames: runs.iter().map(|r| r.frames()).min().unwrap_or(0),
                    mean: mean(&finals),
                    std: std_dev(&finals),
                    repeat_ratio: over_runs(Record::repeat_ratio),
                    late_repeat_ratio: over_runs(Record::late_repeat_ratio),
                    n_score: f64::NAN,
                    frames_per_second: mean_or_nan(&speeds),
                    curve: over_seeds(&curves, |r| r.eval_return),
                    first_frames: runs
                        .iter()
                        .map(|r| threshold.and_then(|t| first_frame_at_least(&r.rows, t)))
                        .collect(),
                    warmups: runs
                        .iter()
                        .map(|r| r.summary.as_ref().map(|s| s.warmup).filter(|w| w.0 > 0))
                        .collect(),
                    finals,
                }
            })
            .collect();
        lines.sort_by(|a, b| {
            (method_rank(&a.method), &a.method).cmp(&(method_rank(&b.method), &b.method))
        });
        let best = lines
            .iter()
            .map(|l| l.mean)
            .fold(f64::NEG_INFINITY, f64::max);
        let category = records
            .iter()
            .find(|r| r.args.plant == plant)
            .map_or_else(String::new, |r| r.args.preset.clone());
        let mut task = Task {
            plant: plant.to_string(),
            category,
            random,
            best,
            threshold,
            lines,
        };
        let normalised: Vec<f64> = task.lines.iter().map(|l| task.normalise(l.mean)).collect();
        for (line, n) in task.lines.iter_mut().zip(normalised) {
            line.n_score = n;
        }
        tasks.push(task);
    }
    Ok(tasks)
}

/// Mean n-score over `tasks` of each method that appears in all of them.
pub fn n_scores(tasks: &[&Task]) -> Vec<(String, f64)> {
    let methods = |t: &&Task| t.lines.iter().map(|l| l.method.clone()).collect();
    let score = |t: &&Task, m: &String| t.lines.iter().find(|l| &l.method == m).map(|l| l.n_score);
    common_means(tasks, methods, score)
}

/// The rank of `score` among `scores`, both as the report prints them (two decimals):
/// one more than the number of higher scores, so that methods the table cannot tell
/// apart share a rank, marked `=` (`1=, 1=, 3`).
fn shared_rank(scores: &[f64], score: f64) -> String {
    let printed = |s: f64| (s * 100.0).round();
    let higher = scores
        .iter()
        .filter(|&&s| printed(s) > printed(score))
        .count();
    let same = scores
        .iter()
        .filter(|&&s| printed(s) == printed(score))
        .count();
    format!("{}{}", higher + 1, if same > 1 { "=" } else { "" })
}

/// The report's comparison with the paper: each method's mean n-score over all tasks
/// here and its rank, beside the paper's over its 14 tasks; TAAC's repeat ratio per task
/// beside the paper's.
fn beside_the_paper(md: &mut String, tasks: &[Task], all: &[&Task]) {
    let ours = n_scores(all);
    if ours.is_empty() {
        return;
    }
    let scores: Vec<f64> = ours.iter().map(|(_, s)| *s).collect();
    let rank = |score: f64| shared_rank(&scores, score);
    let paper_rank = |m: &str| {
        crate::paper::N_SCORES
            .iter()
            .position(|(n, _)| *n == m)
            .map(|p| (p + 1).to_string())
    };
    md.push_str(
        "\n## Beside the paper\n\nThe paper's final n-scores are over its 14 tasks (read off \
         its curves, docs/algorithm.md section 14), ours over the tasks here, so only the order \
         compares.\n\n| method | n-score here | rank here | paper's n-score | paper's rank |\n\
         |---|---|---|---|---|\n",
    );
    for (method, score) in &ours {
        let paper = crate::paper::n_score(method);
        let _ = writeln!(
            md,
            "| {method} | {score:.2} | {} | {} | {} |",
            rank(*score),
            paper.map_or_else(|| "-".into(), |s| format!("{s:.2}")),
            paper_rank(method).unwrap_or_else(|| "-".into())
        );
    }
    let repeats: Vec<String> = tasks
        .iter()
        .filter_map(|t| {
            let line = t.lines.iter().find(|l| l.method == "taac")?;
            let paper = crate::paper::repeat_ratio(&t.plant)
                .map_or_else(|| "-".into(), |r| format!("{r:.2}"));
            Some(format!(
                "| {} | {} | {} | {paper} |",
                t.plant,
                or_dash(line.repeat_ratio, 2),
                or_dash(line.late_repeat_ratio, 2)
            ))
        })
        .collect();
    if !repeats.is_empty() {
        md.push_str(
            "\n| task | TAAC repeat ratio here, final evaluation | mean of the evaluations in the second half | paper's |\n|---|---|---|---|\n",
        );
        for r in repeats {
            let _ = writeln!(md, "{r}");
        }
    }
}

/// Per finished run of a task with a threshold, how many of its initial collection's
/// episodes met the plant's success criterion beside whether the run solved the task,
/// and per method the share solved with and without a success in the warm-up: whether
/// a method needs the warm-up to find the goal (MountainCar's flag) is what this shows.
fn warmups(md: &mut String, tasks: &[Task]) {
    let counted = |l: &Line| l.warmups.iter().any(Option::is_some);
    if !tasks
        .iter()
        .any(|t| t.threshold.is_some() && t.lines.iter().any(counted))
    {
        return;
    }
    md.push_str(
        "\n## The warm-up's successes and the outcome\n\nPer finished run: the episodes of \
         its initial collection (nothing learned yet) that met the plant's success \
         criterion, and whether its final score reached the task's threshold.\n\n\
         | task | method | per seed: warm-up successes / episodes, solved | solved with a success in the warm-up | solved without |\n\
         |---|---|---|---|---|\n",
    );
    for task in tasks {
        let Some(threshold) = task.threshold else {
            continue;
        };
        for line in task.lines.iter().filter(|l| counted(l)) {
            let (mut with, mut without) = ((0, 0), (0, 0));
            let mut cells = Vec::new();
            for ((seed, warmup), &score) in line.seeds.iter().zip(&line.warmups).zip(&line.finals) {
                let Some((episodes, successes)) = *warmup else {
                    continue;
                };
                let solved = score >= threshold;
                let tally = if successes > 0 {
                    &mut with
                } else {
                    &mut without
                };
                *tally = (tally.0 + u32::from(solved), tally.1 + 1);
                cells.push(format!(
                    "{seed}: {successes}/{episodes}, {}",
                    if solved { "solved" } else { "not" }
                ));
            }
            let share = |(solved, of): (u32, u32)| {
                if of == 0 {
                    "-".to_string()
                } else {
                    format!("{solved} of {of}")
                }
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                task.plant,
                line.method,
                cells.join("; "),
                share(with),
                share(without)
            );
        }
    }
}

fn file_name(plant: &str) -> String {
    format!("{}.png", plant.replace(':', "_"))
}

/// The report's account of each sweep's plan: complete, or what is still to come.
fn progress_section(md: &mut String, progress: &[(PathBuf, Progress)]) {
    for (root, p) in progress {
        let file = root.join(PLAN_FILE);
        if p.complete() {
            let _ = writeln!(
                md,
                "All {} runs of the sweep in `{}` (its plan: `{}`) have finished.\n",
                p.total(),
                root.display(),
                file.display()
            );
            continue;
        }
        let _ = writeln!(
            md,
            "**A partial report.** The sweep in `{}` (its plan: `{}`): {}. Scores, \
             n-scores and ranks below are of the runs so far.\n",
            root.display(),
            file.display(),
            p.line()
        );
        for (what, jobs) in p.not_finished() {
            if jobs.is_empty() {
                continue;
            }
            let _ = writeln!(md, "| runs {what}: task | methods |\n|---|---|");
            for (plant, methods) in by_plant(jobs) {
                let _ = writeln!(md, "| {plant} | {methods} |");
            }
            md.push('\n');
        }
    }
}

/// Writes `out/report.md`, a learning-curve plot per task and `out/n-score.png` (the
/// mean n-score curve of each method over the tasks, at the frames all tasks share).
/// `progress` holds each sweep directory reported on that has a plan file: a report
/// of a sweep not yet complete says so at its top, with the runs it still lacks.
///
/// # Errors
/// The directory or a file cannot be written.
pub fn write(
    tasks: &[Task],
    progress: &[(PathBuf, Progress)],
    command: &str,
    out: &Path,
) -> Result<PathBuf, Error> {
    std::fs::create_dir_all(out)
        .map_err(|e| Error::io(format!("cannot create {}", out.display()), e))?;
    let mut md = String::from("# Learning results\n\n");
    let _ = writeln!(md, "Regenerate with `{command}`.\n");
    md.push_str(
        "Final score: the mean greedy return of each run's final evaluation, then mean and \
         standard deviation over seeds. n-score: (score - random) / (best - random), with \
         random the mean return of a uniform random policy over 10 episodes and best the \
         best mean final score of any method here. Repeat ratio: share of greedy steps \
         (first step of each episode excluded) that repeated the previous action. A seed \
         marked running has not finished: it counts with its last evaluation so far.\n\n",
    );
    progress_section(&mut md, progress);
    md.push_str(
        "| task | method | seeds | frames | final score | n-score | repeat ratio | first frame >= threshold, per seed | frames/s |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for task in tasks {
        for line in &task.lines {
            let seeds: Vec<String> = line
                .seeds
                .iter()
                .zip(&line.running)
                .map(|(seed, running)| match running {
                    None => seed.to_string(),
                    Some(frames) => format!("{seed} (running, at {frames})"),
                })
                .collect();
            let first: Vec<String> = line
                .first_frames
                .iter()
                .map(|f| f.map_or_else(|| "-".into(), |f| f.to_string()))
                .collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {:.1} ± {:.1} | {:.2} | {:.2} | {} | {} |",
                task.plant,
                line.method,
                seeds.join(", "),
                line.frames,
                line.mean,
                line.std,
                line.n_score,
                line.repeat_ratio,
                first.join(", "),
                or_dash(line.frames_per_second, 0)
            );
        }
    }
    md.push_str(
        "\n| task | category | random policy | best | threshold |\n|---|---|---|---|---|\n",
    );
    for task in tasks {
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {:.1} | {} |",
            task.plant,
            task.category,
            task.random,
            task.best,
            task.threshold.map_or_else(|| "-".into(), |t| t.to_string())
        );
    }
    let mut categories: BTreeMap<&str, Vec<&Task>> = BTreeMap::new();
    for t in tasks {
        categories.entry(&t.category).or_default().push(t);
    }
    md.push_str(
        "\n## Mean n-score by category\n\n| category | tasks | method: n-score |\n|---|---|---|\n",
    );
    let all: Vec<&Task> = tasks.iter().collect();
    for (name, group) in categories
        .iter()
        .map(|(k, v)| (*k, v.clone()))
        .chain([("all", all.clone())])
    {
        let scores: Vec<String> = n_scores(&group)
            .iter()
            .map(|(m, s)| format!("{m} {s:.2}"))
            .collect();
        let _ = writeln!(md, "| {name} | {} | {} |", group.len(), scores.join(", "));
    }
    beside_the_paper(&mut md, tasks, &all);
    warmups(&mut md, tasks);
    md.push_str(
        "\n## Learning curves\n\nEach line is the mean over seeds at the frames they all \
         have, in a band of +- one standard deviation. Where one seed went further than \
         another (a run still training), it goes on as a thin line of its own.\n\n",
    );
    for task in tasks {
        let series = task
            .lines
            .iter()
            .map(|l| Series {
                band: l.curve.band.clone(),
                faint: l.curve.beyond.clone(),
                ..Series::line(
                    format!("{} ({} seeds)", l.method, l.seeds.len()),
                    l.curve.mean.clone(),
                )
            })
            .collect();
        let panel = Panel {
            y_label: "greedy eval return (mean +- std over seeds)".into(),
            series,
            ..Panel::default()
        };
        let name = file_name(&task.plant);
        line_panels(
            &out.join(&name),
            &task.plant,
            "environment frames",
            &[panel],
        )?;
        let _ = writeln!(md, "![{}]({name})\n", task.plant);
    }
    let methods = n_scores(&all);
    let series = methods
        .iter()
        .map(|(method, _)| {
            let curves: Vec<Vec<(f64, f64)>> = tasks
                .iter()
                .filter_map(|t| {
                    t.lines.iter().find(|l| &l.method == method).map(|l| {
                        l.curve
                            .mean
                            .iter()
                            .map(|&(x, y)| (x, t.normalise(y)))
                            .collect()
                    })
                })
                .collect();
            let xs = |c: &Vec<(f64, f64)>| c.iter().map(|p| p.0).collect();
            let at = |c: &Vec<(f64, f64)>, x: &f64| c.iter().find(|p| p.0 == *x).map(|p| p.1);
            Series::line(method.clone(), common_means(&curves, xs, at))
        })
        .collect();
    let panel = Panel {
        y_label: "mean n-score over tasks".into(),
        series,
        ..Panel::default()
    };
    line_panels(
        &out.join("n-score.png"),
        "n-score",
        "environment frames",
        &[panel],
    )?;
    md.push_str("![mean n-score](n-score.png)\n");
    let path = out.join("report.md");
    std::fs::write(&path, md)
        .map_err(|e| Error::io(format!("cannot write {}", path.display()), e))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(plant: &str, method: &str, seed: u64, returns: &[f64]) -> Record {
        Record {
            dir: PathBuf::from(format!("/r/{plant}/{method}-{seed}")),
            args: RunArgs {
                plant: plant.into(),
                method: method.into(),
                seed,
                frames: 100,
                preset: "simple-control".into(),
                overrides: vec![],
                backend: None,
                trainer: None,
                resolved: None,
            },
            rows: returns
                .iter()
                .enumerate()
                .map(|(i, &r)| Row {
                    frame: 50 * (i as u64 + 1),
                    updates: 0,
                    seconds: 0.0,
                    train_return: 0.0,
                    eval_return: r,
                    eval_repeat_ratio: 0.5,
                    rollout_repeat_ratio: 0.5,
                    learning: None,
                })
                .collect(),
            summary: None,
        }
    }

    #[test]
    fn the_late_repeat_ratio_is_the_mean_over_the_second_half_of_the_budget() {
        let mut r = record("A", "taac", 0, &[0.0; 5]);
        for (row, ratio) in r.rows.iter_mut().zip([0.9, 0.8, 0.2, f64::NAN, 0.4]) {
            row.eval_repeat_ratio = ratio;
        }
        r.args.frames = 200; // rows at 50, 100, 150, 200, 250: the half is 100
        assert!(
            (r.late_repeat_ratio() - 0.3).abs() < 1e-12,
            "0.2 and 0.4, not NaN"
        );
        assert_eq!(r.repeat_ratio(), 0.4, "the last row's before a summary");
        r.rows.truncate(2);
        assert!(r.late_repeat_ratio().is_nan(), "nothing past the half yet");
    }

    #[test]
    fn a_run_not_yet_past_half_its_budget_shows_a_dash_not_nan() {
        let mut r = record("A", "taac", 0, &[0.0, 10.0]);
        r.args.frames = 200; // rows at 50 and 100: none past the half
        let info = |_: &str| {
            Ok(PlantInfo {
                random: 0.0,
                threshold: None,
            })
        };
        let tasks = build(&[r], &info).unwrap();
        let all: Vec<&Task> = tasks.iter().collect();
        let mut md = String::new();
        beside_the_paper(&mut md, &tasks, &all);
        assert!(md.contains("| A | 0.50 | - | - |"), "{md}");
        assert!(!md.contains("NaN"), "{md}");
    }

    #[test]
    fn a_run_found_twice_counts_once_and_the_finished_copy_wins() {
        let mut copy = record("Pendulum-v1", "sac", 0, &[-900.0, -300.0]);
        copy.dir = PathBuf::from("/elsewhere/sac-0");
        copy.summary = Some(Summary {
            frames: 100,
            final_return: -250.0,
            final_returns: vec![-250.0],
            repeat_ratio: 0.0,
            seconds: 1.0,
            frames_per_second: 100.0,
            warmup: (1, 0),
            backend: None,
        });
        let records = vec![
            record("Pendulum-v1", "sac", 0, &[-900.0]),
            record("Pendulum-v1", "sac", 1, &[-800.0]),
            copy,
        ];
        let (kept, notes) = count_once(records);
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[0].final_return(), -250.0, "the finished copy");
        assert_eq!(kept[1].args.seed, 1);
        assert_eq!(notes.len(), 1);
        assert!(
            notes[0].starts_with("/r/Pendulum-v1/sac-0 repeats /elsewhere/sac-0"),
            "{}",
            notes[0]
        );
        // another budget or setting is another run
        let mut longer = record("Pendulum-v1", "sac", 0, &[-900.0]);
        longer.args.frames = 200;
        let (kept, notes) = count_once(vec![record("Pendulum-v1", "sac", 0, &[-900.0]), longer]);
        assert_eq!((kept.len(), notes.len()), (2, 0));
    }

    #[test]
    fn only_runs_of_one_setting_are_seeds_of_one_line() {
        let mut a = record("Pendulum-v1", "sac", 0, &[-150.0]);
        a.args.frames = 3000;
        let mut b = record("Pendulum-v1", "sac", 1, &[-160.0]);
        b.args.frames = 3000;
        let mut odd = record("Pendulum-v1", "sac", 0, &[-900.0]);
        odd.args.frames = 1500;
        odd.args.overrides = vec!["lr=1e-3".into()];
        odd.dir = "runs/odd".into();
        let other_method = record("Pendulum-v1", "taac", 0, &[-140.0]);
        let (kept, notes) = set_apart(vec![a, odd, b, other_method]);
        assert_eq!(kept.len(), 3);
        assert!(kept.iter().all(|r| r.args.overrides.is_empty()));
        assert_eq!(notes.len(), 1);
        assert!(
            notes[0].starts_with("runs/odd set apart: sac on Pendulum-v1 with preset simple-control, overrides lr=1e-3, 1500 frames, where the 2 run(s) reported have preset simple-control, no overrides, 3000 frames"),
            "{}",
            notes[0]
        );
        // a run of another trainer or precision is another experiment
        let made = |seed, trainer: &str, backend: &str| {
            let mut r = record("LunarLander", "taac", seed, &[200.0]);
            r.args.trainer = Some(trainer.into());
            r.args.backend = Some(backend.into());
            r.dir = format!("runs/{trainer}-{backend}-{seed}").into();
            r
        };
        let (kept, notes) = set_apart(vec![
            made(0, "numerics 3", "faer-f32"),
            made(1, "numerics 3", "faer-f32"),
            made(2, "numerics 2", "faer-f32"),
            made(2, "numerics 3", "bf16-amx"),
        ]);
        assert_eq!(kept.len(), 2);
        assert_eq!(notes.len(), 2, "{notes:?}");
        assert!(
            notes[0].contains("100 frames by numerics 2 on faer-f32, where the 2 run(s) reported have preset simple-control, no overrides, 100 frames by numerics 3 on faer-f32"),
            "{}",
            notes[0]
        );
        // a run that barely trained is named
        let mut brief = record("Pendulum-v1", "sac", 2, &[-100.0]);
        brief.rows = vec![Row {
            frame: 1500,
            updates: 2,
            seconds: 1.0,
            train_return: -1000.0,
            eval_return: -100.0,
            eval_repeat_ratio: 0.0,
            rollout_repeat_ratio: 0.0,
            learning: None,
        }];
        let warnings = few_updates(&[brief]);
        assert_eq!(warnings.len(), 1);
        assert!(
            warnings[0].contains("made only 2 gradient update(s)"),
            "{}",
            warnings[0]
        );
    }

    #[test]
    fn scores_and_n_scores_by_hand() {
        let records = [
            record("A", "taac", 0, &[0.0, 10.0]),
            record("A", "taac", 1, &[2.0, 20.0]),
            record("A", "sac", 0, &[0.0, 5.0]),
            record("B", "taac", 0, &[-100.0, -50.0]),
            record("B", "sac", 0, &[-100.0, -20.0]),
        ];
        let info = |plant: &str| {
            Ok(PlantInfo {
                random: if plant == "A" { 0.0 } else { -100.0 },
                threshold: (plant == "A").then_some(12.0),
            })
        };
        let tasks = build(&records, &info).unwrap();
        assert_eq!(tasks.len(), 2);
        let a = &tasks[0];
        assert_eq!((a.plant.as_str(), a.best, a.random), ("A", 15.0, 0.0));
        assert_eq!(a.lines[0].method, "taac", "TAAC first, as in Method::ALL");
        assert_eq!(a.lines[0].seeds, [0, 1]);
        assert_eq!(a.lines[0].mean, 15.0);
        assert!((a.lines[0].std - 50f64.sqrt()).abs() < 1e-12);
        assert_eq!(a.lines[0].curve.mean, [(50.0, 1.0), (100.0, 15.0)]);
        assert!(a.lines[0].curve.beyond.is_empty(), "both seeds stop at 100");
        assert!((a.lines[1].n_score - 5.0 / 15.0).abs() < 1e-12);
        let b = &tasks[1];
        assert_eq!(b.lines[1].n_score, 1.0, "sac is best on B");
        assert!((b.lines[0].n_score - 50.0 / 80.0).abs() < 1e-12);
        let all: Vec<&Task> = tasks.iter().collect();
        let scores = n_scores(&all);
        assert_eq!(scores[0].0, "taac");
        assert!((scores[0].1 - (1.0 + 0.625) / 2.0).abs() < 1e-12);

        let out = std::env::temp_dir().join(format!("taac-report-{}", std::process::id()));
        let path = write(&tasks, &[], "taac-train report x", &out).unwrap();
        let md = std::fs::read_to_string(path).unwrap();
        assert!(
            md.contains(
                "| A | taac | 0 (running, at 100), 1 (running, at 100) | 100 | 15.0 ± 7.1 | 1.00 | 0.50 | -, 100 | - |"
            ),
            "{md}"
        );
        assert!(md.contains("| taac | 0.81 | 1 | 0.96 | 1 |"), "{md}");
        assert!(md.contains("| sac | 0.67 | 2 | 0.67 | 7 |"), "{md}");
        assert!(md.contains("| A | 0.50 | 0.50 | - |"), "{md}");
        assert_eq!(a.lines[0].first_frames, [None, Some(100)]);
        assert_eq!(tasks[1].lines[0].first_frames, [None]);
        assert!(out.join("A.png").is_file() && out.join("n-score.png").is_file());
        assert!(
            !md.contains("warm-up's successes"),
            "no run has finished: {md}"
        );
        std::fs::remove_dir_all(out).unwrap();
    }

    #[test]
    fn methods_the_table_cannot_tell_apart_share_a_rank() {
        let scores = [0.997, 1.0, 0.35, 0.351, 0.349, 0.2];
        let ranks: Vec<String> = scores.iter().map(|&s| shared_rank(&scores, s)).collect();
        assert_eq!(ranks, ["1=", "1=", "3=", "3=", "3=", "6"]);
        assert_eq!(shared_rank(&[0.5], 0.5), "1");
    }

    #[test]
    fn warm_up_successes_are_set_beside_whether_each_run_solved_the_task() {
        let finished = |seed, returns: &[f64], warmup| {
            let mut r = record("A", "taac", seed, returns);
            r.summary = Some(Summary {
                frames: 100,
                final_return: *returns.last().unwrap(),
                final_returns: vec![],
                repeat_ratio: 0.5,
                seconds: 1.0,
                frames_per_second: 100.0,
                warmup,
                backend: None,
            });
            r
        };
        let records = [
            finished(0, &[0.0, 10.0], (10, 2)),
            finished(1, &[0.0, 20.0], (10, 0)),
            finished(2, &[0.0, 30.0], (11, 3)),
            // unfinished: not counted
            record("A", "sac", 0, &[0.0, 5.0]),
        ];
        let info = |_: &str| {
            Ok(PlantInfo {
                random: 0.0,
                threshold: Some(12.0),
            })
        };
        let tasks = build(&records, &info).unwrap();
        assert_eq!(
            tasks[0].lines[0].warmups,
            [Some((10, 2)), Some((10, 0)), Some((11, 3))]
        );
        assert_eq!(tasks[0].lines[1].warmups, [None]);
        // the finished seeds are not marked, the unfinished one is, with its frames
        assert_eq!(tasks[0].lines[0].running, [None, None, None]);
        assert_eq!(tasks[0].lines[1].running, [Some(100)]);
        let mut md = String::new();
        warmups(&mut md, &tasks);
        assert!(
            md.contains(
                "| A | taac | 0: 2/10, not; 1: 0/10, solved; 2: 3/11, solved | 1 of 2 | 1 of 1 |"
            ),
            "{md}"
        );
        assert!(!md.contains("| A | sac |"), "{md}");
    }

    #[test]
    fn the_random_floor_is_seeded() {
        let a = plant_info("Pendulum-v1").unwrap();
        assert_eq!(a, plant_info("Pendulum-v1").unwrap());
        assert!(a.random < -500.0, "{a:?}");
        assert_eq!(
            plant_info("MountainCarContinuous-v0").unwrap().threshold,
            Some(90.0)
        );
        assert!(plant_info("Segway-v9").is_err());
    }
}
