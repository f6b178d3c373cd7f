//! The bf16 products, on AMX tiles and on AVX-512 BF16 vectors, against an f64
//! reference and faer's f32, with an error bound derived from bf16 rounding, on ragged
//! shapes, transposed operands, zeros, huge values and non-finite inputs; and the f32
//! path chosen when asked.
//!
//! A test runs on each unit this machine has and says on stderr which it lacks
//! ("SKIPPED ...: no AMX"); with `TAAC_REQUIRE_AMX=1` or `TAAC_REQUIRE_BF16=1` (CI, on a
//! machine that has the unit) a missing unit fails the test instead.

use taac_test_support::skip;

use faer::{Accum, Mat, MatRef};
use rand::{RngExt as _, SeedableRng};
use taac_train::nn::amx::{Amx, Bf16Vector, Unit};
use taac_train::nn::gemm::{self, Backend, Epilogue, Precision};
use taac_train::nn::pack;

/// The vector token, or `None` after saying why the test does nothing here.
fn vectors_or_skip(test: &str) -> Option<Bf16Vector> {
    let v = Bf16Vector::get();
    if v.is_none() {
        skip::skip(
            &format!("{test}, on AVX-512 BF16 vectors: not on this machine"),
            "TAAC_REQUIRE_BF16",
        );
    }
    v
}

/// The bf16 units this machine has, after saying which it lacks.
fn units(test: &str) -> Vec<Unit> {
    let mut units: Vec<Unit> = vectors_or_skip(test)
        .map(Unit::Vectors)
        .into_iter()
        .collect();
    match Amx::get() {
        Some(amx) => units.push(Unit::Tiles(amx)),
        None => skip::skip(
            &format!("{test}, on AMX tiles: not on this machine"),
            "TAAC_REQUIRE_AMX",
        ),
    }
    units
}

fn random(rows: usize, cols: usize, scale: f32, rng: &mut impl rand::Rng) -> Mat<f32> {
    Mat::from_fn(rows, cols, |_, _| rng.random_range(-scale..scale))
}

/// Unit roundoff of bf16 (8 significant bits, round to nearest).
const U_BF16: f64 = 1.0 / 256.0;
/// Unit roundoff of f32.
const U_F32: f64 = 1.0 / 16_777_216.0;

/// `|c - a b|` against the bound `(2u + u^2) S + k u_f32 S` per entry, `S = sum |a||b|`:
/// each product of two rounded operands is off by at most `2u + u^2` of `|a||b|`, and
/// the f32 sum of `k` terms adds at most `k u_f32` (to first order) of the sum of
/// magnitudes. `slack` adds faer's own f32 error when `reference` is faer's result.
fn check(
    what: &str,
    c: MatRef<'_, f32>,
    base: Option<MatRef<'_, f32>>,
    a: MatRef<'_, f32>,
    b: MatRef<'_, f32>,
) {
    let k = a.ncols();
    for i in 0..c.nrows() {
        for j in 0..c.ncols() {
            let (mut exact, mut mag) = (0.0f64, 0.0f64);
            for l in 0..k {
                let p = f64::from(a[(i, l)]) * f64::from(b[(l, j)]);
                exact += p;
                mag += p.abs();
            }
            if let Some(base) = base {
                exact += f64::from(base[(i, j)]);
                mag += f64::from(base[(i, j)]).abs();
            }
            let bound =
                (2.0 * U_BF16 + U_BF16 * U_BF16) * mag + (k + 1) as f64 * U_F32 * mag + 1e-37;
            let err = (f64::from(c[(i, j)]) - exact).abs();
            assert!(
                err <= bound,
                "{what}: entry ({i}, {j}) is {} where a b = {exact}: error {err:e} over the bound {bound:e}",
                c[(i, j)]
            );
        }
    }
}

#[test]
fn bf16_products_are_within_the_bf16_bound_on_ragged_and_transposed_shapes() {
    for unit in units("bf16 ragged shapes") {
        ragged_shapes(unit);
    }
}

