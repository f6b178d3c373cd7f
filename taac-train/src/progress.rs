//! How far a sweep has come: the plan file a sweep leaves in its directory
//! (`ROOT/sweep.json`, every plan swept into it), and the state of each run those plans
//! name.
//!
//! Why a file: a run directory only exists once its run has started, so the runs under
//! a directory cannot tell a report how many more are to come. A sweep of 72 runs that
//! spans days, machines and Slurm array tasks is read half done many times; with the
//! plan beside the runs, `report` says what is finished, what is part-way and what has
//! not started, and a partial report says so instead of passing for a whole one.

use crate::error::Error;
use crate::rundir;
use crate::sweep::{Job, Plan, State, state};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The plan file's name in a sweep's directory.
pub const PLAN_FILE: &str = "sweep.json";

/// The plan file's `schema` field.
const SCHEMA: &str = "taac.sweep/1";

/// What `sweep.json` holds.
#[derive(Serialize, Deserialize)]
struct PlanFile {
    /// [`SCHEMA`].
    schema: String,
    /// Each distinct plan swept into the directory, in the order first swept.
    plans: Vec<Plan>,
}

/// The plans recorded in `root`'s plan file; `None` where it has none.
///
/// # Errors
/// A plan file that cannot be read, or that is not one (corrupt, another schema).
pub fn recorded_plans(root: &Path) -> Result<Option<Vec<Plan>>, Error> {
    let path = root.join(PLAN_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io(format!("cannot read {}", path.display()), e)),
    };
    let not_a_plan = |why: String| {
        Error::Invalid(format!(
            "{} is not a sweep plan file ({why}); move it aside and sweep again to write a new one",
            path.display()
        ))
    };
    let file: PlanFile = serde_json::from_str(&text).map_err(|e| not_a_plan(e.to_string()))?;
    if file.schema != SCHEMA {
        return Err(not_a_plan(format!(
            "its schema is '{}', this build reads '{SCHEMA}'",
            file.schema
        )));
    }
    Ok(Some(file.plans))
}

/// Adds `plan` to `root`'s plan file (creating it) unless a plan there names the same
/// runs ([`Plan::names_same_runs`]: a sweep continued with its methods listed in
/// another order is the same sweep). The file is rewritten atomically, and not at all
/// when nothing changes, so the many array tasks of one Slurm sweep, each recording
/// the same plan, leave it alone.
///
/// # Errors
/// The existing file is unreadable or not a plan file (it is left as it was), or the
/// new one cannot be written.
pub fn record_plan(root: &Path, plan: &Plan) -> Result<(), Error> {
    let mut plans = recorded_plans(root)?.unwrap_or_default();
    if plans.iter().any(|p| p.names_same_runs(plan)) {
        return Ok(());
    }
    plans.push(plan.clone());
    let file = PlanFile {
        schema: SCHEMA.into(),
        plans,
    };
    let mut text = serde_json::to_string_pretty(&file)
        .map_err(|e| Error::Invalid(format!("cannot encode the sweep plan: {e}")))?;
    text.push('\n');
    rundir::write_atomically(&root.join(PLAN_FILE), text.as_bytes())
}

/// Where the runs of a sweep directory's plans stand.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Runs whose summary covers their budget.
    pub finished: Vec<Job>,
    /// Runs started and not finished (training now, or stopped: the next sweep resumes
    /// them), each with the frames of its last evaluation (0 before the first).
    pub unfinished: Vec<(Job, u64)>,
    /// Runs not started.
    pub not_started: Vec<Job>,
    /// Runs whose directory holds a run of other settings, which a sweep leaves alone.
    pub other: Vec<Job>,
}

impl Progress {
    /// How many runs the plans name.
    pub fn total(&self) -> usize {
        self.finished.len() + self.unfinished.len() + self.not_started.len() + self.other.len()
    }

    /// Whether every run has finished.
    pub fn complete(&self) -> bool {
        self.finished.len() == self.total()
    }

