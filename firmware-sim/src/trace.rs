//! Per-tick records of closed-loop episodes, written as CSV and plotted as PNG.
//!
//! A row holds what the plant put out (`obs_k`), what the policy read after the sensor
//! models and faults (`reading_k`), the command it decided and what the actuator model
//! delivered (`command_k`, `applied_k`, both in the plant's units), the decision itself
//! (`switched` is TAAC's `b`: 1 acted on the new proposal, 0 repeated the previous action,
//! empty when the decision fell back), the critic's two values, and the reward. Each
//! column's header names the channel as the plant's spec does (`obs_1 angular velocity
//! (rad/s)`), and times are printed to the control period's own decimals.

use crate::env::Spec;
use crate::plot::{Panel, PlotError, Series, line_panels};
use std::fmt::Write as _;
use std::path::Path;

/// One tick of an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceRow {
    /// Tick within the episode, from 0.
    pub step: u32,
    /// The plant's observation before the decision.
    pub obs: Vec<f32>,
    /// What the policy read (after sensor models and faults).
    pub reading: Vec<f32>,
    /// The command held after the decision, in `[-1, 1]`.
    pub command: Vec<f32>,
    /// What the actuator model delivered to the plant, in `[-1, 1]`.
    pub applied: Vec<f32>,
    /// `(switched, q_repeat, q_switch)`, or `None` when the decision fell back.
    pub decision: Option<(bool, f32, f32)>,
    /// Reward of the step.
    pub reward: f64,
}

/// The ticks of one episode, with what is needed to read them.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The plant.
    pub plant: &'static str,
    /// The episode's reset seed.
    pub seed: u64,
    /// Seconds per tick.
    pub dt: f64,
    /// Actuator bounds, to report actions in the plant's units.
    pub action_low: Vec<f32>,
    /// Actuator bounds.
    pub action_high: Vec<f32>,
    /// What each observation channel is (empty where the plant does not say).
    pub obs_labels: &'static [&'static str],
    /// What each action channel is.
    pub action_labels: &'static [&'static str],
    /// Tick windows `[start, end)` of the faults the episode ran under (shaded in plots).
    pub faults: Vec<(u32, u32)>,
    /// The ticks.
    pub rows: Vec<TraceRow>,
}

/// `label` of channel `k` of a kind (`obs`, ...): `obs_0 car position`, or `obs_0` where
/// the plant gives no label; commas, which would split a CSV cell, become semicolons.
fn channel_name(kind: &str, k: usize, labels: &[&str]) -> String {
    match labels.get(k).filter(|l| !l.is_empty()) {
        Some(label) => format!("{kind}_{k} {}", label.replace(',', ";")),
        None => format!("{kind}_{k}"),
    }
}

/// The decimals that show multiples of `dt` exactly (0.05 s: 2), at most 9.
fn time_decimals(dt: f64) -> usize {
    (0..9)
        .find(|&d| {
            let scaled = dt * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-9 * scaled.max(1.0)
        })
        .unwrap_or(9)
}

impl Trace {
    /// An empty trace of an episode of `spec`'s plant reset with `seed`.
    pub fn new(spec: &Spec, seed: u64) -> Self {
        Trace {
            plant: spec.name,
            seed,
            dt: spec.dt,
            action_low: spec.action_low.clone(),
            action_high: spec.action_high.clone(),
            obs_labels: spec.obs_labels,
            action_labels: spec.action_labels,
            faults: Vec::new(),
            rows: Vec::new(),
        }
    }

    /// `a` in `[-1, 1]` as element `k` in the plant's units.
    fn to_plant(&self, k: usize, a: f32) -> f64 {
        let (lo, hi) = (
            f64::from(self.action_low[k]),
            f64::from(self.action_high[k]),
        );
        lo + (f64::from(a) + 1.0) * 0.5 * (hi - lo)
    }

    /// The trace as CSV text, a header line then a line per tick.
    pub fn to_csv(&self) -> String {
        let (o, a) = self
            .rows
            .first()
            .map_or((0, 0), |r| (r.obs.len(), r.command.len()));
        let mut out = String::from("step,time (s)");
        let (obs, act) = (self.obs_labels, self.action_labels);
        for (name, n, labels) in [
            ("obs", o, obs),
            ("reading", o, obs),
            ("command", a, act),
            ("applied", a, act),
        ] {
            for k in 0..n {
                let _ = write!(out, ",{}", channel_name(name, k, labels));
            }
        }
        out.push_str(",switched,q_repeat,q_switch,fallback,reward\n");
        let decimals = time_decimals(self.dt);
        for r in &self.rows {
            let time = f64::from(r.step) * self.dt;
            let _ = write!(out, "{},{time:.decimals$}", r.step);
            for v in r.obs.iter().chain(&r.reading) {
                let _ = write!(out, ",{v}");
            }
            for actions in [&r.command, &r.applied] {
                for (k, &v) in actions.iter().enumerate() {
                    let _ = write!(out, ",{}", self.to_plant(k, v));
                }
            }
            match r.decision {
                Some((switched, q0, q1)) => {
                    let _ = write!(out, ",{},{q0},{q1},0", u8::from(switched));
                }
                None => out.push_str(",,,,1"),
            }
            let _ = writeln!(out, ",{}", r.reward);
        }
        out
    }