fn ragged_shapes(unit: Unit) {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
    // (m, n, k): whole tiles, ragged edges in every dimension, one tile, many tiles
    let shapes = [
        (16, 16, 16),
        (32, 32, 32),
        (17, 33, 31),
        (100, 47, 258),
        (1024, 256, 256),
        (256, 256, 1024),
        (61, 300, 19),
        (1, 5, 3),
    ];
    for &(m, n, k) in &shapes {
        for transpose_a in [false, true] {
            for transpose_b in [false, true] {
                let a_store = if transpose_a {
                    random(k, m, 1.0, &mut rng)
                } else {
                    random(m, k, 1.0, &mut rng)
                };
                let b_store = if transpose_b {
                    random(n, k, 1.0, &mut rng)
                } else {
                    random(k, n, 1.0, &mut rng)
                };
                let a = if transpose_a {
                    a_store.as_ref().transpose()
                } else {
                    a_store.as_ref()
                };
                let b = if transpose_b {
                    b_store.as_ref().transpose()
                } else {
                    b_store.as_ref()
                };
                let what = format!("{unit:?} {m}x{n}x{k}, a^T {transpose_a}, b^T {transpose_b}");
                let mut c = Mat::<f32>::from_fn(m, n, |_, _| f32::NAN);
                gemm::bf16_product(unit, c.as_mut(), Accum::Replace, a, b, Epilogue::None);
                check(&what, c.as_ref(), None, a, b);
                // and against faer's f32, which is itself within k u_f32 of exact
                let mut f = Mat::<f32>::zeros(m, n);
                faer::linalg::matmul::matmul(f.as_mut(), Accum::Replace, a, b, 1.0, faer::Par::Seq);
                check(&format!("{what} (faer)"), f.as_ref(), None, a, b);
                // accumulation adds onto what is there
                let base = random(m, n, 1.0, &mut rng);
                let mut acc = base.clone();
                gemm::bf16_product(unit, acc.as_mut(), Accum::Add, a, b, Epilogue::None);
                check(
                    &format!("{what}, accumulated"),
                    acc.as_ref(),
                    Some(base.as_ref()),
                    a,
                    b,
                );
            }
        }
    }
}

#[test]
fn the_vector_packers_lay_out_what_the_reference_packers_do() {
    let Some(vectors) = vectors_or_skip("bf16 packers") else {
        return;
    };
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(6);
    for &(r, c) in &[(1, 1), (16, 32), (17, 33), (33, 17), (100, 258), (257, 31)] {
        let m = random(r, c, 3.0, &mut rng);
        let t = random(c, r, 3.0, &mut rng);
        for src in [
            m.as_ref(),
            t.as_ref().transpose(),
            m.as_ref().reverse_rows(),
        ] {
            let (mut fast, mut reference) = (vec![7u16; 3], Vec::new());
            vectors.pack_rows(src, &mut fast);
            pack::rows(src, &mut reference);
            assert_eq!(fast, reference, "rows layout of {r}x{c}");
            vectors.pack_vnni(src, &mut fast);
            pack::vnni(src, &mut reference);
            assert_eq!(fast, reference, "VNNI layout of {r}x{c}");
        }
    }
}

#[test]
fn epilogues_give_the_values_of_a_separate_pass_bit_for_bit() {
    for unit in units("bf16 epilogues") {
        epilogues(unit);
    }
}

