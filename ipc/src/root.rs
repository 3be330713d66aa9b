//! The private iceoryx2 root folder and the per-instance iceoryx2 configuration.

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, SemanticString};
use thiserror::Error;

use crate::error::CreateError;
use crate::names::{InstanceName, InstanceNameError};

/// Environment variable naming the private iceoryx2 root folder (see [`ipc_root`]).
pub const IPC_ROOT_ENV: &str = "QUADSIM_IPC_ROOT";

/// Why the private iceoryx2 root folder cannot be used.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("iceoryx2 root folder {path}: {problem}")]
pub struct RootError {
    /// The folder.
    pub path: String,
    /// What is wrong with it.
    pub problem: String,
}

/// The private per-user folder that holds the iceoryx2 node records, service records and event
/// sockets of every quadsim instance of this user: `$QUADSIM_IPC_ROOT` if set, else
/// `$XDG_RUNTIME_DIR/quadsim` if `XDG_RUNTIME_DIR` is set, else `/dev/shm/quadsim-<uid>` (or
/// `/tmp/quadsim-<uid>` on a machine without `/dev/shm`).
///
/// The fallback is on tmpfs, beside the instance's shared memory, because iceoryx2 writes
/// (with `fsync`) and deletes these records at every node start and stop: on a disk mounted
/// with online `discard` (ext4 `discard`, as on this project's machines) deleting them can
/// block the exiting process in the kernel's discard under I/O load (seen once: a SIGTERMed
/// sim-server still running seconds later, its kernel stack in `blkdev_issue_discard`).
///
/// iceoryx2's default root, `/tmp/iceoryx2`, is one fixed folder shared by every user, which
/// another local user can create first. This one is created with mode 0700 and, if it already
/// exists, used only when it is a real folder (not a symlink) owned by this user; a group or
/// other permission bit on it is removed. Processes that must meet (a trainer and its
/// sim-servers, a server and its policy-runtime) inherit the same environment and so the same
/// root. Computed once per process; the path ends with `/`.
pub fn ipc_root() -> Result<&'static str, RootError> {
    static ROOT: std::sync::OnceLock<Result<String, RootError>> = std::sync::OnceLock::new();
    ROOT.get_or_init(|| {
        let path = if let Some(p) = std::env::var_os(IPC_ROOT_ENV).filter(|p| !p.is_empty()) {
            std::path::PathBuf::from(p)
        } else if let Some(x) = std::env::var_os("XDG_RUNTIME_DIR").filter(|p| !p.is_empty()) {
            std::path::PathBuf::from(x).join("quadsim")
        } else {
            // SAFETY: getuid cannot fail.
            let uid = unsafe { libc::getuid() };
            let shm = std::path::Path::new("/dev/shm");
            if shm.is_dir() {
                shm.join(format!("quadsim-{uid}"))
            } else {
                std::path::PathBuf::from(format!("/tmp/quadsim-{uid}"))
            }
        };
        private_dir(&path)?;
        let mut s = path.to_string_lossy().into_owned();
        if !s.ends_with('/') {
            s.push('/');
        }
        Ok(s)
    })
    .as_ref()
    .map(String::as_str)
    .map_err(Clone::clone)
}

/// Creates `path` with mode 0700 (or accepts it when it is a folder owned by this user) and
/// removes any group/other permission bit.
fn private_dir(path: &std::path::Path) -> Result<(), RootError> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    let err = |problem: String| RootError {
        path: path.display().to_string(),
        problem,
    };
    match std::fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(err(format!("cannot create: {e}"))),
    }
    let meta = std::fs::symlink_metadata(path).map_err(|e| err(format!("cannot stat: {e}")))?;
    if !meta.file_type().is_dir() {
        return Err(err(
            "is not a folder (a symlink or file is in the way); remove it or set QUADSIM_IPC_ROOT"
                .into(),
        ));
    }
    // SAFETY: getuid cannot fail.
    let uid = unsafe { libc::getuid() };
    if meta.uid() != uid {
        return Err(err(format!(
            "is owned by uid {}, not by this user (uid {uid}); another user may have created it \
             to read this user's shared memory: remove it or set QUADSIM_IPC_ROOT",
            meta.uid()
        )));
    }
    if meta.mode() & 0o077 != 0 {
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| err(format!("cannot make it private (chmod 0700): {e}")))?;
    }
    Ok(())
}

/// The iceoryx2 configuration of one instance: default settings, the private root folder
/// ([`ipc_root`]), the file prefix `qs_<instance>_`, and dead-node cleanup on node creation,
/// service open and node destruction.
pub fn config_for(instance: &InstanceName) -> Result<Config, CreateError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(instance.file_prefix().as_bytes()).map_err(|_| {
        InstanceNameError::Iceoryx {
            name: instance.as_str().to_owned(),
            what: "file prefix",
        }
    })?;
    let root = ipc_root()?;
    let root_path = iceoryx2::prelude::Path::new(root.as_bytes()).map_err(|_| RootError {
        path: root.to_owned(),
        problem: "iceoryx2 refuses it as a path".into(),
    })?;
    config.global.set_root_path(&root_path);
    config.global.node.cleanup_dead_nodes_on_creation = true;
    config.global.node.cleanup_dead_nodes_on_destruction = true;
    config.global.service.cleanup_dead_nodes_on_open = true;
    Ok(config)
}

/// Removes group and other permission bits from every shared-memory file of `instance` in
/// `/dev/shm`; returns how many it changed.
///
/// iceoryx2 0.10 creates its files owner-only except one: the per-prefix global management
/// segment (`qs_<instance>_…global_mgmt`, a node counter), which
/// `iceoryx2-0.10.0/src/node/global_management_segment.rs:54` opens with
/// `.enable_global_access(true)` and so mode 0666
/// (`iceoryx2-cal-0.10.0/src/dynamic_storage/posix_shared_memory.rs:85`,
/// `FINAL_PERMISSIONS_GLOBAL_ACCESS`); no configuration setting changes that. The folders
/// under the root are 0750/0755 (`static_storage/file.rs:73`, `monitoring/file_lock.rs:51`),
/// harmless inside the 0700 root. Every endpoint calls this after creating its ports.
pub fn tighten_permissions(instance: &InstanceName) -> usize {
    use std::os::unix::fs::PermissionsExt;
    let prefix = instance.file_prefix();
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return 0;
    };
    let mut changed = 0;
    for entry in entries.flatten() {
        if !entry.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let path = entry.path();
        // symlink_metadata: never follow a link planted in /dev/shm.
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        let mode = meta.permissions().mode();
        if meta.file_type().is_file()
            && mode & 0o077 != 0
            && std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode & 0o700))
                .is_ok()
        {
            changed += 1;
        }
    }
    changed
}
