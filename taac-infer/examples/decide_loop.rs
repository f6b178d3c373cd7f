//! Runs `N` greedy decisions of a random (W, W) MountainCarContinuous-shaped policy, or
//! of a policy file, for instruction counting under callgrind (`scripts/callgrind.sh`
//! takes the difference of two runs, so that set-up cost cancels out).
//!
//! `cargo run --release -p taac-infer --example decide_loop -- W|FILE N`

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use taac_infer::{Decider, Mode};

fn run<const HID: usize>(bytes: &[u8], n: usize) -> f32 {
    let mut d = Decider::<16, 4, HID>::from_bytes(bytes, 0).expect("a valid policy that fits");
    let dims = usize::from(d.policy().model().obs_dim);
    let mut sum = 0.0;
    let mut obs = [0.0f32; 16];
    for i in 0..n {
        // a slow sweep through a plausible range, the same for every run
        for (k, o) in obs[..dims].iter_mut().enumerate() {
            *o = -0.5 + 0.001 * i as f32 + 0.01 * k as f32;
        }
        sum += d
            .decide(black_box(&obs[..dims]), Mode::Greedy)
            .expect("decides")
            .action()[0];
    }
    sum
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [what, n] = &args[..] else {
        eprintln!("usage: decide_loop WIDTH|POLICY_FILE N");
        std::process::exit(2);
    };
    let n: usize = n.parse().expect("N is a number");
    let (bytes, width) = match what.parse::<u16>() {
        Ok(width) => (
            common::bytes(&common::random(&common::Shape::mcc(width), 1)),
            usize::from(width),
        ),
        Err(_) => {
            let bytes = std::fs::read(what).expect("a readable policy file");
            let width = taac_infer::Policy::from_bytes(&bytes)
                .expect("a valid policy")
                .model()
                .hidden
                .iter()
                .copied()
                .max()
                .map_or(0, usize::from);
            (bytes, width)
        }
    };
    let sum = match width {
        0..=64 => run::<64>(&bytes, n),
        65..=256 => run::<256>(&bytes, n),
        _ => run::<1024>(&bytes, n),
    };
    println!("{sum}");
}
