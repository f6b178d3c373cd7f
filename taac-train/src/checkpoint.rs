//! Checkpoints of a training run: every learned parameter, optimiser moment, normaliser
//! statistic, stored transition and the generator's state, written atomically and
//! durably, so that an interrupted run resumes from its last checkpoint and a crash
//! mid-write loses nothing; and read back trusting nothing in it.
//!
//! A checkpoint is binary ([`save_binary`], [`read_binary`]): the magic `TAACCKPT`, a
//! format version (u32), the payload's length (u64), the payload (the state in postcard:
//! f32 as its four bytes, lengths as varints; the replay holds its filled rows only) and
//! a CRC-32 (ISO-HDLC, as policy files) of everything before it, all little-endian. Its
//! structure is then compared with a fresh run's ([`same_shape`]). Checkpoints of
//! before it, JSON of the whole replay at full capacity (17 MB after 3 000 frames of
//! Pendulum), are still read ([`load`]-like, bounded), so older runs resume.
//!
//! An episode in progress at the checkpoint is not kept: a resumed run starts fresh
//! episodes, and the counts of frames and updates go on from the checkpoint.

use crate::error::Error;
use faer::Mat;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// `faer::Mat<f32>` as `(rows, cols, column-major values)`.
pub mod mat {
    use super::*;

    #[derive(Serialize, Deserialize)]
    struct Plain {
        rows: usize,
        cols: usize,
        data: Vec<f32>,
    }

    /// Serialises a matrix.
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S: Serializer>(m: &Mat<f32>, s: S) -> Result<S::Ok, S::Error> {
        let data = (0..m.ncols())
            .flat_map(|j| m.col_as_slice(j).to_vec())
            .collect();
        Plain {
            rows: m.nrows(),
            cols: m.ncols(),
            data,
        }
        .serialize(s)
    }

    /// Deserialises a matrix.
    ///
    /// # Errors
    /// The deserializer's, or a data length that does not match the shape.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Mat<f32>, D::Error> {
        let p = Plain::deserialize(d)?;
        if p.data.len() != p.rows * p.cols {
            return Err(serde::de::Error::custom(format!(
                "{}x{} matrix with {} values",
                p.rows,
                p.cols,
                p.data.len()
            )));
        }
        Ok(Mat::from_fn(p.rows, p.cols, |i, j| p.data[j * p.rows + i]))
    }
}

/// Writes `value` as JSON to `path` atomically and durably
/// ([`crate::rundir::write_atomically`]).
///
/// # Errors
/// Any I/O or serialisation error; `path` is then unchanged.
pub fn save<T: Serialize>(path: &std::path::Path, value: &T) -> Result<(), Error> {
    let text = serde_json::to_vec(value)
        .map_err(|e| Error::Internal(format!("cannot serialise the checkpoint: {e}")))?;
    crate::rundir::write_atomically(path, &text)
}

/// The first bytes of a binary checkpoint.
pub const MAGIC: &[u8; 8] = b"TAACCKPT";

/// The binary checkpoint's format version this build writes and reads.
pub const BINARY_VERSION: u32 = 1;

/// Magic, version and payload length.
const HEADER_BYTES: usize = 8 + 4 + 8;

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Writes `value` as a binary checkpoint to `path`, atomically and durably.
///
/// # Errors
/// Any I/O or serialisation error; `path` is then unchanged.
pub fn save_binary<T: Serialize>(path: &std::path::Path, value: &T) -> Result<(), Error> {
    let payload = postcard::to_allocvec(value)
        .map_err(|e| Error::Internal(format!("cannot serialise the checkpoint: {e}")))?;
    let mut bytes = Vec::with_capacity(HEADER_BYTES + payload.len() + 4);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&BINARY_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&payload);
    bytes.extend_from_slice(&CRC32.checksum(&bytes).to_le_bytes());
    crate::rundir::write_atomically(path, &bytes)
}

/// The encoded size of `value` in a binary checkpoint.
///
/// # Errors
/// The serialiser's.
pub fn binary_len<T: Serialize>(value: &T) -> Result<u64, Error> {
    postcard::experimental::serialized_size(value)
        .map(|n| (HEADER_BYTES + n + 4) as u64)
        .map_err(|e| Error::Internal(format!("cannot serialise the run's state: {e}")))
}

