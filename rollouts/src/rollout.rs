//! One episode: `(sim, scenario, seed, controller, horizon) → EpisodeResult`.
//!
//! The episode loop and its types live in [`shared_types::episode`], where the sim-server's
//! serve loop uses them too; this module names them for the trainer. The trainer's paths run
//! [`run_episode`] with the [`Controller`](policy_runtime::Controller) as the policy endpoint and
//! one of two sim endpoints: a [`Sim`](sim_server::Sim) in this process (`--via inproc`), or a
//! sim-server process over iceoryx2 ([`crate::ipc_link::IpcLink`], `--via ipc`). With
//! `--via runtime` the same loop runs inside the sim-server with a `policy-runtime` process as
//! the policy endpoint, and this process reads the result from the sim's statistics
//! ([`crate::runtime`]). All carry the same samples bit for bit, so the result and state hash
//! are the same.

use policy_runtime::ControllerError;
pub use shared_types::episode::{
    run_episode, EpisodeEnd, EpisodeError, EpisodeResult, EpisodeSpec, EpisodeTracker, SimEndpoint,
};
use sim_server::StepError;

/// Why an episode with the in-process controller could not run to its end; `E` is the sim
/// endpoint's error.
pub type RolloutError<E = StepError> = EpisodeError<E, ControllerError>;
