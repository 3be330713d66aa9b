//! The run-folder lock: one writer per run folder for the life of the run.
//!
//! Two `trainer train --out same` must not both write: their `config.json`, checkpoint and
//! policy files would interleave into a folder that belongs to neither. [`RunLock::acquire`]
//! takes an exclusive `flock` on `<folder>/.lock` and writes the holder's pid into it; the lock
//! lives as long as the returned value (the run folder holds it), and the kernel releases it
//! when the process dies, however it dies, so a lock file left by a killed run is never in the
//! way. Where `flock` is not supported (some network filesystems), the pid in the file decides:
//! a live process other than this one holds the folder, a dead one left a stale lock that is
//! taken over.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// Name of the lock file in a run folder.
pub const LOCK_FILE: &str = ".lock";

/// Why a run folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process holds the folder.
    #[error("{folder}: in use by another trainer (pid {pid}); wait for it to finish, stop it, or use another --out")]
    Held {
        /// The run folder.
        folder: PathBuf,
        /// The holder's pid (0 if its lock file names none).
        pid: u32,
    },
    /// The lock file could not be created, read or written.
    #[error("{file}: cannot {action} the run-folder lock: {source}")]
    Io {
        /// The lock file.
        file: PathBuf,
        /// What failed.
        action: &'static str,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// An exclusive lock on a run folder, released on drop.
#[derive(Debug)]
pub struct RunLock {
    file: File,
    path: PathBuf,
}

fn pid_alive(pid: u32) -> bool {
    // kill(pid, 0): exists (or exists but is someone else's: EPERM).
    // SAFETY: signal 0 sends nothing.
    pid != 0
        && (unsafe { libc::kill(pid as libc::pid_t, 0) } == 0
            || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

impl RunLock {
    /// Locks `folder` (which must exist) for this process.
    pub fn acquire(folder: &Path) -> Result<Self, LockError> {
        let path = folder.join(LOCK_FILE);
        let io = |action| {
            let file = path.clone();
            move |source| LockError::Io {
                file,
                action,
                source,
            }
        };
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io("open"))?;
        let holder = |file: &mut File| -> u32 {
            let mut text = String::new();
            let _ = file.seek(SeekFrom::Start(0));
            // A pid is at most 10 digits; a larger file is not ours to trust.
            let _ = file.take(64).read_to_string(&mut text);
            text.trim().parse().unwrap_or(0)
        };
        // SAFETY: flock on a file descriptor we own.
        let locked = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if locked != 0 {
            let err = std::io::Error::last_os_error();
            match err.raw_os_error() {
                Some(libc::EWOULDBLOCK) => {
                    return Err(LockError::Held {
                        folder: folder.to_path_buf(),
                        pid: holder(&mut file),
                    })
                }
                // No flock here: the pid in the file decides.
                Some(libc::ENOLCK | libc::EOPNOTSUPP | libc::ENOSYS) => {
                    let pid = holder(&mut file);
                    if pid != std::process::id() && pid_alive(pid) {
                        return Err(LockError::Held {
                            folder: folder.to_path_buf(),
                            pid,
                        });
                    }
                }
                _ => return Err(io("lock")(err)),
            }
        }
        file.set_len(0).map_err(io("write"))?;
        file.seek(SeekFrom::Start(0)).map_err(io("write"))?;
        writeln!(file, "{}", std::process::id()).map_err(io("write"))?;
        file.sync_all().map_err(io("write"))?;
        Ok(Self { file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Empty the pid so a reader never blames a finished run; the flock goes with the fd.
        let _ = self.file.set_len(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_with_the_holder_pid_and_released_on_drop() {
        let d = std::env::temp_dir().join(format!("quadsim-lock-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let first = RunLock::acquire(&d).unwrap();
        let e = RunLock::acquire(&d).unwrap_err();
        assert!(
            matches!(e, LockError::Held { pid, .. } if pid == std::process::id()),
            "{e}"
        );
        assert!(e.to_string().contains("--out"), "{e}");
        drop(first);
        let again = RunLock::acquire(&d).unwrap();
        assert!(again.path().exists());
        drop(again);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_stale_lock_file_of_a_dead_process_is_taken_over() {
        let d = std::env::temp_dir().join(format!("quadsim-lock-stale-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        // A pid that cannot be alive (above pid_max).
        std::fs::write(d.join(LOCK_FILE), "99999999\n").unwrap();
        let lock = RunLock::acquire(&d).unwrap();
        let text = std::fs::read_to_string(lock.path()).unwrap();
        assert_eq!(text.trim(), std::process::id().to_string());
        drop(lock);
        let _ = std::fs::remove_dir_all(&d);
    }
}
