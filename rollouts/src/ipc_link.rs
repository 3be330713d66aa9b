//! `--via ipc`: the sim in a `sim-server serve` process, reached over iceoryx2 through this
//! process's [`PolicySide`]; an [`IpcLink`] is the [`SimEndpoint`] that [`run_episode`] drives.
//!
//! [`run_episode`]: crate::rollout::run_episode

use crate::rollout::{EpisodeSpec, SimEndpoint};
use quadsim_ipc::{PolicySide, PublishError, RequestError, WaitError, WaitMode};
use shared_types::sample::SensorSample;
use shared_types::wire::{ControlRequest, ControlResponse, Done, Observed};
use std::time::Duration;

/// How long a control request may take (a reset rebuilds a 100 m heightfield).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(20);
/// How long an observation may take before the sim counts as unresponsive.
pub const OBSERVATION_TIMEOUT: Duration = Duration::from_secs(10);

/// Why an episode over IPC failed.
#[derive(Debug, thiserror::Error)]
pub enum IpcLinkError {
    /// A control request failed.
    #[error(transparent)]
    Request(#[from] RequestError),
    /// The sim refused a control request.
    #[error("instance `{instance}`: the sim refused the {what} request (error code {code})")]
    Refused {
        /// The instance.
        instance: String,
        /// Which request (`reset`, `stats`).
        what: &'static str,
        /// The sim's error code.
        code: u32,
    },
    /// Waiting for an observation failed.
    #[error(transparent)]
    Wait(#[from] WaitError),
    /// An action could not be published.
    #[error(transparent)]
    Publish(#[from] PublishError),
    /// The sim ended the episode on its side (peer lost, aborted).
    #[error("instance `{instance}`: the sim ended the episode ({done:?})")]
    Ended {
        /// The instance.
        instance: String,
        /// How the sim ended it.
        done: Done,
    },
}

impl IpcLinkError {
    /// Whether restarting the sim and running again can help (the sim died, hung, or lost
    /// us), as opposed to a deterministic failure that would recur.
    pub fn retryable(&self) -> bool {
        !matches!(
            self,
            IpcLinkError::Refused { .. }
                | IpcLinkError::Wait(WaitError::Stopped { .. })
                | IpcLinkError::Request(RequestError::Wait(WaitError::Stopped { .. }))
        )
    }
}

fn next_observation(side: &mut PolicySide, mode: WaitMode) -> Result<Observed, IpcLinkError> {
    loop {
        match side.wait_observation(OBSERVATION_TIMEOUT, mode) {
            Ok(o) => return Ok(o),
            // Counted by the side; an invalid sample is skipped, the next one may be fine.
            Err(WaitError::Refused { .. }) => continue,
            Err(e) => return Err(e.into()),
        }
    }
}

/// Sends the episode's reset through `request` and checks that the sim accepted it.
pub(crate) fn reset_sim(
    instance: &str,
    spec: &EpisodeSpec,
    request: impl FnOnce(&ControlRequest) -> Result<ControlResponse, RequestError>,
) -> Result<ControlResponse, IpcLinkError> {
    let reset = request(&ControlRequest::reset(
        spec.seed,
        &spec.scenario,
        spec.horizon_steps,
    ))?;
    if reset.is_ok() {
        Ok(reset)
    } else {
        Err(IpcLinkError::Refused {
            instance: instance.to_string(),
            what: "reset",
            code: reset.error_code,
        })
    }
}

/// A sim-server behind `side`, as a [`SimEndpoint`].
pub struct IpcLink<'a> {
    side: &'a mut PolicySide,
    mode: WaitMode,
    /// The episode id of the current episode (from its reset observation).
    episode: u64,
    /// Test-only fault injection: kill the sim-server once this many steps were sent.
    kill_after: Option<(u64, &'a mut dyn FnMut())>,
}

impl<'a> IpcLink<'a> {
    /// The sim behind `side`; this process waits for observations as `mode` says (the mode
    /// never changes a result, only how soon it is seen).
    pub fn new(side: &'a mut PolicySide, mode: WaitMode) -> Self {
        Self {
            side,
            mode,
            episode: 0,
            kill_after: None,
        }
    }

    /// Test-only: after the action of step `steps - 1` is sent, `kill` the sim-server (to
    /// exercise the restart path).
    pub fn kill_after(mut self, steps: u64, kill: &'a mut dyn FnMut()) -> Self {
        self.kill_after = Some((steps, kill));
        self
    }

    fn instance(&self) -> String {
        self.side.instance().as_str().to_string()
    }
}

impl SimEndpoint for IpcLink<'_> {
    type Error = IpcLinkError;

    fn reset(&mut self, spec: &EpisodeSpec) -> Result<SensorSample, IpcLinkError> {
        let instance = self.instance();
        let side = &mut *self.side;
        reset_sim(&instance, spec, |r| side.request(r, REQUEST_TIMEOUT))?;
        let obs = next_observation(self.side, self.mode)?;
        self.episode = obs.episode;
        Ok(obs.sensor)
    }

    fn step(
        &mut self,
        last: &SensorSample,
        q_target: &[f64; 12],
    ) -> Result<SensorSample, IpcLinkError> {
        let (episode, step) = (self.episode, last.step);
        self.side.publish_action(|a| {
            a.episode = episode;
            a.step = step;
            a.q_target = *q_target;
        })?;
        if let Some((n, kill)) = self.kill_after.as_mut() {
            if step + 1 == *n {
                kill();
            }
        }
        let obs = next_observation(self.side, self.mode)?;
        if matches!(obs.done, Done::PeerLost | Done::Aborted) {
            return Err(IpcLinkError::Ended {
                instance: self.instance(),
                done: obs.done,
            });
        }
        Ok(obs.sensor)
    }

    fn state_hash(&mut self) -> Result<u64, IpcLinkError> {
        let stats = self
            .side
            .request(&ControlRequest::stats(), REQUEST_TIMEOUT)?;
        if !stats.is_ok() {
            return Err(IpcLinkError::Refused {
                instance: self.instance(),
                what: "stats",
                code: stats.error_code,
            });
        }
        Ok(stats.stats.state_hash)
    }
}
