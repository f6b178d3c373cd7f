//! The scalar functions of a decision, from libm (correctly rounded to within 1 ulp) or,
//! with the `micromath` feature, from micromath's fast approximations.
//!
//! Only `tanh` and `exp` (and so `sigmoid`) differ between the two builds; the
//! matrix-vector products, which are almost all of the work, are the same code either
//! way. The measured error bounds are the `MAX_ERROR` constants of the tests below and
//! are restated in the crate docs.
//!
//! `ln`, `sqrt` and `cos` (Box-Muller, sampled decisions only) stay on libm in both
//! builds: with micromath's versions the variance of the sampled normal came out 1.12
//! instead of 1, a change of the policy's exploration, not just of rounding.

#[cfg(feature = "micromath")]
use micromath::F32Ext;

/// `tanh(x)`.
#[inline]
pub fn tanh(x: f32) -> f32 {
    #[cfg(not(feature = "micromath"))]
    {
        libm::tanhf(x)
    }
    #[cfg(feature = "micromath")]
    {
        // micromath has no tanh; use tanh(x) = 1 - 2 / (exp(2x) + 1), exact at the
        // saturated ends because exp overflows to inf (giving 1) or underflows to 0 (-1).
        1.0 - 2.0 / (F32Ext::exp(2.0 * x) + 1.0)
    }
}

/// `exp(x)`.
#[inline]
pub fn exp(x: f32) -> f32 {
    #[cfg(not(feature = "micromath"))]
    {
        libm::expf(x)
    }
    #[cfg(feature = "micromath")]
    {
        F32Ext::exp(x)
    }
}

/// Natural logarithm.
#[inline]
pub fn ln(x: f32) -> f32 {
    libm::logf(x)
}

/// Square root.
#[inline]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// Cosine.
#[inline]
pub fn cos(x: f32) -> f32 {
    libm::cosf(x)
}

/// The logistic function `1 / (1 + exp(-x))`, evaluated so that neither branch overflows.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + exp(-x))
    } else {
        let e = exp(x);
        e / (1.0 + e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest absolute error over a dense grid, against f64 std.
    fn max_abs_error(f: fn(f32) -> f32, g: fn(f64) -> f64, lo: f32, hi: f32) -> f64 {
        let n = 20_000;
        (0..=n)
            .map(|i| {
                let x = lo + (hi - lo) * i as f32 / n as f32;
                (f64::from(f(x)) - g(f64::from(x))).abs()
            })
            .fold(0.0, f64::max)
    }

    /// Error bounds (tanh abs, sigmoid abs, exp relative) measured on these grids; the
    /// micromath ones are what the crate docs state.
    #[cfg(not(feature = "micromath"))]
    const MAX_ERROR: [f64; 3] = [1e-7, 1e-7, 1e-7];
    #[cfg(feature = "micromath")]
    const MAX_ERROR: [f64; 3] = [1.1e-3, 6e-4, 2.5e-3];

    #[test]
    fn tanh_within_bound() {
        let e = max_abs_error(tanh, f64::tanh, -10.0, 10.0);
        std::println!("tanh max abs error {e:.3e}");
        assert!(e <= MAX_ERROR[0], "tanh error {e}");
        assert_eq!(tanh(100.0), 1.0);
        assert_eq!(tanh(-100.0), -1.0);
    }

    #[test]
    fn sigmoid_within_bound() {
        let e = max_abs_error(sigmoid, |x| 1.0 / (1.0 + (-x).exp()), -30.0, 30.0);
        std::println!("sigmoid max abs error {e:.3e}");
        assert!(e <= MAX_ERROR[1], "sigmoid error {e}");
        assert_eq!(sigmoid(-200.0), 0.0);
        assert_eq!(sigmoid(200.0), 1.0);
    }

    #[test]
    fn exp_within_relative_bound() {
        let rel = |x: f32| ((f64::from(exp(x)) - f64::from(x).exp()) / f64::from(x).exp()).abs();
        let e = (-400..=200)
            .map(|i| rel(i as f32 * 0.1))
            .fold(0.0, f64::max);
        std::println!("exp max relative error {e:.3e}");
        assert!(e <= MAX_ERROR[2], "exp relative error {e}");
    }
}
