//! What stands between the plant and the firmware in a SIL run: sensor and actuator
//! models, and faults injected on a schedule. All seeded, all off by default.
//!
//! Per tick the sensor turns the plant's true observation into a reading (bias, Gaussian
//! noise, quantisation, sample-and-hold, then any sensor fault), and the actuator turns
//! the firmware's command into what the plant receives (an N-tick delay, a rate limit,
//! saturation, then any loss of authority). Commands are in network units, `[-1, 1]`.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;

/// A fault and the ticks `[start, end)` (counted from the start of each episode) it lasts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultWindow {
    /// What goes wrong.
    pub fault: Fault,
    /// First tick.
    pub start: u32,
    /// First tick after it.
    pub end: u32,
}

/// The faults that can be scheduled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// The sensor delivers nothing new: the firmware reads its last value again.
    Dropout,
    /// Every reading is NaN.
    Nan,
    /// Every reading is +infinity.
    Inf,
    /// Every reading is this (out-of-range) value.
    OutOfRange(f32),
    /// The reading freezes at its value when the fault starts.
    Stuck,
    /// The actuator delivers only this fraction of the command.
    LossOfAuthority(f32),
}

impl Fault {
    /// Parses `KIND:START:END[:VALUE]`, KIND one of dropout, nan, inf, range, stuck,
    /// authority (VALUE required for range and authority).
    ///
    /// # Errors
    /// A message naming what is wrong.
    pub fn parse(text: &str) -> Result<FaultWindow, String> {
        let parts: Vec<&str> = text.split(':').collect();
        let num = |i: usize| -> Result<f32, String> {
            parts
                .get(i)
                .ok_or_else(|| format!("fault '{text}' needs a value: KIND:START:END:VALUE"))?
                .parse()
                .map_err(|_| format!("fault '{text}': '{}' is not a number", parts[i]))
        };
        let tick = |i: usize| -> Result<u32, String> {
            parts
                .get(i)
                .ok_or_else(|| format!("fault '{text}' is KIND:START:END[:VALUE]"))?
                .parse()
                .map_err(|_| format!("fault '{text}': '{}' is not a tick count", parts[i]))
        };
        let takes_value = matches!(parts.first().copied(), Some("range" | "authority"));
        if parts.len() > if takes_value { 4 } else { 3 } {
            return Err(format!(
                "fault '{text}' has too many fields: KIND:START:END{}",
                if takes_value {
                    ":VALUE"
                } else {
                    " (this kind takes no value)"
                }
            ));
        }
        let fault = match parts.first().copied() {
            Some("dropout") => Fault::Dropout,
            Some("nan") => Fault::Nan,
            Some("inf") => Fault::Inf,
            Some("range") => match num(3)? {
                v if v.is_finite() => Fault::OutOfRange(v),
                _ => {
                    return Err(format!(
                        "fault '{text}': the value must be finite (nan and inf are faults of their own)"
                    ));
                }
            },
            Some("stuck") => Fault::Stuck,
            Some("authority") => match num(3)? {
                v if (0.0..=1.0).contains(&v) => Fault::LossOfAuthority(v),
                _ => {
                    return Err(format!(
                        "fault '{text}': the fraction of authority left must be in [0, 1]"
                    ));
                }
            },
            _ => {
                return Err(format!(
                    "unknown fault '{text}' (dropout, nan, inf, range, stuck, authority)"
                ));
            }
        };
        let (start, end) = (tick(1)?, tick(2)?);
        if end <= start {
            return Err(format!("fault '{text}': END must be after START"));
        }
        Ok(FaultWindow { fault, start, end })
    }
}

/// Sensor and actuator models and the fault schedule of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Conditions {
    /// Quantisation: `bits` over `[-range, range]` per reading.
    pub quantize: Option<(u32, f32)>,
    /// Standard deviation of additive Gaussian sensor noise.
    pub noise: f32,
    /// Constant sensor bias.
    pub bias: f32,
    /// New readings every this many ticks (1: every tick).
    pub hold: u32,
    /// Saturation of the delivered command, `|a| <= saturation`.
    pub saturation: Option<f32>,
    /// Largest change of the delivered command per tick.
    pub rate_limit: Option<f32>,
    /// Ticks between a command and its delivery.
    pub delay: usize,
    /// Faults.
    pub faults: Vec<FaultWindow>,
    /// Seed of the sensor noise.
    pub seed: u64,
}

