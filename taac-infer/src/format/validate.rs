//! Structural and numerical checks of a [`Model`], shared by the encoder and the decoder
//! so that a file the trainer writes is exactly a file the target accepts.
//!
//! After [`validate`] returns `Ok`, every tensor has the length its dimensions call for,
//! every value is finite, and the scalars are in range; the forward passes rely on this
//! and need no further checks.

use super::model::{Critic, Dense, MAX_HOLD_COUNTS, Model, Switching};
use super::tensor::Floats;
use super::wiring::WeightEncoding;
use crate::error::{Dim, Field, FormatError, Layer, Net, Param, Tensor};

/// Checks `model`, whose weight matrices are stored as `weights` (every other tensor is
/// `f32`); see the module docs for what `Ok` guarantees.
///
/// # Errors
/// The first problem found, in file order.
pub fn validate<T: Floats>(model: &Model<T>, weights: WeightEncoding) -> Result<(), FormatError> {
    let model = Checked { model, weights };
    model.check()
}

/// A model with the encoding its weights are checked in.
struct Checked<'m, T> {
    model: &'m Model<T>,
    weights: WeightEncoding,
}

impl<T: Floats> Checked<'_, T> {
    fn check(&self) -> Result<(), FormatError> {
        let model = self.model;
        let obs = usize::from(model.obs_dim);
        let act = usize::from(model.act_dim);
        nonzero(obs, Dim::Obs)?;
        nonzero(act, Dim::Act)?;
        for (i, &h) in model.hidden.iter().enumerate() {
            nonzero(usize::from(h), Dim::Hidden(layer_index(i)))?;
        }
        if model.hidden.is_empty() {
            return Err(FormatError::InvalidValue {
                field: Field::ZeroDim(Dim::Depth),
            });
        }
        let header = |layer| Tensor {
            net: Net::Header,
            layer,
            param: Param::Values,
        };
        if let Some(norm) = &model.obs_norm {
            vector(&norm.mean, obs, header(Layer::ObsMean))?;
            vector(&norm.std, obs, header(Layer::ObsStd))?;
            if let Some(i) = norm.std.values().position(|s| s <= 0.0) {
                return Err(invalid(Field::ObsStd(i as u16)));
            }
        }
        vector(&model.action_low, act, header(Layer::ActionLow))?;
        vector(&model.action_high, act, header(Layer::ActionHigh))?;
        for i in 0..act {
            let (lo, hi) = (model.action_low.value(i), model.action_high.value(i));
            if !matches!((lo, hi), (Some(lo), Some(hi)) if lo < hi && (hi - lo).is_finite()) {
                return Err(invalid(Field::ActionBounds(i as u16)));
            }
        }
        let ls_ok = model.log_std_min.is_finite()
            && model.log_std_max.is_finite()
            && model.log_std_min <= model.log_std_max;
        if !ls_ok {
            return Err(invalid(Field::LogStdRange));
        }
        if !(model.switch_alpha.is_finite() && model.switch_alpha > 0.0) {
            return Err(invalid(Field::SwitchAlpha));
        }
        match model.switching {
            Switching::Hold(0) => return Err(invalid(Field::HoldTicks)),
            Switching::Count(n) if n == 0 || usize::from(n) > MAX_HOLD_COUNTS => {
                return Err(invalid(Field::HoldCounts(n)));
            }
            _ => {}
        }

        let actor = &model.actor;
        self.dense(
            &actor.prev_projection,
            act,
            obs,
            Net::Actor,
            Layer::PrevProjection,
        )?;
        let last = self.trunk(&actor.trunk, 2 * obs, Net::Actor)?;
        self.dense(&actor.mean, last, act, Net::Actor, Layer::MeanHead)?;
        self.dense(&actor.log_std, last, act, Net::Actor, Layer::LogStdHead)?;
        if let Switching::Gate(gate) = &model.switching {
            self.dense(gate, last, 2, Net::Actor, Layer::GateHead)?;
        }
        for (i, critic) in model.critics().enumerate() {
            self.critic_net(critic, Net::Critic(i as u8))?;
        }
        Ok(())
    }

    fn critic_net(&self, critic: &Critic<T>, net: Net) -> Result<(), FormatError> {
        let model = self.model;
        let inputs = model
            .switching
            .critic_inputs(usize::from(model.obs_dim), usize::from(model.act_dim));
        let last = self.trunk(&critic.trunk, inputs, net)?;
        let outputs = model.switching.critic_outputs();
        self.dense(&critic.output, last, outputs, net, Layer::Output)
    }

    /// Checks a trunk against the model's hidden sizes; returns the width of its last layer.
    fn trunk(&self, layers: &[Dense<T>], inputs: usize, net: Net) -> Result<usize, FormatError> {
        let model = self.model;
        if layers.len() != model.hidden.len() {
            return Err(FormatError::LayerCount {
                net,
                expected: layer_index(model.hidden.len()),
                found: layer_index(layers.len()),
            });
        }
        let mut width = inputs;
        for (i, (layer, &out)) in layers.iter().zip(model.hidden.iter()).enumerate() {
            let out = usize::from(out);
            self.dense(layer, width, out, net, Layer::Hidden(layer_index(i)))?;
            width = out;
        }
        Ok(width)
    }

    fn dense(
        &self,
        layer: &Dense<T>,
        inputs: usize,
        outputs: usize,
        net: Net,
        kind: Layer,
    ) -> Result<(), FormatError> {
        let id = |param| Tensor {
            net,
            layer: kind,
            param,
        };
        match self.weights {
            WeightEncoding::F32 => vector(&layer.weight, inputs * outputs, id(Param::Weight))?,
            encoding => narrow(&layer.weight, encoding, inputs, outputs, id(Param::Weight))?,
        }
        match self.weights {
            WeightEncoding::F32 => vector(&layer.bias, outputs, id(Param::Bias)),
            _ => halves(&layer.bias, outputs, id(Param::Bias)),
        }
    }
}

