//! iceoryx2 building blocks: service names, the node configuration, and the ports of each side.
//!
//! One sim-server instance and its policy side meet on five iceoryx2 services whose names all
//! carry the instance name ([`InstanceName`]):
//!
//! | service | pattern | payload | writer → reader |
//! | --- | --- | --- | --- |
//! | `quadsim/<instance>/observation` | publish-subscribe | [`ObservationSample`] | sim → policy |
//! | `quadsim/<instance>/action` | publish-subscribe | [`ActionSample`] | policy → sim |
//! | `quadsim/<instance>/control` | request-response | [`ControlRequest`] → [`ControlResponse`] | policy → sim → policy |
//! | `quadsim/<instance>/observation-event` | event | wake-ups of the policy side | sim → policy |
//! | `quadsim/<instance>/action-event` | event | wake-ups of the sim side | policy → sim |
//!
//! A publish-subscribe or request-response service wakes nobody: after each send the sender
//! notifies the peer's event service ([`event_id`] tells what was sent), and the receiver blocks
//! on its listener. Each side has a single listener, so one wait covers everything it can
//! receive; a wake-up only means "look at your inputs", which the wait loops always do before
//! blocking, so no notification can be lost.
//!
//! [`SimSide`] (the sim-server) and [`PolicySide`] (the trainer or policy-runtime) own the ports.
//! [`uds`] is a Unix-socket transport carrying the same bytes, for baselines; [`bench`](mod@bench) measures
//! round trips over all of them.
//!
//! # Isolation, stale resources and peers
//!
//! - Every instance has its own iceoryx2 [`Config`] ([`config_for`]): the file prefix
//!   `qs_<instance>_` puts its shared memory (`/dev/shm`), sockets and node records
//!   (the private root, [`ipc_root`]) apart from every other instance and every other iceoryx2 user, so
//!   parallel instances never meet, not even in node listings. The global iceoryx2 config (and
//!   any `iceoryx2.toml`) is never read.
//! - A process killed with `kill -9` leaves its node's resources behind. The config has
//!   `cleanup_dead_nodes_on_creation` (and `..._on_open`, `..._on_destruction`) set, so the next
//!   node of the same instance removes them before it creates its ports: a restarted sim-server
//!   starts cleanly. [`remove_stale_resources`] does the same on demand.
//! - Every wait has a timeout. A wait with nothing to receive also checks, every
//!   [`LIVENESS_INTERVAL`], whether the peer still exists: dead nodes attached to the peer's
//!   service are cleaned up, and if the peer's port is gone the wait ends with `PeerGone`.
//!
//! # Threads, allocation, logging
//!
//! - The ports use [`iceoryx2::service::ipc::Service`] (single-threaded ports): a [`SimSide`] or
//!   [`PolicySide`] is not `Send`; create it on the thread that uses it.
//! - After creation, waiting and receiving do not allocate; only the liveness check of a wait
//!   that found nothing for [`LIVENESS_INTERVAL`] and the error paths may. Publishing allocates
//!   one small block per sample *inside iceoryx2 0.10* (`Publisher::loan_uninit` boxes an `Rc`
//!   of per-loan state; its API has no loan without it), nothing in this crate
//!   (`tests/ipc_no_alloc.rs` holds both to that).
//! - [`quiet_logging`] (called by both constructors) sets iceoryx2's log level to `Warn` unless
//!   `IOX2_LOG_LEVEL` says otherwise.

use std::fmt;
use std::sync::{Arc, Once};
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::NotifierNotifyError;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::{
    ipc, CallbackProgression, FileName, LogLevel, Node, NodeBuilder, NodeName, NodeState,
    PortFactory, SemanticString, ServiceName, SignalHandlingMode,
};
use thiserror::Error;

use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseCreateError, RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

use crate::wire::{ActionSample, ControlRequest, ControlResponse, ObservationSample, SampleError};

pub mod bench;
pub mod control;
pub mod instances;
pub mod policy;
pub mod sim;
pub mod stop;
pub mod uds;

