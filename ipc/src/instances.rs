//! The quadsim instances on this machine, from their files: which exist, who serves them,
//! whether any process still uses them, and removal of the files of the dead ones.
//!
//! An instance's files are those whose name starts with its prefix `qs_u<uid>_<instance>_`
//! ([`crate::InstanceName::file_prefix`]): shared memory and the serving lock in `/dev/shm`,
//! and node records, service records and event sockets under the private root
//! ([`crate::ipc_root`]). Only this user's instances are listed: other users' files carry
//! another uid and are not even looked at, so their number costs nothing here. Files under
//! iceoryx2's old shared root `/tmp/iceoryx2` are listed and cleaned too.
//!
//! An instance is alive while a process holds its serving lock ([`crate::lock`]), whatever
//! IPC root its node records are under, or while a live node of it is listed under this
//! process's root.
//!
//! Instance names may contain `_`, so a file name is split where the rest has the shape of an
//! iceoryx2 file name (see [`split_name`]).

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::{CallbackProgression, Node, NodeState, SemanticString};

use crate::{config_for, InstanceName, Ipc, RootError, SIM_NODE_NAME};

/// iceoryx2's default root folder, used by quadsim before it had a private one.
pub const LEGACY_ROOT: &str = "/tmp/iceoryx2/";

/// What is known of one instance.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InstanceInfo {
    /// The instance name.
    pub name: String,
    /// Pid of its live sim-server, if any.
    pub server_pid: Option<u32>,
    /// Pids of every live process with a node of the instance (sorted, deduplicated).
    pub live_pids: Vec<u32>,
    /// Nodes whose process died without cleaning up.
    pub dead_nodes: u64,
    /// Nodes whose state this user cannot read (counted as alive: never removed).
    pub inaccessible_nodes: u64,
    /// The process holding the instance's serving lock, if one does (`Some(0)`: held by a
    /// process whose pid is not known here).
    pub lock_pid: Option<u32>,
    /// Its files and their sizes in bytes (sorted by path).
    pub files: Vec<(PathBuf, u64)>,
}

impl InstanceInfo {
    /// Whether some process may still use the instance.
    pub fn alive(&self) -> bool {
        !self.live_pids.is_empty() || self.inaccessible_nodes > 0 || self.lock_pid.is_some()
    }

    /// Total size of its files.
    pub fn bytes(&self) -> u64 {
        self.files.iter().map(|(_, b)| b).sum()
    }
}

/// What [`clean`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CleanReport {
    /// Files removed.
    pub removed: usize,
    /// Files that could not be removed, with the reason.
    pub left: Vec<(String, String)>,
}

/// Splits a file name `qs_u<uid>_<instance>_<rest>` of this user into the instance name,
/// where `<rest>` has the shape of an iceoryx2 file name: `<40 hex>…` (shared memory, service
/// records, tags), `<digits>.<suffix>` (node monitors, port tags, event sockets),
/// `node.details`, or is the serving lock's `serve.lock`. The first (shortest) instance name
/// whose rest fits is taken. `None` for another user's files.
pub fn split_name(file: &str) -> Option<&str> {
    let body = file.strip_prefix(&crate::names::user_prefix())?;
    for (i, _) in body.match_indices('_') {
        let (name, rest) = (&body[..i], &body[i + 1..]);
        if !name.is_empty() && InstanceName::new(name).is_ok() && iceoryx_shaped(rest) {
            return Some(name);
        }
    }
    None
}

fn iceoryx_shaped(rest: &str) -> bool {
    let hex = rest.len() >= 40 && rest.as_bytes()[..40].iter().all(u8::is_ascii_hexdigit);
    if hex {
        return matches!(rest.as_bytes().get(40), Some(b'.' | b'_'));
    }
    if rest == "node.details"
        || rest == crate::lock::LOCK_SUFFIX
        || rest == crate::wake::WAKE_SUFFIX
    {
        return true;
    }
    let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
    digits > 0 && rest.as_bytes().get(digits) == Some(&b'.')
}

