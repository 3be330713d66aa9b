//! The serving lock of an instance: `/dev/shm/qs_u<uid>_<instance>_serve.lock`, held with an
//! exclusive `flock` by the sim-server that serves the instance.
//!
//! Node records say who is alive only under the IPC root they are written in (another
//! `QUADSIM_IPC_ROOT` or `XDG_RUNTIME_DIR` sees none of them), while the shared memory in
//! `/dev/shm` is the same for every root. The lock sits beside the shared memory, so every
//! root sees it, and the kernel releases it when its holder dies, however it dies: a server
//! holds it for as long as it serves, a second server of the name is refused whatever its
//! root, and `instances --clean` never takes a locked instance for dead.

use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

use crate::names::InstanceName;
use crate::shm::{kind_of, ShmError, SHM_DIR};

/// The last part of a lock file's name.
pub const LOCK_SUFFIX: &str = "serve.lock";

/// The lock file of `instance`.
pub fn lock_path(instance: &InstanceName) -> PathBuf {
    Path::new(SHM_DIR).join(format!("{}{LOCK_SUFFIX}", instance.file_prefix()))
}

/// Why the serving lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds it.
    #[error("held by pid {}", .pid.map_or_else(|| "?".to_string(), |p| p.to_string()))]
    Held {
        /// The holder, when known.
        pid: Option<u32>,
    },
    /// The lock file is not ours or not a file, or the system refused.
    #[error(transparent)]
    File(#[from] ShmError),
}

/// A held serving lock; dropping it removes the file and releases the lock.
#[derive(Debug)]
pub struct ServeLock {
    file: std::fs::File,
    path: PathBuf,
}

impl ServeLock {
    /// Takes `instance`'s serving lock, without waiting.
    pub fn acquire(instance: &InstanceName) -> Result<Self, LockError> {
        let path = lock_path(instance);
        loop {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC | libc::O_NONBLOCK)
                .open(&path)
                .map_err(|source| match std::fs::symlink_metadata(&path) {
                    Ok(m) if !m.file_type().is_file() => ShmError::NotRegular {
                        path: path.clone(),
                        kind: kind_of(m.file_type()),
                    },
                    // SAFETY: getuid cannot fail.
                    Ok(m) if m.uid() != unsafe { libc::getuid() } => ShmError::ForeignOwner {
                        path: path.clone(),
                        owner: m.uid(),
                        // SAFETY: as above.
                        me: unsafe { libc::getuid() },
                    },
                    _ => ShmError::Io {
                        path: path.clone(),
                        what: "open the serving lock",
                        source,
                    },
                })?;
            let meta = file.metadata().map_err(|source| ShmError::Io {
                path: path.clone(),
                what: "look at the serving lock",
                source,
            })?;
            if !meta.file_type().is_file() {
                return Err(ShmError::NotRegular {
                    path,
                    kind: kind_of(meta.file_type()),
                }
                .into());
            }
            // SAFETY: getuid cannot fail.
            let me = unsafe { libc::getuid() };
            if meta.uid() != me {
                return Err(ShmError::ForeignOwner {
                    path,
                    owner: meta.uid(),
                    me,
                }
                .into());
            }
            // SAFETY: flock on a descriptor this function owns.
            if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
                let e = std::io::Error::last_os_error();
                if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                    return Err(LockError::Held { pid: holder(&path) });
                }
                return Err(ShmError::Io {
                    path,
                    what: "lock the serving lock",
                    source: e,
                }
                .into());
            }
            // The previous holder removes the file before it lets go: a lock taken on a file
            // that is no longer at the path locks nothing; take the new one.
            let same = std::fs::symlink_metadata(&path)
                .map(|m| m.ino() == meta.ino() && m.dev() == meta.dev())
                .unwrap_or(false);
            if !same {
                continue;
            }
            let pid = std::process::id().to_string();
            let _ = file.set_len(0);
            let _ = std::io::Write::write_all(&mut &file, pid.as_bytes());
            return Ok(Self { file, path });
        }
    }
}

impl Drop for ServeLock {
    fn drop(&mut self) {
        // Removed while still held, so that nobody takes a lock on a file about to vanish.
        let _ = std::fs::remove_file(&self.path);
        let _ = &self.file;
    }
}

/// Removes `instance`'s lock file when nobody holds it: what a server killed with `kill -9`
/// leaves. A server that just created the file and is about to lock it sees, once locked,
/// that its file is no longer at the path and takes a new one ([`ServeLock::acquire`]).
pub fn remove_if_stale(instance: &InstanceName) {
    let path = lock_path(instance);
    // SAFETY: getuid cannot fail.
    let me = unsafe { libc::getuid() };
    let ours =
        std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_file() && m.uid() == me);
    if ours && holder(&path).is_none() {
        let _ = std::fs::remove_file(&path);
    }
}

/// The process holding the lock at `path`, if one does: the holder the kernel lists in
/// `/proc/locks` for the file's inode (the pid written in the file is only a hint: it stays
/// after its writer died). Never takes the lock itself, so looking cannot make a starting
/// server fail.
pub fn holder(path: &Path) -> Option<u32> {
    let meta = std::fs::symlink_metadata(path).ok()?;
    let locks = std::fs::read_to_string("/proc/locks").ok()?;
    let (major, minor) = (libc::major(meta.dev()), libc::minor(meta.dev()));
    let want = format!("{major:02x}:{minor:02x}:{}", meta.ino());
    for line in locks.lines() {
        // `1: FLOCK  ADVISORY  WRITE 1234 00:1a:5678 0 EOF`; blocked waiters are `-> FLOCK …`.
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.get(1) != Some(&"FLOCK") {
            continue;
        }
        if fields.get(5) == Some(&want.as_str()) {
            let pid = fields.get(4).and_then(|p| p.parse().ok());
            let written = std::fs::read_to_string(path)
                .ok()
                .and_then(|s| s.trim().parse().ok());
            return pid.filter(|p| *p != 0).or(written).or(Some(0));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_is_seen_and_refuses_a_second_holder() {
        let i = InstanceName::new(&format!("locktest-{}", std::process::id())).unwrap();
        let lock = ServeLock::acquire(&i).unwrap();
        let path = lock_path(&i);
        assert_eq!(holder(&path), Some(std::process::id()));
        // flock locks belong to open file descriptions: a second open in this process
        // conflicts like another process would.
        assert!(matches!(
            ServeLock::acquire(&i),
            Err(LockError::Held { pid: Some(p) }) if p == std::process::id()
        ));
        drop(lock);
        assert!(!path.exists(), "the lock file goes with its lock");
        assert_eq!(holder(&path), None);
        let again = ServeLock::acquire(&i).unwrap();
        drop(again);
    }
}
