//! One episode: what a sim and a policy agree it is, the two endpoints' views of each other, and
//! the one loop that runs it.
//!
//! [`run_episode`] is the only episode loop in quadsim. It drives a [`SimEndpoint`] (the sim as
//! the policy sees it) and a [`PolicyEndpoint`] (the policy as the sim sees it): the policy sees
//! each sample and returns 12 joint targets, the sim steps; the episode ends at the horizon, at
//! a fall, or once the base has gone `stop_at_distance_m` forward. Every process runs this loop
//! with the endpoints it has:
//!
//! | path | sim endpoint | policy endpoint | where the loop runs |
//! |---|---|---|---|
//! | `--via inproc` | the `Sim` | the `Controller` | trainer |
//! | `--via ipc` | a sim-server over iceoryx2 | the `Controller` | trainer (and, mirrored, the sim-server) |
//! | `--via runtime` | the `Sim` | a `policy-runtime` over iceoryx2 | sim-server |
//!
//! The endpoints carry samples and targets unchanged, so every path gives the same result and
//! the same state hash bit for bit. The Unix-socket baseline of `policy-runtime bench`
//! implements the same two traits.
//!
//! ```
//! use shared_types::episode::*;
//! use shared_types::sample::SensorSample;
//! use shared_types::scenario::Scenario;
//!
//! /// A sim whose base moves 1 mm along +x per step, whatever the targets.
//! struct Slide(SensorSample);
//! impl SimEndpoint for Slide {
//!     type Error = std::convert::Infallible;
//!     fn reset(&mut self, _: &EpisodeSpec) -> Result<SensorSample, Self::Error> {
//!         self.0 = SensorSample::default();
//!         self.0.truth.base_pos_f_world[2] = 0.2;
//!         Ok(self.0)
//!     }
//!     fn step(&mut self, _: &SensorSample, _: &[f64; 12]) -> Result<SensorSample, Self::Error> {
//!         self.0.step += 1;
//!         self.0.truth.base_pos_f_world[0] += 0.001;
//!         self.0.reward = 1.0;
//!         Ok(self.0)
//!     }
//!     fn state_hash(&mut self) -> Result<u64, Self::Error> {
//!         Ok(self.0.step)
//!     }
//! }
//! /// A policy that always asks for the zero pose.
//! struct Still;
//! impl<S> PolicyEndpoint<S> for Still {
//!     type Error = std::convert::Infallible;
//!     fn act(&mut self, _: &SensorSample, _: &EpisodeView<'_, S>) -> Result<[f64; 12], Self::Error> {
//!         Ok([0.0; 12])
//!     }
//! }
//! let spec = EpisodeSpec {
//!     scenario: Scenario::flat(),
//!     seed: 1,
//!     horizon_steps: 100,
//!     stop_at_distance_m: Some(0.0305),
//! };
//! let r = run_episode(&mut Slide(SensorSample::default()), &mut Still, &spec, |_, _| {}).unwrap();
//! assert_eq!((r.end, r.steps, r.state_hash), (EpisodeEnd::Distance, 31, 31));
//! assert_eq!(r.return_per_step, 1.0);
//! ```

use crate::sample::SensorSample;
use crate::scenario::Scenario;
use crate::wire::{Done, EpisodeStatsWire};
use crate::{hash, NUM_JOINTS};
use serde::{Deserialize, Serialize};

/// What an episode is asked to be.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpec {
    /// The world.
    pub scenario: Scenario,
    /// Its seed (terrain, dynamics).
    pub seed: u64,
    /// Maximum control steps (0: the episode ends before its first step).
    pub horizon_steps: u64,
    /// End early (alive) once the base is this far along world +x (m), if set.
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

impl EpisodeEnd {
    /// The wire code of this end (a distance stop is an alive end, as the horizon is).
    pub const fn done(self) -> Done {
        match self {
            EpisodeEnd::Fallen => Done::Fallen,
            EpisodeEnd::Horizon | EpisodeEnd::Distance => Done::Horizon,
        }
    }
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
    /// successful run"). Training may score falls differently (`ars::search::FallScoring`).
    pub return_per_step: f64,
    /// The reward of the last step (for `ars::search::FallScoring::HoldLast`).
    pub last_reward: f64,
    /// The sim's state hash at the end.
    pub state_hash: u64,
}

