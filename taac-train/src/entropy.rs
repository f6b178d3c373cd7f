//! Entropy targets in the delta parameterisation of the paper (App. J.1).

/// Eq. 14: the target entropy of an `act_dim`-dimensional policy on `[-1, 1]^A`,
/// `A * ln(delta * (M - m)) = A * ln(2 delta)`: the entropy of a uniform distribution
/// over a fraction `delta` of each dimension's range.
pub fn continuous(act_dim: usize, delta: f64) -> f64 {
    act_dim as f64 * (2.0 * delta).ln()
}

/// Eq. 15: the target entropy of a `k`-way categorical that puts `1 - delta` on one
/// outcome and spreads `delta` evenly over the other `k - 1`.
pub fn discrete(k: usize, delta: f64) -> f64 {
    -delta * (delta / (k as f64 - 1.0)).ln() - (1.0 - delta) * (1.0 - delta).ln()
}

/// The entropy of the two-way categorical `(1 - p, p)` (the switch beta), in nats.
pub fn binary(p: f64) -> f64 {
    let term = |q: f64| if q > 0.0 { -q * q.ln() } else { 0.0 };
    term(p) + term(1.0 - p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_targets() {
        // delta 0.184 is SAC's -1 per dimension (-0.9997; docs/algorithm.md section 8)
        assert!((continuous(1, 0.184) - (-0.999_672)).abs() < 1e-5);
        assert!((continuous(3, 0.184) / 3.0 + 1.0).abs() < 1e-3);
        // SimpleControl's delta 0.1: ln 0.2 = -1.6094 per dimension
        assert!((continuous(2, 0.1) - 2.0 * 0.2f64.ln()).abs() < 1e-12);
        assert!((continuous(1, 0.1) + 1.609_438).abs() < 1e-6);
        // Eq. 15, delta 0.05, K = 2: 0.19852 nats
        assert!((discrete(2, 0.05) - 0.198_515).abs() < 1e-6);
        assert!((binary(0.05) - discrete(2, 0.05)).abs() < 1e-12);
        assert!((binary(0.5) - std::f64::consts::LN_2).abs() < 1e-12);
        assert_eq!(binary(0.0), 0.0);
    }
}