pub use control::ControlClient;
pub use policy::PolicySide;
pub use sim::{ControlCall, SimSide};

/// The iceoryx2 service flavour used by both sides (inter-process, single-threaded ports).
pub type Ipc = ipc::Service;

/// First component of every service name.
pub const SERVICE_ROOT: &str = "quadsim";

/// Longest accepted instance name. iceoryx2 names a listener's Unix socket
/// `<root><prefix><id>.event` and `sun_path` holds 108 bytes; with a root of up to 24 bytes
/// (`/dev/shm/quadsim-<uid>/`, `/run/user/<uid>/quadsim/`) this bound keeps the
/// prefix `qs_<instance>_` short enough.
pub const MAX_INSTANCE_LEN: usize = 40;

/// How often a wait that receives nothing checks that its peer still exists.
pub const LIVENESS_INTERVAL: Duration = Duration::from_millis(20);

/// Event ids carried by the two event services.
pub mod event_id {
    /// On `observation-event`: an observation was published.
    pub const OBSERVATION: usize = 1;
    /// On `observation-event`: a control response was sent.
    pub const CONTROL_RESPONSE: usize = 2;
    /// On `action-event`: an action was published.
    pub const ACTION: usize = 1;
    /// On `action-event`: a control request was sent.
    pub const CONTROL_REQUEST: usize = 2;
    /// Largest id used (the event services' `event_id_max_value`).
    pub const MAX: usize = 2;
}

/// Why an instance name was refused.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum InstanceNameError {
    /// The name is empty.
    #[error("the instance name is empty")]
    Empty,
    /// The name is longer than [`MAX_INSTANCE_LEN`].
    #[error("instance name `{name}` has {len} characters, at most {max} are allowed")]
    TooLong {
        /// The name.
        name: String,
        /// Its length.
        len: usize,
        /// [`MAX_INSTANCE_LEN`].
        max: usize,
    },
    /// The name has a character outside `[A-Za-z0-9_-]`.
    #[error(
        "instance name `{name}` has character {ch:?} at {index}; only [A-Za-z0-9_-] is allowed"
    )]
    InvalidChar {
        /// The name.
        name: String,
        /// The character.
        ch: char,
        /// Its character index.
        index: usize,
    },
    /// iceoryx2 refused a name derived from the instance name (should not happen once the
    /// checks above passed).
    #[error("iceoryx2 refuses the {what} derived from instance name `{name}`")]
    Iceoryx {
        /// The name.
        name: String,
        /// Which derived name (`file prefix`, `service name`).
        what: &'static str,
    },
}

/// A validated instance name: non-empty, at most [`MAX_INSTANCE_LEN`] characters of
/// `[A-Za-z0-9_-]`. Cheap to clone.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct InstanceName(Arc<str>);

impl InstanceName {
    /// Validates `name`.
    pub fn new(name: &str) -> Result<Self, InstanceNameError> {
        if name.is_empty() {
            return Err(InstanceNameError::Empty);
        }
        if let Some((index, ch)) = name
            .chars()
            .enumerate()
            .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
        {
            return Err(InstanceNameError::InvalidChar {
                name: name.to_owned(),
                ch,
                index,
            });
        }
        if name.len() > MAX_INSTANCE_LEN {
            return Err(InstanceNameError::TooLong {
                name: name.to_owned(),
                len: name.len(),
                max: MAX_INSTANCE_LEN,
            });
        }
        Ok(Self(Arc::from(name)))
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this instance: `qs_<instance>_`.
    pub fn file_prefix(&self) -> String {
        format!("qs_{}_", self.0)
    }

    /// Full name of one of the instance's services, e.g. `quadsim/w3/observation`.
    pub fn service_name(&self, service: ServiceKind) -> String {
        format!("{SERVICE_ROOT}/{}/{}", self.0, service.suffix())
    }
}

impl fmt::Display for InstanceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The services of one instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ServiceKind {
    /// `observation`: [`ObservationSample`]s, sim → policy.
    Observation,
    /// `action`: [`ActionSample`]s, policy → sim.
    Action,
    /// `control`: [`ControlRequest`] → [`ControlResponse`].
    Control,
    /// `observation-event`: wake-ups of the policy side.
    ObservationEvent,
    /// `action-event`: wake-ups of the sim side.
    ActionEvent,
}

impl ServiceKind {
    /// All services.
    pub const ALL: [ServiceKind; 5] = [
        ServiceKind::Observation,
        ServiceKind::Action,
        ServiceKind::Control,
        ServiceKind::ObservationEvent,
        ServiceKind::ActionEvent,
    ];