/// An episode's running totals: what the samples add up to, whoever keeps them. A sim-server
/// reports them in its `stats` answers ([`EpisodeTotals::to_wire`]), beside what only the
/// transport knows (episode number, refused samples, deadline misses, wall time).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeTotals {
    /// Control steps taken.
    pub steps: u64,
    /// Sum of the per-step rewards (paper eq. 4); the reset sample's reward is not a step's.
    pub total_reward: f64,
    /// The reward of the last step (0 before the first).
    pub last_reward: f64,
    /// Base origin in the world frame at the last sample (m).
    pub base_pos_f_world: [f64; 3],
    /// Joint targets clipped to the URDF limits, summed over the steps.
    pub clipped_targets: u64,
}

impl EpisodeTotals {
    /// The totals as the wire carries them, with `done` as the episode's state; the fields
    /// that are the reporter's (episode number, transport counters, wall time, state hash)
    /// are 0.
    pub fn to_wire(&self, done: Done) -> EpisodeStatsWire {
        EpisodeStatsWire {
            steps: self.steps,
            done: done.code(),
            total_reward: self.total_reward,
            last_reward: self.last_reward,
            base_pos_f_world: self.base_pos_f_world,
            clipped_targets: self.clipped_targets,
            ..EpisodeStatsWire::default()
        }
    }
}

impl From<&EpisodeStatsWire> for EpisodeTotals {
    fn from(w: &EpisodeStatsWire) -> Self {
        Self {
            steps: w.steps,
            total_reward: w.total_reward,
            last_reward: w.last_reward,
            base_pos_f_world: w.base_pos_f_world,
            clipped_targets: w.clipped_targets,
        }
    }
}

impl EpisodeResult {
    /// The result an episode's statistics describe: `start_f_world` is the base origin at the
    /// reset (m), `stats` the totals at the end with the sim's `state_hash`. What
    /// `trainer rollout --via runtime` builds from a sim-server's `stats` answer; see
    /// [`EpisodeResult::from_totals`].
    pub fn from_stats(start_f_world: [f64; 3], stats: &EpisodeStatsWire, end: EpisodeEnd) -> Self {
        Self::from_totals(
            start_f_world,
            &EpisodeTotals::from(stats),
            stats.state_hash,
            end,
        )
    }

    /// The result of an episode that started with the base at `start_f_world` (m) and ended
    /// (`end`) with `totals` and the sim's `state_hash`. The one place a result is built,
    /// whether the totals were kept here ([`EpisodeTracker`]) or by a sim-server.
    pub fn from_totals(
        start_f_world: [f64; 3],
        totals: &EpisodeTotals,
        state_hash: u64,
        end: EpisodeEnd,
    ) -> Self {
        let steps = totals.steps;
        let p = totals.base_pos_f_world;
        Self {
            distance_m: p[0] - start_f_world[0],
            lateral_m: p[1] - start_f_world[1],
            steps,
            fallen: end == EpisodeEnd::Fallen,
            end,
            return_per_step: if steps > 0 {
                totals.total_reward / steps as f64
            } else {
                0.0
            },
            last_reward: if steps > 0 { totals.last_reward } else { 0.0 },
            state_hash,
        }
    }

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

/// An episode's running totals and end condition, kept from the samples whichever endpoints
/// carry them.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeTracker {
    spec: EpisodeSpec,
    start_f_world: [f64; 3],
    totals: EpisodeTotals,
    end: Option<EpisodeEnd>,
    last: SensorSample,
}

impl EpisodeTracker {
    /// Starts tracking from the reset sample (step 0).
    pub fn new(spec: EpisodeSpec, first: &SensorSample) -> Self {
        Self {
            spec,
            start_f_world: first.truth.base_pos_f_world,
            totals: EpisodeTotals {
                base_pos_f_world: first.truth.base_pos_f_world,
                ..EpisodeTotals::default()
            },
            end: None,
            last: *first,
        }
    }

