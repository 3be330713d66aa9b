//! One episode: `(sim, scenario, seed, controller, horizon) → EpisodeResult`, over any
//! [`SimLink`].
//!
//! [`run_episode`] is the one episode loop: the controller sees each sample, returns 12 joint
//! targets, the sim steps; the episode ends at the horizon, at a fall, or when the base has gone
//! `stop_at_distance_m` forward. The sim is behind a [`SimLink`]: a [`Sim`] in this process
//! (`--via inproc`), or a sim-server process over iceoryx2 ([`crate::ipc_link::IpcLink`],
//! `--via ipc`). Both carry the same samples bit for bit, so the result and state hash are the
//! same. With `--via runtime` the loop runs inside `policy-runtime` and this process only
//! supervises ([`crate::runtime`]); the sim's own episode statistics give the same result.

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

/// Why an episode could not run to its end; `E` is the [`SimLink`]'s error.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError<E: std::error::Error + 'static = StepError> {
    /// The controller refused a sample or produced a bad action.
    #[error("controller, step {step}: {source}")]
    Controller {
        /// The step whose sample it was.
        step: u64,
        /// Why.
        #[source]
        source: ControllerError,
    },
    /// The sim (or the link to it) failed at a reset, a step or the final hash.
    #[error("sim, step {step}: {source}")]
    Sim {
        /// The last step reached.
        step: u64,
        /// Why.
        #[source]
        source: E,
    },
}

/// The policy's view of a sim: where [`run_episode`] sends joint targets and gets samples.
///
/// Implementations carry the samples unchanged (the in-process [`Sim`], or a sim-server over
/// iceoryx2), so every implementation gives the same episode bit for bit.
pub trait SimLink {
    /// Why the link failed.
    type Error: std::error::Error + 'static;
    /// Starts `spec`'s episode; returns the reset sample (step 0).
    fn reset(&mut self, spec: &EpisodeSpec) -> Result<SensorSample, Self::Error>;
    /// Applies `q_target` (rad, 12 joints) for the step after `last`; returns the post-step
    /// sample.
    fn step(
        &mut self,
        last: &SensorSample,
        q_target: &[f64; 12],
    ) -> Result<SensorSample, Self::Error>;
    /// The sim's state hash after the last step.
    fn state_hash(&mut self) -> Result<u64, Self::Error>;
}

/// `--via inproc`: the sim in this process.
impl SimLink for Sim {
    type Error = StepError;

    fn reset(&mut self, spec: &EpisodeSpec) -> Result<SensorSample, StepError> {
        Ok(*Sim::reset(self, &spec.scenario, spec.seed))
    }

    fn step(
        &mut self,
        _last: &SensorSample,
        q_target: &[f64; 12],
    ) -> Result<SensorSample, StepError> {
        Sim::step(self, q_target).copied()
    }

    fn state_hash(&mut self) -> Result<u64, StepError> {
        Ok(Sim::state_hash(self))
    }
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

/// Runs one episode over `sim`. `on_step` sees every post-step sample and the targets that led
/// to it (for traces and figures); pass `|_, _| {}` when not needed.
pub fn run_episode<L: SimLink>(
    sim: &mut L,
    controller: &mut Controller,
    spec: &EpisodeSpec,
    mut on_step: impl FnMut(&SensorSample, &[f64; 12]),
) -> Result<EpisodeResult, RolloutError<L::Error>> {
    controller.reset();
    let first = sim
        .reset(spec)
        .map_err(|source| RolloutError::Sim { step: 0, source })?;
    let mut tracker = EpisodeTracker::new(*spec, &first);
    let mut sample = first;
    while !tracker.ended() {
        let step = sample.step;
        let targets = controller
            .step(&sample)
            .map_err(|source| RolloutError::Controller { step, source })?;
        sample = sim
            .step(&sample, &targets)
            .map_err(|source| RolloutError::Sim { step, source })?;
        on_step(&sample, &targets);
        tracker.observe(&sample);
    }
    let step = sample.step;
    let hash = sim
        .state_hash()
        .map_err(|source| RolloutError::Sim { step, source })?;
    Ok(tracker.result(hash))
}
