//! Writes the fuzzers' seed corpora: the tiny golden model, its learned-count and
//! learned-switch variants and a few random shapes (together, every switching rule), whole for `decode_then_decide`
//! and without the trailing CRC for `resealed_payload`.
//!
//! `cargo run -p taac-infer --example fuzz_seeds` (from the workspace root).

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use taac_infer::format::{Activation, F32Slice, Switching, WeightEncoding, Wiring};

fn main() -> std::io::Result<()> {
    let mut models = vec![
        ("tiny".to_string(), common::tiny()),
        ("count".to_string(), common::counted()),
        ("gate".to_string(), common::gated()),
    ];
    let shapes = [
        (3, 1, vec![8, 8], true),
        (5, 2, vec![4], false),
        (2, 3, vec![6, 5, 4], true),
    ];
    for (i, (obs, act, hidden, two)) in shapes.into_iter().enumerate() {
        let shape = common::Shape {
            obs,
            act,
            hidden,
            two_critics: two,
            norm: i % 2 == 0,
            activation: if i == 1 {
                Activation::Tanh
            } else {
                Activation::Relu
            },
        };
        let mut m = common::random(&shape, i as u64);
        // every switching rule among the seeds (the tiny model has the critic's)
        m.switching = [Switching::Always, Switching::Hold(3), Switching::Critic][i].clone();
        models.push((format!("random{i}"), m));
    }
    // each model with f32 weights, and the first two random shapes also with f16 and
    // int8 weights (format version 5's encodings)
    let mut files = Vec::new();
    for (i, (name, m)) in models.iter().enumerate() {
        files.push((name.clone(), common::bytes(m)));
        if (3..5).contains(&i) {
            for w in [WeightEncoding::F16, WeightEncoding::Int8] {
                let bytes = common::bytes_as(m, &Wiring::<F32Slice<'_>>::unknown(w));
                files.push((format!("{name}-{w}"), bytes));
            }
        }
    }
    for (name, bytes) in &files {
        std::fs::write(format!("fuzz/corpus/decode_then_decide/{name}.taac"), bytes)?;
        std::fs::write(
            format!("fuzz/corpus/resealed_payload/{name}.bin"),
            &bytes[..bytes.len() - 4],
        )?;
    }
    println!("wrote {} seeds per target", files.len());
    Ok(())
}
