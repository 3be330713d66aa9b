//! iceoryx2 nodes of an instance: creating them, finding the live sim-server, cleaning up what
//! dead processes left behind.

use std::sync::Once;

use iceoryx2::config::Config;
use iceoryx2::prelude::{
    CallbackProgression, LogLevel, Node, NodeBuilder, NodeName, NodeState, SignalHandlingMode,
};

use crate::error::CreateError;
use crate::names::{InstanceName, InstanceNameError};
use crate::root::config_for;
use crate::Ipc;

/// The live sim-server of `instance`, if there is one: the pid of a live node named
/// `quadsim-sim` other than this process's.
pub fn serving_pid(instance: &InstanceName) -> Option<u32> {
    use iceoryx2::node::NodeView;
    let config = config_for(instance).ok()?;
    let me = std::process::id();
    let mut found = None;
    let _ = Node::<Ipc>::list(&config, |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(d) = view.details() {
                let pid = d.process_id().value() as u32;
                if d.name().as_str() == SIM_NODE_NAME && pid != me {
                    found = Some(pid);
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    });
    found
}

/// Node name of a sim-server's endpoint.
pub(crate) const SIM_NODE_NAME: &str = "quadsim-sim";

/// Sets iceoryx2's log level to `Error`, or to `IOX2_LOG_LEVEL` when that is set. Runs once
/// per process; both endpoint constructors call it.
///
/// `Warn` is not quiet enough: when a peer dies, iceoryx2 logs several KB of `[W]` struct dumps
/// (stale connections, dead-node cleanup) for an event this crate already reports in one line
/// (`WaitError::PeerGone`, a sim-server's `peer lost`).
pub fn quiet_logging() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error));
}

/// Removes the resources that dead processes of `instance` left behind (shared memory, sockets,
/// node records) by creating and dropping a node of the instance, and removes the instance's
/// global management segment if no live node remains. Returns how many dead nodes were cleaned
/// up and how many could not be (e.g. no permission).
pub fn remove_stale_resources(instance: &str) -> Result<(u64, u64), CreateError> {
    let instance = InstanceName::new(instance)?;
    let config = config_for(&instance)?;
    let dead_before = count_dead_nodes(&config);
    let mut domain = DomainGuard::new(&instance)?;
    let node = create_node(&instance, "quadsim-cleanup")?;
    domain.arm();
    // Blocking, a little: a dead node another process is cleaning up at that moment (its
    // cleaner lock held) is waited for instead of counted as failed.
    node.blocking_cleanup_dead_nodes(std::time::Duration::from_millis(500));
    let dead_after = count_dead_nodes(&config);
    drop(node);
    drop(domain);
    Ok((dead_before.saturating_sub(dead_after), dead_after))
}

fn count_dead_nodes(config: &Config) -> u64 {
    let mut dead = 0;
    // A failed listing counts as nothing found; the cleanup itself reports through iceoryx2's
    // log.
    let _ = Node::<Ipc>::list(config, |state| {
        if matches!(state, NodeState::Dead(_)) {
            dead += 1;
        }
        CallbackProgression::Continue
    });
    dead
}

/// Owned by each endpoint as its last field (so it drops after the node): when no node of the
/// instance is left, it removes the instance's global management segment.
///
/// iceoryx2 0.10 keeps, per file prefix, a *persistent* shared-memory segment
/// (`<prefix>…_node.0_10_0.global_mgmt`, a node counter used in unique ids) that no node ever
/// removes. With one prefix per instance that would leave one file per instance name in
/// `/dev/shm` forever; this guard removes it once the instance is unused. A node of the same
/// instance created concurrently keeps its mapping; the next one creates a fresh segment (ids
/// stay unique: they also hold the pid and the creation time).
///
/// It removes nothing until armed, once its node exists: a node that could not be created
/// (its files another user's, or half-made by a live process) must not take the segment with
/// it. And it removes only this user's regular file.
pub(crate) struct DomainGuard {
    config: Config,
    instance: InstanceName,
    armed: bool,
}

impl DomainGuard {
    /// Create it before the node, so that on every path the node drops first.
    pub(crate) fn new(instance: &InstanceName) -> Result<Self, CreateError> {
        Ok(Self {
            config: config_for(instance)?,
            instance: instance.clone(),
            armed: false,
        })
    }

    /// The node exists: the segment is ours to remove once no node is left.
    pub(crate) fn arm(&mut self) {
        self.armed = true;
    }
}

impl Drop for DomainGuard {
    fn drop(&mut self) {
        use std::os::unix::fs::MetadataExt;
        if !self.armed {
            return;
        }
        // SAFETY: getuid cannot fail.
        let me = unsafe { libc::getuid() };
        let ours = std::fs::symlink_metadata(crate::shm::global_mgmt_path(&self.instance))
            .is_ok_and(|m| m.file_type().is_file() && m.uid() == me);
        if !ours {
            return;
        }
        let mut nodes = 0_usize;
        let listed = Node::<Ipc>::list(&self.config, |_| {
            nodes += 1;
            CallbackProgression::Continue
        });
        if listed.is_ok() && nodes == 0 {
            // SAFETY: no node of this instance exists (the listing is empty), so no process
            // uses the instance's iceoryx2 domain apart from one racing to create a node, which
            // is harmless (see the type's docs). The result is ignored: the segment may already
            // be gone.
            let _ = unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Ipc>(&self.config) };
            // The wake segment first: its check reads the lock file the next line removes.
            crate::wake::remove_if_stale(&self.instance);
            crate::lock::remove_if_stale(&self.instance);
        }
    }
}

/// A live process other than this one that uses `instance`: the holder of its serving lock,
/// a live node listed under this root, or the process its name says owns it.
fn live_user(instance: &InstanceName, config: &Config) -> Option<u32> {
    use iceoryx2::node::NodeView;
    let me = std::process::id();
    if let Some(pid) = crate::lock::holder(&crate::lock::lock_path(instance)) {
        if pid != me {
            return Some(pid);
        }
    }
    let mut found = None;
    let _ = Node::<Ipc>::list(config, |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(d) = view.details() {
                let pid = d.process_id().value() as u32;
                if pid != me {
                    found = Some(pid);
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    });
    found.or_else(|| {
        crate::owner_pid(instance.as_str())
            .filter(|&p| p != me && std::path::Path::new(&format!("/proc/{p}")).exists())
    })
}

/// Creates a node of `instance`. First the instance's files in `/dev/shm` are checked
/// ([`crate::shm::check_files`]: another user's or a non-file is refused, a dead creator's
/// half-made segment removed) and the global management segment is made owner-only
/// ([`crate::shm::create_global_mgmt`]), so that iceoryx2 neither waits on a leftover nor
/// makes a world-writable file.
pub(crate) fn create_node(instance: &InstanceName, name: &str) -> Result<Node<Ipc>, CreateError> {
    quiet_logging();
    let config = config_for(instance)?;
    crate::shm::check_files(instance, || live_user(instance, &config))?;
    crate::shm::create_global_mgmt(instance)?;
    let node_name = NodeName::new(name).map_err(|_| InstanceNameError::Iceoryx {
        name: instance.as_str().to_owned(),
        what: "node name",
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|source| CreateError::Node {
            instance: instance.clone(),
            source,
        })
}
