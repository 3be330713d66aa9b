//! An instance's files in `/dev/shm`, looked at before iceoryx2 sees them.
//!
//! `/dev/shm` is one folder for every user, and iceoryx2 trusts what it finds there:
//!
//! - it waits without end on an empty segment (`iceoryx2-cal-0.10.0/src/dynamic_storage/
//!   posix_shared_memory.rs:251`, a `MappingSizeIsZero` open is retried every millisecond
//!   with no timeout check), and fails with `UnableToGenerateUniqueNodeId` on a segment whose
//!   version word is still zero;
//! - it makes one segment world-writable: the global management segment (a node counter,
//!   `<prefix><hash>_node.0_10_0.global_mgmt`), created with mode 0200 (`:80`, `:314`) and,
//!   once written, `fchmod`ed to 0666 (`iceoryx2-0.10.0/src/node/global_management_segment.rs:54`,
//!   `.enable_global_access(true)`; `posix_shared_memory.rs:85`, `:378`, `:383`;
//!   `iceoryx2-bb-posix-0.10.0/src/file.rs:1051`). `fchmod` is not subject to the umask, so no
//!   umask closes that window (and iceoryx2 sets the process umask itself around every
//!   socket bind, `unix_datagram_socket.rs:435`).
//!
//! So before any node of an instance is created, [`check_files`] refuses a file under the
//! instance's name that another user owns or that is not a regular file, removes a half-made
//! one that no live process is still making, and waits a bounded time for one that may still
//! be in the making; and [`create_global_mgmt`] makes the management segment itself, owner-only
//! from the first instant, so that iceoryx2 opens it instead of creating it.

use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use thiserror::Error;

use crate::names::InstanceName;

/// Where POSIX shared memory lives on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// How long a segment may stay half-made (empty, write-only, or with no version) before it
/// counts as the leftover of a creator that died: iceoryx2 finishes a segment within
/// microseconds of creating it.
pub const HALF_MADE_GRACE: Duration = Duration::from_secs(1);

/// iceoryx2's version, as its global management segment spells it (`node.0_10_0`) and as it
/// stores it in the segment's first word (major << 32 | minor << 16 | patch).
const IOX_VERSION: (u64, u64, u64) = (0, 10, 0);

/// The part of the management segment's name after the prefix: the SHA-1 of iceoryx2's type
/// name for its content, then `_node`, then the version suffix.
const GLOBAL_MGMT_REST: &str = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt";

/// Why an instance's shared memory cannot be used.
#[derive(Debug, Error)]
pub enum ShmError {
    /// A file under the instance's name belongs to another user.
    #[error(
        "{path} is owned by uid {owner}, not by this user (uid {me}): another user made a file \
         under this user's instance name; it is not used or waited on. Have its owner or root \
         remove it, or choose another instance name"
    )]
    ForeignOwner {
        /// The file.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This user.
        me: u32,
    },
    /// A file under the instance's name is a symlink, FIFO, socket, device or folder.
    #[error(
        "{path} is a {kind}, not a regular file: it is not used or followed. Remove it, or \
         choose another instance name"
    )]
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is.
        kind: &'static str,
    },
    /// A half-made segment is still half-made after [`HALF_MADE_GRACE`] while a live process
    /// uses the instance.
    #[error(
        "{path} is still half-made ({state}) after {after:?}, and process {pid} uses instance \
         `{instance}`: stop that process, or choose another instance name"
    )]
    HalfMade {
        /// The file.
        path: PathBuf,
        /// What is missing.
        state: &'static str,
        /// The instance.
        instance: InstanceName,
        /// A live process of the instance.
        pid: u32,
        /// How long it was waited for.
        after: Duration,
    },
    /// A file could not be looked at, removed or created.
    #[error("{path}: cannot {what}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was tried.
        what: &'static str,
        /// Why it failed.
        source: std::io::Error,
    },
}

fn io<'a>(path: &'a Path, what: &'static str) -> impl FnOnce(std::io::Error) -> ShmError + 'a {
    move |source| ShmError::Io {
        path: path.to_owned(),
        what,
        source,
    }
}

fn my_uid() -> u32 {
    // SAFETY: getuid cannot fail.
    unsafe { libc::getuid() }
}

/// What a file that is not a regular file is, for messages.
pub fn kind_of(t: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_symlink() {
        "symlink"
    } else if t.is_dir() {
        "folder"
    } else if t.is_fifo() {
        "FIFO"
    } else if t.is_socket() {
        "socket"
    } else if t.is_char_device() || t.is_block_device() {
        "device"
    } else {
        "special file"
    }
}

/// The instance's files in `/dev/shm`.
fn shm_files(instance: &InstanceName) -> Vec<PathBuf> {
    let prefix = instance.file_prefix();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    let mut out: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect();
    out.sort();
    out
}

/// Why a segment is not finished, if it is not.
fn half_made(path: &Path, meta: &std::fs::Metadata) -> Option<&'static str> {
    if meta.len() == 0 {
        return Some("empty");
    }
    // iceoryx2 creates a segment write-only and makes it readable once written.
    if meta.mode() & 0o400 == 0 {
        return Some("not yet readable");
    }
    let name = path.file_name()?.to_string_lossy();
    if name.ends_with(".global_mgmt") || name.ends_with(".dynamic") {
        use std::io::Read;
        let mut word = [0_u8; 8];
        let read = std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut word));
        if read.is_err() {
            return Some("shorter than its header");
        }
        if u64::from_ne_bytes(word) == 0 {
            return Some("no version written");
        }
    }
    None
}

