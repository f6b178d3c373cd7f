//! Prints the decisions of a policy file on a fixed schedule of observations, one line
//! each with every value's f32 bits, so that another implementation's decisions can be
//! compared with these exactly: `taac-c/examples/print_decisions.c` prints the same
//! schedule through the C interface, and CI compares the two outputs.
//!
//! `cargo run -p taac-infer --features std --example print_decisions -- FILE`

#![allow(missing_docs)]

use taac_infer::{Decider, Mode};

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: print_decisions POLICY_FILE");
        std::process::exit(2);
    };
    let bytes = std::fs::read(&path).unwrap_or_else(|e| {
        eprintln!("cannot read {path}: {e}");
        std::process::exit(2)
    });
    let mut d = match Decider::<64, 16, 256>::from_bytes(&bytes, 1) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(2)
        }
    };
    let n = usize::from(d.policy().model().obs_dim);
    for tick in 0..12u32 {
        // the schedule of print_decisions.c: obs[k] = 0.3 k - 0.5 + 0.25 tick, greedy on
        // even ticks and sampled on odd ones, a new episode at tick 6
        if tick == 6 {
            d.reset();
        }
        let obs: Vec<f32> = (0..n)
            .map(|k| 0.3 * k as f32 - 0.5 + 0.25 * tick as f32)
            .collect();
        let mode = if tick % 2 == 0 {
            Mode::Greedy
        } else {
            Mode::Sampled
        };
        match d.decide(&obs, mode) {
            Ok(x) => {
                let action: Vec<String> = x
                    .action()
                    .iter()
                    .map(|a| format!("{:08x}", a.to_bits()))
                    .collect();
                println!(
                    "tick {tick}: switched {} q {:08x} {:08x} action {}",
                    u8::from(x.switched),
                    x.q_repeat.to_bits(),
                    x.q_switch.to_bits(),
                    action.join(" ")
                );
            }
            Err(e) => println!("tick {tick}: error {e:?}"),
        }
    }
}
