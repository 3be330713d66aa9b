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
//! The Unix-socket baseline and the round-trip benchmark live where they are used
//! (`policy-runtime bench`).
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
//!
//! # Modules
//!
//! - [`names`]: instance names, service names, the file prefix (the only code that knows it);
//! - [`root`]: the private iceoryx2 root folder and an instance's iceoryx2 config;
//! - [`node`], [`services`]: nodes and the five services of an instance;
//! - [`sim`], [`policy`], [`control`]: the ports of each side;
//! - [`wait`]: the one wait loop both sides use, and how it blocks ([`WaitMode`]);
//! - [`error`]: one error enum per operation;
//! - [`instances`]: listing and cleaning the instances on the machine;
//! - [`stop`]: SIGINT / SIGTERM as a stop request every wait sees;
//! - [`wake`]: the futex wake-up of [`WaitMode::Futex`], a word per direction in shared memory;
//! - [`rt`]: absolute-deadline pacing, timer slack and the `--rt` scheduling requests.

pub mod control;
pub mod error;
pub mod instances;
pub mod latency;
pub mod lock;
pub mod names;
pub mod node;
pub mod policy;
pub mod root;
pub mod rt;
pub mod services;
pub mod shm;
pub mod sim;
pub mod stop;
pub mod wait;
pub mod wake;

pub use control::ControlClient;
pub use error::{CreateError, PublishError, RequestError, RespondError, WaitError};
pub use names::{
    event_id, owned_instance, owner_pid, user_prefix, InstanceName, InstanceNameError, ServiceKind,
    ServiceRef, FILE_PREFIX, MAX_INSTANCE_LEN, SERVICE_ROOT,
};
pub use node::{quiet_logging, remove_stale_resources, serving_pid};
pub use policy::PolicySide;
pub use root::{config_for, ipc_root, tighten_permissions, RootError, IPC_ROOT_ENV};
pub use services::SUBSCRIBER_BUFFER;
pub use sim::{ControlCall, SimSide};
pub use wait::{Counters, WaitMode, Waited, LIVENESS_INTERVAL};

pub(crate) use node::{create_node, DomainGuard, SIM_NODE_NAME};
pub(crate) use services::{peer_present, publish, require_peer, Services};
pub(crate) use wait::{poll_until, receive_admitted, wait_for, WaitFor};

/// The iceoryx2 service flavour used by both sides (inter-process, single-threaded ports).
pub type Ipc = iceoryx2::prelude::ipc::Service;
