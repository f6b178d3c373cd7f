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

    /// Held rewards normalised per frame ([`crate::config::HoldRewards::PerFrame`]):
    /// row `i`, the discounted sum `raw[i]` of a hold whose frames' discounts sum to
    /// `weight[i]` (`1 + gamma + ... + gamma^(f-1)`), counts each frame at the hold's
    /// mean `raw[i] / weight[i]`. The moments fold in those means and each is
    /// normalised as a one-frame reward, so the hold gets
    /// `weight[i] * clip((raw[i] / weight[i] - m1) / sd, -c, c)`: `m1` comes off every
    /// frame instead of once per hold. Rows of one frame (`weight` 1) get exactly what
    /// [`RewardNormalizer::apply`] gives them. Without a normaliser, `raw` itself.
    pub fn apply_per_frame(norm: Option<&mut Self>, raw: &[f32], weight: &[f32], out: &mut [f32]) {
        out.copy_from_slice(raw);
        if let Some(norm) = norm {
            for (r, &w) in out.iter_mut().zip(weight) {
                *r /= w;
            }
            norm.update(out);
            for (r, &w) in out.iter_mut().zip(weight) {
                *r = w * norm.normalize(*r);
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
    fn per_frame_holds_are_normalised_frame_by_frame() {
        let gamma = 0.5_f32;
        // holds of 1 and 3 frames, each frame rewarded 2 and 4 in turn
        let raw = [2.0, 4.0 + 0.5 * 2.0 + 0.25 * 4.0];
        let weight = [1.0, 1.0 + gamma + gamma * gamma];
        let mut n = RewardNormalizer::new(5.0);
        let mut out = [0.0; 2];
        RewardNormalizer::apply_per_frame(Some(&mut n), &raw, &weight, &mut out);
        // the first batch sets the moments to those of the holds' means 2 and 6 / 1.75
        let means = [2.0_f64, 6.0 / 1.75];
        let m1 = (means[0] + means[1]) / 2.0;
        let m2 = (means[0] * means[0] + means[1] * means[1]) / 2.0;
        let (s1, s2, _) = n.stats();
        assert!((s1 - m1).abs() < 1e-6 && (s2 - m2).abs() < 1e-5);
        let sd = (m2 - m1 * m1).sqrt();
        for i in 0..2 {
            let want = f64::from(weight[i]) * (means[i] - m1) / sd;
            assert!(
                (f64::from(out[i]) - want).abs() < 1e-5,
                "{i}: {} {want}",
                out[i]
            );
        }
    }

    #[test]
    fn per_frame_is_whole_for_rows_of_one_frame() {
        let raw = [-3.5, 0.25, 7.0, -0.125];
        let (mut whole, mut frame) = (RewardNormalizer::new(5.0), RewardNormalizer::new(5.0));
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        for _ in 0..3 {
            RewardNormalizer::apply(Some(&mut whole), &raw, &mut a);
            RewardNormalizer::apply_per_frame(Some(&mut frame), &raw, &[1.0; 4], &mut b);
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
        }
        assert_eq!(whole, frame);
        RewardNormalizer::apply_per_frame(None, &raw, &[3.0; 4], &mut b);
        assert_eq!(b, raw, "no normaliser: the raw rewards");
    }

    /// The reason for per-frame: a constant `k` added to every frame's reward moves
    /// `whole`-normalised holds apart by how many frames they span, and leaves
    /// `per-frame`-normalised ones where they were.
    #[test]
    fn an_offset_on_every_frame_moves_whole_holds_apart_and_per_frame_ones_not() {
        let gamma = 0.9_f32;
        let weight = [1.0, 1.0 + gamma, 1.0 + gamma + gamma * gamma, 1.0];
        let means = [0.5_f32, -1.0, 0.25, 2.0];
        let normalised = |offset: f32, per_frame: bool| {
            let raw: Vec<f32> = means
                .iter()
                .zip(&weight)
                .map(|(m, w)| (m + offset) * w)
                .collect();
            let mut n = RewardNormalizer::new(100.0);
            let mut out = [0.0; 4];
            if per_frame {
                RewardNormalizer::apply_per_frame(Some(&mut n), &raw, &weight, &mut out);
            } else {
                RewardNormalizer::apply(Some(&mut n), &raw, &mut out);
            }
            out
        };
        // the 3-frame hold's normalised reward per frame, less the 1-frame row's
        let gap = |offset: f32, per_frame: bool| {
            let v = normalised(offset, per_frame);
            v[2] / weight[2] - v[0] / weight[0]
        };
        let (before, after) = (gap(0.0, true), gap(10.0, true));
        assert!(
            (before - after).abs() < 1e-5,
            "per-frame: {before} then {after}"
        );
        // whole: the hold gains on the one-frame row, -0.034 to 1.533 (worked out in f64)
        let (before, after) = (gap(0.0, false), gap(10.0, false));
        assert!((before + 0.0345).abs() < 1e-3, "whole: {before}");
        assert!((after - 1.5331).abs() < 1e-3, "whole: {after}");
    }

    #[test]
    fn constant_rewards_do_not_divide_by_zero() {
        let mut n = RewardNormalizer::new(1.0);
        n.update(&[2.0, 2.0, 2.0]);
        assert_eq!(n.normalize(2.0), 0.0);
        assert_eq!(n.normalize(3.0), 1.0);
    }
}
