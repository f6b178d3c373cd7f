//! Training configuration: methods, the Table 6 presets per task category, and
//! `--set key=value` overrides under the names docs/algorithm.md uses.

use crate::error::Error;
use crate::nn::gemm::Precision;
use std::fmt;

/// The learning method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// TAAC with the compare-through N-step target.
    Taac,
    /// TAAC with one-step TD.
    Taac1td,
    /// TAAC with plain N-step returns.
    TaacNtd,
    /// SAC.
    Sac,
    /// SAC with epsilon-z-greedy exploration ([`crate::learner::ez`]).
    SacEz,
    /// SAC whose every action is held for N frames ([`crate::learner::repeat`]).
    SacNrep,
    /// SAC with a learned repeat count in 1..=N ([`crate::learner::repeat`]).
    SacKrep,
    /// SAC with an independent, learned switch head ([`crate::learner::hybrid`]).
    SacHybrid,
}

impl Method {
    /// Every method, as named on the command line, in the paper's order of results.
    pub const ALL: [(&'static str, Method); 8] = [
        ("taac", Method::Taac),
        ("taac-1td", Method::Taac1td),
        ("taac-ntd", Method::TaacNtd),
        ("sac-nrep", Method::SacNrep),
        ("sac-krep", Method::SacKrep),
        ("sac-ez", Method::SacEz),
        ("sac-hybrid", Method::SacHybrid),
        ("sac", Method::Sac),
    ];

    /// Whether the learner is SAC's (the actor has no previous-action input).
    pub fn is_sac(self) -> bool {
        matches!(
            self,
            Method::Sac | Method::SacEz | Method::SacNrep | Method::SacKrep
        )
    }

    /// The method called `name`.
    ///
    /// # Errors
    /// A message listing the known names.
    pub fn parse(name: &str) -> Result<Self, Error> {
        named(&Self::ALL, "method", name)
    }

    /// Its command-line name.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, m)| *m == self)
            .map_or("?", |(n, _)| n)
    }
}

/// The value called `name` in a table of command-line names, else an error naming
/// `what` and listing the table (`unknown method 'x' (known: taac, ...)`).
pub(crate) fn named<T: Copy>(all: &[(&str, T)], what: &str, name: &str) -> Result<T, Error> {
    all.iter()
        .find(|(n, _)| *n == name)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let known: Vec<_> = all.iter().map(|(n, _)| *n).collect();
            Error::Invalid(format!(
                "unknown {what} '{name}' (known: {})",
                known.join(", ")
            ))
        })
}

/// Every hyperparameter a run uses.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hyper {
    /// Adam learning rate.
    pub lr: f32,
    /// Discount.
    pub gamma: f32,
    /// Parallel environments.
    pub num_envs: usize,
    /// Replay capacity per environment.
    pub replay_size: usize,
    /// Segments per mini-batch.
    pub mini_batch_size: usize,
    /// Steps per segment for TAAC (`N + 1`); one-step methods use 2. The same `N` is
    /// SAC-Nrep's and SAC-Krep's repeat count (docs/algorithm.md section 5).
    pub mini_batch_length: usize,
    /// Environment steps collected before training starts.
    pub initial_collect_steps: usize,
    /// Eq. 14's delta for the policy's entropy target.
    pub entropy_delta: f64,
    /// Eq. 15's delta for the switch's entropy target.
    pub beta_entropy_delta: f64,
    /// Polyak rate.
    pub tau: f32,
    /// Reward normalisation clip (0 turns normalisation off).
    pub reward_clip: f64,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Environment frames between evaluations.
    pub eval_interval: usize,
    /// Episodes per evaluation.
    pub eval_episodes: usize,
    /// Clip TAAC's advantage at 0 in beta*.
    pub advantage_clip: bool,
    /// Actor log-std clip.
    pub log_std_min: f32,
    /// Actor log-std clip.
    pub log_std_max: f32,
    /// Stored steps per environment between training iterations.
    pub unroll_length: usize,
    /// Gradient steps per training iteration, each on a fresh mini-batch.
    pub num_updates_per_train_iter: usize,
    /// SAC-EZ: frames over which epsilon falls from 1 to 0.01, counted from the end of
    /// the initial collection (`train` makes it a tenth of the run's frames unless it is
    /// set).
    pub ez_epsilon_frames: usize,
    /// Precision of the updates' matrix products ([`crate::nn::gemm`]): `auto` in every
    /// preset (bf16 on AMX where the machine has it, f32 elsewhere).
    pub precision: Precision,
    /// How the reward normaliser takes the reward of a held action (SAC-Nrep's and
    /// SAC-Krep's rows of several frames); `whole` in every preset.
    ///
    /// Not serialised: a checkpoint carries the run's `Hyper` in the binary layout of
    /// checkpoint format 1 (`tests/golden/checkpoint-v1`), which one more field would
    /// break. A run that sets it has it in `config.json`'s overrides
    /// (`hold_rewards=per-frame`), which a resume resolves again; without it, `whole`.
    #[serde(skip)]
    pub hold_rewards: HoldRewards,
}

