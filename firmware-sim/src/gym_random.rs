//! Gymnasium's seeded random draws, reproduced, so that a native plant reset with seed
//! `s` starts where `env.reset(seed=s)` starts in Gymnasium.
//!
//! Gymnasium seeds an environment with `numpy.random.Generator(PCG64(SeedSequence(s)))`
//! (`gymnasium.utils.seeding.np_random`), and its plants draw initial states with the
//! generator's `uniform` and `standard_normal`. This module is that chain:
//! - [`GymRng::new`]: numpy's `SeedSequence` (its entropy pool of four 32-bit words, mixed
//!   by its hash, then four 64-bit words generated from the pool) seeding PCG64
//!   (128-bit LCG, multiplier `0x2360ED051FC65DA44385DF649FCCF645`, XSL-RR output), with
//!   the state and increment set as `pcg64_set_seed` sets them;
//! - [`GymRng::next_f64`]: numpy's `random()`, the top 53 bits of a draw times 2^-53;
//! - [`GymRng::uniform`]: `low + (high - low) * random()`, numpy's formula;
//! - [`GymRng::standard_normal`]: numpy's 256-layer ziggurat with its own tables
//!   (the `ziggurat` module), including its tail and wedge paths.
//!
//! Every function is checked bit for bit against numpy through the bridge's venv
//! (`firmware-sim/tests/bridge.rs`) and by values numpy printed (the unit tests).

mod ziggurat;

/// PCG64's 128-bit multiplier.
const PCG_MULTIPLIER: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// The ziggurat's rightmost layer edge, `r`, and its inverse (numpy's constants).
const ZIGGURAT_R: f64 = 3.654_152_885_361_009;
const ZIGGURAT_INV_R: f64 = 0.273_661_237_329_758_3;

/// numpy's `Generator(PCG64(SeedSequence(seed)))`, as far as plants' resets use it.
#[derive(Clone, Debug)]
pub struct GymRng {
    state: u128,
    increment: u128,
}

impl GymRng {
    /// The generator Gymnasium's `reset(seed=seed)` makes.
    pub fn new(seed: u64) -> Self {
        let words = seed_sequence_state(seed);
        let word = |i: usize| u64::from(words[2 * i]) | (u64::from(words[2 * i + 1]) << 32);
        let initial = (u128::from(word(0)) << 64) | u128::from(word(1));
        let sequence = (u128::from(word(2)) << 64) | u128::from(word(3));
        let mut rng = Self {
            state: 0,
            increment: (sequence << 1) | 1,
        };
        rng.step();
        rng.state = rng.state.wrapping_add(initial);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self
            .state
            .wrapping_mul(PCG_MULTIPLIER)
            .wrapping_add(self.increment);
    }

    /// The next 64 random bits (numpy's `PCG64.random_raw()`).
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        // XSL-RR: the two halves xor-ed, rotated by the state's top six bits.
        let folded = ((self.state >> 64) as u64) ^ (self.state as u64);
        folded.rotate_right((self.state >> 122) as u32)
    }

    /// A double in `[0, 1)` (numpy's `Generator.random()`).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// A draw from `[low, high)` (numpy's `Generator.uniform(low, high)`).
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.next_f64()
    }

    /// A standard normal draw (numpy's `Generator.standard_normal()`).
    pub fn standard_normal(&mut self) -> f64 {
        use ziggurat::{FI, KI, WI};
        loop {
            let bits = self.next_u64();
            let layer = (bits & 0xff) as usize;
            let bits = bits >> 8;
            let negative = bits & 1 == 1;
            let magnitude = (bits >> 1) & 0x000f_ffff_ffff_ffff;
            let x = magnitude as f64 * WI[layer];
            let x = if negative { -x } else { x };
            if magnitude < KI[layer] {
                return x;
            }
            if layer == 0 {
                // The tail beyond r, by Marsaglia's method (with 1 - U, as numpy, so
                // that the logarithm never sees zero).
                loop {
                    let xx = -ZIGGURAT_INV_R * (-self.next_f64()).ln_1p();
                    let yy = -(-self.next_f64()).ln_1p();
                    if yy + yy > xx * xx {
                        let tail = ZIGGURAT_R + xx;
                        return if (magnitude >> 8) & 1 == 1 {
                            -tail
                        } else {
                            tail
                        };
                    }
                }
            }
            let below = (FI[layer - 1] - FI[layer]) * self.next_f64() + FI[layer];
            if below < (-0.5 * x * x).exp() {
                return x;
            }
        }
    }
}