fn epilogues(unit: Unit) {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(10);
    // (m, n, k): ragged edges (the value-by-value path), and a product large enough to
    // be packed and multiplied in halves on the two workers, both ways of splitting
    for &(m, n, k) in &[(50, 40, 70), (1024, 256, 256), (32, 2048, 128)] {
        let (a, b) = (random(m, k, 1.0, &mut rng), random(k, n, 1.0, &mut rng));
        let bias: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let gate = random(m, n, 1.0, &mut rng);
        let epilogues = [
            Epilogue::Bias {
                bias: &bias,
                relu: true,
            },
            Epilogue::Bias {
                bias: &bias,
                relu: false,
            },
            Epilogue::Gate(gate.as_ref()),
        ];
        for epilogue in epilogues {
            let mut separate = Mat::<f32>::zeros(m, n);
            gemm::bf16_product(
                unit,
                separate.as_mut(),
                Accum::Replace,
                a.as_ref(),
                b.as_ref(),
                Epilogue::None,
            );
            for j in 0..n {
                let mut col: Vec<f32> = (0..m).map(|i| separate[(i, j)]).collect();
                epilogue.apply(&mut col, 0, j);
                for (i, v) in col.into_iter().enumerate() {
                    separate[(i, j)] = v;
                }
            }
            let mut fused = Mat::<f32>::from_fn(m, n, |_, _| f32::NAN);
            gemm::bf16_product(
                unit,
                fused.as_mut(),
                Accum::Replace,
                a.as_ref(),
                b.as_ref(),
                epilogue,
            );
            assert_eq!(fused, separate, "{unit:?} {m}x{n}x{k}, {epilogue:?}");
        }
    }
}

#[test]
fn bf16_products_of_zeros_huge_and_non_finite_values() {
    for unit in units("bf16 special values") {
        special_values(unit);
    }
}

fn special_values(unit: Unit) {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(8);
    let (m, n, k) = (40, 24, 70);
    // zeros give exact zeros
    let zero_a = Mat::<f32>::zeros(m, k);
    let b = random(k, n, 1.0, &mut rng);
    let mut c = Mat::<f32>::from_fn(m, n, |_, _| 5.0);
    gemm::bf16_product(
        unit,
        c.as_mut(),
        Accum::Replace,
        zero_a.as_ref(),
        b.as_ref(),
        Epilogue::None,
    );
    assert!(c.col_iter().all(|col| col.iter().all(|&v| v == 0.0)));
    // huge operands, products near f32's top: the bound is relative, so it holds
    let a = random(m, k, 1e18, &mut rng);
    let b = random(k, n, 1e18, &mut rng);
    gemm::bf16_product(
        unit,
        c.as_mut(),
        Accum::Replace,
        a.as_ref(),
        b.as_ref(),
        Epilogue::None,
    );
    check("huge", c.as_ref(), None, a.as_ref(), b.as_ref());
    // a NaN or an infinity in one row of a reaches that row of c and no other
    let mut a = random(m, k, 1.0, &mut rng);
    a[(3, 10)] = f32::NAN;
    a[(7, 0)] = f32::INFINITY;
    gemm::bf16_product(
        unit,
        c.as_mut(),
        Accum::Replace,
        a.as_ref(),
        b.as_ref(),
        Epilogue::None,
    );
    for j in 0..n {
        assert!(c[(3, j)].is_nan(), "NaN lost in column {j}");
        assert!(!c[(7, j)].is_finite(), "infinity lost in column {j}");
        assert!(
            c[(0, j)].is_finite() && c[(8, j)].is_finite(),
            "a NaN leaked across rows"
        );
    }
}

#[test]
fn f32_is_faer_exactly_when_chosen_or_when_acting() {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
    let (a, b) = (random(64, 48, 1.0, &mut rng), random(48, 80, 1.0, &mut rng));
    let mut want = Mat::<f32>::zeros(64, 80);
    faer::linalg::matmul::matmul(
        want.as_mut(),
        Accum::Replace,
        a.as_ref(),
        b.as_ref(),
        1.0,
        faer::Par::Seq,
    );
    let run = || {
        let mut c = Mat::<f32>::zeros(64, 80);
        gemm::product(c.as_mut(), Accum::Replace, a.as_ref(), b.as_ref());
        c
    };
    // this test alone selects backends in this binary (the selection is per process)
    assert_eq!(Backend::resolve(Precision::F32).unwrap(), Backend::F32);
    gemm::select(Backend::F32);
    assert_eq!(run(), want, "forced f32 is faer bit for bit");
    let amx = Amx::get().is_some();
    match Backend::resolve(Precision::Bf16) {
        Ok(backend) => {
            let (bf16, auto) = if amx {
                (Backend::AmxBf16, Backend::AmxBf16)
            } else {
                (Backend::VectorBf16, Backend::F32)
            };
            assert_eq!(backend, bf16);
            assert_eq!(Backend::resolve(Precision::Auto).unwrap(), auto);
            gemm::select(backend);
            assert_ne!(run(), want, "bf16 products round their operands");
            assert_eq!(
                gemm::exact_f32(run),
                want,
                "acting stays f32 under bf16 training"
            );
            gemm::select(Backend::F32);
        }
        Err(e) => {
            assert!(
                matches!(&e, taac_train::error::Error::Unsupported(m) if m.contains("precision=f32 or auto")),
                "{e}"
            );
            assert_eq!(Backend::resolve(Precision::Auto).unwrap(), Backend::F32);
            let _ = units("bf16 selection");
        }
    }
    assert_eq!(Precision::parse("bf16").unwrap(), Precision::Bf16);
    assert!(
        Precision::parse("fp8")
            .unwrap_err()
            .to_string()
            .contains("f32, bf16, auto")
    );
}