/// How the reward normaliser takes a held action's reward, the discounted sum of the
/// frames it was held (`--set hold_rewards=...`; docs/algorithm.md section 10).
///
/// Why there is a choice: the normaliser subtracts its running mean `m1` from each
/// reward it normalises. Taken `whole`, a hold's sum loses `m1` once, whatever its
/// length, so the normalised return of a run loses `m1 / sd` per decision: a cost per
/// decision where rewards are mostly positive, a bonus where they are mostly negative.
/// SAC-Krep, which chooses how long to hold, follows that term instead of the task
/// (docs/comparison/README.md, "SAC-Krep's repeat ratio and the reward normaliser").
/// `per-frame` subtracts it from every frame, as the one-frame methods do.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HoldRewards {
    /// A hold's discounted sum normalised as one reward: the comparison's records.
    #[default]
    Whole,
    /// Each frame of a hold normalised as a one-frame reward (taken at the hold's
    /// discount-weighted mean), then summed back with the discount: the centring of
    /// ALF's `DynamicActionRepeatAgent`. The same as `whole` for rows of one frame.
    PerFrame,
}

impl HoldRewards {
    /// Every choice, as named on the command line.
    pub const ALL: [(&'static str, HoldRewards); 2] = [
        ("whole", HoldRewards::Whole),
        ("per-frame", HoldRewards::PerFrame),
    ];

    /// The choice called `name`.
    ///
    /// # Errors
    /// A message listing the known names.
    pub fn parse(name: &str) -> Result<Self, Error> {
        named(&Self::ALL, "hold_rewards", name)
    }
}

/// The task categories of Table 6.
pub const PRESETS: [&str; 4] = ["simple-control", "locomotion", "terrain", "manipulation"];

impl Hyper {
    /// Table 6's column for `preset` (docs/algorithm.md section 12).
    ///
    /// # Errors
    /// A message listing the known presets.
    pub fn preset(preset: &str) -> Result<Self, Error> {
        let simple = Hyper {
            lr: 1e-4,
            gamma: 0.99,
            num_envs: 1,
            replay_size: 100_000,
            mini_batch_size: 256,
            mini_batch_length: 4,
            initial_collect_steps: 10_000,
            entropy_delta: 0.1,
            beta_entropy_delta: 0.05,
            tau: 5e-3,
            reward_clip: 5.0,
            hidden: vec![256, 256],
            eval_interval: 2_500,
            eval_episodes: 10,
            advantage_clip: false,
            log_std_min: -20.0,
            log_std_max: 2.0,
            ez_epsilon_frames: 10_000,
            unroll_length: 1,
            num_updates_per_train_iter: 1,
            precision: Precision::Auto,
            hold_rewards: HoldRewards::Whole,
        };
        match preset {
            "simple-control" => Ok(simple),
            "locomotion" => Ok(Hyper {
                lr: 3e-4,
                replay_size: 1_000_000,
                initial_collect_steps: 50_000,
                entropy_delta: 0.184,
                reward_clip: 0.0,
                eval_interval: 20_000,
                eval_episodes: 20,
                advantage_clip: true,
                log_std_min: -10.0,
                ..simple
            }),
            "terrain" => Ok(Hyper {
                lr: 5e-4,
                num_envs: 32,
                mini_batch_size: 4096,
                mini_batch_length: 6,
                initial_collect_steps: 20_000,
                reward_clip: 1.0,
                eval_interval: 32_000,
                unroll_length: 5,
                ..simple
            }),
            "manipulation" => Ok(Hyper {
                lr: 1e-3,
                gamma: 0.98,
                num_envs: 38,
                replay_size: 20_000,
                mini_batch_size: 4864,
                entropy_delta: 0.2,
                tau: 5e-2,
                reward_clip: 1.0,
                hidden: vec![256, 256, 256],
                eval_interval: 114_000,
                unroll_length: 50,
                num_updates_per_train_iter: 40,
                ..simple
            }),
            _ => Err(Error::Invalid(format!(
                "unknown preset '{preset}' (known: {})",
                PRESETS.join(", ")
            ))),
        }
    }

