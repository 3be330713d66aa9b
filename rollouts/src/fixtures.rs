//! Synthetic episode results for other crates' unit tests (feature `fixtures`, a
//! dev-dependency only).

use crate::rollout::{EpisodeEnd, EpisodeResult};

/// An episode that went `distance_m` in `steps` steps, fell or ran to the horizon.
pub fn result(
    distance_m: f64,
    steps: u64,
    fallen: bool,
    return_per_step: f64,
    last_reward: f64,
) -> EpisodeResult {
    EpisodeResult {
        distance_m,
        lateral_m: 0.0,
        steps,
        fallen,
        end: if fallen {
            EpisodeEnd::Fallen
        } else {
            EpisodeEnd::Horizon
        },
        return_per_step,
        last_reward,
        state_hash: 0,
    }
}
