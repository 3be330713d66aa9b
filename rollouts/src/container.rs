//! Files that must never be half-written: atomic writes, and the checksummed bincode container
//! of episode traces ([`crate::trace::TRACE`]) and training checkpoints (the ARS crate's kind).
//!
//! Container layout, all little-endian:
//! `magic (8 bytes) | format version u32 | payload length u64 | FNV-1a 64 of payload u64 |
//!  payload (bincode 2, serde, standard config)`.
//! A file with another magic is foreign, one shorter than its header says is truncated, and one
//! whose payload hash differs has been altered; each is refused with its own error.

use serde::de::DeserializeOwned;
use serde::Serialize;
use shared_types::fs::{FileError, FileOp};
use shared_types::hash;
use std::io::Write;
use std::path::{Path, PathBuf};

const HEADER_LEN: usize = 8 + 4 + 8 + 8;

/// Why a container file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ContainerError {
    /// An I/O error on the file (the OS's error is the cause).
    #[error(transparent)]
    Io(#[from] FileError),
    /// The file is not of this kind.
    #[error("{file}: not a quadsim {kind} file (magic bytes differ)")]
    Foreign {
        /// The file.
        file: PathBuf,
        /// The container kind expected.
        kind: &'static str,
    },
    /// Another format version.
    #[error("{file}: {kind} format version {got}, this build reads version {want}")]
    Version {
        /// The file.
        file: PathBuf,
        /// The container kind expected.
        kind: &'static str,
        /// What the file has.
        got: u32,
        /// What this build expects.
        want: u32,
    },
    /// Shorter than its header says.
    #[error("{file}: truncated: {got} bytes, the header promises {want}")]
    Truncated {
        /// The file.
        file: PathBuf,
        /// What the file has.
        got: u64,
        /// What this build expects.
        want: u64,
    },
    /// Bytes after the payload the header describes.
    #[error("{file}: {extra} trailing bytes after the {want}-byte {kind} the header describes: the file was appended to or corrupted")]
    Trailing {
        /// The file.
        file: PathBuf,
        /// The container kind expected.
        kind: &'static str,
        /// Bytes after the payload.
        extra: u64,
        /// What this build expects.
        want: u64,
    },
    /// The payload's checksum does not match.
    #[error("{file}: checksum mismatch (stored {stored:016x}, computed {computed:016x}): the file was altered or corrupted")]
    Checksum {
        /// The file.
        file: PathBuf,
        /// The payload hash stored in the header.
        stored: u64,
        /// The hash of the payload as read.
        computed: u64,
    },
    /// The payload does not decode.
    #[error("{file}: payload does not decode: {message}")]
    Decode {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The value does not encode.
    #[error("{file}: cannot encode: {message}")]
    Encode {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// The kind of a container: its magic, version and name for messages.
#[derive(Clone, Copy, Debug)]
pub struct Kind {
    /// 8 magic bytes.
    pub magic: [u8; 8],
    /// Format version.
    pub version: u32,
    /// Name in messages ("checkpoint", "trace").
    pub name: &'static str,
    /// Largest file read (a device or a runaway file fails fast instead of filling memory).
    pub max_bytes: u64,
}

/// Writes `bytes` to `path` atomically: a uniquely named temporary file in the same folder
/// (`tempfile`: two writers of one path never share it), fsync, rename over the target, fsync
/// of the folder. A crash leaves either the old file or the new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ContainerError> {
    let io = |op| FileError::of(op, path);
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    remove_stale_temporaries(dir, name);
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        // The mode a plain `File::create` gives (tempfile's default is 0600): run folders are
        // read by other tools and users, as before.
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644))
        .tempfile_in(dir)
        .map_err(io(FileOp::CreateTemporary))?;
    tmp.write_all(bytes).map_err(io(FileOp::Write))?;
    tmp.as_file().sync_all().map_err(io(FileOp::Sync))?;
    tmp.persist(path).map_err(|e| io(FileOp::Rename)(e.error))?;
    if let Ok(d) = std::fs::File::open(dir) {
        // Persist the rename; not all filesystems support fsync on a directory.
        let _ = d.sync_all();
    }
    Ok(())
}