impl Default for Conditions {
    /// A perfect sensor and actuator, no faults: the plain SIL loop.
    fn default() -> Self {
        Self {
            quantize: None,
            noise: 0.0,
            bias: 0.0,
            hold: 1,
            saturation: None,
            rate_limit: None,
            delay: 0,
            faults: Vec::new(),
            seed: 0,
        }
    }
}

/// The longest actuator delay [`Conditions::validate`] accepts, in ticks: far beyond any
/// episode, and small enough that the delay line it allocates stays a few megabytes.
pub const MAX_DELAY: usize = 100_000;

impl std::fmt::Display for FaultWindow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (start, end) = (self.start, self.end);
        match self.fault {
            Fault::Dropout => write!(f, "dropout {start}..{end}"),
            Fault::Nan => write!(f, "NaN {start}..{end}"),
            Fault::Inf => write!(f, "inf {start}..{end}"),
            Fault::OutOfRange(v) => write!(f, "reading {v} {start}..{end}"),
            Fault::Stuck => write!(f, "stuck {start}..{end}"),
            Fault::LossOfAuthority(k) => write!(f, "authority x{k} {start}..{end}"),
        }
    }
}

/// One line a user can read back: what the sensor, the actuator and the faults do, or
/// "ideal" where nothing is set. Ticks are counted from each episode's start.
impl std::fmt::Display for Conditions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts = Vec::new();
        if let Some((bits, range)) = self.quantize {
            parts.push(format!("{bits}-bit readings over +-{range}"));
        }
        if self.noise > 0.0 {
            parts.push(format!("noise sd {} (seed {})", self.noise, self.seed));
        }
        if self.bias != 0.0 {
            parts.push(format!("bias {}", self.bias));
        }
        if self.hold > 1 {
            parts.push(format!("a new reading every {} ticks", self.hold));
        }
        if let Some(s) = self.saturation {
            parts.push(format!("command saturated at {s}"));
        }
        if let Some(r) = self.rate_limit {
            parts.push(format!("command rate <= {r} per tick"));
        }
        if self.delay > 0 {
            parts.push(format!("command delayed {} ticks", self.delay));
        }
        parts.extend(self.faults.iter().map(|w| format!("fault {w}")));
        if parts.is_empty() {
            f.write_str("ideal (no sensor, actuator or fault model)")
        } else {
            f.write_str(&parts.join(", "))
        }
    }
}

impl Conditions {
    /// Checks every setting before a run, so that a bad one is a message instead of a
    /// panic in a clamp or an allocation of the delay line; each message names the
    /// `firmware-sim run` flag that sets the value.
    ///
    /// # Errors
    /// The first value out of its range.
    pub fn validate(&self) -> Result<(), String> {
        if let Some((bits, range)) = self.quantize {
            if !(1..=24).contains(&bits) {
                return Err(format!(
                    "--sensor-bits must be between 1 and 24, not {bits}"
                ));
            }
            if !(range.is_finite() && range > 0.0) {
                return Err(format!(
                    "--sensor-range must be positive and finite, not {range}"
                ));
            }
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(format!(
                "--sensor-noise must be finite and not negative, not {}",
                self.noise
            ));
        }
        if !self.bias.is_finite() {
            return Err(format!("--sensor-bias must be finite, not {}", self.bias));
        }
        if self.hold == 0 {
            return Err("--sample-hold must be at least 1 (1: a new reading every tick)".into());
        }
        if let Some(s) = self.saturation.filter(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(format!(
                "--act-saturation must be positive and finite, not {s}"
            ));
        }
        if let Some(r) = self.rate_limit.filter(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(format!("--act-rate must be positive and finite, not {r}"));
        }
        if self.delay > MAX_DELAY {
            return Err(format!(
                "--act-delay must be at most {MAX_DELAY} ticks, not {}",
                self.delay
            ));
        }
        Ok(())
    }
}

/// The per-episode state of [`Conditions`].
pub struct Channel<'c> {
    c: &'c Conditions,
    rng: rand_xoshiro::Xoshiro256PlusPlus,
    reading: Vec<f32>,
    stuck: Option<Vec<f32>>,
    /// What the firmware is shown when a fault overwrites the reading.
    shown: Vec<f32>,
    queue: VecDeque<Vec<f32>>,
    delivered: Vec<f32>,
    /// What the plant receives under a loss of authority.
    applied: Vec<f32>,
}