    /// Last component of the service name.
    pub const fn suffix(self) -> &'static str {
        match self {
            ServiceKind::Observation => "observation",
            ServiceKind::Action => "action",
            ServiceKind::Control => "control",
            ServiceKind::ObservationEvent => "observation-event",
            ServiceKind::ActionEvent => "action-event",
        }
    }
}

/// Displays `quadsim/<instance>/<service>` without allocating.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServiceRef {
    /// The instance.
    pub instance: InstanceName,
    /// The service.
    pub service: ServiceKind,
}

impl fmt::Display for ServiceRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{SERVICE_ROOT}/{}/{}",
            self.instance,
            self.service.suffix()
        )
    }
}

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
    let domain = DomainGuard::new(&instance)?;
    let node = create_node(&instance, "quadsim-cleanup")?;
    node.try_cleanup_dead_nodes();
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
pub(crate) struct DomainGuard {
    config: Config,
}

impl DomainGuard {
    /// Create it before the node, so that on every path the node drops first.
    pub(crate) fn new(instance: &InstanceName) -> Result<Self, CreateError> {
        Ok(Self {
            config: config_for(instance)?,
        })
    }
}

impl Drop for DomainGuard {
    fn drop(&mut self) {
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
        }
    }
}

pub(crate) fn create_node(instance: &InstanceName, name: &str) -> Result<Node<Ipc>, CreateError> {
    quiet_logging();
    let config = config_for(instance)?;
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

pub(crate) fn service_name(
    instance: &InstanceName,
    service: ServiceKind,
) -> Result<ServiceName, InstanceNameError> {
    ServiceName::new(&instance.service_name(service)).map_err(|_| InstanceNameError::Iceoryx {
        name: instance.as_str().to_owned(),
        what: "service name",
    })
}

/// Subscriber buffer of the observation and action services. Lockstep has one sample in
/// flight; the slack absorbs realtime jitter. Overflow drops the oldest sample (a publisher never
/// blocks on a slow reader).
pub const SUBSCRIBER_BUFFER: usize = 4;

pub(crate) type ObservationService = publish_subscribe::PortFactory<Ipc, ObservationSample, ()>;
pub(crate) type ActionService = publish_subscribe::PortFactory<Ipc, ActionSample, ()>;
pub(crate) type ControlService =
    request_response::PortFactory<Ipc, ControlRequest, (), ControlResponse, ()>;
pub(crate) type EventService = event::PortFactory<Ipc>;

/// The five services of one instance, opened (or created) with the same settings by both sides:
///
/// - observation / action: one publisher (a second sim-server or policy side of the same
///   instance fails to create its publisher), up to 4 subscribers, [`SUBSCRIBER_BUFFER`],
///   safe overflow, no history;
/// - control: one server, up to 4 clients, no fire-and-forget requests;
/// - events: up to 4 notifiers and 4 listeners, event ids up to [`event_id::MAX`].
pub(crate) struct Services {
    pub(crate) instance: InstanceName,
    pub(crate) observation: ObservationService,
    pub(crate) action: ActionService,
    pub(crate) control: ControlService,
    pub(crate) observation_event: EventService,
    pub(crate) action_event: EventService,
}

impl Services {
    pub(crate) fn open(node: &Node<Ipc>, instance: &InstanceName) -> Result<Self, CreateError> {
        let err = |service: ServiceKind| {
            let service = ServiceRef {
                instance: instance.clone(),
                service,
            };
            move |e: Box<dyn std::error::Error + Send + Sync>| CreateError::Service {
                service,
                source: e,
            }
        };
        let observation_name = service_name(instance, ServiceKind::Observation)?;
        let observation = open_stream::<ObservationSample>(node, &observation_name)
            .map_err(|e| err(ServiceKind::Observation)(Box::new(e)))?;
        let action_name = service_name(instance, ServiceKind::Action)?;
        let action = open_stream::<ActionSample>(node, &action_name)
            .map_err(|e| err(ServiceKind::Action)(Box::new(e)))?;
        let control_name = service_name(instance, ServiceKind::Control)?;
        let control = retry_creation_race(|| {
            node.service_builder(&control_name)
                .request_response::<ControlRequest, ControlResponse>()
                .max_servers(1)
                .max_clients(4)
                .enable_fire_and_forget_requests(false)
                .max_active_requests_per_client(2)
                .max_response_buffer_size(2)
                .max_nodes(8)
                .open_or_create()
        })
        .map_err(|e| err(ServiceKind::Control)(Box::new(e)))?;
        let event = |kind: ServiceKind| -> Result<EventService, CreateError> {
            let name = service_name(instance, kind)?;
            retry_creation_race(|| {
                node.service_builder(&name)
                    .event()
                    .max_notifiers(4)
                    .max_listeners(4)
                    .event_id_max_value(event_id::MAX)
                    .max_nodes(8)
                    .open_or_create()
            })
            .map_err(|e| err(kind)(Box::new(e)))
        };
        let observation_event = event(ServiceKind::ObservationEvent)?;
        let action_event = event(ServiceKind::ActionEvent)?;
        Ok(Self {
            instance: instance.clone(),
            observation,
            action,
            control,
            observation_event,
            action_event,
        })
    }

    pub(crate) fn service_ref(&self, service: ServiceKind) -> ServiceRef {
        ServiceRef {
            instance: self.instance.clone(),
            service,
        }
    }

    pub(crate) fn port_error<E: std::error::Error + Send + Sync + 'static>(
        &self,
        service: ServiceKind,
        port: &'static str,
    ) -> impl FnOnce(E) -> CreateError + '_ {
        move |e| CreateError::Port {
            service: self.service_ref(service),
            port,
            source: Box::new(e),
        }
    }
}

