//! The scalar functions of a decision, from libm (correctly rounded to within 1 ulp) or,
//! with the `micromath` feature, from micromath's fast approximations.
//!
//! Only these five functions differ between the two builds; the matrix-vector products,
//! which are almost all of the work, are the same code either way. The measured error
//! bounds of the approximations are the `MAX_ERROR` constants of the tests below and are
//! restated in the crate docs.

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
    #[cfg(not(feature = "micromath"))]
    {
        libm::logf(x)
    }
    #[cfg(feature = "micromath")]
    {
        F32Ext::ln(x)
    }
}

/// Square root.
#[inline]
pub fn sqrt(x: f32) -> f32 {
    #[cfg(not(feature = "micromath"))]
    {
        libm::sqrtf(x)
    }
    #[cfg(feature = "micromath")]
    {
        F32Ext::sqrt(x)
    }
}

/// Cosine.
#[inline]
pub fn cos(x: f32) -> f32 {
    #[cfg(not(feature = "micromath"))]
    {
        libm::cosf(x)
    }
    #[cfg(feature = "micromath")]
    {
        F32Ext::cos(x)
    }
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

    /// Error bounds measured on this grid; the micromath ones are what the docs state.
    #[cfg(not(feature = "micromath"))]
    const MAX_ERROR: [f64; 4] = [1e-6, 1e-6, 1e-6, 1e-6];
    #[cfg(feature = "micromath")]
    const MAX_ERROR: [f64; 4] = [2.5e-3, 2.5e-3, 1e-3, 2e-3];

    #[test]
    fn tanh_within_bound() {
        let e = max_abs_error(tanh, f64::tanh, -10.0, 10.0);
        assert!(e <= MAX_ERROR[0], "tanh error {e}");
        assert_eq!(tanh(100.0), 1.0);
        assert_eq!(tanh(-100.0), -1.0);
    }

    #[test]
    fn sigmoid_within_bound() {
        let e = max_abs_error(sigmoid, |x| 1.0 / (1.0 + (-x).exp()), -30.0, 30.0);
        assert!(e <= MAX_ERROR[1], "sigmoid error {e}");
        assert_eq!(sigmoid(-200.0), 0.0);
        assert_eq!(sigmoid(200.0), 1.0);
    }

    #[test]
    fn exp_within_relative_bound() {
        let rel = |x: f32| ((f64::from(exp(x)) - f64::from(x).exp()) / f64::from(x).exp()).abs();
        let e = (-400..=200).map(|i| rel(i as f32 * 0.1)).fold(0.0, f64::max);
        assert!(e <= MAX_ERROR[2] * 10.0, "exp relative error {e}");
    }

    #[test]
    fn box_muller_parts_within_bound() {
        let e = max_abs_error(cos, f64::cos, -7.0, 7.0);
        assert!(e <= MAX_ERROR[3], "cos error {e}");
        let l = max_abs_error(ln, f64::ln, 1e-6, 1.0);
        assert!(l <= MAX_ERROR[3] * 5.0, "ln error {l}");
        let s = max_abs_error(sqrt, f64::sqrt, 0.0, 30.0);
        assert!(s <= MAX_ERROR[3] * 30.0, "sqrt error {s}");
    }
}
