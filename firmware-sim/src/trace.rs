//! Per-tick records of closed-loop episodes, written as CSV and plotted as PNG.
//!
//! A row holds what the plant put out (`obs_k`), what the policy read after the sensor
//! models and faults (`reading_k`), the command it decided and what the actuator model
//! delivered (`command_k`, `applied_k`, both in the plant's units), the decision itself
//! (`switched` is TAAC's `b`: 1 acted on the new proposal, 0 repeated the previous action,
//! empty when the decision fell back), the critic's two values, and the reward.

use crate::env::Spec;
use crate::plot::{Corner, Panel, PlotError, Series, line_panels};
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
    /// The ticks.
    pub rows: Vec<TraceRow>,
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
        let mut out = String::from("step,time");
        for (name, n) in [("obs", o), ("reading", o), ("command", a), ("applied", a)] {
            for k in 0..n {
                let _ = write!(out, ",{name}_{k}");
            }
        }
        out.push_str(",switched,q_repeat,q_switch,fallback,reward\n");
        for r in &self.rows {
            let _ = write!(out, "{},{}", r.step, f64::from(r.step) * self.dt);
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

    /// Plots the trace into the PNG file `path`: observations, actions, the switch `b`
    /// and the critic's two values against time.
    ///
    /// # Errors
    /// [`PlotError`] when the file cannot be written.
    pub fn plot(&self, path: &Path) -> Result<(), PlotError> {
        let time = |r: &TraceRow| f64::from(r.step) * self.dt;
        let column = |label: String, f: &dyn Fn(&TraceRow) -> f64| Series {
            label,
            points: self.rows.iter().map(|r| (time(r), f(r))).collect(),
        };
        let a = self.action_low.len();
        let o = self.rows.first().map_or(0, |r| r.obs.len());
        let observations = (0..o)
            .map(|k| column(format!("obs {k}"), &|r| f64::from(r.obs[k])))
            .collect();
        let actions = (0..a)
            .flat_map(|k| {
                [
                    column(format!("command {k}"), &|r| self.to_plant(k, r.command[k])),
                    column(format!("applied {k}"), &|r| self.to_plant(k, r.applied[k])),
                ]
            })
            .collect();
        let decision =
            |f: fn((bool, f32, f32)) -> f64| move |r: &TraceRow| r.decision.map_or(f64::NAN, f);
        let panels = [
            Panel {
                y_label: "observation".into(),
                series: observations,
                legend: Corner::UpperRight,
            },
            Panel {
                y_label: "action (plant units)".into(),
                series: actions,
                legend: Corner::UpperRight,
            },
            Panel {
                y_label: "b (1 = act on the proposal)".into(),
                series: vec![column("b".into(), &decision(|d| f64::from(u8::from(d.0))))],
                legend: Corner::UpperRight,
            },
            Panel {
                y_label: "critic value".into(),
                series: vec![
                    column("q repeat".into(), &decision(|d| f64::from(d.1))),
                    column("q switch".into(), &decision(|d| f64::from(d.2))),
                ],
                legend: Corner::UpperRight,
            },
        ];
        let title = format!("{}, episode seed {}", self.plant, self.seed);
        line_panels(path, &title, "time (s)", &panels)
    }
}
