//! The subcommands, one module each: the arguments and a thin body over the library.

pub mod bench;
pub mod eval;
pub mod export;
pub mod merge;
pub mod plot_timing;
pub mod replay;
pub mod reproduce;
pub mod rollout;
pub mod study;
pub mod train;

use rollouts::backend::{make_backend, PoolVia};
use rollouts::pool::{ControllerSetup, PoolError, RolloutBackend};
use std::ffi::OsString;

/// The rollout backend factory of the long commands (`study run`, `reproduce`): `workers`
/// workers `via` in-process threads or IPC servers started with `child_args`, one pool per
/// controller setup.
pub(crate) fn backend_factory(
    via: PoolVia,
    workers: usize,
    child_args: Vec<OsString>,
) -> impl FnMut(&ControllerSetup) -> Result<Box<dyn RolloutBackend>, PoolError> {
    move |setup| make_backend(via, setup, workers, child_args.clone(), None)
}

/// A progress line on stderr with the minutes since the command began (the long commands'
/// log).
pub(crate) fn minutes_log() -> impl FnMut(&str) {
    let started = std::time::Instant::now();
    move |line| {
        eprintln!(
            "[{:>6.1} min] {line}",
            started.elapsed().as_secs_f64() / 60.0
        )
    }
}