/// Reads the binary checkpoint at `path`, no larger than `max` bytes: its magic,
/// version, length and CRC, then the payload as a `T`, every byte of it.
///
/// # Errors
/// A message naming the file and what is wrong with it.
pub fn read_binary<T: for<'de> Deserialize<'de>>(
    path: &std::path::Path,
    max: u64,
) -> Result<T, Error> {
    let bytes = read_bounded(path, max)?;
    let bad = |why: String| not_this_runs(path, why);
    let Some((body, crc)) = bytes.split_last_chunk::<4>() else {
        return Err(bad(format!("{} bytes, too short", bytes.len())));
    };
    let Some((header, payload)) = body.split_first_chunk::<HEADER_BYTES>() else {
        return Err(bad(format!("{} bytes, too short", bytes.len())));
    };
    if &header[..8] != MAGIC {
        return Err(bad("it does not start with TAACCKPT".into()));
    }
    let version = u32::from_le_bytes([header[8], header[9], header[10], header[11]]);
    if version != BINARY_VERSION {
        return Err(bad(format!(
            "its format version is {version}; this build reads {BINARY_VERSION}"
        )));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&header[12..]);
    if u64::from_le_bytes(len) != payload.len() as u64 {
        return Err(bad(format!(
            "it declares {} payload bytes and holds {} (cut short?)",
            u64::from_le_bytes(len),
            payload.len()
        )));
    }
    if CRC32.checksum(body) != u32::from_le_bytes(*crc) {
        return Err(bad("its CRC does not match (corrupted)".into()));
    }
    match postcard::take_from_bytes::<T>(payload) {
        Ok((value, [])) => Ok(value),
        Ok((_, rest)) => Err(bad(format!("{} bytes after the state", rest.len()))),
        Err(e) => Err(bad(e.to_string())),
    }
}

/// Checks a state read from `path` against `fresh` (a just-built trainer's state, of the
/// same configuration), both without their bulk (the replay's rows, which the trainer
/// checks itself): the same structure, the same length for every array (every weight
/// matrix, bias and optimiser moment), the same value for every setting the
/// configuration fixes ([`FIXED`]), and finite numbers that fit in an `f32` where
/// `fresh` has a fraction.
///
/// # Errors
/// A message naming the file and the first place where it differs from `fresh`.
pub fn same_shape<F: Serialize, T: Serialize>(
    path: &std::path::Path,
    fresh: &F,
    found: &T,
) -> Result<(), Error> {
    let expected = serde_json::to_value(fresh)
        .map_err(|e| Error::Internal(format!("cannot serialise the run's state: {e}")))?;
    let found = serde_json::to_value(found)
        .map_err(|e| Error::Internal(format!("cannot serialise the checkpoint: {e}")))?;
    same_structure(&expected, &found, &mut String::from("checkpoint"))
        .map_err(|why| not_this_runs(path, why))
}

/// [`Error::BadFile`]: `path` is not a checkpoint of this run, because `why`.
pub(crate) fn not_this_runs(path: &std::path::Path, why: impl std::fmt::Display) -> Error {
    Error::BadFile(format!(
        "{} is not a checkpoint of this run: {why}",
        path.display()
    ))
}

/// Whether the file at `path` starts as a binary checkpoint (else it is taken for a
/// JSON one of an older build).
///
/// # Errors
/// An unreadable file, named.
pub fn is_binary(path: &std::path::Path) -> Result<bool, Error> {
    use std::io::Read;
    let mut start = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|f| f.take(8).read(&mut start))
        .map_err(|e| Error::io(format!("cannot read {}", path.display()), e))?;
    Ok(n > 0 && start[0] != b'{' && !start[..n].iter().all(u8::is_ascii_whitespace))
}

/// Reads a checkpoint written as JSON by builds before the binary format, no larger
/// than `max` bytes.
///
/// # Errors
/// An unreadable, oversized or malformed file, named.
pub fn read_json<T: for<'de> Deserialize<'de>>(
    path: &std::path::Path,
    max: u64,
) -> Result<T, Error> {
    let text = read_bounded(path, max)?;
    serde_json::from_slice(&text).map_err(|e| not_this_runs(path, e))
}

