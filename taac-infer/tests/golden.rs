//! The committed golden file pins the byte layout: if the encoding of the tiny model
//! changes, this fails until `FORMAT_VERSION` is bumped and a new golden file is added.
//!
//! Regenerate with `TAAC_BLESS=1 cargo test -p taac-infer --test golden` (only after a
//! version bump; the old files stay, as the record of what older versions wrote).

mod common;
mod envelope;

use taac_infer::format::{F32Slice, FORMAT_VERSION, MAGIC, WeightEncoding, Wiring};
use taac_infer::{Decider, Mode, Policy};

fn golden_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(format!("tiny-v{FORMAT_VERSION}.taac"))
}

#[test]
fn encoding_of_the_tiny_model_matches_the_golden_file() {
    let bytes = common::bytes(&common::tiny());
    let path = golden_path();
    if std::env::var_os("TAAC_BLESS").is_some() {
        std::fs::write(&path, &bytes).unwrap();
    }
    let golden = std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; a layout change needs a FORMAT_VERSION bump and a new golden file",
            path.display()
        )
    });
    assert_eq!(bytes, golden, "the layout changed: bump FORMAT_VERSION");
}

/// A golden file of one of the later rules, blessed like the tiny model's.
fn golden_rule(name: &str, model: &common::Owned) -> Vec<u8> {
    let bytes = common::bytes(model);
    let path = golden_path().with_file_name(format!("tiny-{name}-v{FORMAT_VERSION}.taac"));
    if std::env::var_os("TAAC_BLESS").is_some() {
        std::fs::write(&path, &bytes).unwrap();
    }
    let golden = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(bytes, golden, "the layout changed: bump FORMAT_VERSION");
    golden
}

