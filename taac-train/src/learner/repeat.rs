//! Holding an action open-loop for several frames: SAC-Nrep's fixed count and SAC-Krep's
//! learned one (docs/algorithm.md sections 11 and 15).
//!
//! SAC-Krep's critic has one head per count `k = 1..=N`; the count follows the closed
//! form `pi(k | s, a) ∝ exp(Q(s, a, k) / alpha')`, as TAAC's switch does for two
//! outcomes. Both methods store one macro-transition per held action: the discounted sum
//! of its rewards, and the number of frames it spanned, whose power of gamma discounts
//! the bootstrap.

use rand::RngExt as _;

/// How a SAC policy holds its actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Repeat {
    /// SAC: a new action every frame.
    Never,
    /// SAC-Nrep: every action held for `n` frames.
    Fixed(usize),
    /// SAC-Krep: the critic values counts `1..=n` and the policy picks one.
    Learned(usize),
}

impl Repeat {
    /// Output heads of the critic: one per count for SAC-Krep, else one.
    pub fn heads(self) -> usize {
        match self {
            Repeat::Learned(n) => n,
            _ => 1,
        }
    }
}

/// The Boltzmann distribution `p_k ∝ exp(q_k / alpha)` into `probs`, and its soft value
/// `alpha ln sum_k exp(q_k / alpha) = sum_k p_k (q_k - alpha ln p_k)` and entropy. As for
/// TAAC's switch, `alpha` is floored at 1e-10 and the largest logit subtracted first.
pub fn boltzmann(q: &[f32], alpha: f32, probs: &mut [f32]) -> (f32, f32) {
    let alpha = alpha.max(1e-10);
    let top = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0;
    for (p, &v) in probs.iter_mut().zip(q) {
        *p = ((v - top) / alpha).exp();
        sum += *p;
    }
    let mut entropy = 0.0;
    for p in probs.iter_mut() {
        *p /= sum;
        if *p > 0.0 {
            entropy -= *p * p.ln();
        }
    }
    (top + alpha * sum.ln(), entropy)
}

/// A count `k` in `1..=q.len()`: drawn from the Boltzmann distribution over `q` (worked
/// out in `probs`, at least as long as `q`), or its mode (ties to the shorter hold) when
/// `greedy`.
pub fn choose_count(
    q: &[f32],
    probs: &mut [f32],
    alpha: f32,
    greedy: bool,
    rng: &mut impl rand::Rng,
) -> usize {
    if greedy {
        let mut best = 0;
        for (k, &v) in q.iter().enumerate() {
            if v > q[best] {
                best = k;
            }
        }
        return best + 1;
    }
    let probs = &mut probs[..q.len()];
    boltzmann(q, alpha, probs);
    let u: f32 = rng.random();
    let mut acc = 0.0;
    for (k, p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return k + 1;
        }
    }
    q.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn boltzmann_by_hand() {
        // q = (0, ln 3), alpha 1: p = (1/4, 3/4), soft value ln 4, entropy of (1/4, 3/4)
        let mut p = [0.0; 2];
        let (v, h) = boltzmann(&[0.0, 3f32.ln()], 1.0, &mut p);
        assert!((p[0] - 0.25).abs() < 1e-6 && (p[1] - 0.75).abs() < 1e-6);
        assert!((v - 4f32.ln()).abs() < 1e-6);
        let h_hand = -(0.25f32 * 0.25f32.ln() + 0.75 * 0.75f32.ln());
        assert!((h - h_hand).abs() < 1e-6);
        // the soft value is sum p (q - alpha ln p) at any temperature
        let q = [1.0, -2.0, 0.5];
        let mut p = [0.0; 3];
        let (v, _) = boltzmann(&q, 0.7, &mut p);
        let direct: f32 = p.iter().zip(q).map(|(p, q)| p * (q - 0.7 * p.ln())).sum();
        assert!((v - direct).abs() < 1e-5);
        // a cold temperature is the max, without overflow
        let (v, h) = boltzmann(&[1.0, 3.0], 0.0, &mut p[..2]);
        assert_eq!((v, p[1], h), (3.0, 1.0, 0.0));
        // one head: the value itself
        let (v, h) = boltzmann(&[-4.5], 2.0, &mut p[..1]);
        assert_eq!((v, p[0], h), (-4.5, 1.0, 0.0));
    }

    #[test]
    fn counts_follow_the_distribution_and_the_mode() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let q = [0.0, 2f32.ln(), 0.0]; // p = (1/4, 1/2, 1/4)
        let mut seen = [0usize; 3];
        for _ in 0..40_000 {
            seen[choose_count(&q, &mut [0.0; 3], 1.0, false, &mut rng) - 1] += 1;
        }
        for (k, want) in [(0, 0.25), (1, 0.5), (2, 0.25)] {
            let got = seen[k] as f64 / 40_000.0;
            assert!((got - want).abs() < 0.01, "count {}: {got}", k + 1);
        }
        assert_eq!(choose_count(&q, &mut [0.0; 3], 1.0, true, &mut rng), 2);
        assert_eq!(
            choose_count(&[1.0, 1.0], &mut [0.0; 3], 1.0, true, &mut rng),
            1
        );
        assert_eq!(Repeat::Learned(3).heads(), 3);
        assert_eq!((Repeat::Fixed(3).heads(), Repeat::Never.heads()), (1, 1));
    }
}
