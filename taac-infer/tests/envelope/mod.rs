//! The envelope of a policy file, for the tests of this crate that edit files byte by
//! byte (not shared with other crates: it needs this crate's own `postcard` and `crc`).
#![allow(dead_code)]

use taac_infer::format::{F32Bytes, Wiring};

/// A file's payload: where it starts and how long it is.
pub fn payload(file: &[u8]) -> (usize, usize) {
    let (len, rest) = postcard::take_from_bytes::<u32>(&file[5..]).expect("a length");
    (file.len() - rest.len(), len as usize)
}

/// Offset of the model in a version-5 file: after the envelope and the wiring.
pub fn model_start(file: &[u8]) -> usize {
    let (start, len) = payload(file);
    let body = &file[start..start + len];
    let (_, rest) = postcard::take_from_bytes::<Wiring<'_, F32Bytes<'_>>>(body).expect("a wiring");
    start + (body.len() - rest.len())
}

/// A version-5 file rewritten as `version` (2 to 4): the wiring removed, the payload
/// length and the version rewritten and the checksum recomputed. The weights must be f32.
pub fn as_version(file: &[u8], version: u16) -> Vec<u8> {
    let (start, len) = payload(file);
    let model = &file[model_start(file)..start + len];
    let mut out = b"TAAC".to_vec();
    let mut buf = [0u8; 5];
    out.extend_from_slice(postcard::to_slice(&version, &mut buf).unwrap());
    out.extend_from_slice(postcard::to_slice(&(model.len() as u32), &mut buf).unwrap());
    out.extend_from_slice(model);
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&out);
    out.extend(crc.to_le_bytes());
    out
}
