//! Writes a seeded random TAAC policy of a chosen shape, for measuring what a decision
//! costs on a target before any policy of that shape is trained (instructions, flash,
//! RAM and stack depend on the shape and the encoding, not on the weights' values).
//!
//! `cargo run -p taac-infer --features std --example random_policy -- OBS ACT HIDDEN,... WEIGHTS OUT`
//! e.g. `... -- 2 1 256,256 f32 mcc-256.taac` (MountainCar's dimensions, (256, 256)).

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use taac_infer::format::{Activation, F32Slice, WeightEncoding, Wiring};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [obs, act, hidden, weights, out] = args.as_slice() else {
        eprintln!("usage: random_policy OBS ACT HIDDEN,... f32|f16|int8 OUT");
        std::process::exit(2);
    };
    let bad = |what: &str| -> ! {
        eprintln!("random_policy: {what}");
        std::process::exit(2)
    };
    let obs: u16 = obs.parse().unwrap_or_else(|_| bad("OBS is not a number"));
    let act: u16 = act.parse().unwrap_or_else(|_| bad("ACT is not a number"));
    let hidden: Vec<u16> = hidden
        .split(',')
        .map(|h| {
            h.parse()
                .unwrap_or_else(|_| bad("HIDDEN is not a list of widths"))
        })
        .collect();
    let weights = WeightEncoding::ALL
        .into_iter()
        .find(|w| w.name() == weights)
        .unwrap_or_else(|| bad("WEIGHTS is not one of f32, f16, int8"));
    let shape = common::Shape {
        obs,
        act,
        hidden,
        two_critics: true,
        norm: true,
        activation: Activation::Relu,
    };
    let model = common::random(&shape, 1);
    let bytes = common::bytes_as(&model, &Wiring::<F32Slice<'_>>::unknown(weights));
    if let Err(e) = std::fs::write(out, &bytes) {
        bad(&format!("cannot write {out}: {e}"));
    }
    println!("{out}: {} bytes", bytes.len());
}