    /// Plots the trace into the PNG file `path`: observations (with what the policy
    /// read, dashed, where the sensor models or faults made it differ), actions, the
    /// switch `b` and the critic's two values against time, fault windows shaded.
    ///
    /// # Errors
    /// [`PlotError`] when the file cannot be written.
    pub fn plot(&self, path: &Path) -> Result<(), PlotError> {
        let time = |r: &TraceRow| f64::from(r.step) * self.dt;
        let column = |label: String, f: &dyn Fn(&TraceRow) -> f64| {
            Series::line(label, self.rows.iter().map(|r| (time(r), f(r))).collect())
        };
        let label = |labels: &[&str], k: usize, kind: &str| {
            labels
                .get(k)
                .filter(|l| !l.is_empty())
                .map_or_else(|| format!("{kind} {k}"), |l| (*l).to_string())
        };
        let a = self.action_low.len();
        let o = self.rows.first().map_or(0, |r| r.obs.len());
        let mut observations = Vec::new();
        for k in 0..o {
            let name = label(self.obs_labels, k, "obs");
            observations.push(column(name.clone(), &|r| f64::from(r.obs[k])));
            let differs = self
                .rows
                .iter()
                .any(|r| r.reading[k].to_bits() != r.obs[k].to_bits());
            if differs {
                observations.push(Series {
                    dashed: true,
                    ..column(format!("{name}, as read"), &|r| f64::from(r.reading[k]))
                });
            }
        }
        let actions = (0..a)
            .flat_map(|k| {
                let name = label(self.action_labels, k, "action");
                [
                    column(format!("{name}, command"), &|r| {
                        self.to_plant(k, r.command[k])
                    }),
                    column(format!("{name}, applied"), &|r| {
                        self.to_plant(k, r.applied[k])
                    }),
                ]
            })
            .collect();
        let shaded: Vec<(f64, f64)> = self
            .faults
            .iter()
            .map(|&(start, end)| (f64::from(start) * self.dt, f64::from(end) * self.dt))
            .collect();
        let decision =
            |f: fn((bool, f32, f32)) -> f64| move |r: &TraceRow| r.decision.map_or(f64::NAN, f);
        let panels = [
            Panel {
                y_label: "observation".into(),
                series: observations,
                shaded: shaded.clone(),
            },
            Panel {
                y_label: "action (plant units)".into(),
                series: actions,
                shaded: shaded.clone(),
            },
            Panel {
                y_label: "b (1 = act on the proposal)".into(),
                series: vec![column("b".into(), &decision(|d| f64::from(u8::from(d.0))))],
                shaded: shaded.clone(),
            },
            Panel {
                y_label: "critic value".into(),
                series: vec![
                    column("q repeat".into(), &decision(|d| f64::from(d.1))),
                    column("q switch".into(), &decision(|d| f64::from(d.2))),
                ],
                shaded,
            },
        ];
        let title = format!("{}, episode seed {}", self.plant, self.seed);
        line_panels(path, &title, "time (s)", &panels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_print_to_the_periods_decimals_and_channels_by_name() {
        assert_eq!(time_decimals(0.05), 2);
        assert_eq!(time_decimals(0.02), 2);
        assert_eq!(time_decimals(1.0), 0);
        assert_eq!(time_decimals(0.0125), 4);
        let spec = crate::make("Pendulum-v1").unwrap().spec().clone();
        let mut trace = Trace::new(&spec, 0);
        for step in [5, 6] {
            trace.rows.push(TraceRow {
                step,
                obs: vec![1.0, 0.0, 0.5],
                reading: vec![1.0, 0.0, 0.5],
                command: vec![0.0],
                applied: vec![0.0],
                decision: Some((true, 1.0, 2.0)),
                reward: -1.0,
            });
        }
        let csv = trace.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert!(
            lines[0].starts_with("step,time (s),obs_0 cos(theta),obs_1 sin(theta),obs_2 angular velocity (rad/s),reading_0 cos(theta)"),
            "{}",
            lines[0]
        );
        assert!(lines[0].contains(",command_0 torque (N m),applied_0 torque (N m),"));
        // 6 * 0.05 is 0.30000000000000004 in f64
        assert!(lines[2].starts_with("6,0.30,"), "{}", lines[2]);
        assert_eq!(channel_name("obs", 0, &["a, b"]), "obs_0 a; b");
        assert_eq!(channel_name("obs", 3, &[]), "obs_3");
    }
}
