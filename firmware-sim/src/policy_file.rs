//! Reading a policy file from disk without trusting it: the read stops at the length the
//! file's header declares, so `/dev/zero`, a 2 GB file of something else or a pipe that
//! never ends cost a few bytes, not the machine's memory.

use std::io::Read;
use std::path::Path;
use taac_infer::FormatError;
use taac_infer::format::{HEAD_BYTES, declared_len};

/// Why a policy file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// Its header, or its length against the header, is wrong.
    #[error("{0}")]
    Format(FormatError),
}

/// The bytes of the policy file at `path`, at most as many as its header declares (and
/// one more, so that trailing bytes on a stream are still seen): decode them with
/// [`taac_infer::Policy::from_bytes`].
///
/// # Errors
/// [`ReadError::Io`], or [`ReadError::Format`] for a header that is not a policy's
/// ([`FormatError::BadMagic`], [`FormatError::UnsupportedVersion`],
/// [`FormatError::Truncated`]) and for a regular file whose size differs from the
/// declared one ([`FormatError::Truncated`], [`FormatError::TrailingBytes`]).
pub fn read_policy(path: &Path) -> Result<Vec<u8>, ReadError> {
    let io = |source| ReadError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    let mut bytes = Vec::with_capacity(HEAD_BYTES);
    let mut reader = file.take(HEAD_BYTES as u64);
    reader.read_to_end(&mut bytes).map_err(io)?;
    let declared = declared_len(&bytes).map_err(ReadError::Format)?;
    if meta.is_file() {
        let size = meta.len();
        let declared = declared as u64;
        if size < declared {
            return Err(ReadError::Format(FormatError::Truncated));
        }
        if size > declared {
            let count = u32::try_from(size - declared).unwrap_or(u32::MAX);
            return Err(ReadError::Format(FormatError::TrailingBytes { count }));
        }
    }
    let mut reader = reader
        .into_inner()
        .take((declared + 1 - bytes.len()) as u64);
    reader.read_to_end(&mut bytes).map_err(io)?;
    Ok(bytes)
}

/// `bytes` (a policy file) as a C header defining `const uint8_t NAME[]` and
/// `NAME_LEN`, for firmware that has no file system: the array is the file, byte for
/// byte, to hand to `taac_decider_init` (`taac-c`) or `Decider::from_bytes` (host tools
/// only). `name` must be a C identifier ([`taac_infer::format::is_c_identifier`]).
pub fn c_array(bytes: &[u8], name: &str) -> String {
    use core::fmt::Write as _;
    let mut out = String::new();
    let guard = name.to_ascii_uppercase();
    let version = taac_infer::Policy::from_bytes(bytes).map_or(0, |p| p.version());
    let _ = writeln!(
        out,
        "/* A taac policy file as a C array: {} bytes, format version {version}. */",
        bytes.len()
    );
    let _ = writeln!(out, "#ifndef {guard}_H\n#define {guard}_H\n");
    let _ = writeln!(out, "#include <stddef.h>\n#include <stdint.h>\n");
    let _ = writeln!(out, "static const uint8_t {name}[{}] = {{", bytes.len());
    for line in bytes.chunks(12) {
        let cells: std::vec::Vec<String> = line.iter().map(|b| format!("0x{b:02x}")).collect();
        let _ = writeln!(out, "    {},", cells.join(", "));
    }
    let _ = writeln!(
        out,
        "}};\nstatic const size_t {name}_LEN = {};\n",
        bytes.len()
    );
    let _ = writeln!(out, "#endif /* {guard}_H */");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let path = std::env::temp_dir().join(format!("taac-read-{}-{name}", std::process::id()));
        std::fs::write(&path, bytes).unwrap();
        path
    }

    const TINY: &[u8] = include_bytes!("../../taac-infer/tests/data/tiny-v5.taac");

    #[test]
    fn a_valid_file_reads_whole() {
        let path = scratch("ok", TINY);
        assert_eq!(read_policy(&path).unwrap(), TINY);
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn sizes_other_than_the_declared_one_are_refused_before_reading() {
        let mut long = TINY.to_vec();
        long.extend_from_slice(&[0; 1000]);
        let path = scratch("long", &long);
        assert!(matches!(
            read_policy(&path),
            Err(ReadError::Format(FormatError::TrailingBytes {
                count: 1000
            }))
        ));
        let path2 = scratch("short", &TINY[..TINY.len() - 1]);
        assert!(matches!(
            read_policy(&path2),
            Err(ReadError::Format(FormatError::Truncated))
        ));
        for p in [path, path2] {
            std::fs::remove_file(p).unwrap();
        }
    }

    #[test]
    fn an_endless_stream_costs_its_header() {
        // /dev/zero: the magic is wrong after four bytes
        if Path::new("/dev/zero").exists() {
            assert!(matches!(
                read_policy(Path::new("/dev/zero")),
                Err(ReadError::Format(FormatError::BadMagic {
                    found: [0, 0, 0, 0]
                }))
            ));
        }
    }

    #[test]
    fn a_missing_file_names_itself() {
        let e = read_policy(Path::new("/nonexistent/p.taac")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("cannot read /nonexistent/p.taac: "),
            "{e}"
        );
    }
}