/// Every file whose name starts with `qs_` in `dir` and (for the iceoryx2 roots) its sub-folders.
fn scan(dir: &Path, depth: u32, out: &mut Vec<(String, PathBuf, u64)>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if meta.is_dir() {
            if depth > 0 {
                scan(&path, depth - 1, out);
            }
            continue;
        }
        let file = entry.file_name();
        if let Some(name) = file.to_str().and_then(split_name) {
            out.push((name.to_owned(), path, meta.len()));
        }
    }
}

fn roots() -> Result<Vec<String>, RootError> {
    let mut roots = vec![crate::ipc_root()?.to_owned()];
    if roots[0] != LEGACY_ROOT {
        roots.push(LEGACY_ROOT.to_owned());
    }
    Ok(roots)
}

/// Node states of `name` under `root`: (live pids, server pid, dead, inaccessible).
fn nodes_of(name: &InstanceName, root: &str) -> (Vec<u32>, Option<u32>, u64, u64) {
    let mut live = Vec::new();
    let (mut server, mut dead, mut inaccessible) = (None, 0, 0);
    let Ok(mut config) = config_for(name) else {
        return (live, server, dead, inaccessible);
    };
    if let Ok(p) = iceoryx2::prelude::Path::new(root.as_bytes()) {
        config.global.set_root_path(&p);
    }
    let _ = Node::<Ipc>::list(&config, |state| {
        match &state {
            NodeState::Alive(view) => {
                if let Some(d) = view.details() {
                    let pid = d.process_id().value() as u32;
                    live.push(pid);
                    if d.name().as_str() == SIM_NODE_NAME {
                        server = Some(pid);
                    }
                } else {
                    inaccessible += 1;
                }
            }
            NodeState::Dead(_) => dead += 1,
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => inaccessible += 1,
        }
        CallbackProgression::Continue
    });
    (live, server, dead, inaccessible)
}

/// Every quadsim file on this machine, `(instance, path, bytes)`, sorted.
fn all_files() -> Result<Vec<(String, PathBuf, u64)>, RootError> {
    let mut files = Vec::new();
    scan(Path::new("/dev/shm"), 0, &mut files);
    for root in &roots()? {
        scan(Path::new(root), 2, &mut files);
    }
    files.sort();
    Ok(files)
}

/// The files of exactly `instance` (not of an instance whose name merely starts the same way,
/// e.g. `a` and `a_1`): shared memory, node and service records, event sockets.
pub fn files_of(instance: &str) -> Result<Vec<PathBuf>, RootError> {
    Ok(all_files()?
        .into_iter()
        .filter(|(name, _, _)| name == instance)
        .map(|(_, path, _)| path)
        .collect())
}

/// Lists the instances that have files on this machine, sorted by name.
pub fn list() -> Result<Vec<InstanceInfo>, RootError> {
    let files = all_files()?;
    let roots = roots()?;
    let mut out: Vec<InstanceInfo> = Vec::new();
    for (name, path, bytes) in files {
        match out.last_mut() {
            Some(i) if i.name == name => i.files.push((path, bytes)),
            _ => out.push(InstanceInfo {
                name,
                server_pid: None,
                live_pids: Vec::new(),
                dead_nodes: 0,
                inaccessible_nodes: 0,
                lock_pid: None,
                files: vec![(path, bytes)],
            }),
        }
    }
    for info in &mut out {
        let Ok(name) = InstanceName::new(&info.name) else {
            continue;
        };
        for root in &roots {
            let (live, server, dead, inaccessible) = nodes_of(&name, root);
            info.live_pids.extend(live);
            info.server_pid = info.server_pid.or(server);
            info.dead_nodes += dead;
            info.inaccessible_nodes += inaccessible;
        }
        info.lock_pid = crate::lock::holder(&crate::lock::lock_path(&name));
        info.server_pid = info.server_pid.or(info.lock_pid.filter(|p| *p != 0));
        info.live_pids.sort_unstable();
        info.live_pids.dedup();
        info.files.sort();
    }
    Ok(out)
}

