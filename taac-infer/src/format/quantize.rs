//! Host side of the f16 and int8 encodings (feature `std`): a model's weights converted
//! to a [`WeightEncoding`], and back to the exact values a target multiplies by.

use std::vec::Vec;

use super::model::{Dense, Model};
use super::tensor::{F32Bytes, Floats};
use super::wiring::{WeightEncoding, Wiring};
use crate::error::FormatError;

/// A model whose every tensor is owned bytes as a file stores them: `f32` little-endian,
/// except the weight matrices, which are in the encoding they were quantised to. View it
/// for [`super::encode`] with `model.map(&|b| F32Bytes::new(b))`.
pub type Owned = Model<Vec<u8>>;

/// `model` with its layers stored as `weights` (weight matrices, and biases as halves
/// for the narrow encodings) and every other tensor as `f32`.
///
/// f16 rounds to nearest, ties to even; a weight beyond f16's range (65 504) becomes
/// infinite, which [`super::encode`] then refuses naming the tensor and the index. int8 is
/// symmetric per output channel: row `j`'s scale is `max_i |w_ji| / 127` (0 for a row of
/// zeros) and each weight `round(w / scale)`, so the largest weight of every row is exact
/// in magnitude and every other is within half a scale.
pub fn quantize<T: Floats>(model: &Model<T>, weights: WeightEncoding) -> Owned {
    model.map_dense(
        &|d: &Dense<T>| Dense {
            weight: encode_weights(&d.weight, weights, d.bias.len()),
            bias: encode_weights(&d.bias, weights.bias_encoding(), 1),
        },
        &f32_bytes,
    )
}

/// A weight matrix of `outputs` rows widened back to `f32`: the values the target's
/// forward pass multiplies by (an int8 weight is `scale * q`, rounded once to `f32`).
pub fn widened(weight: &[u8], weights: WeightEncoding, outputs: usize) -> Vec<f32> {
    match weights {
        WeightEncoding::F32 => weight
            .as_chunks::<4>()
            .0
            .iter()
            .map(|b| f32::from_le_bytes(*b))
            .collect(),
        WeightEncoding::F16 => weight
            .as_chunks::<2>()
            .0
            .iter()
            .map(|b| crate::kernel::f16_to_f32(u16::from_le_bytes(*b)))
            .collect(),
        WeightEncoding::Int8 => {
            let row = weight.len().checked_div(outputs).unwrap_or(0);
            weight
                .chunks_exact(row.max(1))
                .flat_map(|r| {
                    let (scale, q) = r.split_first_chunk::<4>().unwrap_or((&[0; 4], &[]));
                    let scale = f32::from_le_bytes(*scale);
                    q.iter().map(move |&b| scale * f32::from(b as i8))
                })
                .collect()
        }
    }
}

/// The policy file of `model` (f32 weights) with its weights stored as
/// `wiring.weights`: [`quantize`], then [`super::encode_to_vec`].
///
/// # Errors
/// As [`super::encode`]; a weight beyond f16's range is [`FormatError::NonFinite`].
pub fn encode_quantized<T: Floats>(
    model: &Model<T>,
    wiring: &Wiring<'_, T>,
) -> Result<Vec<u8>, FormatError> {
    let model = quantize(model, wiring.weights);
    let (low, high) = (
        f32_bytes(&wiring.observation_low),
        f32_bytes(&wiring.observation_high),
    );
    let wiring = Wiring {
        observation_low: F32Bytes::new(&low),
        observation_high: F32Bytes::new(&high),
        weights: wiring.weights,
        plant: wiring.plant,
        method: wiring.method,
        control_period: wiring.control_period,
        observations: wiring.observations,
        actions: wiring.actions,
    };
    super::encode_to_vec(&model.map(&|b: &Vec<u8>| F32Bytes::new(b)), &wiring)
}

/// A layer's biases widened back to `f32` (a narrow file stores them as halves).
pub fn widened_bias(bias: &[u8], weights: WeightEncoding) -> Vec<f32> {
    widened(bias, weights.bias_encoding(), 1)
}

fn f32_bytes<T: Floats>(values: &T) -> Vec<u8> {
    values.raw().collect()
}

fn encode_weights<T: Floats>(weight: &T, weights: WeightEncoding, outputs: usize) -> Vec<u8> {
    let values: Vec<f32> = weight.values().collect();
    match weights {
        WeightEncoding::F32 => f32_bytes(weight),
        WeightEncoding::F16 => values
            .iter()
            .flat_map(|&v| half::f16::from_f32(v).to_bits().to_le_bytes())
            .collect(),
        WeightEncoding::Int8 => {
            let inputs = values.len().checked_div(outputs).unwrap_or(0);
            let mut out = Vec::with_capacity(outputs * weights.row_bytes(inputs));
            for row in values.chunks_exact(inputs.max(1)).take(outputs) {
                let max = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                let scale = max / 127.0;
                out.extend_from_slice(&scale.to_le_bytes());
                out.extend(row.iter().map(|&v| {
                    let q = if scale > 0.0 {
                        (v / scale).round()
                    } else {
                        0.0
                    };
                    q.clamp(-127.0, 127.0) as i8 as u8
                }));
            }
            out
        }
    }
}