    /// Records a post-step sample; returns how the episode ended if it just did.
    pub fn observe(&mut self, s: &SensorSample) -> Option<EpisodeEnd> {
        self.totals.steps = s.step;
        self.totals.total_reward += s.reward;
        self.totals.last_reward = s.reward;
        self.totals.base_pos_f_world = s.truth.base_pos_f_world;
        self.totals.clipped_targets += u64::from(s.clipped_targets);
        self.last = *s;
        let dx = s.truth.base_pos_f_world[0] - self.start_f_world[0];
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

    /// The episode asked for.
    pub fn spec(&self) -> &EpisodeSpec {
        &self.spec
    }

    /// The last sample recorded (the reset sample before the first step).
    pub fn last(&self) -> &SensorSample {
        &self.last
    }

    /// The base origin at the reset, world frame (m).
    pub fn start_f_world(&self) -> [f64; 3] {
        self.start_f_world
    }

    /// The totals so far.
    pub fn totals(&self) -> &EpisodeTotals {
        &self.totals
    }

    /// The totals so far as the sim-server reports them ([`EpisodeTotals::to_wire`]), with
    /// `done` the end if there is one ([`Done::Running`] before).
    pub fn stats(&self) -> EpisodeStatsWire {
        self.totals
            .to_wire(self.end.map_or(Done::Running, EpisodeEnd::done))
    }

    /// The result, with the sim's state hash at the end.
    pub fn result(&self, state_hash: u64) -> EpisodeResult {
        EpisodeResult::from_totals(
            self.start_f_world,
            &self.totals,
            state_hash,
            self.end.unwrap_or(EpisodeEnd::Horizon),
        )
    }
}

/// Why an episode could not run to its end: the sim endpoint's error `S` or the policy
/// endpoint's `P`, with the step it happened at.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError<S: std::error::Error + 'static, P: std::error::Error + 'static> {
    /// The policy refused a sample, produced a bad action, or its link failed.
    #[error("policy, step {step}: {source}")]
    Policy {
        /// The step whose sample it was.
        step: u64,
        /// Why.
        #[source]
        source: P,
    },
    /// The sim (or the link to it) failed at a reset, a step or the final hash.
    #[error("sim, step {step}: {source}")]
    Sim {
        /// The last step reached.
        step: u64,
        /// Why.
        #[source]
        source: S,
    },
}

/// The sim as the policy sees it: where [`run_episode`] sends joint targets and gets samples.
pub trait SimEndpoint {
    /// Why the endpoint failed.
    type Error: std::error::Error + 'static;
    /// Starts `spec`'s episode; returns the reset sample (step 0).
    fn reset(&mut self, spec: &EpisodeSpec) -> Result<SensorSample, Self::Error>;
    /// Applies `q_target` (rad, 12 joints) for the step after `last`; returns the post-step
    /// sample.
    fn step(
        &mut self,
        last: &SensorSample,
        q_target: &[f64; NUM_JOINTS],
    ) -> Result<SensorSample, Self::Error>;
    /// The sim's state hash after the last step.
    fn state_hash(&mut self) -> Result<u64, Self::Error>;
}

/// What a [`PolicyEndpoint`] may look at while it works: the sim it drives (`S`, read-only;
/// a sim-server answers `stats` requests with its state hash while it waits for an action) and
/// the episode's totals so far.
pub struct EpisodeView<'a, S: ?Sized> {
    /// The sim.
    pub sim: &'a S,
    /// The episode so far.
    pub tracker: &'a EpisodeTracker,
}

/// The policy as the sim sees it: what [`run_episode`] asks for joint targets. `S` is the sim
/// endpoint it is used with (most policies work with any).
pub trait PolicyEndpoint<S: ?Sized> {
    /// Why the endpoint failed (or ended the episode early: a remote policy lost, a stop).
    type Error: std::error::Error + 'static;
    /// The episode starts (`episode.tracker` holds its spec and reset sample), before the
    /// first [`PolicyEndpoint::act`].
    fn begin(&mut self, episode: &EpisodeView<'_, S>) -> Result<(), Self::Error> {
        let _ = episode;
        Ok(())
    }
    /// Joint targets (rad, `[leg][hip, upper, lower]` flattened `[FL, FR, BL, BR]`) for the
    /// step after `sample`.
    fn act(
        &mut self,
        sample: &SensorSample,
        episode: &EpisodeView<'_, S>,
    ) -> Result<[f64; NUM_JOINTS], Self::Error>;
    /// The episode ended with `result` (`episode.tracker.last()` is its last sample).
    fn finish(
        &mut self,
        episode: &EpisodeView<'_, S>,
        result: &EpisodeResult,
    ) -> Result<(), Self::Error> {
        let _ = (episode, result);
        Ok(())
    }
}