/// Removes the files of `info` if no live process uses the instance (checked again here,
/// the serving lock first): first through iceoryx2 (dead nodes' resources), then whatever is
/// left by hand, then node folders left empty. Does nothing to a live instance: its files
/// are reported in [`CleanReport::left`]. A file owned by another user is left and reported.
pub fn clean(info: &InstanceInfo) -> CleanReport {
    let mut report = CleanReport::default();
    let Ok(name) = InstanceName::new(&info.name) else {
        return report;
    };
    if let Some(pid) = crate::lock::holder(&crate::lock::lock_path(&name)) {
        let why = format!("instance `{name}` is alive (pid {pid} holds its serving lock)");
        report.left = info
            .files
            .iter()
            .map(|(p, _)| (p.display().to_string(), why.clone()))
            .collect();
        return report;
    }
    let roots = roots().unwrap_or_default();
    for root in &roots {
        let (live, _, _, inaccessible) = nodes_of(&name, root);
        if !live.is_empty() || inaccessible > 0 {
            return report;
        }
    }
    // SAFETY: getuid cannot fail.
    let me = unsafe { libc::getuid() };
    // Dead nodes' resources, the iceoryx2 way (only under the current root).
    if let Err(e) = crate::remove_stale_resources(&info.name) {
        report.left.push((
            format!("instance `{name}`"),
            format!("iceoryx2 cleanup: {e}"),
        ));
    }
    let mut files = Vec::new();
    scan(Path::new("/dev/shm"), 0, &mut files);
    for root in &roots {
        scan(Path::new(root), 2, &mut files);
    }
    let mut dirs = Vec::new();
    for (n, path, _) in files {
        if n != info.name {
            continue;
        }
        if let Ok(m) = std::fs::symlink_metadata(&path) {
            if m.uid() != me {
                report.left.push((
                    path.display().to_string(),
                    format!("owned by uid {}, not by this user (uid {me})", m.uid()),
                ));
                continue;
            }
        }
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => report
                .left
                .push((path.display().to_string(), e.to_string())),
        }
        if let Some(parent) = path.parent() {
            dirs.push(parent.to_path_buf());
        }
    }
    // Node folders (`<root>/nodes/<id>/`) whose last file was the instance's; `remove_dir`
    // refuses a non-empty folder, so nothing else is touched.
    dirs.sort();
    dirs.dedup();
    for d in dirs {
        if d.parent().and_then(Path::file_name) == Some(std::ffi::OsStr::new("nodes")) {
            let _ = std::fs::remove_dir(&d);
        }
    }
    // Count what the listing held and is gone now (iceoryx2's cleanup removed some).
    report.removed = info.files.iter().filter(|(p, _)| !p.exists()).count();
    report
}

#[cfg(test)]
mod tests {
    use super::split_name;

    #[test]
    fn names_with_underscores_split_where_iceoryx_names_start() {
        let h = "0354a209029e7d094a819e2d4030ea331e6caaf0";
        let u = crate::names::user_prefix();
        assert_eq!(
            split_name(&format!("{u}lay_1_{h}_4753.data")),
            Some("lay_1")
        );
        assert_eq!(split_name(&format!("{u}w0_{h}.service")), Some("w0"));
        assert_eq!(
            split_name(&format!("{u}w0_{h}_node.0_10_0.global_mgmt")),
            Some("w0")
        );
        assert_eq!(
            split_name(&format!("{u}a_123_4750.port_tag")),
            Some("a_123")
        );
        assert_eq!(
            split_name(&format!("{u}t12-w0_node.details")),
            Some("t12-w0")
        );
        assert_eq!(
            split_name(&format!("{u}x_314077010810104499405695.node_monitor")),
            Some("x")
        );
        assert_eq!(split_name("iox2_foo"), None);
        assert_eq!(split_name(&format!("{u}nothing")), None);
        assert_eq!(split_name(&format!("{u}w0_serve.lock")), Some("w0"));
        // Another user's files, and files of the old unprefixed layout, are not this user's.
        let q = crate::names::FILE_PREFIX;
        assert_eq!(split_name(&format!("{q}u999999_w0_{h}.service")), None);
        assert_eq!(split_name(&format!("{q}w0_{h}.service")), None);
    }
}
