//! The private iceoryx2 root folder and the per-instance iceoryx2 configuration.

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, SemanticString};
use thiserror::Error;

use crate::error::CreateError;
use crate::names::{InstanceName, InstanceNameError};

/// Longest Unix socket path (`sun_path` is 108 bytes with its NUL).
pub const MAX_SOCKET_PATH: usize = 107;

/// What iceoryx2 appends to the root and prefix for an event socket: a 30-digit id and
/// `.event`.
const SOCKET_NAME_REST: usize = 36;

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
        // SAFETY: getuid cannot fail.
        let uid = unsafe { libc::getuid() };
        let path = root_choice(
            std::env::var_os(IPC_ROOT_ENV),
            std::env::var_os("XDG_RUNTIME_DIR"),
            uid,
            std::path::Path::new("/dev/shm").is_dir(),
        );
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

/// Which folder [`ipc_root`] uses, from `$QUADSIM_IPC_ROOT`, `$XDG_RUNTIME_DIR`, the user id
/// and whether `/dev/shm` exists (an empty variable counts as unset).
fn root_choice(
    ipc_root: Option<std::ffi::OsString>,
    xdg_runtime_dir: Option<std::ffi::OsString>,
    uid: libc::uid_t,
    dev_shm_exists: bool,
) -> std::path::PathBuf {
    let set = |v: Option<std::ffi::OsString>| v.filter(|p| !p.is_empty());
    if let Some(p) = set(ipc_root) {
        std::path::PathBuf::from(p)
    } else if let Some(x) = set(xdg_runtime_dir) {
        std::path::PathBuf::from(x).join("quadsim")
    } else if dev_shm_exists {
        std::path::PathBuf::from(format!("/dev/shm/quadsim-{uid}"))
    } else {
        std::path::PathBuf::from(format!("/tmp/quadsim-{uid}"))
    }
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
    let socket_len = root.len() + instance.file_prefix().len() + SOCKET_NAME_REST;
    if socket_len > MAX_SOCKET_PATH {
        return Err(RootError {
            path: root.to_owned(),
            problem: format!(
                "is {} bytes long; with instance `{instance}` iceoryx2's event socket paths \
                 would be {socket_len} bytes, more than the {MAX_SOCKET_PATH} a Unix socket \
                 path holds: set {IPC_ROOT_ENV} to a shorter folder (at most {} bytes here) or \
                 use a shorter instance name",
                root.len(),
                MAX_SOCKET_PATH.saturating_sub(instance.file_prefix().len() + SOCKET_NAME_REST)
            ),
        }
        .into());
    }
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
/// `FINAL_PERMISSIONS_GLOBAL_ACCESS`, applied with `fchmod`, which the umask does not
/// limit); no configuration setting changes that. [`crate::shm::create_global_mgmt`] therefore
/// makes that segment itself, owner-only, before iceoryx2 looks for it, and this pass only
/// catches a segment some other path created. The folders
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsString;
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    use std::path::{Path, PathBuf};

    fn os(s: &str) -> Option<OsString> {
        Some(OsString::from(s))
    }

    #[test]
    fn the_root_is_quadsim_ipc_root_then_xdg_runtime_dir_then_dev_shm() {
        let choose = |a, b, shm| root_choice(a, b, 1000, shm);
        assert_eq!(choose(os("/r"), os("/x"), true), PathBuf::from("/r"));
        assert_eq!(choose(None, os("/x"), true), PathBuf::from("/x/quadsim"));
        assert_eq!(choose(os(""), os("/x"), true), PathBuf::from("/x/quadsim"));
        assert_eq!(
            choose(None, None, true),
            PathBuf::from("/dev/shm/quadsim-1000")
        );
        assert_eq!(
            choose(None, os(""), true),
            PathBuf::from("/dev/shm/quadsim-1000")
        );
        assert_eq!(
            choose(None, None, false),
            PathBuf::from("/tmp/quadsim-1000")
        );
    }

    /// A scratch folder under the temp dir, removed on drop.
    struct Scratch(PathBuf);
    impl Scratch {
        fn new(tag: &str) -> Self {
            let p = std::env::temp_dir().join(format!("quadsim-root-{tag}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).unwrap();
            Self(p)
        }
    }
    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn mode(p: &Path) -> u32 {
        std::fs::symlink_metadata(p).unwrap().mode() & 0o777
    }

    #[test]
    fn a_new_root_is_private_and_an_open_one_is_made_private() {
        let s = Scratch::new("mode");
        let new = s.0.join("new");
        private_dir(&new).unwrap();
        assert_eq!(mode(&new), 0o700);
        let open = s.0.join("open");
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
        private_dir(&open).unwrap();
        assert_eq!(mode(&open), 0o700);
    }

    #[test]
    fn a_symlink_or_a_file_in_the_way_is_refused_and_left_alone() {
        let s = Scratch::new("link");
        let target = s.0.join("elsewhere");
        std::fs::create_dir(&target).unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o755)).unwrap();
        let link = s.0.join("root");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = private_dir(&link).unwrap_err();
        assert_eq!(e.path, link.display().to_string());
        assert!(e.problem.contains("is not a folder"), "{e}");
        assert_eq!(mode(&target), 0o755, "the link's target is untouched");
        let file = s.0.join("file");
        std::fs::write(&file, b"x").unwrap();
        assert!(private_dir(&file)
            .unwrap_err()
            .problem
            .contains("is not a folder"));
    }

    /// Needs root (to give the folder away); as another user the test says so and passes.
    #[test]
    fn a_root_owned_by_another_user_is_refused() {
        // SAFETY: getuid cannot fail.
        if unsafe { libc::getuid() } != 0 {
            eprintln!("skipped: only root can make a folder owned by another user");
            return;
        }
        let s = Scratch::new("owner");
        let theirs = s.0.join("theirs");
        std::fs::create_dir(&theirs).unwrap();
        std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o777)).unwrap();
        std::os::unix::fs::chown(&theirs, Some(65534), Some(65534)).unwrap();
        let e = private_dir(&theirs).unwrap_err();
        assert!(e.problem.contains("owned by uid 65534"), "{e}");
        assert_eq!(mode(&theirs), 0o777, "someone else's folder is not changed");
    }
}
