//! Every malformed input is a typed error that names what is wrong.

mod common;
mod envelope;

use taac_infer::error::{Dim, Field, Layer, Net, Param, Tensor};
use taac_infer::format::{
    F32Slice, FORMAT_VERSION, WeightEncoding, Wiring, encode, encode_to_vec, encoded_len,
};

/// Nothing said about the plant, f32 weights.
fn f32_unknown() -> Wiring<'static, F32Slice<'static>> {
    Wiring::unknown(WeightEncoding::F32)
}
use taac_infer::{Decider, FormatError, Policy};

/// Recomputes the trailing CRC, so that a deliberate corruption reaches the payload checks.
pub fn reseal(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

fn tiny_bytes() -> Vec<u8> {
    common::bytes(&common::tiny())
}

#[test]
fn truncated_at_every_length() {
    let bytes = tiny_bytes();
    for n in 0..bytes.len() {
        let err = Policy::from_bytes(&bytes[..n]).unwrap_err();
        assert!(
            matches!(err, FormatError::Truncated | FormatError::Checksum { .. }),
            "prefix {n}: {err:?}"
        );
    }
    assert_eq!(Policy::from_bytes(&bytes[..3]), Err(FormatError::Truncated));
    assert_eq!(
        Policy::from_bytes(&bytes[..bytes.len() - 1]),
        Err(FormatError::Truncated)
    );
}

#[test]
fn bad_magic() {
    let mut bytes = tiny_bytes();
    bytes[0] = b'X';
    assert_eq!(
        Policy::from_bytes(&bytes),
        Err(FormatError::BadMagic { found: *b"XAAC" })
    );
}

#[test]
fn unsupported_version_is_reported_before_anything_else() {
    let mut bytes = tiny_bytes();
    bytes[4] = 9;
    let err = Policy::from_bytes(&bytes).unwrap_err();
    assert_eq!(err, FormatError::UnsupportedVersion { found: 9 });
    assert_eq!(
        err.to_string(),
        format!(
            "unsupported policy format version 9 (this build reads versions 2 to {FORMAT_VERSION})"
        )
    );
}

#[test]
fn checksum_and_trailing_bytes() {
    let mut bytes = tiny_bytes();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    assert!(matches!(
        Policy::from_bytes(&bytes),
        Err(FormatError::Checksum { .. })
    ));
    let mut bytes = tiny_bytes();
    bytes.extend_from_slice(&[0, 0]);
    assert_eq!(
        Policy::from_bytes(&bytes),
        Err(FormatError::TrailingBytes { count: 2 })
    );
}

#[test]
fn non_finite_weight_names_the_tensor_and_index() {
    let mut m = common::tiny();
    m.critic2.as_mut().unwrap().trunk[0].weight[4] = f32::NAN;
    let expected = FormatError::NonFinite {
        tensor: Tensor {
            net: Net::Critic(1),
            layer: Layer::Hidden(0),
            param: Param::Weight,
        },
        index: 4,
    };
    // the encoder refuses it ...
    assert_eq!(
        encode_to_vec(&common::view(&m), &f32_unknown()),
        Err(expected)
    );
    // ... and so does the decoder, for a file written by something else.
    let mut bytes = tiny_bytes();
    let at = offset_after(&bytes, &[1.0f32, 0.0, 2.0, 0.0]);
    bytes[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    reseal(&mut bytes);
    let err = Policy::from_bytes(&bytes).unwrap_err();
    assert_eq!(err, expected);
    assert_eq!(
        err.to_string(),
        "critic 1 hidden layer 0 weight value 4 is not finite"
    );
}

/// Offset just past the last occurrence of `before` (here: element 4 of critic 2's
/// first weight matrix, found by the values that precede it).
fn offset_after(bytes: &[u8], before: &[f32]) -> usize {
    let pat: Vec<u8> = before.iter().flat_map(|v| v.to_le_bytes()).collect();
    let pos = bytes.windows(pat.len()).rposition(|w| w == pat).unwrap();
    pos + pat.len()
}

#[test]
fn length_mismatch_names_the_tensor() {
    let mut m = common::tiny();
    m.actor.mean.bias.push(0.0);
    let err = encode_to_vec(&common::view(&m), &f32_unknown()).unwrap_err();
    assert_eq!(
        err,
        FormatError::LengthMismatch {
            tensor: Tensor {
                net: Net::Actor,
                layer: Layer::MeanHead,
                param: Param::Bias
            },
            expected_bytes: 4,
            found_bytes: 8
        }
    );
    assert_eq!(
        err.to_string(),
        "actor mean head bias is 8 bytes, expected 4"
    );
}

#[test]
fn a_tensor_of_odd_byte_length_is_a_length_mismatch() {
    // Rewrite the first tensor's length prefix (obs mean: 8 bytes) to 7 and drop a byte.
    let bytes = tiny_bytes();
    let payload_start = envelope::model_start(&bytes); // envelope 7 (payload length 2), wiring 11
    assert_eq!(payload_start, 7 + 11);
    assert_eq!(
        &bytes[payload_start..payload_start + 7],
        &[2, 1, 1, 2, 0, 1, 8]
    );
    let mut b = bytes[..payload_start + 6].to_vec();
    b.push(7);
    b.extend_from_slice(&bytes[payload_start + 7..payload_start + 14]);
    b.extend_from_slice(&bytes[payload_start + 15..]);
    let len = b.len() - 7 - 4;
    b[5] = (len & 0x7f) as u8 | 0x80;
    b[6] = (len >> 7) as u8;
    reseal(&mut b);
    assert_eq!(
        Policy::from_bytes(&b),
        Err(FormatError::LengthMismatch {
            tensor: Tensor {
                net: Net::Header,
                layer: Layer::ObsMean,
                param: Param::Values
            },
            expected_bytes: 8,
            found_bytes: 7
        })
    );
}

#[test]
fn dims_over_capacity() {
    let mut shape = common::Shape::mcc(8);
    shape.hidden = vec![8; 4];
    let ok = common::bytes(&common::random(&shape, 1));
    // four layers is the format's maximum; five cannot even be encoded by this build,
    // so write the depth field by hand.
    let policy = Policy::from_bytes(&ok).unwrap();
    assert_eq!(policy.model().depth(), 4);
    let mut bytes = ok.clone();
    let at = envelope::model_start(&ok) + 2; // model: obs (1 byte), act (1 byte), then the hidden count
    assert_eq!(bytes[at], 4);
    bytes[at] = 5;
    reseal(&mut bytes);
    assert_eq!(
        Policy::from_bytes(&bytes),
        Err(FormatError::OverCapacity {
            dim: Dim::Depth,
            capacity: 4,
            found: 5
        })
    );
    let err = Decider::<2, 1, 4>::from_bytes(&ok, 0).unwrap_err();
    assert_eq!(
        err,
        FormatError::OverCapacity {
            dim: Dim::Hidden(0),
            capacity: 4,
            found: 8
        }
    );
    let err = Decider::<1, 1, 8>::from_bytes(&ok, 0).unwrap_err();
    assert_eq!(
        err,
        FormatError::OverCapacity {
            dim: Dim::Obs,
            capacity: 1,
            found: 2
        }
    );
}

#[test]
fn invalid_scalars_are_refused_by_the_encoder() {
    type Corrupt = fn(&mut common::Owned);
    let cases: [(Corrupt, Field); 6] = [
        (|m| m.switch_alpha = 0.0, Field::SwitchAlpha),
        (|m| m.switch_alpha = f32::NAN, Field::SwitchAlpha),
        (|m| m.log_std_min = 3.0, Field::LogStdRange),
        (|m| m.action_high[0] = 0.0, Field::ActionBounds(0)),
        (
            |m| m.obs_norm.as_mut().unwrap().std[1] = 0.0,
            Field::ObsStd(1),
        ),
        (|m| m.obs_dim = 0, Field::ZeroDim(Dim::Obs)),
    ];
    for (corrupt, field) in cases {
        let mut m = common::tiny();
        corrupt(&mut m);
        assert_eq!(
            encode_to_vec(&common::view(&m), &f32_unknown()),
            Err(FormatError::InvalidValue { field })
        );
    }
}

#[test]
fn layer_count_must_match_the_header() {
    let mut m = common::tiny();
    m.critic.trunk.push(m.critic.trunk[0].clone()).unwrap();
    assert_eq!(
        encode_to_vec(&common::view(&m), &f32_unknown()),
        Err(FormatError::LayerCount {
            net: Net::Critic(0),
            expected: 1,
            found: 2
        })
    );
}

#[test]
fn encoder_reports_the_size_it_needs() {
    let m = common::tiny();
    let v = common::view(&m);
    let needed = encoded_len(&v, &f32_unknown()).unwrap();
    let mut small = vec![0u8; needed - 1];
    assert_eq!(
        encode(&v, &f32_unknown(), &mut small),
        Err(FormatError::BufferTooSmall {
            needed: needed as u32
        })
    );
    let mut big = vec![0u8; needed + 10];
    assert_eq!(encode(&v, &f32_unknown(), &mut big), Ok(needed));
    assert_eq!(&big[..needed], &tiny_bytes()[..]);
}

#[test]
fn malformed_payload() {
    // activation tag 7 does not exist
    let mut bytes = tiny_bytes();
    let at = envelope::model_start(&bytes) + 4;
    assert_eq!(bytes[at], 0);
    bytes[at] = 7;
    reseal(&mut bytes);
    assert_eq!(Policy::from_bytes(&bytes), Err(FormatError::Malformed));
}

#[test]
fn a_header_older_than_its_switching_rule_is_refused() {
    use taac_infer::format::Switching;
    // each rule written in each older version's layout (no wiring) and labelled as it
    let rule = |s: Switching<Vec<f32>>| {
        let mut m = common::tiny();
        m.switching = s;
        m
    };
    for (m, since) in [
        (rule(Switching::Hold(3)), 3u16),
        (common::counted(), 4),
        (common::gated(), 4),
        (rule(Switching::Always), 2),
    ] {
        let good = common::bytes(&m);
        for version in 2..FORMAT_VERSION {
            let bytes = envelope::as_version(&good, version);
            let result = Policy::from_bytes(&bytes);
            if version >= since {
                assert!(
                    result.is_ok(),
                    "v{version} holds rule of v{since}: {result:?}"
                );
            } else {
                let err = result.unwrap_err();
                assert_eq!(
                    err,
                    FormatError::InvalidValue {
                        field: Field::SwitchingVersion {
                            file: version,
                            needs: since
                        }
                    }
                );
                assert_eq!(
                    err.to_string(),
                    format!(
                        "invalid value: a version-{version} file with a switching rule of version {since} and later"
                    )
                );
            }
        }
    }
}
