//! SAC-EZ's exploration: epsilon-z-greedy (Dabney, Ostrovski and Barreto, 2021), as
//! docs/algorithm.md sections 11 and 15 fix it. When no exploratory option is running,
//! with probability epsilon the rollout starts one: an action drawn uniformly from the
//! action box, held for `n ~ zeta(2)` steps (`P(n) = 6 / (pi^2 n^2)`), capped at the
//! episode's time limit. Otherwise it acts with the SAC policy. Epsilon falls linearly
//! from 1 to 0.01 over a tenth of the run's frames counted from the end of the initial
//! collection (where the policy starts acting; the collection samples SAC's initial
//! actor afresh every frame, as SAC's does), then stays at 0.01.
//! Training itself is SAC's.

use rand::RngExt;

/// Epsilon at the start of training.
pub const EPSILON_START: f64 = 1.0;
/// Epsilon once annealed.
pub const EPSILON_END: f64 = 0.01;

/// Epsilon after `frame` frames of a run that anneals over `anneal` frames.
pub fn epsilon(frame: u64, anneal: u64) -> f64 {
    if anneal == 0 || frame >= anneal {
        return EPSILON_END;
    }
    EPSILON_START + (EPSILON_END - EPSILON_START) * frame as f64 / anneal as f64
}

/// The duration whose zeta(2) CDF first reaches `u` in `[0, 1)`, at most `cap`.
pub fn zeta2_duration(u: f64, cap: u32) -> u32 {
    let norm = 6.0 / (std::f64::consts::PI * std::f64::consts::PI);
    let mut cdf = 0.0;
    for n in 1..cap.max(1) {
        cdf += norm / f64::from(n * n);
        if u < cdf {
            return n;
        }
    }
    cap.max(1)
}

/// One rollout stream's exploratory option, if one is running.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Explorer {
    option: Option<(Vec<f32>, u32)>,
}

/// What the explorer decided for one step.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// Act with the policy.
    Policy,
    /// Take this exploratory action; `continued` when it repeats the previous step's.
    Explore {
        /// The action, in `[-1, 1]^A`.
        action: Vec<f32>,
        /// Whether the option was already running.
        continued: bool,
    },
}

impl Explorer {
    /// The decision for the next step of a stream at training frame `frame`.
    pub fn step(
        &mut self,
        frame: u64,
        anneal: u64,
        cap: u32,
        act_dim: usize,
        rng: &mut impl rand::Rng,
    ) -> Step {
        if let Some((action, left)) = &mut self.option {
            let action = action.clone();
            *left -= 1;
            if *left == 0 {
                self.option = None;
            }
            return Step::Explore {
                action,
                continued: true,
            };
        }
        if rng.random::<f64>() >= epsilon(frame, anneal) {
            return Step::Policy;
        }
        let action: Vec<f32> = (0..act_dim).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let n = zeta2_duration(rng.random::<f64>(), cap);
        if n > 1 {
            self.option = Some((action.clone(), n - 1));
        }
        Step::Explore {
            action,
            continued: false,
        }
    }

    /// Ends any running option (the episode ended).
    pub fn end_episode(&mut self) {
        self.option = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn epsilon_falls_linearly_then_stays() {
        assert_eq!(epsilon(0, 1000), 1.0);
        assert!((epsilon(500, 1000) - 0.505).abs() < 1e-12);
        assert_eq!(epsilon(1000, 1000), 0.01);
        assert_eq!(epsilon(5000, 1000), 0.01);
        assert_eq!(epsilon(3, 0), 0.01);
    }

    #[test]
    fn durations_follow_zeta_2_up_to_the_cap() {
        let p1 = 6.0 / std::f64::consts::PI.powi(2);
        assert_eq!(zeta2_duration(0.0, 100), 1);
        assert_eq!(zeta2_duration(p1 - 1e-9, 100), 1);
        assert_eq!(zeta2_duration(p1 + 1e-9, 100), 2);
        assert_eq!(zeta2_duration(p1 * 1.25 - 1e-9, 100), 2);
        assert_eq!(zeta2_duration(p1 * 1.25 + 1e-9, 100), 3);
        assert_eq!(
            zeta2_duration(0.999_999, 50),
            50,
            "the tail goes to the cap"
        );
        // frequencies from the sampler
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let draws: Vec<u32> = (0..100_000)
            .map(|_| zeta2_duration(rng.random::<f64>(), 1000))
            .collect();
        let share = |n| draws.iter().filter(|&&d| d == n).count() as f64 / 1e5;
        assert!((share(1) - p1).abs() < 0.005, "{}", share(1));
        assert!((share(2) - p1 / 4.0).abs() < 0.004, "{}", share(2));
    }

    #[test]
    fn an_option_holds_its_action_for_its_duration() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let mut ex = Explorer::default();
        // epsilon 1: every free step starts an option; runs of equal actions appear
        let mut steps = Vec::new();
        for _ in 0..4000 {
            match ex.step(0, 1000, 20, 2, &mut rng) {
                Step::Explore { action, continued } => steps.push((action, continued)),
                Step::Policy => unreachable!("epsilon is 1 at frame 0"),
            }
        }
        for pair in steps.windows(2) {
            let ((a, _), (b, continued)) = (&pair[0], &pair[1]);
            assert_eq!(*continued, a == b, "a new option draws a new action");
            assert!(b.iter().all(|v| (-1.0..=1.0).contains(v)));
        }
        // mean duration of zeta(2) capped at 20, and its standard deviation
        let norm = 6.0 / std::f64::consts::PI.powi(2);
        let p = |n: u32| norm / f64::from(n * n);
        let tail = 1.0 - (1..20).map(p).sum::<f64>();
        let mean: f64 = (1..20).map(|n| f64::from(n) * p(n)).sum::<f64>() + 20.0 * tail;
        let square: f64 = (1..20).map(|n| f64::from(n * n) * p(n)).sum::<f64>() + 400.0 * tail;
        let starts = steps.iter().filter(|s| !s.1).count() as f64;
        let sd = ((square - mean * mean) / starts).sqrt();
        let measured = steps.len() as f64 / starts;
        assert!(
            (measured - mean).abs() < 4.0 * sd,
            "{measured} vs {mean} +- {sd}"
        );
        ex.end_episode();
        assert_eq!(ex, Explorer::default());
        // epsilon at its floor: almost always the policy
        let free = (0..1000)
            .filter(|_| {
                ex.end_episode();
                ex.step(10_000, 1000, 1000, 2, &mut rng) == Step::Policy
            })
            .count();
        assert!(free > 970, "{free}");
    }
}
