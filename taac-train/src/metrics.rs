//! A run's `metrics.csv`: one row per evaluation, written by `train`, read back by `plot`
//! (and by anything that summarises runs). The header names the columns, so the file is
//! also easy to load into a spreadsheet or pandas.

use firmware_sim::plot::{Panel, PlotError, Series, line_panels};
use std::path::Path;

/// The header line of `metrics.csv`: [`BASE`], then what the updates since the previous
/// row measured ([`Learning`]; empty cells where no update ran, `NaN` where the method
/// has no such quantity).
pub const HEADER: &str = "frame,updates,seconds,train_return,eval_return,eval_repeat_ratio,rollout_repeat_ratio,critic_loss,actor_loss,alpha,switch_alpha,entropy,switch_entropy,q,switch_prob,updates_per_second";

/// The columns of every version; files written before the learning columns have these
/// alone, and are read as rows without [`Learning`].
pub const BASE: &str =
    "frame,updates,seconds,train_return,eval_return,eval_repeat_ratio,rollout_repeat_ratio";

/// What the updates between two rows measured, averaged over them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Learning {
    /// The learners' statistics ([`crate::run::UpdateStats`]).
    pub stats: crate::run::UpdateStats,
    /// Updates per wall-clock second between the rows.
    pub updates_per_second: f64,
}

/// One evaluation of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Environment frames so far.
    pub frame: u64,
    /// Gradient updates so far.
    pub updates: u64,
    /// Wall-clock seconds of training up to this row, summed over the sessions of a
    /// resumed run (in records made before the sum, since the last resumption).
    pub seconds: f64,
    /// Mean return of the last training episodes.
    pub train_return: f64,
    /// Mean greedy evaluation return.
    pub eval_return: f64,
    /// Repeat ratio of the greedy evaluation episodes.
    pub eval_repeat_ratio: f64,
    /// Repeat ratio of the training rollout since the previous row.
    pub rollout_repeat_ratio: f64,
    /// What the updates since the previous row measured (none during the collection).
    pub learning: Option<Learning>,
}

impl Row {
    /// The row as a CSV line (with its newline).
    pub fn to_line(&self) -> String {
        let learning = match &self.learning {
            None => ",,,,,,,,,".to_string(),
            Some(l) => {
                let cells: Vec<String> = l.stats.values().iter().map(f32::to_string).collect();
                format!(",{},{:.1}", cells.join(","), l.updates_per_second)
            }
        };
        format!(
            "{},{},{:.1},{:.3},{:.3},{:.4},{:.4}{learning}\n",
            self.frame,
            self.updates,
            self.seconds,
            self.train_return,
            self.eval_return,
            self.eval_repeat_ratio,
            self.rollout_repeat_ratio
        )
    }
}

/// Parses the text of a `metrics.csv`.
///
/// # Errors
/// A message naming the first bad line.
pub fn parse(text: &str) -> Result<Vec<Row>, String> {
    let mut lines = text.lines();
    let columns = match lines.next().map(str::trim) {
        Some(HEADER) => 16,
        Some(BASE) => 7,
        _ => return Err(format!("the first line is not `{HEADER}`")),
    };
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, line)| {
            let bad = || format!("line {} is not a metrics row: {line:?}", i + 2);
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != columns {
                return Err(bad());
            }
            let num = |k: usize| f[k].parse::<f64>().map_err(|_| bad());
            let int = |k: usize| f[k].parse::<u64>().map_err(|_| bad());
            let learning = if columns == 7 || f[7..].iter().all(|c| c.is_empty()) {
                None
            } else {
                let mut stats = crate::run::UpdateStats::default();
                for (k, v) in stats.fields().into_iter().enumerate() {
                    *v = f[7 + k].parse::<f32>().map_err(|_| bad())?;
                }
                Some(Learning {
                    stats,
                    updates_per_second: num(15)?,
                })
            };
            Ok(Row {
                learning,
                frame: int(0)?,
                updates: int(1)?,
                seconds: num(2)?,
                train_return: num(3)?,
                eval_return: num(4)?,
                eval_repeat_ratio: num(5)?,
                rollout_repeat_ratio: num(6)?,
            })
        })
        .collect()
}