/// The f32 products' epilogue pass at each wider width this CPU has (AVX-512 F, AVX2)
/// gives the SSE pass's values bit for bit: every epilogue, ragged lengths (not a
/// multiple of 8 or 16), a gate that is a strided view, and values where a wider max or
/// select could differ (signed zeros, NaN, infinities, a gate of exactly zero).
#[test]
fn the_wide_epilogue_passes_are_the_plain_pass_bit_for_bit() {
    let widths = taac_train::nn::amx::WideEpilogue::all();
    if widths.is_empty() {
        skip::skip(
            "the wide epilogue passes: neither AVX-512 F nor AVX2 on this machine",
            "TAAC_REQUIRE_BF16",
        );
        return;
    }
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(31);
    let special = [0.0, -0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e-40];
    for (rows, cols) in [(1, 1), (37, 19), (256, 64), (1024, 3)] {
        let value = |rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
            if rng.random_range(0..8) == 0 {
                special[rng.random_range(0..special.len())]
            } else {
                rng.random_range(-2.0..2.0)
            }
        };
        let c = Mat::from_fn(rows, cols, |_, _| value(&mut rng));
        let bias: Vec<f32> = (0..cols).map(|_| value(&mut rng)).collect();
        let gate = Mat::from_fn(rows, cols, |_, _| value(&mut rng));
        let gate_t = Mat::from_fn(cols, rows, |i, j| gate[(j, i)]);
        let epilogues = [
            (
                "bias and ReLU",
                Epilogue::Bias {
                    bias: &bias,
                    relu: true,
                },
            ),
            (
                "bias",
                Epilogue::Bias {
                    bias: &bias,
                    relu: false,
                },
            ),
            ("gate", Epilogue::Gate(gate.as_ref())),
            ("strided gate", Epilogue::Gate(gate_t.as_ref().transpose())),
        ];
        for (what, epilogue) in epilogues {
            let mut plain = c.clone();
            gemm::epilogue_pass(plain.as_mut(), &epilogue);
            // the plain pass itself against each epilogue's definition, element by element
            for j in 0..cols {
                for i in 0..rows {
                    let want = match what {
                        "bias and ReLU" => (c[(i, j)] + bias[j]).max(0.0),
                        "bias" => c[(i, j)] + bias[j],
                        _ if gate[(i, j)] <= 0.0 => 0.0,
                        _ => c[(i, j)],
                    };
                    assert_eq!(
                        plain[(i, j)].to_bits(),
                        want.to_bits(),
                        "{what}, {rows}x{cols} at ({i}, {j}): {} from {}, not {want}",
                        plain[(i, j)],
                        c[(i, j)]
                    );
                }
            }
            for &wide in &widths {
                let mut vector = c.clone();
                wide.epilogue_pass(vector.as_mut(), &epilogue);
                for j in 0..cols {
                    for i in 0..rows {
                        assert_eq!(
                            plain[(i, j)].to_bits(),
                            vector[(i, j)].to_bits(),
                            "{what} at {}, {rows}x{cols} at ({i}, {j}): {} from {}",
                            wide.name(),
                            vector[(i, j)],
                            c[(i, j)]
                        );
                    }
                }
            }
        }
    }
}
