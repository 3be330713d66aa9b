//! Which rollout backend a command runs on, and making it.

use crate::ipc_pool::{CrashInjection, IpcPool, PinWorkers};
use crate::pool::{ControllerSetup, InProcessPool, PoolError, RolloutBackend, StopAware};
use serde::Serialize;
use std::ffi::OsString;

/// Where a batch of rollouts runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum PoolVia {
    /// `sim-server serve` processes over iceoryx2, one per worker.
    Ipc,
    /// Threads of this process, one sim each.
    Inproc,
}

/// Makes a rollout backend for a controller setup (each training or evaluation of a
/// reproduction gets its own).
pub type BackendFactory<'a> =
    dyn FnMut(&ControllerSetup) -> Result<Box<dyn RolloutBackend>, PoolError> + 'a;

/// The backend `via` with `workers` workers, stopping between batches on SIGINT / SIGTERM
/// ([`StopAware`]). `child_args` go to every sim-server (`--urdf`, `--config`, `--wait`);
/// `crash` is the tests' fault injection. The IPC pool pins its workers where it may
/// ([`crate::ipc_pool::placement`]); [`make_backend_with`] can say not to.
pub fn make_backend(
    via: PoolVia,
    setup: &ControllerSetup,
    workers: usize,
    child_args: Vec<OsString>,
    crash: Option<CrashInjection>,
) -> Result<Box<dyn RolloutBackend>, PoolError> {
    make_backend_with(via, setup, workers, child_args, crash, PinWorkers::Auto)
}

/// [`make_backend`] with the IPC pool's pinning chosen.
pub fn make_backend_with(
    via: PoolVia,
    setup: &ControllerSetup,
    workers: usize,
    child_args: Vec<OsString>,
    crash: Option<CrashInjection>,
    pin: PinWorkers,
) -> Result<Box<dyn RolloutBackend>, PoolError> {
    if workers == 0 {
        return Err(PoolError::NoWorkers);
    }
    let inner: Box<dyn RolloutBackend> = match via {
        PoolVia::Inproc => Box::new(InProcessPool::new(setup, workers)?),
        PoolVia::Ipc => Box::new(IpcPool::new(setup, workers, child_args, crash, pin)?),
    };
    Ok(Box::new(StopAware(inner)))
}
