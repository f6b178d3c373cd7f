//! Property tests: round trips, hostile bytes, and decisions against an f64 reference.

mod common;

use common::Shape;
use proptest::prelude::*;
use taac_infer::format::{
    Activation, Dense, F32Bytes, F32Slice, Floats, WeightEncoding, Wiring, widened, widened_bias,
};
use taac_infer::{DecideError, Decider, Mode, Policy};

/// Capacities large enough for every generated shape.
type Big<'a> = Decider<'a, 6, 3, 24>;

fn shape() -> impl Strategy<Value = Shape> {
    (
        1u16..=6,
        1u16..=3,
        prop::collection::vec(1u16..=24, 1..=4),
        any::<bool>(),
        any::<bool>(),
        prop_oneof![Just(Activation::Relu), Just(Activation::Tanh)],
    )
        .prop_map(|(obs, act, hidden, two_critics, norm, activation)| Shape {
            obs,
            act,
            hidden,
            two_critics,
            norm,
            activation,
        })
}

fn reseal(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

fn owned(t: &F32Bytes<'_>) -> Vec<f32> {
    t.iter().collect()
}

/// Decides on a policy that may be garbage; must not panic, and any action is in bounds.
fn decide_anything(bytes: &[u8]) {
    if let Ok(mut d) = Big::from_bytes(bytes, 1) {
        let m = d.policy().model().clone();
        let obs = vec![0.5f32; usize::from(m.obs_dim)];
        for mode in [Mode::Greedy, Mode::Sampled] {
            if let Ok(out) = d.decide(&obs, mode) {
                for (i, a) in out.action().iter().enumerate() {
                    let (lo, hi) = (
                        m.action_low.value(i).unwrap(),
                        m.action_high.value(i).unwrap(),
                    );
                    assert!(*a >= lo && *a <= hi);
                }
            }
        }
    }
}

fn encoding() -> impl Strategy<Value = WeightEncoding> {
    prop::sample::select(WeightEncoding::ALL.to_vec())
}

/// The file of `m` with its weights stored as `w`.
fn narrow(m: &common::Owned, w: WeightEncoding) -> Vec<u8> {
    common::bytes_as(m, &Wiring::<F32Slice<'_>>::unknown(w))
}

/// A decoded policy's networks with every weight widened to the f32 value the target
/// multiplies by.
fn widened_model(policy: &Policy<'_>) -> common::Owned {
    let w = policy.weights();
    policy.model().map_dense(
        &|d: &Dense<F32Bytes<'_>>| Dense {
            weight: widened(d.weight.as_bytes(), w, d.bias.byte_len() / w.bias_bytes()),
            bias: widened_bias(d.bias.as_bytes(), w),
        },
        &owned,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    /// f16 and int8 weights are within their rounding of the originals: f16 to nearest
    /// (half an ulp, 2^-11 relative, or 2^-25 among the subnormals); int8 within half of
    /// the row's scale `max |w| / 127`; a narrow file's biases are halves. Everything
    /// else is kept exactly.
    #[test]
    fn narrow_weights_are_within_their_rounding(
        shape in shape(), seed in any::<u64>(), w in encoding(),
    ) {
        let m = common::random(&shape, seed);
        let bytes = narrow(&m, w);
        let policy = Policy::from_bytes(&bytes).unwrap();
        prop_assert_eq!(policy.weights(), w);
        let back = widened_model(&policy);
        let pairs = |a: &common::Owned, b: &common::Owned| -> Vec<(Vec<f32>, Vec<f32>, usize)> {
            let mut out = Vec::new();
            let mut push = |x: &Dense<Vec<f32>>, y: &Dense<Vec<f32>>| {
                out.push((x.weight.clone(), y.weight.clone(), x.bias.len()));
                for (b, q) in x.bias.iter().zip(&y.bias) {
                    let bound = match w {
                        WeightEncoding::F32 => 0.0,
                        _ => b.abs() * 2f32.powi(-11) + 2f32.powi(-25),
                    };
                    assert!((b - q).abs() <= bound, "bias {b} -> {q} ({w})");
                }
            };
            push(&a.actor.prev_projection, &b.actor.prev_projection);
            for (x, y) in a.actor.trunk.iter().zip(&b.actor.trunk) { push(x, y); }
            push(&a.actor.mean, &b.actor.mean);
            push(&a.actor.log_std, &b.actor.log_std);
            for (c, d) in a.critics().zip(b.critics()) {
                for (x, y) in c.trunk.iter().zip(&d.trunk) { push(x, y); }
                push(&c.output, &d.output);
            }
            out
        };
        for (orig, got, outputs) in pairs(&m, &back) {
            prop_assert_eq!(orig.len(), got.len());
            let inputs = orig.len() / outputs;
            for (j, (row, qrow)) in orig.chunks(inputs).zip(got.chunks(inputs)).enumerate() {
                let max = row.iter().fold(0f32, |a, v| a.max(v.abs()));
                for (v, q) in row.iter().zip(qrow) {
                    let bound = match w {
                        WeightEncoding::F32 => 0.0,
                        WeightEncoding::F16 => v.abs() * 2f32.powi(-11) + 2f32.powi(-25),
                        WeightEncoding::Int8 => max / 127.0 * 0.5 + max * 1e-6,
                    };
                    prop_assert!((v - q).abs() <= bound, "row {j}: {v} -> {q} ({w})");
                }
            }
        }
    }

    /// A narrow file decides as the f32 file of its widened weights: bit for bit for f16
    /// (the widening is exact and the sums are the same), within float rounding for int8
    /// (whose scale multiplies each row's sum, not each weight).
    #[test]
    fn narrow_files_decide_as_their_widened_f32_file(
        shape in shape(), seed in any::<u64>(), w in encoding(),
        obs in prop::collection::vec(-3.0f32..3.0, 6), steps in 1usize..4,
    ) {
        let bytes = narrow(&common::random(&shape, seed), w);
        let wide = common::bytes(&widened_model(&Policy::from_bytes(&bytes).unwrap()));
        let (mut a, mut b) = (Big::from_bytes(&bytes, seed).unwrap(), Big::from_bytes(&wide, seed).unwrap());
        let obs = &obs[..usize::from(shape.obs)];
        for _ in 0..steps {
            let (x, y) = (a.decide(obs, Mode::Greedy).unwrap(), b.decide(obs, Mode::Greedy).unwrap());
            if w == WeightEncoding::Int8 {
                let tol = |q: f32| 1e-4 * (1.0 + q.abs());
                prop_assert!((x.q_switch - y.q_switch).abs() < tol(y.q_switch));
                if x.switched != y.switched || x.q_repeat.is_nan() {
                    // a near-tie may go either way; the states differ from here on
                    prop_assert!((y.q_switch - y.q_repeat).abs() < 2.0 * tol(y.q_switch) || x.q_repeat.is_nan());
                    break;
                }
                for (p, q) in x.net_action().iter().zip(y.net_action()) {
                    prop_assert!((p - q).abs() < 1e-4);
                }
                // continue both from the same previous action
                let prev = y.net_action().to_vec();
                a.set_prev_action(&prev).unwrap();
            } else {
                prop_assert_eq!(x, y);
            }
        }
    }

    #[test]
    fn encode_decode_round_trip(shape in shape(), seed in any::<u64>()) {
        let m = common::random(&shape, seed);
        let bytes = common::bytes(&m);
        let policy = Policy::from_bytes(&bytes).unwrap();
        prop_assert_eq!(policy.model().map(&owned), m);
        prop_assert_eq!(policy.file_len(), bytes.len());
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let _ = Policy::from_bytes(&bytes);
        let mut framed = b"TAAC\x01".to_vec();
        framed.extend_from_slice(&bytes);
        decide_anything(&framed);
    }

    #[test]
    fn truncated_and_bit_flipped_files_are_errors(
        shape in shape(), seed in any::<u64>(), cut in any::<prop::sample::Index>(),
        flip in any::<prop::sample::Index>(), bit in 0u8..8,
    ) {
        let bytes = common::bytes(&common::random(&shape, seed));
        let n = cut.index(bytes.len());
        prop_assert!(Policy::from_bytes(&bytes[..n]).is_err());
        let mut flipped = bytes.clone();
        flipped[flip.index(bytes.len())] ^= 1 << bit;
        prop_assert!(Policy::from_bytes(&flipped).is_err());
    }

    /// With the checksum repaired, corruptions reach the payload decoder and validation.
    #[test]
    fn resealed_corruptions_never_panic(
        shape in shape(), seed in any::<u64>(), w in encoding(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        let mut bytes = narrow(&common::random(&shape, seed), w);
        let len = bytes.len();
        for (at, v) in edits {
            // keep magic and version, so the payload is what gets exercised
            let i = 5 + at.index(len - 9);
            bytes[i] = v;
        }
        reseal(&mut bytes);
        decide_anything(&bytes);
    }

    /// Greedy decisions match an f64 reference of the same networks.
    #[test]
    fn greedy_decisions_match_the_reference(
        shape in shape(), seed in any::<u64>(),
        obs in prop::collection::vec(-3.0f32..3.0, 6), steps in 1usize..4,
    ) {
        let m = common::random(&shape, seed);
        let bytes = common::bytes(&m);
        let mut d = Big::from_bytes(&bytes, seed).unwrap();
        let obs = &obs[..usize::from(shape.obs)];
        let mut prev = vec![0.0f64; usize::from(shape.act)];
        for _ in 0..steps {
            let (a_hat, q0, q1) = common::greedy_ref(&m, obs, &prev);
            let out = d.decide(obs, Mode::Greedy).unwrap();
            // micromath's tanh is within 1.1e-3 (the crate docs); libm's within an ulp
            let eps = if cfg!(feature = "micromath") { 5e-3 } else { 1e-4 };
            let tol = |x: f64| eps * (1.0 + x.abs());
            prop_assert!((f64::from(out.q_repeat) - q0).abs() < tol(q0), "{} vs {}", out.q_repeat, q0);
            prop_assert!((f64::from(out.q_switch) - q1).abs() < tol(q1), "{} vs {}", out.q_switch, q1);
            if (q1 - q0).abs() > tol(q0) + tol(q1) {
                prop_assert_eq!(out.switched, q1 > q0);
            }
            let chosen: Vec<f64> = if out.switched { a_hat } else { prev.clone() };
            for (got, want) in out.net_action().iter().zip(&chosen) {
                prop_assert!((f64::from(*got) - want).abs() < eps);
            }
            prev = out.net_action().iter().map(|v| f64::from(*v)).collect();
        }
    }

    /// Under the count rule, the decision takes the proposal and holds it for the count
    /// whose reference value is best (when the best is clear of the rest).
    #[test]
    fn count_decisions_match_the_reference(
        shape in shape(), seed in any::<u64>(),
        obs in prop::collection::vec(-3.0f32..3.0, 6),
    ) {
        let m = common::random_rule(&shape, seed, false);
        let bytes = common::bytes(&m);
        let mut d = Big::from_bytes(&bytes, seed).unwrap();
        let obs = &obs[..usize::from(shape.obs)];
        let (a_hat, _, _) = common::greedy_ref(&m, obs, &vec![0.0; usize::from(shape.act)]);
        let s = common::normalise_ref(&m, obs);
        let x: Vec<f64> = s.iter().chain(&a_hat).copied().collect();
        let q = common::critic_heads_ref(&m, &x);
        let eps = if cfg!(feature = "micromath") { 5e-3 } else { 1e-4 };
        let out = d.decide(obs, Mode::Greedy).unwrap();
        prop_assert!(out.switched && out.q_repeat.is_nan());
        for (got, want) in out.net_action().iter().zip(&a_hat) {
            prop_assert!((f64::from(*got) - want).abs() < eps);
        }
        let best = (0..3).fold(0, |b, k| if q[k] > q[b] { k } else { b });
        let clear = (0..3).all(|k| k == best || q[best] - q[k] > 2.0 * eps * (1.0 + q[k].abs()));
        if clear {
            prop_assert!((f64::from(out.q_switch) - q[best]).abs() < eps * (1.0 + q[best].abs()));
            for _ in 0..best {
                prop_assert!(!d.decide(obs, Mode::Greedy).unwrap().switched);
            }
            prop_assert!(d.decide(obs, Mode::Greedy).unwrap().switched);
        }
    }

    /// Under the gate rule, the actor's switch head decides and the three-part critics
    /// report, both as in the reference.
    #[test]
    fn gate_decisions_match_the_reference(
        shape in shape(), seed in any::<u64>(),
        obs in prop::collection::vec(-3.0f32..3.0, 6), steps in 1usize..4,
    ) {
        let m = common::random_rule(&shape, seed, true);
        let bytes = common::bytes(&m);
        let mut d = Big::from_bytes(&bytes, seed).unwrap();
        let obs = &obs[..usize::from(shape.obs)];
        let eps = if cfg!(feature = "micromath") { 5e-3 } else { 1e-4 };
        let tol = |x: f64| eps * (1.0 + x.abs());
        let mut prev = vec![0.0f64; usize::from(shape.act)];
        for _ in 0..steps {
            let (a_hat, _, _) = common::greedy_ref(&m, obs, &prev);
            let s = common::normalise_ref(&m, obs);
            let l = common::logits_ref(&m, &s, &prev);
            let x: Vec<f64> = s.iter().chain(&prev).chain(&a_hat).copied().collect();
            let q = common::critic_heads_ref(&m, &x);
            let out = d.decide(obs, Mode::Greedy).unwrap();
            prop_assert!((f64::from(out.q_repeat) - q[0]).abs() < tol(q[0]));
            prop_assert!((f64::from(out.q_switch) - q[1]).abs() < tol(q[1]));
            if (l[1] - l[0]).abs() > tol(l[0]) + tol(l[1]) {
                prop_assert_eq!(out.switched, l[1] > l[0]);
            }
            let chosen: Vec<f64> = if out.switched { a_hat } else { prev.clone() };
            for (got, want) in out.net_action().iter().zip(&chosen) {
                prop_assert!((f64::from(*got) - want).abs() < eps);
            }
            prev = out.net_action().iter().map(|v| f64::from(*v)).collect();
        }
    }

    /// Any finite observation gives a finite action within bounds, or a reported overflow.
    #[test]
    fn finite_observations_give_bounded_actions(
        shape in shape(), seed in any::<u64>(),
        obs in prop::collection::vec(prop::num::f32::NORMAL | prop::num::f32::ZERO | prop::num::f32::SUBNORMAL, 6),
        sampled in any::<bool>(),
    ) {
        let m = common::random(&shape, seed);
        let bytes = common::bytes(&m);
        let mut d = Big::from_bytes(&bytes, seed).unwrap();
        let mode = if sampled { Mode::Sampled } else { Mode::Greedy };
        match d.decide(&obs[..usize::from(shape.obs)], mode) {
            Ok(out) => {
                for ((a, lo), hi) in out.action().iter().zip(&m.action_low).zip(&m.action_high) {
                    prop_assert!(a.is_finite() && *a >= *lo && *a <= *hi, "{a} not in [{lo}, {hi}]");
                }
                for a in out.net_action() {
                    prop_assert!((-1.0..=1.0).contains(a));
                }
            }
            Err(e) => prop_assert_eq!(e, DecideError::NumericOverflow),
        }
    }
}