    /// Every key [`Hyper::set`] takes (`hidden` takes widths, `hidden=256,256`;
    /// `precision` one of f32, bf16, auto; `hold_rewards` whole or per-frame).
    pub const KEYS: [&'static str; 22] = [
        "lr",
        "gamma",
        "num_envs",
        "replay_size",
        "mini_batch_size",
        "mini_batch_length",
        "initial_collect_steps",
        "entropy_delta",
        "beta_entropy_delta",
        "tau",
        "reward_clip",
        "eval_interval",
        "eval_episodes",
        "advantage_clip",
        "log_std_min",
        "log_std_max",
        "ez_epsilon_frames",
        "unroll_length",
        "num_updates_per_train_iter",
        "precision",
        "hold_rewards",
        "hidden",
    ];

    /// Applies one `key=value` override.
    ///
    /// # Errors
    /// A message naming an unknown key or a value that does not parse or is out of range.
    pub fn set(&mut self, assignment: &str) -> Result<(), Error> {
        let (key, value) = assignment.split_once('=').ok_or_else(|| {
            Error::Invalid(format!(
                "--set takes KEY=VALUE (e.g. --set lr=3e-4), got '{assignment}'; the keys: {}",
                Self::KEYS.join(", ")
            ))
        })?;
        fn num<T: Setting>(key: &str, value: &str) -> Result<T, Error> {
            T::read(value.trim()).ok_or_else(|| {
                Error::Invalid(format!(
                    "bad value '{value}' for {key}: expected {}",
                    T::EXPECTED
                ))
            })
        }
        let positive = |key: &str, v: usize| {
            if v == 0 {
                Err(Error::Invalid(format!("{key} must be positive")))
            } else {
                Ok(v)
            }
        };
        match key.trim() {
            "lr" => self.lr = num(key, value)?,
            "gamma" => self.gamma = num(key, value)?,
            "num_envs" => self.num_envs = positive(key, num(key, value)?)?,
            "replay_size" => self.replay_size = positive(key, num(key, value)?)?,
            "mini_batch_size" => self.mini_batch_size = positive(key, num(key, value)?)?,
            "mini_batch_length" => {
                let v: usize = num(key, value)?;
                if v < 2 {
                    return Err(Error::Invalid(
                        "mini_batch_length must be at least 2".into(),
                    ));
                }
                self.mini_batch_length = v;
            }
            "initial_collect_steps" => self.initial_collect_steps = num(key, value)?,
            "entropy_delta" => self.entropy_delta = num(key, value)?,
            "beta_entropy_delta" => self.beta_entropy_delta = num(key, value)?,
            "tau" => self.tau = num(key, value)?,
            "reward_clip" => self.reward_clip = num(key, value)?,
            "eval_interval" => self.eval_interval = positive(key, num(key, value)?)?,
            "eval_episodes" => self.eval_episodes = positive(key, num(key, value)?)?,
            "advantage_clip" => self.advantage_clip = num(key, value)?,
            "log_std_min" => self.log_std_min = num(key, value)?,
            "log_std_max" => self.log_std_max = num(key, value)?,
            "ez_epsilon_frames" => self.ez_epsilon_frames = num(key, value)?,
            "unroll_length" => self.unroll_length = positive(key, num(key, value)?)?,
            "num_updates_per_train_iter" => {
                self.num_updates_per_train_iter = positive(key, num(key, value)?)?;
            }
            "precision" => self.precision = Precision::parse(value.trim())?,
            "hold_rewards" => self.hold_rewards = HoldRewards::parse(value.trim())?,
            "hidden" => {
                let widths: Result<Vec<usize>, Error> = value
                    .split(',')
                    .map(|w| positive(key, num(key, w)?))
                    .collect();
                self.hidden = widths?;
            }
            other => {
                return Err(Error::Invalid(format!(
                    "unknown key '{other}' for --set; the keys: {}",
                    Self::KEYS.join(", ")
                )));
            }
        }
        self.check_ranges()
    }