/// Reads a small JSON file written by [`save`] (a run's configuration or summary).
///
/// # Errors
/// An unreadable, oversized or malformed file, named.
pub fn load<T: for<'de> Deserialize<'de>>(path: &std::path::Path) -> Result<T, Error> {
    let text = read_bounded(path, SMALL_FILE_BYTES)?;
    serde_json::from_slice(&text)
        .map_err(|e| Error::BadFile(format!("{} is not valid: {e}", path.display())))
}

/// The largest configuration or summary [`load`] reads: far above any real one (a few
/// hundred bytes), far below what would hurt.
const SMALL_FILE_BYTES: u64 = 1 << 20;

/// Settings that a run's configuration determines and a checkpoint repeats: sizes of
/// matrices and buffers, and the optimisers' and normaliser's constants.
pub const FIXED: [&str; 11] = [
    "rows", "cols", "capacity", "obs_dim", "act_dim", "lr", "beta1", "beta2", "eps", "xi", "clip",
];

/// Lists whose length a run's state does not fix (the returns of the last few training
/// episodes): any short list of numbers will do.
pub const VARIABLE: [&str; 1] = ["recent_returns"];

/// `found` is a list of at most 1 000 finite numbers.
fn numbers(found: &serde_json::Value, at: &str) -> Result<(), String> {
    let ok = found.as_array().is_some_and(|a| {
        a.len() <= 1000 && a.iter().all(|x| x.as_f64().is_some_and(f64::is_finite))
    });
    if ok {
        Ok(())
    } else {
        Err(format!("{at} is not a short list of numbers"))
    }
}

/// Checks `found` against `expected` (see [`same_shape`]); `at` is the path so far.
fn same_structure(
    expected: &serde_json::Value,
    found: &serde_json::Value,
    at: &mut String,
) -> Result<(), String> {
    use serde_json::Value;
    match (expected, found) {
        (Value::Object(e), Value::Object(f)) => {
            if let Some(k) = f.keys().find(|k| !e.contains_key(*k)) {
                return Err(format!("{at} has `{k}`, which this run's has not"));
            }
            for (k, v) in e {
                // a missing field is one an older version did not write: its default
                // (or serde's error, if it has none) decides
                if let Some(w) = f.get(k) {
                    let len = at.len();
                    at.push('.');
                    at.push_str(k);
                    if VARIABLE.contains(&k.as_str()) {
                        numbers(w, at)?;
                        at.truncate(len);
                        continue;
                    }
                    same_structure(v, w, at)?;
                    if FIXED.contains(&k.as_str()) && v.is_number() && !same_number(v, w) {
                        return Err(format!(
                            "{at} is {}; this run's configuration says {}",
                            show(w),
                            show(v)
                        ));
                    }
                    at.truncate(len);
                }
            }
            Ok(())
        }
        (Value::Array(e), Value::Array(f)) => {
            if e.len() != f.len() {
                return Err(format!(
                    "{at} has {} entries where this run has {}",
                    f.len(),
                    e.len()
                ));
            }
            for (i, (v, w)) in e.iter().zip(f).enumerate() {
                let len = at.len();
                at.push_str(&format!("[{i}]"));
                same_structure(v, w, at)?;
                at.truncate(len);
            }
            Ok(())
        }
        (Value::Number(e), Value::Number(f)) => {
            let fits = f.as_f64().is_some_and(|x| (x as f32).is_finite());
            if e.is_f64() && !fits {
                return Err(format!("{at} is {f}, which no f32 holds"));
            }
            Ok(())
        }
        (Value::String(e), Value::String(f)) if e != f => {
            Err(format!("{at} is {f:?}; this run's is {e:?}"))
        }
        (Value::Null, Value::Null)
        | (Value::Bool(_), Value::Bool(_))
        | (Value::String(_), Value::String(_)) => Ok(()),
        // an integer where a fraction is expected is a valid JSON number for it
        (e, f) if std::mem::discriminant(e) != std::mem::discriminant(f) => Err(format!(
            "{at} is {}, where this run has {}",
            kind(f),
            kind(e)
        )),
        _ => Ok(()),
    }
}