/// Opens (or creates) the publish-subscribe service `name` carrying `T`, with the settings
/// both sides must agree on (see [`Services`]).
fn open_stream<T: fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> Result<publish_subscribe::PortFactory<Ipc, T, ()>, PublishSubscribeOpenOrCreateError> {
    retry_creation_race(|| {
        node.service_builder(name)
            .publish_subscribe::<T>()
            .max_publishers(1)
            .max_subscribers(4)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .max_nodes(8)
            .open_or_create()
    })
}

/// An open-or-create failure that comes from a peer creating or removing the same service at
/// that moment, not from the service itself.
trait CreationRace {
    fn is_creation_race(&self) -> bool;
}

/// The same three cases for each pattern's open-or-create error: iceoryx2 0.10 names them
/// alike but gives every pattern its own enums.
macro_rules! creation_race {
    ($either:ident: $open:ident($open_error:ident), $create:ident($create_error:ident)) => {
        impl CreationRace for $either {
            fn is_creation_race(&self) -> bool {
                matches!(
                    self,
                    Self::SystemInFlux
                        | Self::$open($open_error::HangsInCreation)
                        | Self::$create(
                            $create_error::IsBeingCreatedByAnotherInstance
                                | $create_error::AlreadyExists
                        )
                )
            }
        }
    };
}

creation_race!(PublishSubscribeOpenOrCreateError:
    PublishSubscribeOpenError(PublishSubscribeOpenError),
    PublishSubscribeCreateError(PublishSubscribeCreateError));
