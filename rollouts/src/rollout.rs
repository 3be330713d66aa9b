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
use shared_types::sample::SensorSample;
use shared_types::NUM_JOINTS;
use sim_server::{Sim, StepError};

/// The in-process sim as a [`SimEndpoint`] that ends the episode before the first step after a
/// stop was requested (SIGINT / SIGTERM, [`quadsim_ipc::stop`]) with [`StepError::Stopped`]:
/// an in-process run stops within one step, as the IPC paths do (their waits end). While no
/// stop is requested every call is the sim's own, so the episode's bits are unchanged.
pub struct StopOnSignal<'a>(pub &'a mut Sim);

impl StopOnSignal<'_> {
    fn check() -> Result<(), StepError> {
        match quadsim_ipc::stop::stop_signal() {
            Some(signal) => Err(StepError::Stopped { signal }),
            None => Ok(()),
        }
    }
}

impl SimEndpoint for StopOnSignal<'_> {
    type Error = StepError;

    fn reset(&mut self, spec: &EpisodeSpec) -> Result<SensorSample, StepError> {
        Self::check()?;
        SimEndpoint::reset(self.0, spec)
    }

    fn step(
        &mut self,
        last: &SensorSample,
        q_target: &[f64; NUM_JOINTS],
    ) -> Result<SensorSample, StepError> {
        Self::check()?;
        SimEndpoint::step(self.0, last, q_target)
    }

    fn state_hash(&mut self) -> Result<u64, StepError> {
        SimEndpoint::state_hash(self.0)
    }
}

/// Why an episode with the in-process controller could not run to its end; `E` is the sim
/// endpoint's error.
pub type RolloutError<E = StepError> = EpisodeError<E, ControllerError>;
