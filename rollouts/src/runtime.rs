//! `--via runtime`: the sim in `sim-server serve`, the controller in `policy-runtime run`, this
//! process only resetting the sim and reading its episode statistics. The episode loop runs in
//! the sim-server (`shared_types::episode::run_episode`, with the `policy-runtime` process as its
//! policy endpoint), so the result is built from the sim's totals by
//! [`EpisodeResult::from_stats`], as every other path builds it.

use crate::ipc_link::{reset_sim, IpcLinkError, OBSERVATION_TIMEOUT, REQUEST_TIMEOUT};
use crate::rollout::{EpisodeEnd, EpisodeResult, EpisodeSpec};
use shared_types::wire::{ControlRequest, Done};
use std::time::{Duration, Instant};

/// How often the sim's statistics are asked for while the episode runs.
const POLL_PERIOD: Duration = Duration::from_millis(5);

/// Runs one episode with both the sim and the controller in other processes (`sim-server
/// serve` and `policy-runtime run` on the same instance): this process only resets the sim and
/// polls its statistics until the episode ends. Ends at the horizon or a fall (the sim does not
/// know `stop_at_distance_m`). The episode counts as lost when its step count stands still for
/// [`OBSERVATION_TIMEOUT`] (a progress counter, not a wall-clock bound on the episode).
pub fn run_episode_runtime(
    client: &mut quadsim_ipc::ControlClient,
    spec: &EpisodeSpec,
) -> Result<EpisodeResult, IpcLinkError> {
    let instance = client.instance().as_str().to_string();
    let reset = reset_sim(&instance, spec, |r| client.request(r, REQUEST_TIMEOUT))?;
    let start_f_world = reset.stats.base_pos_f_world;
    let mut last_steps = 0;
    let mut last_progress = Instant::now();
    loop {
        std::thread::sleep(POLL_PERIOD);
        let st = client
            .request(&ControlRequest::stats(), REQUEST_TIMEOUT)?
            .stats;
        let end = match Done::from_code(st.done).unwrap_or(Done::Aborted) {
            Done::Running => {
                if st.steps != last_steps {
                    last_steps = st.steps;
                    last_progress = Instant::now();
                } else if last_progress.elapsed() > OBSERVATION_TIMEOUT {
                    return Err(IpcLinkError::Ended {
                        instance,
                        done: Done::PeerLost,
                    });
                }
                continue;
            }
            Done::Fallen => EpisodeEnd::Fallen,
            Done::Horizon => EpisodeEnd::Horizon,
            done @ (Done::PeerLost | Done::Aborted) => {
                return Err(IpcLinkError::Ended { instance, done })
            }
        };
        return Ok(EpisodeResult::from_stats(start_f_world, &st, end));
    }
}