/// The count rule's encoding: variant index 3, then the number of counts, as the last
/// bytes of the payload (`switching` is the model's last field).
#[test]
fn a_count_policy_matches_its_golden_file() {
    let golden = golden_rule("count", &common::counted());
    assert_eq!(golden[golden.len() - 6..golden.len() - 4], [3, 3]);
    let mut d = Decider::<2, 1, 2>::from_bytes(&golden, 0).unwrap();
    assert!(d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
    assert!(!d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
}

/// The gate rule's encoding: variant index 4, then its layer as any other (weight bytes
/// 16 and four f32, bias bytes 8 and two f32) ending the payload.
#[test]
fn a_gate_policy_matches_its_golden_file() {
    let golden = golden_rule("gate", &common::gated());
    let end = golden.len() - 4;
    assert_eq!(golden[end - 27..end - 24], [4, 16, 0]);
    assert_eq!(golden[end - 9], 8);
    let mut d = Decider::<2, 1, 2>::from_bytes(&golden, 0).unwrap();
    assert!(d.decide(&[3.0, 0.25], Mode::Greedy).unwrap().switched);
    assert!(!d.decide(&[1.0, -2.0], Mode::Greedy).unwrap().switched);
}

#[test]
fn golden_file_header_bytes() {
    let golden = std::fs::read(golden_path()).unwrap();
    assert_eq!(golden[..4], MAGIC);
    assert_eq!(golden[4], 5, "version 5 as a one-byte varint");
    // payload length varint, then the wiring (f32, nothing known: eleven bytes), then the
    // model's first fields: obs 2, act 1, hidden [2], activation ReLU, Some(norm).
    let (len, rest) = if golden[5] < 0x80 {
        (usize::from(golden[5]), &golden[6..])
    } else {
        (
            usize::from(golden[5] & 0x7f) | usize::from(golden[6]) << 7,
            &golden[7..],
        )
    };
    assert_eq!(rest.len(), len + 4, "payload then a 4-byte CRC");
    // weights tag 0, plant "", method "", period 0.0 (four bytes), no labels, no range
    assert_eq!(&rest[..11], &[0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(&rest[11..17], &[2, 1, 1, 2, 0, 1]);
}

#[test]
fn older_readable_files_decode_and_decide_the_same() {
    // version 4 is version 5's model without the wiring; versions 2 and 3 are version
    // 4's layout without the later Switching variants: all decode and decide alike
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let current = std::fs::read(golden_path()).unwrap();
    let decide = |bytes: &[u8]| {
        let mut d = Decider::<2, 1, 2>::from_bytes(bytes, 0).unwrap();
        d.decide(&[3.0, 0.25], Mode::Greedy).unwrap()
    };
    let v4 = std::fs::read(dir.join("tiny-v4.taac")).unwrap();
    assert_eq!(envelope::as_version(&current, 4), v4);
    for old in ["tiny-v2.taac", "tiny-v3.taac", "tiny-v4.taac"] {
        let old = std::fs::read(dir.join(old)).unwrap();
        assert_eq!(old[5..old.len() - 4], v4[5..v4.len() - 4]);
        assert_eq!(decide(&old), decide(&current));
        let policy = Policy::from_bytes(&old).unwrap();
        assert_eq!(policy.version(), old[4].into());
        assert!(policy.wiring().is_none());
        assert_eq!(policy.weights(), WeightEncoding::F32);
    }
    assert_eq!(
        Policy::from_bytes(&current).unwrap().version(),
        FORMAT_VERSION
    );
    // version 1 (before Model::switching) is refused
    let v1 = std::fs::read(dir.join("tiny-v1.taac")).unwrap();
    assert_eq!(
        Policy::from_bytes(&v1).unwrap_err(),
        taac_infer::FormatError::UnsupportedVersion { found: 1 }
    );
}

/// The tiny model with everything a file can say about its plant, its weights as `w`.
fn wired(w: WeightEncoding) -> Vec<u8> {
    let (low, high) = ([-1.2f32, f32::NEG_INFINITY], [0.6f32, f32::INFINITY]);
    let wiring = Wiring {
        weights: w,
        plant: "tiny",
        method: "taac",
        control_period: 0.05,
        observations: "position (m)\nvelocity (m/s)",
        observation_low: F32Slice(&low),
        observation_high: F32Slice(&high),
        actions: "force (N)",
    };
    common::bytes_as(&common::tiny(), &wiring)
}

/// The golden f16 and int8 files: the tiny model's weights (0, 1, -1, 2, 0.5) are
/// halves exactly, so the f16 file decides bit for bit as the f32 one; in int8 a row's
/// largest weight is `127 * (max / 127)` rounded to f32, within an ulp of it.
#[test]
fn narrow_weights_match_their_golden_files_and_decide_as_f32() {
    let f32_file = std::fs::read(golden_path()).unwrap();
    let reference = {
        let mut d = Decider::<2, 1, 2>::from_bytes(&f32_file, 0).unwrap();
        d.decide(&[3.0, 0.25], Mode::Greedy).unwrap()
    };
    for (w, name) in [(WeightEncoding::F16, "f16"), (WeightEncoding::Int8, "int8")] {
        let bytes = wired(w);
        let path = golden_path().with_file_name(format!("tiny-{name}-v{FORMAT_VERSION}.taac"));
        if std::env::var_os("TAAC_BLESS").is_some() {
            std::fs::write(&path, &bytes).unwrap();
        }
        let golden = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            bytes, golden,
            "the {name} layout changed: bump FORMAT_VERSION"
        );
        let policy = Policy::from_bytes(&golden).unwrap();
        assert_eq!(policy.weights(), w);
        let wiring = policy.wiring().unwrap();
        assert_eq!((wiring.plant, wiring.method), ("tiny", "taac"));
        assert_eq!(wiring.control_period, 0.05);
        assert_eq!(
            wiring.observation_labels().collect::<Vec<_>>(),
            ["position (m)", "velocity (m/s)"]
        );
        assert_eq!(wiring.action_labels().collect::<Vec<_>>(), ["force (N)"]);
        assert_eq!(
            wiring.observation_high.iter().collect::<Vec<_>>(),
            [0.6, f32::INFINITY]
        );
        // the same parameters and work as the f32 file, in fewer bytes
        let f32_policy = Policy::from_bytes(&f32_file).unwrap();
        assert_eq!(policy.parameter_count(), f32_policy.parameter_count());
        assert_eq!(
            policy.multiply_adds_per_decision(),
            f32_policy.multiply_adds_per_decision()
        );
        let mut d = Decider::<2, 1, 2>::new(policy, 0).unwrap();
        let out = d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
        assert_eq!(out.switched, reference.switched);
        let (got, want) = (out.action()[0], reference.action()[0]);
        match w {
            WeightEncoding::F16 => assert_eq!(got.to_bits(), want.to_bits()),
            _ => assert!((got - want).abs() < 1e-5, "{name}: {got} vs {want}"),
        }
    }
}

#[test]
fn golden_file_decides_as_computed_by_hand() {
    let golden = std::fs::read(golden_path()).unwrap();
    let policy = Policy::from_bytes(&golden).unwrap();
    assert_eq!(policy.model().obs_dim, 2);
    assert_eq!(policy.file_len(), golden.len());
    assert_eq!(
        policy.parameter_count(),
        2 + 2 + 8 + 2 + 2 + 1 + 2 + 1 + 2 * (6 + 2 + 2 + 1)
    );
    // actor weights once (projection 2, trunk 8, heads 2 + 2), both replicas' weights
    // (trunk 6, output 2) twice
    assert_eq!(policy.multiply_adds_per_decision(), 14 + 2 * 2 * 8);
    let mut d = Decider::<2, 1, 2>::new(policy, 0).unwrap();
    let out = d.decide(&[3.0, 0.25], Mode::Greedy).unwrap();
    assert!(out.switched);
    // micromath's tanh is within 1.1e-3, times the bounds' half-range of 5
    let tol = if cfg!(feature = "micromath") {
        6e-3
    } else {
        1e-5
    };
    assert!((out.action()[0] - 9.241_418).abs() < tol);
}
