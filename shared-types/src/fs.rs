//! Reading the files a user names: bounded in size, regular files only, so that a wrong path
//! (`/dev/zero`, a FIFO nobody writes to, a huge file) fails at once with a sentence instead of
//! hanging or filling memory.

use std::path::{Path, PathBuf};

/// What was being done to a file when it failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileOp {
    /// Reading it.
    Read,
    /// Writing (or replacing) it.
    Write,
    /// Creating it as a folder (with its parents).
    CreateFolder,
    /// Creating a temporary file beside it (an atomic write's first step).
    CreateTemporary,
    /// Flushing it to the disk (fsync).
    Sync,
    /// Renaming a finished temporary file over it.
    Rename,
}

impl std::fmt::Display for FileOp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FileOp::Read => "read",
            FileOp::Write => "write",
            FileOp::CreateFolder => "create the folder",
            FileOp::CreateTemporary => "create a temporary file for it",
            FileOp::Sync => "fsync",
            FileOp::Rename => "rename the temporary file into place",
        })
    }
}

/// A file that could not be read, written or created: which, doing what, and the OS's error
/// as the cause ([`std::error::Error::source`]), for callers to look at and for the binaries
/// to print after the message (`trainer: c.json: cannot read: No such file or directory`).
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot {op}", path.display())]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// What was being done.
    pub op: FileOp,
    /// Why it failed.
    #[source]
    pub source: std::io::Error,
}

impl FileError {
    /// The error of `op` on `path`, for `map_err`: `.map_err(FileError::of(FileOp::Read, p))`.
    pub fn of(op: FileOp, path: &Path) -> impl FnOnce(std::io::Error) -> FileError + '_ {
        move |source| FileError {
            path: path.to_path_buf(),
            op,
            source,
        }
    }
}

/// An error's message followed by its causes (`source()`), joined by `: `; a cause is left out
/// where the message before it already ends with it (errors that print their cause themselves).
/// What a caller that has only a string to give (a Python exception, a log line) shows.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let c_text = c.to_string();
        if !text.ends_with(&c_text) {
            text.push_str(": ");
            text.push_str(&c_text);
        }
        cause = c.source();
    }
    text
}

/// Reads a text file of at most `limit` bytes. A larger file fails before it is read, with
/// an `InvalidData` error that states the limit; a file that is not UTF-8 fails likewise. Only
/// regular files are read: a FIFO, socket or device (`/dev/zero`, a named pipe nobody writes
/// to) is refused up front with `InvalidInput`, without blocking.
pub fn read_limited(path: &Path, limit: u64) -> std::io::Result<String> {
    let bytes = read_limited_bytes(path, limit)?;
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// [`read_limited`] for binary files.
pub fn read_limited_bytes(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    // Non-blocking, so that opening a FIFO without a writer returns at once; a regular file
    // reads the same either way.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let too_big = |size: String| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{size} bytes, more than the {limit}-byte limit for this kind of file"),
        )
    };
    let meta = file.metadata()?;
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        // A device (`/dev/zero`) or a FIFO may never end, or never start: refuse it unread.
        let kind = if t.is_char_device() || t.is_block_device() {
            Some("a device")
        } else if t.is_fifo() {
            Some("a FIFO (named pipe)")
        } else if t.is_socket() {
            Some("a socket")
        } else if t.is_dir() {
            Some("a folder")
        } else {
            None
        };
        if let Some(kind) = kind {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("{kind}, not a regular file"),
            ));
        }
        if meta.len() > limit {
            return Err(too_big(meta.len().to_string()));
        }
    }
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_big("at least ".to_string() + &(limit + 1).to_string()));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_error_names_the_file_and_keeps_the_os_error_as_its_cause() {
        let p = Path::new("/nonexistent/c.json");
        let e = read_limited(p, 10)
            .map_err(FileError::of(FileOp::Read, p))
            .unwrap_err();
        assert_eq!(e.to_string(), "/nonexistent/c.json: cannot read");
        let cause = std::error::Error::source(&e).expect("a cause");
        let io = cause
            .downcast_ref::<std::io::Error>()
            .expect("an io::Error");
        assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
        assert_eq!(
            error_chain(&e),
            format!("/nonexistent/c.json: cannot read: {io}")
        );
    }

    #[test]
    fn devices_folders_and_big_files_are_refused_unread() {
        let e = read_limited(Path::new("/dev/zero"), 10).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        assert_eq!(e.to_string(), "a device, not a regular file");
        let e = read_limited(Path::new("/"), 10).unwrap_err();
        assert_eq!(e.to_string(), "a folder, not a regular file");
        let dir = std::env::temp_dir().join(format!("quadsim-fs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("big");
        std::fs::write(&f, [b'x'; 11]).unwrap();
        let e = read_limited(&f, 10).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("10-byte limit"), "{e}");
        assert_eq!(read_limited(&f, 11).unwrap(), "x".repeat(11));
        std::fs::write(&f, [0xff, 0xfe]).unwrap();
        assert!(read_limited(&f, 10)
            .unwrap_err()
            .to_string()
            .contains("not UTF-8"));
        assert_eq!(read_limited_bytes(&f, 10).unwrap(), [0xff, 0xfe]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
