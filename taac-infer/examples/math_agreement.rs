//! Share of greedy decisions whose switch `b` differs from an f64 reference (what libm
//! rounds to), and the largest action difference, over random (64, 64) policies and
//! random observations. Run once per math build and compare:
//!
//! ```text
//! cargo run --release -p taac-infer --example math_agreement
//! cargo run --release -p taac-infer --example math_agreement --features micromath
//! ```

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use taac_infer::{Decider, Mode};

fn main() {
    let (policies, steps) = (200, 500);
    let (mut differ, mut total, mut max_diff) = (0usize, 0usize, 0.0f64);
    for seed in 0..policies {
        let mut shape = common::Shape::mcc(64);
        shape.norm = true;
        let m = common::random(&shape, seed);
        let bytes = common::bytes(&m);
        let mut d = Decider::<2, 1, 64>::from_bytes(&bytes, seed).expect("valid policy");
        let mut g = common::Gen(seed ^ 0xabcdef);
        for _ in 0..steps {
            let obs = [g.sym() * 1.5, g.sym() * 0.1];
            let prev: Vec<f64> = d.prev_action().iter().map(|v| f64::from(*v)).collect();
            let (a_hat, q0, q1) = common::greedy_ref(&m, &obs, &prev);
            let out = d.decide(&obs, Mode::Greedy).expect("decides");
            total += 1;
            if out.switched != (q1 > q0) {
                differ += 1;
            } else if out.switched {
                max_diff = max_diff.max((f64::from(out.net_action()[0]) - a_hat[0]).abs());
            }
        }
    }
    let build = if cfg!(feature = "micromath") {
        "micromath"
    } else {
        "libm"
    };
    println!(
        "{build}: {differ} of {total} decisions ({:.3}%) switch differently from the f64 reference; \
         max |a - a_ref| where they agree: {max_diff:.2e}",
        100.0 * differ as f64 / total as f64
    );
}
