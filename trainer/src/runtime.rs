//! `--via runtime`: the sim in `sim-server serve`, the controller in `policy-runtime run`, this
//! process only resetting the sim and reading its episode statistics.

use crate::ipc_link::{reset_sim, IpcLinkError, OBSERVATION_TIMEOUT, REQUEST_TIMEOUT};
use crate::rollout::{EpisodeResult, EpisodeSpec};
use shared_types::wire::{ControlRequest, Done};
use std::time::Duration;

/// Runs one episode with both the sim and the controller in other processes (`sim-server
/// serve` and `policy-runtime run` on the same instance): this process only resets the sim and
/// polls its statistics until the episode ends. Ends at the horizon or a fall (the sim does not
/// know `stop_at_distance_m`).
pub fn run_episode_runtime(
    client: &mut quadsim_ipc::ControlClient,
    spec: &EpisodeSpec,
) -> Result<EpisodeResult, IpcLinkError> {
    use crate::rollout::EpisodeEnd;
    let instance = client.instance().as_str().to_string();
    let reset = reset_sim(&instance, spec, |r| client.request(r, REQUEST_TIMEOUT))?;
    let start = reset.stats.base_pos_f_world;
    let mut last_steps = 0;
    let mut last_progress = std::time::Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(5));
        let r = client.request(&ControlRequest::stats(), REQUEST_TIMEOUT)?;
        let st = r.stats;
        let done = Done::from_code(st.done).unwrap_or(Done::Aborted);
        match done {
            Done::Running => {
                if st.steps != last_steps {
                    last_steps = st.steps;
                    last_progress = std::time::Instant::now();
                } else if last_progress.elapsed() > OBSERVATION_TIMEOUT {
                    return Err(IpcLinkError::Ended {
                        instance,
                        done: Done::PeerLost,
                    });
                }
            }
            Done::Fallen | Done::Horizon => {
                return Ok(EpisodeResult {
                    distance_m: st.base_pos_f_world[0] - start[0],
                    lateral_m: st.base_pos_f_world[1] - start[1],
                    steps: st.steps,
                    fallen: done == Done::Fallen,
                    end: if done == Done::Fallen {
                        EpisodeEnd::Fallen
                    } else {
                        EpisodeEnd::Horizon
                    },
                    return_per_step: if st.steps > 0 {
                        st.total_reward / st.steps as f64
                    } else {
                        0.0
                    },
                    last_reward: if st.steps > 0 { st.last_reward } else { 0.0 },
                    state_hash: st.state_hash,
                })
            }
            other => {
                return Err(IpcLinkError::Ended {
                    instance,
                    done: other,
                })
            }
        }
    }
}