/// So that a plant of one's own can draw with `rand`'s distributions too (those draws
/// are not numpy's: only the methods above reproduce Gymnasium's).
impl rand::TryRng for GymRng {
    type Error = core::convert::Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok((self.next_u64() >> 32) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        Ok(self.next_u64())
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(8) {
            let bytes = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
        Ok(())
    }
}

/// Hash constants of numpy's `SeedSequence`.
const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;

/// `SeedSequence(seed).generate_state(4, uint64)` as eight 32-bit words, low word first.
fn seed_sequence_state(seed: u64) -> [u32; 8] {
    // The seed as 32-bit words, least significant first; zero is one word.
    let entropy: &[u32] = &[seed as u32, (seed >> 32) as u32];
    let entropy = if seed >> 32 == 0 {
        &entropy[..1]
    } else {
        entropy
    };
    let mut hash = INIT_A;
    let mut hashmix = |value: u32| {
        let mut v = value ^ hash;
        hash = hash.wrapping_mul(MULT_A);
        v = v.wrapping_mul(hash);
        v ^ (v >> 16)
    };
    let mix = |x: u32, y: u32| {
        let r = MIX_MULT_L
            .wrapping_mul(x)
            .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
        r ^ (r >> 16)
    };
    let mut pool = [0u32; 4];
    for (i, slot) in pool.iter_mut().enumerate() {
        *slot = hashmix(entropy.get(i).copied().unwrap_or(0));
    }
    for src in 0..pool.len() {
        for dst in 0..pool.len() {
            if src != dst {
                let h = hashmix(pool[src]);
                pool[dst] = mix(pool[dst], h);
            }
        }
    }
    // (An entropy longer than the pool would be mixed in here; a u64 is two words.)
    let mut hash = INIT_B;
    let mut out = [0u32; 8];
    for (i, word) in out.iter_mut().enumerate() {
        let mut v = pool[i % pool.len()] ^ hash;
        hash = hash.wrapping_mul(MULT_B);
        v = v.wrapping_mul(hash);
        *word = v ^ (v >> 16);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::GymRng;

    /// First raw draws numpy printed: `PCG64(SeedSequence(s)).random_raw()`.
    #[test]
    fn raw_draws_match_numpy() {
        for (seed, first) in [
            (0, 0xa30f_ebcf_d9c2_825f),
            (1, 0x8306_bdf3_7922_e4ff),
            (123, 0xaeae_9c99_03f3_e9cd),
            ((1 << 32) + 5, 0xc632_3ec3_21de_b8d1),
            ((1 << 63) + 7, 0x0af9_e6dd_f4e0_e06e),
            (u64::MAX, 0xae16_3a7a_8c47_568f),
        ] {
            assert_eq!(GymRng::new(seed).next_u64(), first, "seed {seed}");
        }
    }

    #[test]
    fn doubles_lie_in_the_unit_interval_and_uniform_spans_its_bounds() {
        let mut rng = GymRng::new(7);
        for _ in 0..10_000 {
            let d = rng.next_f64();
            assert!((0.0..1.0).contains(&d));
            let u = rng.uniform(-0.6, -0.4);
            assert!((-0.6..-0.4).contains(&u));
        }
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut rng = GymRng::new(11);
        let n = 200_000;
        let draws: Vec<f64> = (0..n).map(|_| rng.standard_normal()).collect();
        let mean = draws.iter().sum::<f64>() / n as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
        // the tail path (|x| > r) is taken about 0.03 % of the time
        assert!(draws.iter().any(|x| x.abs() > super::ZIGGURAT_R));
    }

    #[test]
    fn rand_distributions_draw_from_it() {
        use rand_distr::{Distribution, Uniform};
        let mut rng = GymRng::new(3);
        let u = Uniform::new(-2.0, 2.0).unwrap();
        let draws: Vec<f64> = (0..1000).map(|_| u.sample(&mut rng)).collect();
        assert!(draws.iter().all(|x| (-2.0..2.0).contains(x)));
        let mut bytes = [0u8; 13];
        rand::Rng::fill_bytes(&mut rng, &mut bytes);
        assert!(bytes.iter().any(|&b| b != 0));
    }
}