    /// The runs not finished, grouped as the report names them: unfinished, not started,
    /// of other settings in their directory (groups may be empty).
    pub fn not_finished(&self) -> [(&'static str, Vec<&Job>); 3] {
        [
            (
                "unfinished",
                self.unfinished.iter().map(|(j, _)| j).collect(),
            ),
            ("not started", self.not_started.iter().collect()),
            (
                "of other settings in their directory",
                self.other.iter().collect(),
            ),
        ]
    }

    /// One line: `26 of 72 runs finished, 2 unfinished, 44 not started`.
    pub fn line(&self) -> String {
        let mut line = format!("{} of {} runs finished", self.finished.len(), self.total());
        for (what, jobs) in self.not_finished() {
            if !jobs.is_empty() {
                line.push_str(&format!(", {} {what}", jobs.len()));
            }
        }
        line
    }

    /// The `sweeps` entry of `report --json`: counts, and the runs not finished by name.
    pub fn json(&self, root: &Path) -> serde_json::Value {
        let name = |j: &Job| serde_json::json!({"plant": j.args.plant, "method": j.args.method, "seed": j.args.seed});
        let unfinished: Vec<_> = self
            .unfinished
            .iter()
            .map(|(j, frames)| {
                let mut run = name(j);
                run["frames"] = (*frames).into();
                run
            })
            .collect();
        serde_json::json!({
            "root": root.display().to_string(),
            "runs": self.total(),
            "finished": self.finished.len(),
            "unfinished": unfinished,
            "not_started": self.not_started.iter().map(name).collect::<Vec<_>>(),
            "other_settings": self.other.iter().map(name).collect::<Vec<_>>(),
        })
    }
}

/// The progress of the sweep in `root`, from its plan file; `None` where it has none
/// (runs trained one by one, or a sweep of a build before the plan file).
///
/// A run named by two plans (the same plant, method, seed, budget and settings) counts
/// once.
///
/// # Errors
/// As [`recorded_plans`].
pub fn progress(root: &Path) -> Result<Option<Progress>, Error> {
    let Some(plans) = recorded_plans(root)? else {
        return Ok(None);
    };
    let mut jobs: Vec<Job> = Vec::new();
    for job in plans.iter().flat_map(|p| p.jobs(root)) {
        if !jobs.iter().any(|j| j.args == job.args) {
            jobs.push(job);
        }
    }
    let mut progress = Progress {
        finished: Vec::new(),
        unfinished: Vec::new(),
        not_started: Vec::new(),
        other: Vec::new(),
    };
    for job in jobs {
        match state(&job) {
            State::Finished => progress.finished.push(job),
            State::Partial => {
                let frames = crate::metrics::read(&job.dir)
                    .ok()
                    .and_then(|rows| rows.last().map(|r| r.frame))
                    .unwrap_or(0);
                progress.unfinished.push((job, frames));
            }
            State::Fresh => progress.not_started.push(job),
            State::Other => progress.other.push(job),
        }
    }
    Ok(Some(progress))
}

/// Each sweep at or under `root` (a directory holding a plan file) with its progress:
/// `report runs/` over several sweeps' directories accounts for each.
///
/// # Errors
/// As [`recorded_plans`], for the first plan file that fails.
pub fn sweeps_under(root: &Path) -> Result<Vec<(std::path::PathBuf, Progress)>, Error> {
    let mut sweeps = Vec::new();
    for dir in rundir::find_dirs_with(root, PLAN_FILE) {
        if let Some(p) = progress(&dir)? {
            sweeps.push((dir, p));
        }
    }
    Ok(sweeps)
}

/// Methods, each with its seeds, in the order first met.
type MethodSeeds = Vec<(String, Vec<u64>)>;

/// `jobs` as one `(plant, "method (seeds 0, 2), method (seed 1)")` pair per plant, in
/// the order first met: the runs a partial report lacks, short enough to read.
pub fn by_plant<'a>(jobs: impl IntoIterator<Item = &'a Job>) -> Vec<(String, String)> {
    let mut plants: Vec<(String, MethodSeeds)> = Vec::new();
    for job in jobs {
        let a = &job.args;
        let at = match plants.iter().position(|(p, _)| *p == a.plant) {
            Some(i) => i,
            None => {
                plants.push((a.plant.clone(), Vec::new()));
                plants.len() - 1
            }
        };
        let methods = &mut plants[at].1;
        match methods.iter_mut().find(|(m, _)| *m == a.method) {
            Some((_, seeds)) => seeds.push(a.seed),
            None => methods.push((a.method.clone(), vec![a.seed])),
        }
    }
    plants
        .into_iter()
        .map(|(plant, methods)| {
            let methods: Vec<String> = methods
                .into_iter()
                .map(|(m, seeds)| {
                    let word = if seeds.len() == 1 { "seed" } else { "seeds" };
                    let seeds: Vec<String> = seeds.iter().map(u64::to_string).collect();
                    format!("{m} ({word} {})", seeds.join(", "))
                })
                .collect();
            (plant, methods.join(", "))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use taac_test_support::cli::scratch;

    fn plan(seeds: &[u64]) -> Plan {
        Plan {
            methods: vec!["taac".into(), "sac".into()],
            plants: vec!["Pendulum-v1".into()],
            seeds: seeds.to_vec(),
            frames: 300,
            preset: "simple-control".into(),
            overrides: vec!["hidden=8,8".into()],
        }
    }

    #[test]
    fn a_plan_is_recorded_once_and_a_second_plan_beside_it() {
        let dir = scratch("progress-record");
        assert_eq!(recorded_plans(&dir).unwrap(), None);
        record_plan(&dir, &plan(&[0, 1])).unwrap();
        let first = std::fs::read(dir.join(PLAN_FILE)).unwrap();
        record_plan(&dir, &plan(&[0, 1])).unwrap();
        assert_eq!(std::fs::read(dir.join(PLAN_FILE)).unwrap(), first);
        // the same runs listed in another order: the same plan
        let mut reordered = plan(&[1, 0]);
        reordered.methods.reverse();
        record_plan(&dir, &reordered).unwrap();
        assert_eq!(std::fs::read(dir.join(PLAN_FILE)).unwrap(), first);
        record_plan(&dir, &plan(&[1, 2])).unwrap();
        assert_eq!(
            recorded_plans(&dir).unwrap(),
            Some(vec![plan(&[0, 1]), plan(&[1, 2])])
        );
        // the union: seed 1 of both plans is one run each for taac and sac
        let p = progress(&dir).unwrap().unwrap();
        assert_eq!(p.total(), 6);
        assert_eq!(p.not_started.len(), 6);
        assert_eq!(p.line(), "0 of 6 runs finished, 6 not started");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn sweeps_are_found_under_a_parent_directory_beside_each_other() {
        let outer = scratch("progress-outer");
        let inner = outer.join("a").join("b");
        std::fs::create_dir_all(&inner).unwrap();
        record_plan(&outer.join("a"), &plan(&[7])).unwrap();
        record_plan(&inner, &plan(&[0, 1])).unwrap();
        let found = sweeps_under(&outer).unwrap();
        assert_eq!(found.len(), 2);
        assert_eq!(
            found[1],
            (inner, progress(&outer.join("a/b")).unwrap().unwrap())
        );
        assert_eq!(found[0].1.total(), 2);
        std::fs::remove_dir_all(outer).unwrap();
    }

    #[test]
    fn a_corrupt_plan_file_is_named_and_left_as_it_was() {
        let dir = scratch("progress-corrupt");
        for bad in [
            "{\"schema\": \"taac.sweep/1\", \"pla",
            "{\"schema\": \"taac.sweep/9\", \"plans\": []}",
        ] {
            std::fs::write(dir.join(PLAN_FILE), bad).unwrap();
            let err = record_plan(&dir, &plan(&[0])).unwrap_err().to_string();
            assert!(
                err.contains("is not a sweep plan file") && err.contains(PLAN_FILE),
                "{err}"
            );
            assert_eq!(std::fs::read_to_string(dir.join(PLAN_FILE)).unwrap(), bad);
            assert!(progress(&dir).is_err());
        }
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn missing_runs_are_listed_plant_by_plant() {
        let mut p = plan(&[0, 1, 2]);
        p.plants.push("gym:Hopper-v5".into());
        let jobs = p.jobs(Path::new("/r"));
        let missing: Vec<&Job> = jobs.iter().filter(|j| j.args.seed != 1).collect();
        assert_eq!(
            by_plant(missing),
            vec![
                (
                    "Pendulum-v1".into(),
                    "taac (seeds 0, 2), sac (seeds 0, 2)".into()
                ),
                (
                    "gym:Hopper-v5".into(),
                    "taac (seeds 0, 2), sac (seeds 0, 2)".into()
                ),
            ]
        );
        let one: Vec<&Job> = jobs.iter().filter(|j| j.args.seed == 1).take(1).collect();
        assert_eq!(
            by_plant(one),
            vec![("Pendulum-v1".into(), "taac (seed 1)".into())]
        );
    }
}