/// Checks every file of `instance` in `/dev/shm` before iceoryx2 opens them:
///
/// - one owned by another user, or not a regular file, is refused ([`ShmError::ForeignOwner`],
///   [`ShmError::NotRegular`]), never opened or waited on;
/// - a half-made one (empty, write-only, no version word) is waited on until it is
///   [`HALF_MADE_GRACE`] old; then, if `live()` names a live process of the instance, it is
///   reported ([`ShmError::HalfMade`]), otherwise it is the leftover of a creator that died
///   and is removed, with one line on stderr.
///
/// A leftover older than the grace costs no wait. Returns how many leftovers it removed.
pub fn check_files(
    instance: &InstanceName,
    live: impl Fn() -> Option<u32>,
) -> Result<usize, ShmError> {
    let me = my_uid();
    let mut removed = 0;
    for path in shm_files(instance) {
        let started = Instant::now();
        loop {
            let meta = match std::fs::symlink_metadata(&path) {
                Ok(m) => m,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => break,
                Err(e) => return Err(io(&path, "look at it")(e)),
            };
            if !meta.file_type().is_file() {
                return Err(ShmError::NotRegular {
                    kind: kind_of(meta.file_type()),
                    path,
                });
            }
            if meta.uid() != me {
                return Err(ShmError::ForeignOwner {
                    path,
                    owner: meta.uid(),
                    me,
                });
            }
            let Some(state) = half_made(&path, &meta) else {
                break;
            };
            let age = meta
                .modified()
                .ok()
                .and_then(|m| SystemTime::now().duration_since(m).ok())
                .unwrap_or_default();
            if age < HALF_MADE_GRACE {
                std::thread::sleep(Duration::from_millis(10));
                continue;
            }
            if let Some(pid) = live() {
                return Err(ShmError::HalfMade {
                    path,
                    state,
                    instance: instance.clone(),
                    pid,
                    after: started.elapsed(),
                });
            }
            match std::fs::remove_file(&path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io(&path, "remove the half-made leftover")(e)),
            }
            eprintln!(
                "quadsim: removed {} ({state}): a half-made shared-memory segment whose creator died",
                path.display()
            );
            removed += 1;
            break;
        }
    }
    Ok(removed)
}

/// The first file of `instance` in `/dev/shm` that it cannot use: one another user owns or
/// that is not a regular file. Looks, never waits.
pub fn blocked_by(instance: &InstanceName) -> Option<ShmError> {
    let me = my_uid();
    shm_files(instance).into_iter().find_map(|path| {
        let meta = std::fs::symlink_metadata(&path).ok()?;
        if !meta.file_type().is_file() {
            Some(ShmError::NotRegular {
                kind: kind_of(meta.file_type()),
                path,
            })
        } else if meta.uid() != me {
            Some(ShmError::ForeignOwner {
                path,
                owner: meta.uid(),
                me,
            })
        } else {
            None
        }
    })
}

/// An instance name for process `pid`'s `tag` ([`crate::owned_instance`]) that no other
/// user's file blocks: `<tag>-<pid>`, else `<tag>_1-<pid>`, `<tag>_2-<pid>`, … with one line
/// on stderr naming the file in the way. The names stay ones the janitor can tell the owner
/// of.
pub fn claim_owned_instance(tag: &str, pid: u32) -> String {
    let mut name = crate::owned_instance(tag, pid);
    for n in 1..=16 {
        let Ok(i) = InstanceName::new(&name) else {
            break;
        };
        let Some(why) = blocked_by(&i) else {
            break;
        };
        let next = crate::owned_instance(&format!("{tag}_{n}"), pid);
        eprintln!("quadsim: instance `{name}` is not usable ({why}); using `{next}`");
        name = next;
    }
    name
}

/// The path of `instance`'s iceoryx2 global management segment.
pub fn global_mgmt_path(instance: &InstanceName) -> PathBuf {
    Path::new(SHM_DIR).join(format!("{}{GLOBAL_MGMT_REST}", instance.file_prefix()))
}

/// Creates `instance`'s global management segment, mode 0600 from the start and fully written
/// (version word, node counter 0), unless it exists. iceoryx2 then opens it rather than
/// creating it world-writable. Two processes racing here are fine: creation is exclusive and
/// the loser leaves the winner's segment alone.
pub fn create_global_mgmt(instance: &InstanceName) -> Result<(), ShmError> {
    use std::io::Write;
    let path = global_mgmt_path(instance);
    let file = match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(&path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Ok(()),
        Err(e) => return Err(io(&path, "create it")(e)),
    };
    // The umask may have cleared bits of 0600, never added any; make it exactly 0600.
    file.set_permissions(std::fs::Permissions::from_mode(0o600))
        .map_err(io(&path, "make it owner-only"))?;
    let (major, minor, patch) = IOX_VERSION;
    let version = (major << 32) | (minor << 16) | patch;
    // iceoryx2's layout: the version word (u64), then the node counter (u32), padded to 16.
    let mut bytes = [0_u8; 16];
    bytes[..8].copy_from_slice(&version.to_ne_bytes());
    (&file).write_all(&bytes).map_err(io(&path, "write it"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_management_segments_name_carries_iceoryx2s_version() {
        let (major, minor, patch) = IOX_VERSION;
        assert!(GLOBAL_MGMT_REST.ends_with(&format!("node.{major}_{minor}_{patch}.global_mgmt")));
        let i = InstanceName::new("w0").unwrap();
        let p = global_mgmt_path(&i);
        assert!(p.starts_with(SHM_DIR));
        assert!(crate::instances::split_name(&p.file_name().unwrap().to_string_lossy()).is_some());
    }
}
