//! One episode, in process: `(sim, scenario, seed, controller, horizon) → EpisodeResult`.
//!
//! This is the pure definition of a rollout that every other path (over IPC with the trainer,
//! over IPC with a policy-runtime process) must reproduce bit for bit: the controller sees each
//! sample, returns 12 joint targets, the sim steps; the episode ends at the horizon, at a fall,
//! or when the base has gone `stop_at_distance_m` forward.

use policy_runtime::{Controller, ControllerError};
use serde::{Deserialize, Serialize};
use shared_types::hash;
use shared_types::sample::SensorSample;
use shared_types::scenario::Scenario;
use sim_server::{Sim, StepError};

/// What an episode is asked to be.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpec {
    /// The world.
    pub scenario: Scenario,
    /// Its seed (terrain, dynamics).
    pub seed: u64,
    /// Maximum control steps.
    pub horizon_steps: u64,
    /// End early (alive) once the base is this far along +x (m), if set.
    pub stop_at_distance_m: Option<f64>,
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EpisodeEnd {
    /// Ran to the horizon.
    Horizon,
    /// Reached `stop_at_distance_m`.
    Distance,
    /// The robot fell.
    Fallen,
}

/// What an episode did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Forward progress of the base along world x (m).
    pub distance_m: f64,
    /// Sideways drift of the base along world y (m).
    pub lateral_m: f64,
    /// Control steps taken.
    pub steps: u64,
    /// Whether it ended by a fall.
    pub fallen: bool,
    /// How it ended.
    pub end: EpisodeEnd,
    /// Sum of the per-step rewards (eq. 4) divided by the steps taken: the paper's
    /// normalization ("reduces the penalty for abrupt failures following an otherwise
    /// successful run"). Training may score falls differently ([`crate::ars::FallScoring`]).
    pub return_per_step: f64,
    /// The reward of the last step (for [`crate::ars::FallScoring::HoldLast`]).
    pub last_reward: f64,
    /// The sim's state hash at the end.
    pub state_hash: u64,
}

impl EpisodeResult {
    /// The JSON object of `trainer rollout --json`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "distance_m": self.distance_m,
            "lateral_m": self.lateral_m,
            "steps": self.steps,
            "fallen": self.fallen,
            "end": self.end,
            "return_per_step": self.return_per_step,
            "state_hash": hash::hex(self.state_hash),
        })
    }
}

/// Why an episode could not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    /// The controller refused a sample or produced a bad action.
    #[error("controller, step {step}: {source}")]
    Controller {
        step: u64,
        #[source]
        source: ControllerError,
    },
    /// The sim refused the targets.
    #[error("sim, step {step}: {source}")]
    Sim {
        step: u64,
        #[source]
        source: StepError,
    },
}

/// Tracks an episode's return and end condition from the samples, whichever path carries them.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeTracker {
    spec: EpisodeSpec,
    start: [f64; 3],
    reward_sum: f64,
    end: Option<EpisodeEnd>,
    last: SensorSample,
}

impl EpisodeTracker {
    /// Starts tracking from the reset sample.
    pub fn new(spec: EpisodeSpec, first: &SensorSample) -> Self {
        Self {
            spec,
            start: first.truth.base_pos_f_world,
            reward_sum: 0.0,
            end: None,
            last: *first,
        }
    }

    /// Records a post-step sample; returns how the episode ended if it just did.
    pub fn observe(&mut self, s: &SensorSample) -> Option<EpisodeEnd> {
        self.reward_sum += s.reward;
        self.last = *s;
        let dx = s.truth.base_pos_f_world[0] - self.start[0];
        self.end = if s.has_fallen() {
            Some(EpisodeEnd::Fallen)
        } else if self.spec.stop_at_distance_m.is_some_and(|d| dx >= d) {
            Some(EpisodeEnd::Distance)
        } else if s.step >= self.spec.horizon_steps {
            Some(EpisodeEnd::Horizon)
        } else {
            None
        };
        self.end
    }

    /// Whether the episode is over.
    pub fn ended(&self) -> bool {
        self.end.is_some() || self.spec.horizon_steps == 0
    }

    /// The result, with the sim's state hash at the end.
    pub fn result(&self, state_hash: u64) -> EpisodeResult {
        let steps = self.last.step;
        let p = self.last.truth.base_pos_f_world;
        EpisodeResult {
            distance_m: p[0] - self.start[0],
            lateral_m: p[1] - self.start[1],
            steps,
            fallen: self.end == Some(EpisodeEnd::Fallen),
            end: self.end.unwrap_or(EpisodeEnd::Horizon),
            return_per_step: if steps > 0 {
                self.reward_sum / steps as f64
            } else {
                0.0
            },
            last_reward: if steps > 0 { self.last.reward } else { 0.0 },
            state_hash,
        }
    }
}

/// Runs one episode in process. `on_step` sees every post-step sample and the targets that led
/// to it (for traces and figures); pass `|_, _| {}` when not needed.
pub fn run_episode(
    sim: &mut Sim,
    controller: &mut Controller,
    spec: &EpisodeSpec,
    mut on_step: impl FnMut(&SensorSample, &[f64; 12]),
) -> Result<EpisodeResult, RolloutError> {
    controller.reset();
    let first = *sim.reset(&spec.scenario, spec.seed);
    let mut tracker = EpisodeTracker::new(*spec, &first);
    let mut sample = first;
    while !tracker.ended() {
        let step = sample.step;
        let targets = controller
            .step(&sample)
            .map_err(|source| RolloutError::Controller { step, source })?;
        sample = *sim
            .step(&targets)
            .map_err(|source| RolloutError::Sim { step, source })?;
        on_step(&sample, &targets);
        tracker.observe(&sample);
    }
    Ok(tracker.result(sim.state_hash()))
}