creation_race!(RequestResponseOpenOrCreateError:
    RequestResponseOpenError(RequestResponseOpenError),
    RequestResponseCreateError(RequestResponseCreateError));
creation_race!(EventOpenOrCreateError:
    EventOpenError(EventOpenError),
    EventCreateError(EventCreateError));

/// Attempts of [`retry_creation_race`].
const CREATION_RACE_ATTEMPTS: u32 = 5;

/// Runs `open_or_create` again while it fails with a [`CreationRace`], up to
/// [`CREATION_RACE_ATTEMPTS`] times.
///
/// A policy side opening the services while its sim-server removes them on exit can open a
/// service's static record that is being unlinked: iceoryx2 0.10 waits `creation_timeout` (1 s)
/// for it to be finalized and reports `HangsInCreation`. By the next attempt the record is gone
/// and the service is created afresh, so the caller goes on to wait for a server instead of
/// failing.
fn retry_creation_race<T, E: CreationRace>(
    mut open_or_create: impl FnMut() -> Result<T, E>,
) -> Result<T, E> {
    let mut attempt = 1;
    loop {
        match open_or_create() {
            Err(e) if e.is_creation_race() && attempt < CREATION_RACE_ATTEMPTS => {
                attempt += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
            result => return result,
        }
    }
}

/// Removes the resources of dead nodes attached to `factory`'s service; returns whether the
/// service still has at least one `port` of the peer (`count` reads it from the dynamic config).
pub(crate) fn peer_present<F: PortFactory>(factory: &F, count: impl Fn(&F) -> usize) -> bool {
    if count(factory) == 0 {
        return false;
    }
    let mut dead = false;
    let listed = factory.nodes(|state| {
        if matches!(state, NodeState::Dead(_)) {
            dead = true;
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    if dead || listed.is_err() {
        factory.try_cleanup_dead_nodes();
    }
    count(factory) > 0
}

/// How a wait blocks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WaitMode {
    /// Block on the event listener (a syscall each way, ≈ 8–10 µs round trip). The default:
    /// costs no CPU while waiting.
    #[default]
    Event,
    /// Busy-poll the ports (≈ 1–2 µs round trip when both sides have a core). Burns a core;
    /// with fewer free cores than spinning processes they preempt each other (ms outliers).
    Spin,
    /// Busy-poll for the given time, then block on the event listener.
    Hybrid(Duration),
}

impl std::str::FromStr for WaitMode {
    type Err = String;

    /// `event`, `spin`, or `hybrid:MICROSECONDS` (spin that long, then block).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "event" => Ok(WaitMode::Event),
            "spin" => Ok(WaitMode::Spin),
            _ => match s.strip_prefix("hybrid:").map(str::parse::<u64>) {
                Some(Ok(us)) => Ok(WaitMode::Hybrid(Duration::from_micros(us))),
                _ => Err(format!(
                    "wait mode '{s}': expected event, spin or hybrid:MICROSECONDS"
                )),
            },
        }
    }
}

impl fmt::Display for WaitMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WaitMode::Event => f.write_str("event"),
            WaitMode::Spin => f.write_str("spin"),
            WaitMode::Hybrid(d) => write!(f, "hybrid:{}", d.as_micros()),
        }
    }
}

/// What a wait was waiting for (for timeout messages).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Waited {
    /// An observation.
    Observation,
    /// The action answering `(episode, step)`.
    Action {
        /// Episode.
        episode: u64,
        /// Step.
        step: u64,
    },
    /// A control request.
    ControlRequest,
    /// A control server to appear.
    Server,
    /// A policy side to attach.
    Policy,
    /// The response to a control request.
    ControlResponse,
}

impl fmt::Display for Waited {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Waited::Observation => f.write_str("an observation"),
            Waited::Action { episode, step } => {
                write!(f, "the action for episode {episode} step {step}")
            }
            Waited::ControlRequest => f.write_str("a control request"),
            Waited::Server => f.write_str("the control server (sim-server)"),
            Waited::Policy => f.write_str("a policy side"),
            Waited::ControlResponse => f.write_str("a control response"),
        }
    }
}