    /// The range of every value that has one by itself (each `--set` is checked
    /// against these as it is applied).
    fn check_ranges(&self) -> Result<(), Error> {
        let within = |ok: bool, what: &str| {
            if ok {
                Ok(())
            } else {
                Err(Error::Invalid(what.to_string()))
            }
        };
        within(
            self.gamma > 0.0 && self.gamma <= 1.0,
            "gamma must be in (0, 1]",
        )?;
        within(self.lr > 0.0 && self.lr.is_finite(), "lr must be positive")?;
        within(self.tau > 0.0 && self.tau <= 1.0, "tau must be in (0, 1]")?;
        within(
            self.entropy_delta > 0.0 && self.entropy_delta <= 1.0,
            "entropy_delta must be in (0, 1]",
        )?;
        within(
            self.beta_entropy_delta > 0.0 && self.beta_entropy_delta < 1.0,
            "beta_entropy_delta must be in (0, 1)",
        )?;
        within(
            self.reward_clip >= 0.0 && self.reward_clip.is_finite(),
            "reward_clip must be 0 (off) or positive",
        )?;
        within(
            self.log_std_min.is_finite() && self.log_std_max.is_finite(),
            "log_std_min and log_std_max must be finite",
        )?;
        // sizes: beyond these a run would not fit in memory (or in a policy file), and
        // the allocation would abort the process instead of saying so
        let at_most = |v: usize, max: usize, key: &str| {
            within(v <= max, &format!("{key} must be at most {max}, not {v}"))
        };
        at_most(self.num_envs, 1024, "num_envs")?;
        at_most(self.replay_size, 10_000_000, "replay_size")?;
        at_most(self.mini_batch_size, 1_000_000, "mini_batch_size")?;
        at_most(self.mini_batch_length, 256, "mini_batch_length")?;
        at_most(self.unroll_length, 100_000, "unroll_length")?;
        at_most(
            self.num_updates_per_train_iter,
            10_000,
            "num_updates_per_train_iter",
        )?;
        at_most(self.eval_episodes, 10_000, "eval_episodes")?;
        let layers = taac_infer::format::MAX_HIDDEN_LAYERS;
        within(
            (1..=layers).contains(&self.hidden.len()),
            &format!("hidden must list 1 to {layers} layer widths"),
        )?;
        for &w in &self.hidden {
            at_most(w, 8192, "a hidden width")?;
        }
        at_most(
            self.num_envs.saturating_mul(self.replay_size),
            50_000_000,
            "num_envs x replay_size",
        )?;
        at_most(
            self.mini_batch_size.saturating_mul(self.mini_batch_length),
            10_000_000,
            "mini_batch_size x mini_batch_length",
        )
    }

    /// Checks what depends on several values together, once all `--set`s are applied.
    ///
    /// # Errors
    /// A message naming the values that do not fit together.
    pub fn validate(&self) -> Result<(), Error> {
        self.check_ranges()?;
        if self.log_std_min >= self.log_std_max {
            return Err(Error::Invalid(format!(
                "log_std_min ({}) must be below log_std_max ({})",
                self.log_std_min, self.log_std_max
            )));
        }
        if self.replay_size < self.mini_batch_length {
            return Err(Error::Invalid(format!(
                "replay_size ({}) must hold at least one segment of mini_batch_length ({})",
                self.replay_size, self.mini_batch_length
            )));
        }
        Ok(())
    }
}

impl Hyper {
    /// `N`: TAAC's compare-through horizon and SAC-Nrep's and SAC-Krep's repeat count.
    pub fn repeat_n(&self) -> usize {
        self.mini_batch_length - 1
    }
}

impl fmt::Display for Hyper {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self:#?}")
    }
}