/// Reads `dir/metrics.csv`.
///
/// # Errors
/// A message naming the file and what is wrong with it.
pub fn read(dir: &Path) -> Result<Vec<Row>, crate::error::Error> {
    use crate::error::Error;
    let path = dir.join(crate::rundir::METRICS);
    let bytes = crate::checkpoint::read_bounded(&path, MAX_BYTES)?;
    let text = String::from_utf8(bytes)
        .map_err(|_| Error::BadFile(format!("{} is not text", path.display())))?;
    parse(&text).map_err(|e| Error::BadFile(format!("{}: {e}", path.display())))
}

/// The largest `metrics.csv` [`read`] takes: millions of rows (a row is about 60 bytes).
const MAX_BYTES: u64 = 256 << 20;

/// The first frame whose greedy evaluation return reached `threshold`.
pub fn first_frame_at_least(rows: &[Row], threshold: f64) -> Option<u64> {
    rows.iter()
        .find(|r| r.eval_return >= threshold)
        .map(|r| r.frame)
}

/// The mean of `v` (0 when empty).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The sample standard deviation of `v` (0 for fewer than two values).
pub fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Several runs' curves of one quantity as one, at the frames every run has.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OverSeeds {
    /// `(frame, mean over runs)`.
    pub mean: Vec<(f64, f64)>,
    /// `(frame, mean - std, mean + std)`, the sample standard deviation over runs.
    pub band: Vec<(f64, f64, f64)>,
    /// Each run that goes on past the last frame all runs share: its own points from
    /// that frame on (so a plotted line joins the mean's end). A run still training
    /// beside finished seeds shows here; empty when no run is ahead, or for one run.
    pub beyond: Vec<Vec<(f64, f64)>>,
}

/// `value` of `runs` (each a run's rows) over seeds: its mean and its band at every
/// frame all of them evaluated, and the curves of the runs that went further.
pub fn over_seeds(runs: &[&[Row]], value: fn(&Row) -> f64) -> OverSeeds {
    let mut out = OverSeeds::default();
    let Some(first) = runs.first() else {
        return out;
    };
    for frame in first.iter().map(|r| r.frame) {
        let at: Option<Vec<f64>> = runs
            .iter()
            .map(|rows| rows.iter().find(|r| r.frame == frame).map(value))
            .collect();
        if let Some(values) = at {
            let (m, s) = (mean(&values), std_dev(&values));
            out.mean.push((frame as f64, m));
            out.band.push((frame as f64, m - s, m + s));
        }
    }
    if runs.len() > 1 {
        let shared = out.mean.last().map_or(f64::NEG_INFINITY, |p| p.0);
        out.beyond = runs
            .iter()
            .filter(|rows| rows.iter().any(|r| r.frame as f64 > shared))
            .map(|rows| {
                rows.iter()
                    .filter(|r| r.frame as f64 >= shared)
                    .map(|r| (r.frame as f64, value(r)))
                    .collect()
            })
            .collect();
    }
    out
}

