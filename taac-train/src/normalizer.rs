//! The reward normaliser of App. I.1 (ALF's adaptive normaliser): running first and
//! second moments with an adaptive rate `xi / (L + xi)`, updated once per sampled
//! mini-batch, and normalised rewards clipped to `[-c, c]`.

/// Running statistics of the rewards seen in mini-batches.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RewardNormalizer {
    m1: f64,
    m2: f64,
    updates: f64,
    /// The rate constant xi (8 in the paper).
    pub xi: f64,
    /// The clip c of the normalised reward.
    pub clip: f64,
}

impl RewardNormalizer {
    /// Fresh statistics (`L = m1 = m2 = 0`) with `xi = 8` and clip `c`.
    pub fn new(clip: f64) -> Self {
        Self {
            m1: 0.0,
            m2: 0.0,
            updates: 0.0,
            xi: 8.0,
            clip,
        }
    }

    /// Folds in one mini-batch of rewards (their mean and mean square).
    pub fn update(&mut self, rewards: &[f32]) {
        if rewards.is_empty() {
            return;
        }
        let n = rewards.len() as f64;
        let mean = rewards.iter().map(|&r| f64::from(r)).sum::<f64>() / n;
        let mean_sq = rewards
            .iter()
            .map(|&r| f64::from(r) * f64::from(r))
            .sum::<f64>()
            / n;
        let eta = self.xi / (self.updates + self.xi);
        self.m1 = (1.0 - eta) * self.m1 + eta * mean;
        self.m2 = (1.0 - eta) * self.m2 + eta * mean_sq;
        self.updates += 1.0;
    }

    /// `clip((r - m1) / sqrt(max(m2 - m1^2, 0) + 1e-10), -c, c)`.
    pub fn normalize(&self, r: f32) -> f32 {
        let var = (self.m2 - self.m1 * self.m1).max(0.0);
        ((f64::from(r) - self.m1) / (var + 1e-10).sqrt()).clamp(-self.clip, self.clip) as f32
    }

    /// The rewards a learner's targets use: `raw` normalised after folding it in, or
    /// `raw` itself when the run has no normaliser (`reward_clip` unset).
    pub fn apply(norm: Option<&mut Self>, raw: &[f32], out: &mut [f32]) {
        out.copy_from_slice(raw);
        if let Some(norm) = norm {
            norm.update(raw);
            for r in out {
                *r = norm.normalize(*r);
            }
        }
    }

    /// `(m1, m2, L)`.
    pub fn stats(&self) -> (f64, f64, f64) {
        (self.m1, self.m2, self.updates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_updates() {
        let mut n = RewardNormalizer::new(5.0);
        // L = 0: eta = 8 / 8 = 1, so the first batch sets the moments outright
        n.update(&[1.0, 3.0]);
        assert_eq!(n.stats(), (2.0, 5.0, 1.0));
        // L = 1: eta = 8 / 9
        n.update(&[4.0, 4.0]);
        let eta = 8.0 / 9.0;
        let (m1, m2, l) = n.stats();
        assert!((m1 - ((1.0 - eta) * 2.0 + eta * 4.0)).abs() < 1e-12);
        assert!((m2 - ((1.0 - eta) * 5.0 + eta * 16.0)).abs() < 1e-12);
        assert_eq!(l, 2.0);
        // normalised with the current moments, then clipped at +-5
        let sd = (m2 - m1 * m1).sqrt();
        assert!((f64::from(n.normalize(4.0)) - (4.0 - m1) / sd).abs() < 1e-6);
        assert_eq!(n.normalize(1e6), 5.0);
        assert_eq!(n.normalize(-1e6), -5.0);
    }

    #[test]
    fn constant_rewards_do_not_divide_by_zero() {
        let mut n = RewardNormalizer::new(1.0);
        n.update(&[2.0, 2.0, 2.0]);
        assert_eq!(n.normalize(2.0), 0.0);
        assert_eq!(n.normalize(3.0), 1.0);
    }
}