/// A whole number as a user writes one: digits (`10000`, `10_000`) or scientific
/// notation of a whole number (`1e4`, `2.5e4`).
pub fn whole_number(text: &str) -> Option<u64> {
    let plain: String = text.chars().filter(|c| *c != '_').collect();
    plain.parse::<u64>().ok().or_else(|| {
        let x: f64 = plain.parse().ok()?;
        (x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < 1.8e19).then_some(x as u64)
    })
}

/// A value type of [`Hyper::set`]: how it is read and what its error says is expected.
trait Setting: Sized {
    const EXPECTED: &'static str;
    fn read(text: &str) -> Option<Self>;
}

impl Setting for usize {
    const EXPECTED: &'static str = "a whole number (10000, 10_000 or 1e4)";
    fn read(text: &str) -> Option<Self> {
        whole_number(text).and_then(|n| usize::try_from(n).ok())
    }
}

impl Setting for u64 {
    const EXPECTED: &'static str = "a whole number (10000, 10_000 or 1e4)";
    fn read(text: &str) -> Option<Self> {
        whole_number(text)
    }
}

impl Setting for bool {
    const EXPECTED: &'static str = "true or false";
    fn read(text: &str) -> Option<Self> {
        text.parse().ok()
    }
}

impl Setting for f32 {
    const EXPECTED: &'static str = "a number (0.005, 5e-3)";
    fn read(text: &str) -> Option<Self> {
        text.parse().ok()
    }
}