/// Length and finiteness of a weight matrix stored as f16 or int8 (see
/// [`WeightEncoding`]): a half with an all-ones exponent is not finite; an int8 row's
/// scale must be finite and not negative (any byte is a valid weight).
fn narrow<T: Floats>(
    weight: &T,
    encoding: WeightEncoding,
    inputs: usize,
    outputs: usize,
    tensor: Tensor,
) -> Result<(), FormatError> {
    sized(
        weight,
        encoding.row_bytes(inputs) as u64 * outputs as u64,
        tensor,
    )?;
    let mut bytes = weight.raw();
    match encoding {
        WeightEncoding::F16 => finite_halves(bytes, tensor)?,
        _ => {
            for r in 0..outputs {
                let mut scale = [0u8; 4];
                for b in &mut scale {
                    *b = bytes.next().unwrap_or(0);
                }
                let scale = f32::from_le_bytes(scale);
                let row_id = u32::try_from(r).unwrap_or(u32::MAX);
                if !scale.is_finite() {
                    let index = row_id.saturating_mul(u32::try_from(inputs).unwrap_or(u32::MAX));
                    return Err(FormatError::NonFinite { tensor, index });
                }
                if scale < 0.0 {
                    return Err(invalid(Field::WeightScale {
                        tensor,
                        row: row_id,
                    }));
                }
                if let Some(last) = inputs.checked_sub(1) {
                    let _ = bytes.nth(last);
                }
            }
        }
    }
    Ok(())
}

/// Length and finiteness of a tensor of `expected` halves (a narrow file's biases).
fn halves<T: Floats>(values: &T, expected: usize, tensor: Tensor) -> Result<(), FormatError> {
    sized(values, expected as u64 * 2, tensor)?;
    finite_halves(values.raw(), tensor)
}

/// `LengthMismatch` unless `values` is `expected_bytes` long.
pub(crate) fn sized<T: Floats>(
    values: &T,
    expected_bytes: u64,
    tensor: Tensor,
) -> Result<(), FormatError> {
    let found_bytes = values.byte_len() as u64;
    if found_bytes == expected_bytes {
        Ok(())
    } else {
        Err(FormatError::LengthMismatch {
            tensor,
            expected_bytes,
            found_bytes,
        })
    }
}

/// No half among `bytes` (little-endian pairs) has an all-ones exponent.
fn finite_halves(mut bytes: impl Iterator<Item = u8>, tensor: Tensor) -> Result<(), FormatError> {
    let mut index = 0u32;
    while let (Some(lo), Some(hi)) = (bytes.next(), bytes.next()) {
        if u16::from_le_bytes([lo, hi]) & 0x7c00 == 0x7c00 {
            return Err(FormatError::NonFinite { tensor, index });
        }
        index += 1;
    }
    Ok(())
}

/// Length and finiteness of one tensor.
fn vector<T: Floats>(values: &T, expected: usize, tensor: Tensor) -> Result<(), FormatError> {
    sized(values, expected as u64 * 4, tensor)?;
    match values.values().position(|v| !v.is_finite()) {
        Some(i) => Err(FormatError::NonFinite {
            tensor,
            index: i as u32,
        }),
        None => Ok(()),
    }
}

fn nonzero(value: usize, dim: Dim) -> Result<(), FormatError> {
    if value == 0 {
        Err(invalid(Field::ZeroDim(dim)))
    } else {
        Ok(())
    }
}

fn invalid(field: Field) -> FormatError {
    FormatError::InvalidValue { field }
}

/// Layer indices are below [`super::MAX_HIDDEN_LAYERS`], so they fit a `u8`.
fn layer_index(i: usize) -> u8 {
    i as u8
}
