//! Runs `N` greedy decisions of a random (W, W) MountainCarContinuous-shaped policy, for
//! instruction counting under callgrind (`scripts/callgrind.sh` takes the difference of
//! two runs, so that set-up cost cancels out).
//!
//! `cargo run --release -p taac-infer --example decide_loop -- W N`

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use taac_infer::{Decider, Mode};

fn run<const HID: usize>(bytes: &[u8], n: usize) -> f32 {
    let mut d = Decider::<2, 1, HID>::from_bytes(bytes, 0).expect("valid policy");
    let mut sum = 0.0;
    for i in 0..n {
        let obs = [-0.5 + 0.001 * i as f32, 0.01];
        sum += d
            .decide(black_box(&obs), Mode::Greedy)
            .expect("decides")
            .action()[0];
    }
    sum
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("a number"))
        .collect();
    let [width, n] = args[..] else {
        eprintln!("usage: decide_loop WIDTH N");
        std::process::exit(2);
    };
    let bytes = common::bytes(&common::random(&common::Shape::mcc(width as u16), 1));
    let sum = match width {
        64 => run::<64>(&bytes, n),
        256 => run::<256>(&bytes, n),
        _ => {
            eprintln!("WIDTH must be 64 or 256");
            std::process::exit(2);
        }
    };
    println!("{sum}");
}