/// Plots learning curves: greedy evaluation return and repeat ratio against frames,
/// into the PNG file `out`. Runs that share a label are one line, their mean over
/// seeds, in a band of +- one standard deviation; the legend counts their seeds. A run
/// that went further than the others goes on as a thin line of its own.
///
/// # Errors
/// [`PlotError`] when the file cannot be written.
pub fn plot(runs: &[(String, Vec<Row>)], title: &str, out: &Path) -> Result<(), PlotError> {
    let mut groups: Vec<(&str, Vec<&[Row]>)> = Vec::new();
    for (label, rows) in runs {
        match groups.iter_mut().find(|(l, _)| l == label) {
            Some((_, g)) => g.push(rows),
            None => groups.push((label, vec![rows])),
        }
    }
    let series = |value: fn(&Row) -> f64| {
        groups
            .iter()
            .map(|(label, rows)| {
                let seeds = over_seeds(rows, value);
                let label = match rows.len() {
                    1 => (*label).to_string(),
                    n => format!("{label} ({n} seeds)"),
                };
                Series {
                    band: if rows.len() > 1 {
                        seeds.band
                    } else {
                        Vec::new()
                    },
                    faint: seeds.beyond,
                    ..Series::line(label, seeds.mean)
                }
            })
            .collect()
    };
    let panels = [
        Panel {
            y_label: "greedy eval return".into(),
            series: series(|r| r.eval_return),
            ..Panel::default()
        },
        Panel {
            y_label: "repeat ratio (eval)".into(),
            series: series(|r| r.eval_repeat_ratio),
            ..Panel::default()
        },
    ];
    line_panels(out, title, "environment frames", &panels)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(frame: u64, eval_return: f64) -> Row {
        Row {
            frame,
            updates: frame / 2,
            seconds: 1.5,
            train_return: -3.0,
            eval_return,
            eval_repeat_ratio: 0.25,
            rollout_repeat_ratio: 0.5,
            learning: (frame > 2500).then_some(Learning {
                stats: crate::run::UpdateStats {
                    critic_loss: 0.125,
                    actor_loss: -3.5,
                    alpha: 0.25,
                    switch_alpha: 0.5,
                    entropy: -1.5,
                    switch_entropy: 0.375,
                    q: 12.5,
                    switch: 0.75,
                },
                updates_per_second: 150.5,
            }),
        }
    }

    #[test]
    fn rows_round_trip_through_the_csv_text() {
        let rows = vec![row(2500, -1.25), row(5000, 93.5)];
        let text = format!("{HEADER}\n{}{}", rows[0].to_line(), rows[1].to_line());
        assert_eq!(parse(&text).unwrap(), rows);
        assert_eq!(first_frame_at_least(&rows, 90.0), Some(5000));
        assert_eq!(first_frame_at_least(&rows, 95.0), None);
    }

    #[test]
    fn files_of_before_the_learning_columns_still_read() {
        let text = format!("{BASE}\n2500,1250,1.5,-3.000,-1.250,0.2500,0.5000\n");
        assert_eq!(parse(&text).unwrap(), vec![row(2500, -1.25)]);
    }

    #[test]
    fn seeds_make_a_mean_and_a_band_at_the_frames_all_have() {
        let a = [row(2500, 1.0), row(5000, 3.0)];
        let b = [row(2500, 3.0), row(5000, 5.0), row(7500, 9.0)];
        let c = over_seeds(&[&a, &b], |r| r.eval_return);
        assert_eq!(c.mean, [(2500.0, 2.0), (5000.0, 4.0)]);
        let s = 2f64.sqrt(); // sample std of {1, 3}
        assert_eq!(
            c.band,
            [(2500.0, 2.0 - s, 2.0 + s), (5000.0, 4.0 - s, 4.0 + s)]
        );
        // b went on past 5000: its own line from the last shared frame
        assert_eq!(c.beyond, [vec![(5000.0, 5.0), (7500.0, 9.0)]]);
        assert!(over_seeds(&[&a, &a], |r| r.eval_return).beyond.is_empty());
        assert!(over_seeds(&[&b], |r| r.eval_return).beyond.is_empty());
        // no frame in common: each run is all its own
        let late = [row(10_000, 7.0)];
        assert_eq!(
            over_seeds(&[&a, &late], |r| r.eval_return).beyond,
            [vec![(2500.0, 1.0), (5000.0, 3.0)], vec![(10_000.0, 7.0)]]
        );
        assert_eq!(std_dev(&[5.0]), 0.0);
        assert_eq!(mean(&[]), 0.0);
    }

    #[test]
    fn bad_files_name_the_problem() {
        assert!(parse("frame,x\n").unwrap_err().contains("first line"));
        let err = parse(&format!("{HEADER}\n1,2,3\n")).unwrap_err();
        assert!(err.contains("line 2"), "{err}");
        let err = parse(&format!(
            "{HEADER}\n{}1,2,x,4,5,6,7\n",
            row(1, 0.0).to_line()
        ))
        .unwrap_err();
        assert!(err.contains("line 3"), "{err}");
    }
}
