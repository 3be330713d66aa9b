//! Reading the files a user names: bounded in size, regular files only, so that a wrong path
//! (`/dev/zero`, a FIFO nobody writes to, a huge file) fails at once with a sentence instead of
//! hanging or filling memory.

use std::path::Path;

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