/// Equal as integers, or as `f32` when either is a fraction: the fresh state's `f32`
/// settings come widened to `f64` (0.8999999761581421) where the file has the `f32`'s
/// shortest text (0.9).
fn same_number(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    match (a.as_u64(), b.as_u64()) {
        (Some(x), Some(y)) => x == y,
        _ => match (a.as_f64(), b.as_f64()) {
            (Some(x), Some(y)) => x as f32 == y as f32,
            _ => false,
        },
    }
}

/// A number as its `f32` prints, or as its integer.
fn show(v: &serde_json::Value) -> String {
    match (v.as_u64(), v.as_f64()) {
        (Some(i), _) => i.to_string(),
        (None, Some(x)) => (x as f32).to_string(),
        _ => v.to_string(),
    }
}

fn kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "a list",
        serde_json::Value::Object(_) => "an object",
    }
}

/// The bytes of `path`, refusing a file over `max` bytes before reading it (and reading
/// no more than `max` from anything that is not a regular file).
///
/// # Errors
/// An unreadable or oversized file, named.
pub fn read_bounded(path: &std::path::Path, max: u64) -> Result<Vec<u8>, Error> {
    use std::io::Read;
    let cannot = |e: std::io::Error| Error::io(format!("cannot read {}", path.display()), e);
    let file = std::fs::File::open(path).map_err(cannot)?;
    let too_big = || {
        Error::BadFile(format!(
            "{} is over {max} bytes, larger than any it can be",
            path.display()
        ))
    };
    if file.metadata().map_err(cannot)?.len() > max {
        return Err(too_big());
    }
    let mut bytes = Vec::new();
    file.take(max + 1).read_to_end(&mut bytes).map_err(cannot)?;
    if bytes.len() as u64 > max {
        return Err(too_big());
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn check(expected: serde_json::Value, found: serde_json::Value) -> Result<(), String> {
        same_structure(&expected, &found, &mut String::from("c"))
    }

    #[test]
    fn the_structure_must_match_and_names_where_it_does_not() {
        let fresh = json!({"w": {"rows": 2, "cols": 1, "data": [0.0, 0.0]}, "b": [0.0], "lr": 0.001, "t": 0});
        let ok = json!({"w": {"rows": 2, "cols": 1, "data": [0.5, -1]}, "b": [3.0], "lr": 0.001, "t": 9});
        assert_eq!(check(fresh.clone(), ok), Ok(()));
        let cases = [
            (json!({"b": []}), "c.b has 0 entries where this run has 1"),
            (
                json!({"w": {"rows": 1}}),
                "c.w.rows is 1; this run's configuration says 2",
            ),
            (
                json!({"lr": -0.001}),
                "c.lr is -0.001; this run's configuration says 0.001",
            ),
            (json!({"b": [1e39]}), "c.b[0] is 1e+39, which no f32 holds"),
            (
                json!({"b": [null]}),
                "c.b[0] is null, where this run has a number",
            ),
            (
                json!({"extra": 1}),
                "c has `extra`, which this run's has not",
            ),
            (
                json!({"w": [1]}),
                "c.w is a list, where this run has an object",
            ),
        ];
        for (found, message) in cases {
            assert_eq!(check(fresh.clone(), found).unwrap_err(), message);
        }
    }

    #[test]
    fn oversized_files_are_refused_unread() {
        let path = std::env::temp_dir().join(format!("taac-bounded-{}", std::process::id()));
        std::fs::write(&path, [b' '; 100]).unwrap();
        let err = read_bounded(&path, 99).unwrap_err();
        assert!(
            matches!(&err, Error::BadFile(m) if m.contains("over 99 bytes")),
            "{err}"
        );
        assert_eq!(read_bounded(&path, 100).unwrap().len(), 100);
        std::fs::remove_file(path).unwrap();
        if std::path::Path::new("/dev/zero").exists() {
            let e = read_bounded(std::path::Path::new("/dev/zero"), 1000)
                .unwrap_err()
                .to_string();
            assert!(e.contains("over 1000 bytes"), "{e}");
        }
    }
}
