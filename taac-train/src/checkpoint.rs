//! Checkpoints of a training run: every learned parameter, optimiser moment, normaliser
//! statistic, stored transition and the generator's state, as one JSON document written
//! atomically (a temporary file, then a rename), so that an interrupted run resumes
//! from its last checkpoint and a crash mid-write loses nothing.
//!
//! An episode in progress at the checkpoint is not kept: a resumed run starts fresh
//! episodes, and the counts of frames and updates go on from the checkpoint.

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

/// Writes `value` as JSON to `path` atomically.
///
/// # Errors
/// Any I/O or serialisation error; a half-written temporary file is removed.
pub fn save<T: Serialize>(path: &std::path::Path, value: &T) -> Result<(), String> {
    let text =
        serde_json::to_vec(value).map_err(|e| format!("cannot serialise the checkpoint: {e}"))?;
    crate::export::write_atomically(path, &text)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Reads a checkpoint written by [`save`].
///
/// # Errors
/// An unreadable or malformed file, named.
pub fn load<T: for<'de> Deserialize<'de>>(path: &std::path::Path) -> Result<T, String> {
    let text = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    serde_json::from_slice(&text)
        .map_err(|e| format!("{} is not a valid checkpoint: {e}", path.display()))
}
