//! The squashed diagonal Gaussian of the actor: `a = tanh(mu + std * eps)`, the
//! reparameterised sample, its log-probability with the tanh correction, and the
//! gradients of a loss through both back to `mu` and the log-std.
//!
//! The log-std is hard-clipped to `[min, max]` (no gradient outside, as a clip has
//! none). With `z = mu + std * eps` and `eps` held fixed:
//! - `log pi(a) = sum_i [-eps_i^2 / 2 - ls_i - ln(2 pi) / 2 - ln(1 - tanh(z_i)^2)]`, the
//!   last term computed stably as `2 (ln 2 - z - softplus(-2 z))`;
//! - `d a_i / d mu_i = 1 - a_i^2`, `d a_i / d ls_i = (1 - a_i^2) std_i eps_i`;
//! - `d log pi / d mu_i = 2 a_i`, `d log pi / d ls_i = -1 + 2 a_i std_i eps_i`.

use std::f32::consts::LN_2;

/// `ln(1 + e^x)` without overflow.
fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// One sample of a squashed Gaussian and what its gradients need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SquashedGaussian {
    /// Pre-squash mean.
    pub mu: f32,
    /// Log-std after clipping.
    pub log_std: f32,
    /// True when the raw log-std was inside the clip range (it has a gradient).
    pub in_range: bool,
    /// The standard normal draw.
    pub eps: f32,
    /// The action `tanh(mu + std * eps)`.
    pub action: f32,
    /// Its log-probability (one dimension's term).
    pub log_prob: f32,
}

impl SquashedGaussian {
    /// Samples from `(mu, raw log-std)` with the draw `eps`; `eps = 0` gives the mode.
    pub fn sample(mu: f32, raw_log_std: f32, (min, max): (f32, f32), eps: f32) -> Self {
        let log_std = raw_log_std.clamp(min, max);
        let z = mu + log_std.exp() * eps;
        let action = z.tanh();
        let log_det = 2.0 * (LN_2 - z - softplus(-2.0 * z));
        let log_prob =
            -0.5 * eps * eps - log_std - 0.5 * (2.0 * std::f32::consts::PI).ln() - log_det;
        Self {
            mu,
            log_std,
            in_range: raw_log_std > min && raw_log_std < max,
            eps,
            action,
            log_prob,
        }
    }

    /// `(dL/dmu, dL/d raw log-std)` for `L = g_action * a + g_log_prob * log pi(a)`.
    pub fn backward(&self, g_action: f32, g_log_prob: f32) -> (f32, f32) {
        let a = self.action;
        let dz = g_action * (1.0 - a * a) + g_log_prob * 2.0 * a;
        let d_mu = dz;
        let std_eps = self.log_std.exp() * self.eps;
        let d_ls = if self.in_range {
            dz * std_eps - g_log_prob
        } else {
            0.0
        };
        (d_mu, d_ls)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// log pi of the squashed sample equals the Gaussian density of z minus ln|da/dz|.
    #[test]
    fn log_prob_is_gaussian_density_with_tanh_jacobian() {
        for &(mu, ls, eps) in &[
            (0.3f32, -0.5f32, 1.2f32),
            (-2.0, 0.4, -0.7),
            (5.0, -1.0, 2.0),
            (0.0, 0.0, 0.0),
        ] {
            let s = SquashedGaussian::sample(mu, ls, (-20.0, 2.0), eps);
            let (mu64, sd, e) = (f64::from(mu), f64::from(ls).exp(), f64::from(eps));
            let z = mu64 + sd * e;
            let normal = -0.5 * e * e - f64::from(ls) - 0.5 * (2.0 * std::f64::consts::PI).ln();
            let expect = normal - (1.0 - z.tanh().powi(2)).ln();
            assert!(
                (f64::from(s.log_prob) - expect).abs() < 1e-4 * (1.0 + expect.abs()),
                "{} {}",
                s.log_prob,
                expect
            );
            assert!((f64::from(s.action) - z.tanh()).abs() < 1e-6);
        }
    }

    /// Central differences in f64 of L = g_a a + g_l log pi against `backward`.
    #[test]
    fn gradients_match_finite_differences() {
        let f = |mu: f64, ls: f64, eps: f64, ga: f64, gl: f64| {
            let z = mu + ls.exp() * eps;
            let a = z.tanh();
            let lp = -0.5 * eps * eps
                - ls
                - 0.5 * (2.0 * std::f64::consts::PI).ln()
                - (1.0 - a * a).ln();
            ga * a + gl * lp
        };
        for &(mu, ls, eps, ga, gl) in &[
            (0.3f32, -0.5f32, 1.2f32, 0.7f32, 0.2f32),
            (-1.0, 0.4, -0.7, -1.3, 1.0),
            (0.1, -3.0, 0.5, 2.0, -0.5),
        ] {
            let s = SquashedGaussian::sample(mu, ls, (-20.0, 2.0), eps);
            let (dmu, dls) = s.backward(ga, gl);
            let h = 1e-6;
            let (m, l, e, a, g) = (
                f64::from(mu),
                f64::from(ls),
                f64::from(eps),
                f64::from(ga),
                f64::from(gl),
            );
            let fd_mu = (f(m + h, l, e, a, g) - f(m - h, l, e, a, g)) / (2.0 * h);
            let fd_ls = (f(m, l + h, e, a, g) - f(m, l - h, e, a, g)) / (2.0 * h);
            assert!((f64::from(dmu) - fd_mu).abs() < 1e-4, "mu {dmu} vs {fd_mu}");
            assert!((f64::from(dls) - fd_ls).abs() < 1e-4, "ls {dls} vs {fd_ls}");
        }
    }

    #[test]
    fn clipped_log_std_has_no_gradient_and_mode_is_tanh_mu() {
        let s = SquashedGaussian::sample(0.5, 5.0, (-20.0, 2.0), 0.3);
        assert_eq!(s.log_std, 2.0);
        assert_eq!(s.backward(1.0, 1.0).1, 0.0);
        let mode = SquashedGaussian::sample(0.5, -1.0, (-20.0, 2.0), 0.0);
        assert_eq!(mode.action, 0.5f32.tanh());
    }
}