/// Counts of received samples that were not used.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Samples refused by validation (each was returned as an error once).
    pub refused_samples: u64,
    /// Samples of earlier episodes, dropped silently.
    pub stale_samples: u64,
}

/// Why a [`SimSide`] or [`PolicySide`] could not be created.
#[derive(Debug, Error)]
pub enum CreateError {
    /// The instance name is invalid.
    #[error(transparent)]
    InstanceName(#[from] InstanceNameError),
    /// The private iceoryx2 root folder cannot be used.
    #[error(transparent)]
    Root(#[from] RootError),
    /// A live sim-server already serves the instance.
    #[error("quadsim instance `{instance}` is already served by sim-server pid {pid}; stop it first or choose another --instance")]
    AlreadyServed {
        /// The instance.
        instance: InstanceName,
        /// The serving process.
        pid: u32,
    },
    /// iceoryx2 could not create the node.
    #[error("quadsim instance `{instance}`: cannot create the iceoryx2 node: {source:?}")]
    Node {
        /// The instance.
        instance: InstanceName,
        /// iceoryx2's reason.
        source: NodeCreationFailure,
    },
    /// A service could not be opened or created (e.g. it exists with other settings or types:
    /// a peer built from another revision).
    #[error("cannot open or create service `{service}`: {source}")]
    Service {
        /// The service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A port could not be created (e.g. the service's port limit is reached because another
    /// live process of this instance holds it).
    #[error("cannot create the {port} on service `{service}`: {source}")]
    Port {
        /// The service.
        service: ServiceRef,
        /// Which port (`publisher`, `subscriber`, `notifier`, `listener`, `server`, `client`).
        port: &'static str,
        /// iceoryx2's reason.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Why a sample could not be published.
#[derive(Debug, Error)]
pub enum PublishError {
    /// No shared-memory sample could be loaned.
    #[error("`{service}`: cannot loan a sample: {source:?}")]
    Loan {
        /// The service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: LoanError,
    },
    /// The sample could not be delivered.
    #[error("`{service}`: cannot send: {source:?}")]
    Send {
        /// The service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: SendError,
    },
    /// The peer could not be woken up.
    #[error("`{service}`: cannot notify the peer: {source:?}")]
    Notify {
        /// The event service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: NotifierNotifyError,
    },
}

/// Why a wait ended without a sample.
#[derive(Debug, Error)]
pub enum WaitError {
    /// Nothing arrived in time.
    #[error("quadsim instance `{instance}`: timed out after {after:?} waiting for {what}")]
    Timeout {
        /// The instance.
        instance: InstanceName,
        /// What was awaited.
        what: Waited,
        /// The timeout.
        after: Duration,
    },
    /// The peer's port on the service is gone (its process exited or died).
    #[error("`{service}`: the peer is gone (no live {port} on the service)")]
    PeerGone {
        /// The service whose peer port vanished.
        service: ServiceRef,
        /// The missing port (`publisher`, `server`).
        port: &'static str,
    },
    /// A sample arrived and was refused; it is consumed, wait again to go on.
    #[error("`{service}`: sample refused: {source}")]
    Refused {
        /// The service.
        service: ServiceRef,
        /// Why.
        source: SampleError,
    },
    /// A control request arrived while the sim waited for an action: handle it
    /// ([`SimSide::poll_control`]) before waiting again.
    #[error("quadsim instance `{instance}`: a control request is pending")]
    ControlPending {
        /// The instance.
        instance: InstanceName,
    },
    /// iceoryx2 failed to receive.
    #[error("`{service}`: cannot receive: {source:?}")]
    Receive {
        /// The service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: ReceiveError,
    },
    /// A stop was requested (SIGINT / SIGTERM, see [`stop`]) while waiting.
    #[error("quadsim instance `{instance}`: stopped by {} while waiting for {what}", stop::signal_name(*signal))]
    Stopped {
        /// The instance.
        instance: InstanceName,
        /// What was awaited.
        what: Waited,
        /// The signal.
        signal: i32,
    },
    /// iceoryx2 failed to wait on the event listener.
    #[error("`{service}`: cannot wait on the listener: {source:?}")]
    Listener {
        /// The event service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: ListenerWaitError,
    },
}

/// Why a control request got no valid response.
#[derive(Debug, Error)]
pub enum RequestError {
    /// No control server appeared within the timeout (no sim-server for this instance).
    #[error("quadsim instance `{instance}`: no sim-server (control server) within {after:?}")]
    NoServer {
        /// The instance.
        instance: InstanceName,
        /// The timeout.
        after: Duration,
    },
    /// The request could not be loaned or sent.
    #[error("`{service}`: cannot send the request: {source:?}")]
    Send {
        /// The service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: RequestSendError,
    },
    /// The server could not be woken up.
    #[error("`{service}`: cannot notify the server: {source:?}")]
    Notify {
        /// The event service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: NotifierNotifyError,
    },
    /// No response within the timeout.
    #[error("quadsim instance `{instance}`: no response to the {kind} request within {after:?}")]
    Timeout {
        /// The instance.
        instance: InstanceName,
        /// Request kind (`reset`, `stats`, `shutdown`, or `unknown`).
        kind: &'static str,
        /// The timeout.
        after: Duration,
    },
    /// The server dropped the request without responding.
    #[error("`{service}`: the server dropped the request without a response")]
    Dropped {
        /// The service.
        service: ServiceRef,
    },
    /// Waiting for the response failed (the server died, or iceoryx2 failed).
    #[error(transparent)]
    Wait(#[from] WaitError),
}

/// Why a control response could not be sent.
#[derive(Debug, Error)]
pub enum RespondError {
    /// No response sample could be loaned.
    #[error("`{service}`: cannot loan a response: {source:?}")]
    Loan {
        /// The service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: LoanError,
    },
    /// The response could not be delivered (the client may be gone).
    #[error("`{service}`: cannot send the response: {source:?}")]
    Send {
        /// The service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: SendError,
    },
    /// The client could not be woken up.
    #[error("`{service}`: cannot notify the client: {source:?}")]
    Notify {
        /// The event service.
        service: ServiceRef,
        /// iceoryx2's reason.
        source: NotifierNotifyError,
    },
}

/// Deadline bookkeeping shared by the wait loops; `Duration::MAX` waits forever.
pub(crate) struct Deadline {
    end: Option<Instant>,
    next_liveness: Instant,
    spin_until: Option<Instant>,
}

/// What the wait loop should do after a poll found nothing.
pub(crate) enum Pause {
    /// Time is up.
    Expired,
    /// Time for a liveness check.
    Liveness,
    /// Poll again (after spinning or blocking on the listener).
    Again,
    /// A stop was requested ([`stop`]): end the wait with [`WaitError::Stopped`].
    Stopped(i32),
}

impl Deadline {
    pub(crate) fn new(timeout: Duration, mode: WaitMode) -> Self {
        let start = Instant::now();
        let spin_until = match mode {
            WaitMode::Event => None,
            WaitMode::Spin => start.checked_add(timeout).or(Some(far_future(start))),
            WaitMode::Hybrid(spin) => start.checked_add(spin.min(timeout)),
        };
        Self {
            end: start.checked_add(timeout),
            next_liveness: start + LIVENESS_INTERVAL,
            spin_until,
        }
    }

    /// Spins or blocks on `listener` until the next event, liveness check or the deadline.
    pub(crate) fn pause(&mut self, listener: &Listener<Ipc>) -> Result<Pause, ListenerWaitError> {
        if let Some(signal) = stop::stop_signal() {
            return Ok(Pause::Stopped(signal));
        }
        let now = Instant::now();
        if self.end.is_some_and(|end| now >= end) {
            return Ok(Pause::Expired);
        }
        if now >= self.next_liveness {
            self.next_liveness = now + LIVENESS_INTERVAL;
            return Ok(Pause::Liveness);
        }
        if self.spin_until.is_some_and(|until| now < until) {
            std::hint::spin_loop();
            return Ok(Pause::Again);
        }
        let mut wake = self.next_liveness;
        if let Some(end) = self.end {
            wake = wake.min(end);
        }
        match listener.timed_wait(|_| {}, wake.saturating_duration_since(now)) {
            // A signal interrupted the wait (a stop request, or SIGSTOP/SIGCONT): never fatal;
            // the caller polls its inputs again and the next pause sees a stop flag.
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(Pause::Again),
            Err(e) => Err(e),
        }
    }
}

/// Takes the next sample of `subscriber` and admits it: a fresh one is returned, stale ones are
/// counted and skipped, a refused one is counted and returned as [`WaitError::Refused`].
/// `Ok(None)` when there is nothing to receive. Shared by both sides' waits.
pub(crate) fn receive_admitted<T>(
    subscriber: &iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    counters: &mut Counters,
    service: impl Fn() -> ServiceRef,
    mut admit: impl FnMut(&T) -> Result<crate::wire::Admit, SampleError>,
) -> Result<Option<T>, WaitError>
where
    T: Copy + fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
{
    loop {
        match subscriber.receive() {
            Ok(Some(sample)) => {
                let value = *sample.payload();
                drop(sample);
                match admit(&value) {
                    Ok(crate::wire::Admit::Fresh) => return Ok(Some(value)),
                    Ok(crate::wire::Admit::Stale) => counters.stale_samples += 1,
                    Err(source) => {
                        counters.refused_samples += 1;
                        return Err(WaitError::Refused {
                            service: service(),
                            source,
                        });
                    }
                }
            }
            Ok(None) => return Ok(None),
            Err(source) => {
                return Err(WaitError::Receive {
                    service: service(),
                    source,
                })
            }
        }
    }
}

fn far_future(start: Instant) -> Instant {
    start + Duration::from_secs(100 * 365 * 24 * 3600)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_names_are_validated() {
        assert!(InstanceName::new("w-3_ab").is_ok());
        assert_eq!(InstanceName::new(""), Err(InstanceNameError::Empty));
        assert!(matches!(
            InstanceName::new("a/b"),
            Err(InstanceNameError::InvalidChar {
                ch: '/',
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            InstanceName::new("w 1"),
            Err(InstanceNameError::InvalidChar { ch: ' ', .. })
        ));
        assert!(matches!(
            InstanceName::new("é"),
            Err(InstanceNameError::InvalidChar { ch: 'é', .. })
        ));
        let long = "x".repeat(MAX_INSTANCE_LEN + 1);
        assert!(matches!(
            InstanceName::new(&long),
            Err(InstanceNameError::TooLong {
                len: 41,
                max: 40,
                ..
            })
        ));
        assert!(InstanceName::new(&long[1..]).is_ok());
    }

    #[test]
    fn service_names_carry_the_instance() {
        let i = InstanceName::new("w3").expect("valid name");
        assert_eq!(
            i.service_name(ServiceKind::Observation),
            "quadsim/w3/observation"
        );
        assert_eq!(i.service_name(ServiceKind::Action), "quadsim/w3/action");
        assert_eq!(i.service_name(ServiceKind::Control), "quadsim/w3/control");
        assert_eq!(
            i.service_name(ServiceKind::ObservationEvent),
            "quadsim/w3/observation-event"
        );
        assert_eq!(
            i.service_name(ServiceKind::ActionEvent),
            "quadsim/w3/action-event"
        );
        let r = ServiceRef {
            instance: i.clone(),
            service: ServiceKind::Control,
        };
        assert_eq!(r.to_string(), "quadsim/w3/control");
        for s in ServiceKind::ALL {
            assert!(service_name(&i, s).is_ok());
        }
        let config = config_for(&i).expect("config");
        assert_eq!(config.global.prefix.to_string(), "qs_w3_");
        assert!(config.global.node.cleanup_dead_nodes_on_creation);
    }
}