impl Setting for f64 {
    const EXPECTED: &'static str = "a number (0.005, 5e-3)";
    fn read(text: &str) -> Option<Self> {
        text.parse().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values each key refuses, for every key: a key added without its line here fails.
    const INVALID: [(&str, &[&str]); 22] = [
        ("lr", &["-1e-3", "0", "nan", "inf", "x"]),
        ("gamma", &["0", "1.5", "nan", "-1"]),
        ("num_envs", &["0", "100000", "-1"]),
        ("replay_size", &["0", "100000000000", "x"]),
        ("mini_batch_size", &["0", "10000000"]),
        ("mini_batch_length", &["0", "1", "1000"]),
        ("initial_collect_steps", &["-1", "x"]),
        ("entropy_delta", &["0", "nan", "2"]),
        ("beta_entropy_delta", &["0", "1", "nan"]),
        ("tau", &["-1", "0", "2", "nan"]),
        ("reward_clip", &["-1", "inf", "nan"]),
        ("eval_interval", &["0", "-5"]),
        ("eval_episodes", &["0", "1000000"]),
        ("advantage_clip", &["maybe", "1"]),
        ("log_std_min", &["nan", "inf"]),
        ("log_std_max", &["nan", "-inf"]),
        ("ez_epsilon_frames", &["-1", "1.5"]),
        ("unroll_length", &["0", "10000000"]),
        ("num_updates_per_train_iter", &["0", "1000000"]),
        ("precision", &["f16", ""]),
        ("hold_rewards", &["per_frame", "macro", ""]),
        ("hidden", &["", "0", "64,0", "100000", "8,8,8,8,8", "a,b"]),
    ];

    #[test]
    fn every_key_refuses_its_invalid_values_and_names_itself() {
        let keys: Vec<&str> = INVALID.iter().map(|(k, _)| *k).collect();
        assert_eq!(
            keys,
            Hyper::KEYS,
            "one line of invalid values per key, in order"
        );
        for (key, values) in INVALID {
            for value in values {
                let mut h = Hyper::preset("simple-control").unwrap();
                let set = format!("{key}={value}");
                let err = h.set(&set).expect_err(&set);
                assert!(matches!(err, Error::Invalid(_)), "{set}: {err:?}");
                let err = err.to_string();
                let named = err.contains(key) || (key == "hidden" && err.contains("hidden width"));
                assert!(named, "{set}: {err}");
            }
        }
    }

    #[test]
    fn hold_rewards_is_whole_unless_set_and_stays_out_of_the_serialised_settings() {
        let mut h = Hyper::preset("simple-control").unwrap();
        assert_eq!(h.hold_rewards, HoldRewards::Whole);
        h.set("hold_rewards=per-frame").unwrap();
        assert_eq!(h.hold_rewards, HoldRewards::PerFrame);
        // the serialised form (config.json's resolved list, a checkpoint's settings) is
        // the one from before the key, whatever it is set to
        let json = serde_json::to_value(&h).unwrap();
        assert!(json.get("hold_rewards").is_none(), "{json}");
        let whole = Hyper::preset("simple-control").unwrap();
        assert_eq!(json, serde_json::to_value(&whole).unwrap());
        // and a config.json that lists it (written by a build that serialised it) reads
        let mut listed = json;
        listed["hold_rewards"] = "per-frame".into();
        let read: Hyper = serde_json::from_value(listed).unwrap();
        assert_eq!(read, whole);
    }

    #[test]
    fn presets_and_overrides() {
        let mut h = Hyper::preset("simple-control").unwrap();
        assert_eq!(
            (h.lr, h.mini_batch_size, h.initial_collect_steps),
            (1e-4, 256, 10_000)
        );
        h.set("lr=3e-4").unwrap();
        h.set("hidden=64,64").unwrap();
        assert_eq!((h.lr, h.hidden.clone()), (3e-4, vec![64, 64]));
        let unknown = h.set("nope=1").unwrap_err().to_string();
        assert!(
            unknown.starts_with("unknown key 'nope' for --set; the keys: lr, gamma, num_envs,"),
            "{unknown}"
        );
        assert!(
            unknown.ends_with("precision, hold_rewards, hidden"),
            "{unknown}"
        );
        assert_eq!(
            h.set("gamma=x").unwrap_err().to_string(),
            "bad value 'x' for gamma: expected a number (0.005, 5e-3)"
        );
        assert!(
            h.set("lr")
                .unwrap_err()
                .to_string()
                .starts_with("--set takes KEY=VALUE (e.g. --set lr=3e-4), got 'lr'; the keys: lr,")
        );
        // counts as the docs write them
        h.set("initial_collect_steps=1e4").unwrap();
        h.set("replay_size=100_000").unwrap();
        assert_eq!((h.initial_collect_steps, h.replay_size), (10_000, 100_000));
        assert_eq!(
            h.set("eval_episodes=2.5").unwrap_err().to_string(),
            "bad value '2.5' for eval_episodes: expected a whole number (10000, 10_000 or 1e4)"
        );
        assert!(h.set("gamma=2").is_err());
        // every value with a range of its own, at its invalid values
        for bad in [
            "tau=-1",
            "tau=nan",
            "tau=2",
            "entropy_delta=nan",
            "entropy_delta=0",
            "beta_entropy_delta=1",
            "reward_clip=-1",
            "reward_clip=inf",
            "log_std_min=nan",
            "lr=-1e-3",
        ] {
            let mut h = Hyper::preset("simple-control").unwrap();
            let key = bad.split('=').next().unwrap();
            let err = h.set(bad).unwrap_err().to_string();
            assert!(err.contains(key), "{bad}: {err}");
        }
        // values that must fit together are checked once all are set
        let mut h = Hyper::preset("simple-control").unwrap();
        h.set("log_std_min=5").unwrap();
        h.set("log_std_max=-5").unwrap();
        let err = h.validate().unwrap_err();
        assert!(
            matches!(&err, Error::Invalid(m) if m.contains("log_std_min (5)")),
            "{err}"
        );
        h.set("log_std_max=6").unwrap();
        h.validate().unwrap();
        h.set("replay_size=2").unwrap();
        let err = h.validate().unwrap_err().to_string();
        assert!(err.contains("replay_size (2)"), "{err}");
        assert!(h.set("mini_batch_length=1").is_err());
        assert!(
            Hyper::preset("driving")
                .unwrap_err()
                .to_string()
                .starts_with("unknown preset 'driving'")
        );
        assert!(Hyper::preset("locomotion").unwrap().advantage_clip);
        assert_eq!(Method::parse("taac-1td").unwrap(), Method::Taac1td);
        assert!(
            Method::parse("ppo")
                .unwrap_err()
                .to_string()
                .contains("taac, taac-1td, taac-ntd, sac")
        );
    }
}
