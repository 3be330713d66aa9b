//! One error enum per operation: creating a side, publishing, waiting, requesting, responding.

use std::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::notifier::NotifierNotifyError;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use shared_types::wire::SampleError;
use thiserror::Error;

use crate::names::{InstanceName, InstanceNameError, ServiceRef};
use crate::root::RootError;
use crate::stop;
use crate::wait::Waited;

/// Why a [`SimSide`] or [`PolicySide`] could not be created.
#[derive(Debug, Error)]
pub enum CreateError {
    /// The instance name is invalid.
    #[error(transparent)]
    InstanceName(#[from] InstanceNameError),
    /// The private iceoryx2 root folder cannot be used.
    #[error(transparent)]
    Root(#[from] RootError),
    /// A file of the instance in `/dev/shm` cannot be used (another user's, not a file,
    /// half-made by a live process).
    #[error(transparent)]
    Shm(#[from] crate::shm::ShmError),
    /// The futex wake segment could not be made.
    #[error(transparent)]
    Wake(#[from] crate::wake::WakeError),
    /// A live sim-server already serves the instance.
    #[error("quadsim instance `{instance}` is already served by sim-server pid {pid}; stop it first or choose another --instance")]
    AlreadyServed {
        /// The instance.
        instance: InstanceName,
        /// The serving process.
        pid: u32,
    },
    /// iceoryx2 could not create the node.
    #[error(
        "quadsim instance `{instance}`: iceoryx2 cannot create the node (its shared memory in \
         /dev/shm or its records under the IPC root are unusable; `sim-server instances \
         --clean` removes dead instances' files): {source:?}"
    )]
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
    /// The sim serves another robot or config than the policy side was built for (another
    /// URDF, control period or standing pose): acting on it would steer the wrong robot.
    #[error(
        "quadsim instance `{instance}`: the sim-server's robot and config (fingerprint \
         {sim:016x}) are not this controller's ({policy:016x}): give both the same --urdf and \
         --config"
    )]
    RobotMismatch {
        /// The instance.
        instance: InstanceName,
        /// The sim's fingerprint.
        sim: u64,
        /// The policy side's.
        policy: u64,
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