impl<'c> Channel<'c> {
    /// Fresh state for an episode with `obs_dim` readings and `act_dim` commands.
    pub fn new(c: &'c Conditions, episode: u64, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            c,
            rng: rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(
                c.seed ^ episode.wrapping_mul(0x9E37_79B9),
            ),
            reading: vec![0.0; obs_dim],
            stuck: None,
            shown: vec![0.0; obs_dim],
            queue: VecDeque::with_capacity(c.delay + 1),
            delivered: vec![0.0; act_dim],
            applied: vec![0.0; act_dim],
        }
    }

    fn active(&self, tick: u32) -> impl Iterator<Item = Fault> + '_ {
        self.c
            .faults
            .iter()
            .filter(move |w| (w.start..w.end).contains(&tick))
            .map(|w| w.fault)
    }

    /// The firmware's reading of the true observation `obs` at `tick`.
    pub fn sense(&mut self, tick: u32, obs: &[f32]) -> &[f32] {
        let c = self.c;
        let fresh = c.hold <= 1 || tick.is_multiple_of(c.hold);
        let dropout = self.active(tick).any(|f| f == Fault::Dropout);
        if fresh && !dropout {
            for (r, &x) in self.reading.iter_mut().zip(obs) {
                let noise = if c.noise > 0.0 {
                    let z: f32 = StandardNormal.sample(&mut self.rng);
                    c.noise * z
                } else {
                    0.0
                };
                let mut v = x + c.bias + noise;
                if let Some((bits, range)) = c.quantize {
                    let levels = ((1u64 << bits.min(31)) - 1) as f32;
                    let unit = ((v + range) / (2.0 * range)).clamp(0.0, 1.0);
                    v = (unit * levels).round() / levels * 2.0 * range - range;
                }
                *r = v;
            }
        }
        let stuck_now = self.active(tick).any(|f| f == Fault::Stuck);
        if stuck_now {
            let frozen = self.stuck.get_or_insert_with(|| self.reading.clone());
            self.reading.copy_from_slice(frozen);
        } else {
            self.stuck = None;
        }
        let overwrite = self.active(tick).find_map(|f| match f {
            Fault::Nan => Some(f32::NAN),
            Fault::Inf => Some(f32::INFINITY),
            Fault::OutOfRange(v) => Some(v),
            _ => None,
        });
        match overwrite {
            // shown to the firmware without disturbing the held value underneath
            Some(v) => {
                self.shown.iter_mut().for_each(|s| *s = v);
                &self.shown
            }
            None => &self.reading,
        }
    }

    /// What the plant receives at `tick` when the firmware commands `command`.
    pub fn actuate(&mut self, tick: u32, command: &[f32]) -> &[f32] {
        let c = self.c;
        self.queue.push_back(command.to_vec());
        let target = if self.queue.len() > c.delay {
            self.queue.pop_front()
        } else {
            None
        };
        if let Some(target) = target {
            for (d, &t) in self.delivered.iter_mut().zip(&target) {
                let mut next = t;
                if let Some(rate) = c.rate_limit {
                    next = next.clamp(*d - rate, *d + rate);
                }
                if let Some(sat) = c.saturation {
                    next = next.clamp(-sat, sat);
                }
                *d = next;
            }
        }
        let gain = self.active(tick).find_map(|f| {
            if let Fault::LossOfAuthority(g) = f {
                Some(g)
            } else {
                None
            }
        });
        match gain {
            Some(g) => {
                for (a, d) in self.applied.iter_mut().zip(&self.delivered) {
                    *a = d * g;
                }
                &self.applied
            }
            None => &self.delivered,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_conditions_change_nothing() {
        let c = Conditions::default();
        let mut ch = Channel::new(&c, 0, 2, 1);
        assert_eq!(ch.sense(0, &[0.3, -0.2]), &[0.3, -0.2]);
        assert_eq!(ch.actuate(0, &[0.7]), &[0.7]);
    }

    #[test]
    fn conditions_read_back_as_one_line() {
        assert_eq!(
            Conditions::default().to_string(),
            "ideal (no sensor, actuator or fault model)"
        );
        let c = Conditions {
            quantize: Some((12, 10.0)),
            noise: 0.05,
            seed: 3,
            delay: 2,
            faults: vec![
                Fault::parse("dropout:50:60").unwrap(),
                Fault::parse("authority:100:200:0.5").unwrap(),
            ],
            ..Conditions::default()
        };
        assert_eq!(
            c.to_string(),
            "12-bit readings over +-10, noise sd 0.05 (seed 3), command delayed 2 ticks, \
             fault dropout 50..60, fault authority x0.5 100..200"
        );
    }

    #[test]
    fn quantisation_bias_and_hold() {
        // 2 bits over [-1, 1]: levels -1, -1/3, 1/3, 1
        let c = Conditions {
            quantize: Some((2, 1.0)),
            bias: 0.1,
            hold: 2,
            ..Conditions::default()
        };
        let mut ch = Channel::new(&c, 0, 1, 1);
        let r = ch.sense(0, &[0.3])[0]; // 0.4 -> 1/3
        assert!((r - 1.0 / 3.0).abs() < 1e-6, "{r}");
        assert_eq!(ch.sense(1, &[-0.9])[0], r, "held between samples");
        assert_eq!(
            ch.sense(2, &[-0.9])[0],
            -1.0,
            "-0.8 -> -1, and saturates at the range"
        );
    }

    #[test]
    fn noise_is_seeded_and_has_its_spread() {
        let c = Conditions {
            noise: 0.5,
            seed: 3,
            ..Conditions::default()
        };
        let draws = |episode| {
            let mut ch = Channel::new(&c, episode, 1, 1);
            (0..4000)
                .map(|t| ch.sense(t, &[0.0])[0])
                .collect::<Vec<_>>()
        };
        assert_eq!(draws(1), draws(1));
        assert_ne!(draws(1), draws(2));
        let d = draws(1);
        let var = d.iter().map(|v| v * v).sum::<f32>() / d.len() as f32;
        assert!((var.sqrt() - 0.5).abs() < 0.03, "{}", var.sqrt());
    }

    #[test]
    fn delay_rate_limit_and_saturation() {
        let c = Conditions {
            delay: 2,
            rate_limit: Some(0.25),
            saturation: Some(0.6),
            ..Conditions::default()
        };
        let mut ch = Channel::new(&c, 0, 1, 1);
        let out: Vec<f32> = (0..6).map(|t| ch.actuate(t, &[1.0])[0]).collect();
        // nothing for two ticks, then +0.25 per tick up to the saturation
        assert_eq!(out, vec![0.0, 0.0, 0.25, 0.5, 0.6, 0.6]);
        // a delay line, first in first out: each command two ticks later, in order
        let c = Conditions {
            delay: 2,
            ..Conditions::default()
        };
        let mut ch = Channel::new(&c, 0, 1, 1);
        let commands = [0.5, -0.25, 0.75, 0.0, -1.0, 0.125];
        let out: Vec<f32> = (0..6)
            .map(|t| ch.actuate(t, &[commands[t as usize]])[0])
            .collect();
        assert_eq!(out, vec![0.0, 0.0, 0.5, -0.25, 0.75, 0.0]);
    }

    #[test]
    fn scheduled_faults() {
        let faults = vec![
            Fault::parse("dropout:2:4").unwrap(),
            Fault::parse("nan:5:6").unwrap(),
            Fault::parse("stuck:7:9").unwrap(),
            Fault::parse("range:10:11:99").unwrap(),
            Fault::parse("authority:0:2:0.5").unwrap(),
        ];
        let c = Conditions {
            faults,
            ..Conditions::default()
        };
        let mut ch = Channel::new(&c, 0, 1, 1);
        let seen: Vec<f32> = (0..12).map(|t| ch.sense(t, &[t as f32])[0]).collect();
        assert_eq!(
            seen[..5],
            [0.0, 1.0, 1.0, 1.0, 4.0],
            "dropout repeats the last reading"
        );
        assert!(seen[5].is_nan());
        assert_eq!(
            seen[6..],
            [6.0, 7.0, 7.0, 9.0, 99.0, 11.0],
            "stuck, then out of range"
        );
        assert_eq!(ch.actuate(1, &[0.8]), &[0.4], "half authority");
        assert_eq!(ch.actuate(2, &[0.8]), &[0.8]);
    }

    #[test]
    fn fault_syntax_errors_name_the_problem() {
        assert!(
            Fault::parse("melt:1:2")
                .unwrap_err()
                .starts_with("unknown fault 'melt:1:2'")
        );
        assert!(
            Fault::parse("range:1:2")
                .unwrap_err()
                .contains("needs a value")
        );
        assert!(
            Fault::parse("nan:5:5")
                .unwrap_err()
                .contains("END must be after START")
        );
        assert!(
            Fault::parse("nan:x:5")
                .unwrap_err()
                .contains("not a tick count")
        );
    }
}
