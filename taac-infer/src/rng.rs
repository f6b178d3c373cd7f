//! The core's own seeded randomness: Xoshiro128++ (16 bytes of state, 32-bit arithmetic,
//! fast on a Cortex-M) and the two distributions a sampled decision needs.

use rand_xoshiro::Xoshiro128PlusPlus;
use rand_xoshiro::rand_core::{Rng as _, SeedableRng as _};

/// Seeded generator for sampled decisions; cloning it snapshots the stream.
///
/// `None` only in an unbound decider, which draws nothing (the generator has no
/// constant constructor, and an unbound decider is a constant).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng(Option<Xoshiro128PlusPlus>);

impl Rng {
    /// The generator of an unbound decider.
    pub const UNSEEDED: Self = Self(None);

    /// A generator whose stream depends only on `seed`.
    pub fn new(seed: u64) -> Self {
        Self(Some(Xoshiro128PlusPlus::seed_from_u64(seed)))
    }

    /// Uniform on `[0, 1)` with 24 bits of resolution (every value exact in `f32`).
    pub fn uniform(&mut self) -> f32 {
        let bits = self.0.as_mut().map_or(0, |g| g.next_u32());
        (bits >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// Standard normal by Box-Muller (one of the pair; the other is discarded so that
    /// the stream stays a function of the number of draws only).
    pub fn normal(&mut self) -> f32 {
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln is finite
        let u2 = self.uniform();
        crate::math::sqrt(-2.0 * crate::math::ln(u1))
            * crate::math::cos(core::f32::consts::TAU * u2)
    }
}

#[cfg(test)]
mod tests {
    use super::Rng;

    #[test]
    fn same_seed_same_stream_and_moments() {
        let (mut a, mut b) = (Rng::new(7), Rng::new(7));
        assert_eq!(a.uniform(), b.uniform());
        let n = 200_000;
        let xs: std::vec::Vec<f64> = (0..n).map(|_| f64::from(a.normal())).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
        let us: std::vec::Vec<f32> = (0..n).map(|_| b.uniform()).collect();
        assert!(us.iter().all(|u| (0.0..1.0).contains(u)));
        let below = us.iter().filter(|u| **u < 0.25).count() as f64 / n as f64;
        assert!((below - 0.25).abs() < 0.01, "{below}");
    }
}
