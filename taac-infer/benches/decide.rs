//! One decision at hidden (64, 64) and (256, 256), MountainCarContinuous dims (obs 2,
//! act 1), two critic replicas; beside it the bound set by reading every byte of the
//! file once (a plain 32-lane sum over the same bytes, measured in the same run), a
//! DRAM stream over a 256 MiB buffer for the cold-memory bound, and the kernel alone on a
//! 256 x 256 matrix for the arithmetic bound.
//!
//! `cargo bench -p taac-infer --bench decide`; the sizes are printed first.

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use taac_infer::format::WeightEncoding;
use taac_infer::{Decider, Mode, Policy};

type D64<'a> = Decider<'a, 2, 1, 64>;
type D256<'a> = Decider<'a, 2, 1, 256>;

/// Sum of the file's bytes read as f32 with 32 independent lanes (enough to hide the
/// add latency, so the loop runs at load bandwidth): the cost of touching every weight
/// once with no arithmetic to speak of.
fn stream_sum(bytes: &[u8]) -> f32 {
    let (chunks, _) = bytes.as_chunks::<128>();
    let mut acc = [0.0f32; 32];
    for c in chunks {
        for (a, w) in acc.iter_mut().zip(c.as_chunks::<4>().0) {
            *a += f32::from_le_bytes(*w);
        }
    }
    acc.iter().sum()
}

fn sizes() {
    println!("| hidden | file bytes | parameters | Decider RAM bytes |");
    println!("|---|---|---|---|");
    for width in [64u16, 256] {
        let bytes = common::bytes(&common::random(&common::Shape::mcc(width), 1));
        let p = Policy::from_bytes(&bytes).unwrap();
        let ram = if width == 64 {
            std::mem::size_of::<D64<'_>>()
        } else {
            std::mem::size_of::<D256<'_>>()
        };
        println!(
            "| ({width}, {width}) | {} | {} | {ram} |",
            bytes.len(),
            p.parameter_count()
        );
    }
}

fn bench(c: &mut Criterion) {
    sizes();
    let obs = [-0.5f32, 0.01];
    for width in [64u16, 256] {
        let bytes = common::bytes(&common::random(&common::Shape::mcc(width), 1));
        let mut g = c.benchmark_group(format!("hidden{width}"));
        g.throughput(Throughput::Bytes(bytes.len() as u64));
        macro_rules! decide {
            ($ty:ty) => {{
                let mut d = <$ty>::from_bytes(&bytes, 0).unwrap();
                g.bench_function("decide_greedy", |b| {
                    b.iter(|| d.decide(black_box(&obs), Mode::Greedy).unwrap())
                });
                g.bench_function("decide_sampled", |b| {
                    b.iter(|| d.decide(black_box(&obs), Mode::Sampled).unwrap())
                });
            }};
        }
        if width == 64 {
            decide!(D64<'_>);
        } else {
            decide!(D256<'_>);
        }
        g.bench_function("stream_file_once", |b| {
            b.iter(|| stream_sum(black_box(&bytes)))
        });
        g.bench_function("decode", |b| {
            b.iter(|| Policy::from_bytes(black_box(&bytes)).unwrap())
        });
        g.finish();
    }
    // The arithmetic bound: the kernel alone on a 256 x 256 matrix (65 536 multiply-adds).
    let matrix: Vec<u8> = (0..256 * 256)
        .flat_map(|i| ((i % 13) as f32 * 0.01).to_le_bytes())
        .collect();
    let x = vec![0.5f32; 256];
    let mut g = c.benchmark_group("kernel");
    g.throughput(Throughput::Elements(256 * 256));
    g.bench_function("sum1_256x256", |b| {
        b.iter(|| {
            matrix
                .chunks_exact(1024)
                .map(|row| taac_infer::__bench::sum1(0.0, WeightEncoding::F32, black_box(row), &x))
                .sum::<f32>()
        })
    });
    g.bench_function("sum4x2_256x256", |b| {
        b.iter(|| {
            let mut total = 0.0f32;
            for rows in matrix.chunks_exact(4096) {
                let w: [&[u8]; 4] = core::array::from_fn(|r| &rows[r * 1024..(r + 1) * 1024]);
                let sums = taac_infer::__bench::sum4x2(
                    [[0.0; 2]; 4],
                    WeightEncoding::F32,
                    black_box(w),
                    [&x, &x],
                );
                total += sums.as_flattened().iter().sum::<f32>();
            }
            total
        })
    });
    g.finish();
    let big = vec![1u8; 256 << 20];
    let mut g = c.benchmark_group("dram");
    g.throughput(Throughput::Bytes(big.len() as u64));
    g.sample_size(10);
    g.bench_function("stream_256MiB", |b| b.iter(|| stream_sum(black_box(&big))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