/// How old a temporary file of [`write_atomic`] must be to count as the leftover of a killed
/// write: far longer than any write of a run folder's files takes.
const STALE_TEMPORARY: std::time::Duration = std::time::Duration::from_secs(60);

/// Removes `.{name}.*.tmp` in `dir` older than [`STALE_TEMPORARY`]: what a write killed
/// between creating its temporary file and renaming it left. A write in progress has a fresh
/// one and keeps it.
fn remove_stale_temporaries(dir: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let prefix = format!(".{name}.");
    for e in entries.flatten() {
        let n = e.file_name();
        let Some(n) = n.to_str() else { continue };
        if !(n.starts_with(&prefix) && n.ends_with(".tmp")) {
            continue;
        }
        let old = e
            .metadata()
            .ok()
            .filter(std::fs::Metadata::is_file)
            .and_then(|m| m.modified().ok())
            .and_then(|m| m.elapsed().ok())
            .is_some_and(|age| age > STALE_TEMPORARY);
        if old {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Encodes `value` into a container of `kind`.
pub fn encode<T: Serialize>(kind: Kind, value: &T, file: &Path) -> Result<Vec<u8>, ContainerError> {
    let payload =
        bincode::serde::encode_to_vec(value, bincode::config::standard()).map_err(|e| {
            ContainerError::Encode {
                file: file.to_path_buf(),
                message: e.to_string(),
            }
        })?;
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&kind.magic);
    out.extend_from_slice(&kind.version.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&hash::of_bytes(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Decodes a container of `kind`; `file` names it in errors.
pub fn decode<T: DeserializeOwned>(
    kind: Kind,
    bytes: &[u8],
    file: &Path,
) -> Result<T, ContainerError> {
    let file_buf = || file.to_path_buf();
    // Shorter than the magic but agreeing with it as far as it goes (an empty file included):
    // a write cut short, not a file of another kind.
    if bytes.len() < 8 && kind.magic.starts_with(bytes) {
        return Err(ContainerError::Truncated {
            file: file_buf(),
            got: bytes.len() as u64,
            want: HEADER_LEN as u64,
        });
    }
    if bytes.len() < 8 || bytes[..8] != kind.magic {
        return Err(ContainerError::Foreign {
            file: file_buf(),
            kind: kind.name,
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(ContainerError::Truncated {
            file: file_buf(),
            got: bytes.len() as u64,
            want: HEADER_LEN as u64,
        });
    }
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap_or([0; 4]));
    let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().unwrap_or([0; 8]));
    let version = u32_at(8);
    if version != kind.version {
        return Err(ContainerError::Version {
            file: file_buf(),
            kind: kind.name,
            got: version,
            want: kind.version,
        });
    }
    let len = u64_at(12);
    let stored = u64_at(20);
    let want = HEADER_LEN as u64 + len;
    if (bytes.len() as u64) < want {
        return Err(ContainerError::Truncated {
            file: file_buf(),
            got: bytes.len() as u64,
            want,
        });
    }
    let payload = &bytes[HEADER_LEN..want as usize];
    let computed = hash::of_bytes(payload);
    if computed == stored && bytes.len() as u64 > want {
        return Err(ContainerError::Trailing {
            file: file_buf(),
            kind: kind.name,
            extra: bytes.len() as u64 - want,
            want,
        });
    }
    if computed != stored {
        return Err(ContainerError::Checksum {
            file: file_buf(),
            stored,
            computed,
        });
    }
    let (value, _) = bincode::serde::decode_from_slice(payload, bincode::config::standard())
        .map_err(|e| ContainerError::Decode {
            file: file_buf(),
            message: e.to_string(),
        })?;
    Ok(value)
}

/// Writes a container file atomically.
pub fn save<T: Serialize>(kind: Kind, value: &T, path: &Path) -> Result<(), ContainerError> {
    write_atomic(path, &encode(kind, value, path)?)
}

/// Reads a container file.
pub fn load<T: DeserializeOwned>(kind: Kind, path: &Path) -> Result<T, ContainerError> {
    let bytes = shared_types::fs::read_limited_bytes(path, kind.max_bytes)
        .map_err(FileError::of(FileOp::Read, path))?;
    decode(kind, &bytes, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kind for the tests alone.
    const TEST: Kind = Kind {
        magic: *b"QSIMTEST",
        version: 2,
        name: "test",
        max_bytes: 1 << 20,
    };

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("quadsim-ckpt-{name}-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&d);
        d.join("x.bin")
    }

    #[test]
    fn a_killed_writes_temporary_is_removed_by_the_next_write() {
        let p = tmp("stale");
        let dir = p.parent().unwrap();
        let stale = dir.join(".x.bin.abc123.tmp");
        let fresh = dir.join(".x.bin.def456.tmp");
        let other = dir.join(".y.bin.abc123.tmp");
        for f in [&stale, &fresh, &other] {
            std::fs::write(f, b"half").unwrap();
        }
        let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        for f in [&stale, &other] {
            std::fs::File::options()
                .write(true)
                .open(f)
                .unwrap()
                .set_modified(old)
                .unwrap();
        }
        write_atomic(&p, b"whole").unwrap();
        assert!(!stale.exists(), "the killed write's temporary is left");
        assert!(fresh.exists(), "a write in progress lost its temporary");
        assert!(other.exists(), "another file's temporary was touched");
        assert_eq!(std::fs::read(&p).unwrap(), b"whole");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn round_trip_and_every_corruption_is_named() {
        let p = tmp("rt");
        let v: (u64, Vec<f64>) = (7, vec![1.5, -0.0, 3.25]);
        save(TEST, &v, &p).unwrap();
        let back: (u64, Vec<f64>) = load(TEST, &p).unwrap();
        assert_eq!(back.1[1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(back, v);

        let bytes = std::fs::read(&p).unwrap();
        let e = decode::<(u64, Vec<f64>)>(TEST, &bytes[..bytes.len() - 3], &p).unwrap_err();
        assert!(matches!(e, ContainerError::Truncated { .. }), "{e}");
        let mut flipped = bytes.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 0x01;
        let e = decode::<(u64, Vec<f64>)>(TEST, &flipped, &p).unwrap_err();
        assert!(matches!(e, ContainerError::Checksum { .. }), "{e}");
        let mut longer = bytes.clone();
        longer.push(0xaa);
        let e = decode::<(u64, Vec<f64>)>(TEST, &longer, &p).unwrap_err();
        assert!(
            matches!(e, ContainerError::Trailing { extra: 1, .. }),
            "{e}"
        );
        for short in [&b""[..], &bytes[..4]] {
            let e = decode::<(u64, Vec<f64>)>(TEST, short, &p).unwrap_err();
            assert!(matches!(e, ContainerError::Truncated { .. }), "{e}");
        }
        let e = decode::<(u64, Vec<f64>)>(TEST, b"{\"json\": true}", &p).unwrap_err();
        assert!(matches!(e, ContainerError::Foreign { .. }), "{e}");
        assert!(e.to_string().contains("x.bin"));
        let _ = std::fs::remove_dir_all(p.parent().unwrap());
    }

    /// Every length at a boundary of the header, and a short file of another kind.
    #[test]
    fn cut_files_are_truncated_at_every_boundary_and_short_foreign_ones_foreign() {
        let p = tmp("cut");
        let bytes = encode(TEST, &(7u64, vec![1.5f64]), &p).unwrap();
        let full = bytes.len() as u64;
        let header = HEADER_LEN as u64;
        let decode_err = |b: &[u8]| decode::<(u64, Vec<f64>)>(TEST, b, &p).unwrap_err();
        let truncated = |b: &[u8]| match decode_err(b) {
            ContainerError::Truncated { got, want, .. } => (got, want),
            e => panic!("{} bytes: {e}", b.len()),
        };
        // The magic alone, the magic and part of the version: cut inside the header.
        assert_eq!(truncated(&bytes[..8]), (8, header));
        assert_eq!(truncated(&bytes[..10]), (10, header));
        // The whole header but no payload: cut in the payload, which the header says is longer.
        assert_eq!(truncated(&bytes[..HEADER_LEN]), (header, full));
        assert_eq!(truncated(&bytes[..bytes.len() - 1]), (full - 1, full));
        // Shorter than the magic and not its beginning: another kind of file, not a cut one.
        for short in [&b"xyz"[..], &b"QSCKPTxx"[..7]] {
            assert!(
                matches!(decode_err(short), ContainerError::Foreign { .. }),
                "{short:?}"
            );
        }
    }
}