/// Runs one episode of `spec` between `sim` and `policy`. `on_step` sees every post-step
/// sample and the targets that led to it (for traces and figures); pass `|_, _| {}` when not
/// needed. Allocates nothing.
pub fn run_episode<S: SimEndpoint, P: PolicyEndpoint<S>>(
    sim: &mut S,
    policy: &mut P,
    spec: &EpisodeSpec,
    mut on_step: impl FnMut(&SensorSample, &[f64; NUM_JOINTS]),
) -> Result<EpisodeResult, EpisodeError<S::Error, P::Error>> {
    let first = sim
        .reset(spec)
        .map_err(|source| EpisodeError::Sim { step: 0, source })?;
    let mut tracker = EpisodeTracker::new(*spec, &first);
    let view = EpisodeView {
        sim: &*sim,
        tracker: &tracker,
    };
    policy
        .begin(&view)
        .map_err(|source| EpisodeError::Policy { step: 0, source })?;
    let mut sample = first;
    while !tracker.ended() {
        let step = sample.step;
        let view = EpisodeView {
            sim: &*sim,
            tracker: &tracker,
        };
        let targets = policy
            .act(&sample, &view)
            .map_err(|source| EpisodeError::Policy { step, source })?;
        sample = sim
            .step(&sample, &targets)
            .map_err(|source| EpisodeError::Sim { step, source })?;
        on_step(&sample, &targets);
        tracker.observe(&sample);
    }
    let step = sample.step;
    let hash = sim
        .state_hash()
        .map_err(|source| EpisodeError::Sim { step, source })?;
    let result = tracker.result(hash);
    let view = EpisodeView {
        sim: &*sim,
        tracker: &tracker,
    };
    policy
        .finish(&view, &result)
        .map_err(|source| EpisodeError::Policy { step, source })?;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(step: u64, x: f64, reward: f64) -> SensorSample {
        let mut s = SensorSample {
            step,
            reward,
            ..SensorSample::default()
        };
        s.truth.base_pos_f_world = [x, 0.5, 0.2];
        s
    }

    fn spec(horizon_steps: u64, stop_at_distance_m: Option<f64>) -> EpisodeSpec {
        EpisodeSpec {
            scenario: Scenario::flat(),
            seed: 0,
            horizon_steps,
            stop_at_distance_m,
        }
    }

    #[test]
    fn totals_and_the_result_are_built_from_the_samples() {
        let mut t = EpisodeTracker::new(spec(3, None), &sample(0, 1.0, 9.0));
        assert!(!t.ended());
        assert_eq!(t.stats().done, Done::Running.code());
        assert_eq!(t.observe(&sample(1, 1.1, 0.5)), None);
        assert_eq!(t.observe(&sample(2, 1.3, 0.25)), None);
        assert_eq!(t.observe(&sample(3, 1.6, -0.25)), Some(EpisodeEnd::Horizon));
        assert!(t.ended());
        let st = t.stats();
        assert_eq!((st.steps, st.done), (3, Done::Horizon.code()));
        assert_eq!(
            st.total_reward, 0.5,
            "the reset sample's reward is not a step's"
        );
        let r = t.result(7);
        assert!((r.distance_m - 0.6).abs() < 1e-12);
        assert_eq!(r.lateral_m, 0.0);
        assert_eq!(r.return_per_step, 0.5 / 3.0);
        assert_eq!(r.last_reward, -0.25);
        assert_eq!((r.state_hash, r.fallen), (7, false));
    }

    #[test]
    fn totals_go_to_the_wire_and_back_unchanged() {
        let totals = EpisodeTotals {
            steps: 12,
            total_reward: -0.1,
            last_reward: 0.3,
            base_pos_f_world: [1.0, -2.0, 0.19],
            clipped_targets: 4,
        };
        let w = totals.to_wire(Done::Fallen);
        assert_eq!(
            (w.done, w.episode, w.state_hash),
            (Done::Fallen.code(), 0, 0)
        );
        assert_eq!(EpisodeTotals::from(&w), totals);
        let r = EpisodeResult::from_stats(
            [0.5, 0.0, 0.0],
            &EpisodeStatsWire { state_hash: 9, ..w },
            EpisodeEnd::Fallen,
        );
        assert_eq!(
            r,
            EpisodeResult::from_totals([0.5, 0.0, 0.0], &totals, 9, EpisodeEnd::Fallen)
        );
    }

    #[test]
    fn a_fall_outranks_the_distance_and_the_distance_the_horizon() {
        let mut fallen = sample(5, 9.0, 0.0);
        fallen.fallen = 1;
        let mut t = EpisodeTracker::new(spec(5, Some(1.0)), &sample(0, 0.0, 0.0));
        assert_eq!(t.observe(&fallen), Some(EpisodeEnd::Fallen));
        assert!(t.result(0).fallen);
        assert_eq!(t.stats().done, Done::Fallen.code());
        let mut t = EpisodeTracker::new(spec(5, Some(1.0)), &sample(0, 0.0, 0.0));
        assert_eq!(t.observe(&sample(5, 1.0, 0.0)), Some(EpisodeEnd::Distance));
        assert_eq!(
            t.stats().done,
            Done::Horizon.code(),
            "a distance stop is alive"
        );
        let t = EpisodeTracker::new(spec(0, None), &sample(0, 0.0, 0.0));
        assert!(t.ended(), "horizon 0 takes no step");
        assert_eq!(t.result(0).return_per_step, 0.0);
    }
}
