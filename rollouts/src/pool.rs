//! Rollout workers: a batch of independent rollout tasks in, their outcomes out, in task order.
//!
//! A task carries everything its result depends on (θ, the frozen normalizer, the episode
//! spec), so a batch's outcomes are the same whichever worker ran which task and in what order
//! they finished: workers pull the next task index from a shared counter, and each outcome is
//! written to its task's slot.

use crate::rollout::{run_episode, EpisodeResult, EpisodeSpec, RolloutError};
use crate::trace::TraceStep;
use policy_runtime::{ActionScaling, Controller, GaitConfig, Normalizer, Policy, PolicyError};
use serde::{Deserialize, Serialize};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::sample::SensorSample;
use sim_server::Sim;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// One rollout to run. Serializable, so a task can be run by a worker in another process or on
/// another machine (the Python package's Ray actors) with the same result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RolloutTask {
    /// θ, row-major 14 × n.
    #[serde(with = "shared")]
    pub theta: Arc<Vec<f64>>,
    /// The normalizer every rollout of the iteration uses.
    #[serde(with = "shared")]
    pub normalizer: Arc<Normalizer>,
    /// The episode.
    pub spec: EpisodeSpec,
    /// Whether to return the statistics of the observations seen.
    pub record_observations: bool,
    /// What per-step data to bring back.
    pub record: Record,
}

/// Per-step data a rollout brings back.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Record {
    /// Nothing (training).
    #[default]
    Nothing,
    /// Roll and pitch of every step (stability figures).
    Attitude,
    /// Every step's sample and targets (traces).
    Trace,
}

/// Collects what a [`Record`] asks for from each step.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Recorder {
    /// `(roll, pitch)` per step (rad), with [`Record::Attitude`] or [`Record::Trace`].
    pub attitude: Vec<[f64; 2]>,
    /// Every step, with [`Record::Trace`].
    pub steps: Vec<TraceStep>,
}

impl Recorder {
    /// Records one step as `record` asks.
    pub fn push(&mut self, record: Record, sample: &SensorSample, q_target: &[f64; 12]) {
        if record == Record::Nothing {
            return;
        }
        self.attitude
            .push([sample.imu.roll_rad, sample.imu.pitch_rad]);
        if record == Record::Trace {
            self.steps.push(TraceStep {
                q_target: *q_target,
                sample: *sample,
            });
        }
    }
}

/// What a rollout gave back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RolloutOutcome {
    /// The episode's result.
    pub result: EpisodeResult,
    /// Statistics of the raw observations seen (empty unless asked for).
    pub observations: Normalizer,
    /// Per-step data, as the task's [`Record`] asked.
    pub recorded: Recorder,
}

/// Serde for the `Arc`s a batch's tasks share: written as their contents (what serde's `rc`
/// feature would do); a task read back alone owns its copy.
mod shared {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::sync::Arc;

    pub fn serialize<T: Serialize, S: Serializer>(v: &Arc<T>, s: S) -> Result<S::Ok, S::Error> {
        T::serialize(v, s)
    }

    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Arc<T>, D::Error> {
        T::deserialize(d).map(Arc::new)
    }
}

/// Why a batch failed.
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    /// A rollout failed in a way a retry cannot fix.
    #[error("rollout {task}: {source}")]
    Rollout {
        /// The task's index in its batch.
        task: usize,
        /// The underlying error.
        #[source]
        source: RolloutError,
    },
    /// A task's θ does not fit the policy.
    #[error("rollout {task}: {source}")]
    Policy {
        /// The task's index in its batch.
        task: usize,
        /// The underlying error.
        #[source]
        source: PolicyError,
    },
    /// A worker could not be set up.
    #[error("worker {worker}: {message}")]
    Worker {
        /// The worker's index.
        worker: usize,
        /// What is wrong.
        message: String,
    },
    /// No workers were asked for.
    #[error("--workers 0: at least 1 worker is needed")]
    NoWorkers,
}

/// Runs batches of rollouts.
pub trait RolloutBackend {
    /// Runs every task; outcome `i` belongs to task `i`. `finished` is called once per task as
    /// it ends, in completion order, with how many have ended so far (for progress lines; the
    /// outcomes never depend on it).
    fn run_batch_observed(
        &mut self,
        tasks: &[RolloutTask],
        finished: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RolloutOutcome>, PoolError>;
    /// Runs every task; outcome `i` belongs to task `i`.
    fn run_batch(&mut self, tasks: &[RolloutTask]) -> Result<Vec<RolloutOutcome>, PoolError> {
        self.run_batch_observed(tasks, &|_| {})
    }
    /// Number of workers.
    fn workers(&self) -> usize;
    /// How many times a worker had to be restarted (0 for backends that cannot fail so).
    fn restarts(&self) -> u64 {
        0
    }
}

/// Everything a worker needs to build its controller.
#[derive(Clone, Debug)]
pub struct ControllerSetup {
    /// The robot.
    pub robot: RobotDescription,
    /// Sim config (the control period comes from it).
    pub sim: SimConfig,
    /// Observation space.
    pub obs: ObservationSpace,
    /// Gait.
    pub gait: GaitConfig,
    /// Action scaling and pipeline (the policy file's, or the training plan's).
    pub scaling: ActionScaling,
}

impl ControllerSetup {
    /// A controller with θ = 0.
    pub fn controller(&self) -> Result<Controller, String> {
        let kin = shared_types::kinematics::from_description(&self.robot);
        Controller::new(
            &kin,
            Policy {
                scaling: self.scaling.clone(),
                ..Policy::zero(self.obs)
            },
            self.gait.clone(),
            self.sim.control_dt_s,
        )
        .map_err(|e| e.to_string())
    }

    /// Worker `worker`'s own sim and controller (θ = 0), for [`run_task`].
    pub fn worker(&self, worker: usize) -> Result<(Sim, Controller), PoolError> {
        let fail = |message| PoolError::Worker { worker, message };
        let sim =
            Sim::new(self.robot.clone(), self.sim.clone()).map_err(|e| fail(e.to_string()))?;
        Ok((sim, self.controller().map_err(fail)?))
    }
}

/// Loads a task's θ and normalizer into a controller.
pub fn prepare(
    controller: &mut Controller,
    task: &RolloutTask,
    index: usize,
) -> Result<(), PoolError> {
    let refused = |source| PoolError::Policy {
        task: index,
        source,
    };
    controller.set_theta(&task.theta).map_err(refused)?;
    controller
        .set_normalizer(&task.normalizer)
        .map_err(refused)?;
    controller.set_record_observations(task.record_observations);
    Ok(())
}

/// The observation statistics a task asked for (empty otherwise).
pub fn observations_of(controller: &Controller, task: &RolloutTask) -> Normalizer {
    if task.record_observations {
        controller.observation_stats().clone()
    } else {
        Normalizer::new(0)
    }
}

/// Runs task `index` on an in-process sim: what each [`InProcessPool`] thread does, and what a
/// worker elsewhere (the Python package's Ray actors) does with a task it was sent.
pub fn run_task(
    sim: &mut Sim,
    controller: &mut Controller,
    task: &RolloutTask,
    index: usize,
) -> Result<RolloutOutcome, PoolError> {
    prepare(controller, task, index)?;
    let mut recorded = Recorder::default();
    let result = run_episode(
        &mut crate::rollout::StopOnSignal(sim),
        controller,
        &task.spec,
        |s, q| recorded.push(task.record, s, q),
    )
    .map_err(|source| PoolError::Rollout {
        task: index,
        source,
    })?;
    Ok(RolloutOutcome {
        result,
        observations: observations_of(controller, task),
        recorded,
    })
}

/// Workers as threads of this process, each with its own sim.
pub struct InProcessPool {
    workers: Vec<(Sim, Controller)>,
}

impl InProcessPool {
    /// `n` workers.
    pub fn new(setup: &ControllerSetup, n: usize) -> Result<Self, PoolError> {
        let workers = (0..n.max(1))
            .map(|worker| setup.worker(worker))
            .collect::<Result<_, _>>()?;
        Ok(Self { workers })
    }
}

impl RolloutBackend for InProcessPool {
    fn run_batch_observed(
        &mut self,
        tasks: &[RolloutTask],
        finished: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RolloutOutcome>, PoolError> {
        let next = AtomicUsize::new(0);
        let ended = AtomicUsize::new(0);
        let slots: Mutex<Vec<Option<Result<RolloutOutcome, PoolError>>>> =
            Mutex::new((0..tasks.len()).map(|_| None).collect());
        std::thread::scope(|scope| {
            for (sim, controller) in self.workers.iter_mut() {
                let (next, slots, ended) = (&next, &slots, &ended);
                scope.spawn(move || loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(task) = tasks.get(i) else { break };
                    let outcome = run_task(sim, controller, task, i);
                    // Only episodes that ran to their end count (not one a stop cut short).
                    let ran = outcome.is_ok();
                    if let Ok(mut s) = slots.lock() {
                        s[i] = Some(outcome);
                    }
                    if ran {
                        finished(ended.fetch_add(1, Ordering::Relaxed) + 1);
                    }
                });
            }
        });
        let slots = slots.into_inner().unwrap_or_default();
        slots
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                s.unwrap_or(Err(PoolError::Worker {
                    worker: 0,
                    message: format!("task {i} was not run"),
                }))
            })
            .collect()
    }

    fn workers(&self) -> usize {
        self.workers.len()
    }
}

/// A backend that starts no batch once a stop was requested (SIGINT / SIGTERM, see
/// [`quadsim_ipc::stop`]). A batch in hand is abandoned: IPC workers' waits end, in-process
/// episodes end at their next step ([`crate::rollout::StopOnSignal`]). Either way training
/// stops between iterations,
/// after the last checkpoint, so the run folder stays consistent and `--resume` continues it.
pub struct StopAware(pub Box<dyn RolloutBackend>);

impl RolloutBackend for StopAware {
    fn run_batch_observed(
        &mut self,
        tasks: &[RolloutTask],
        finished: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RolloutOutcome>, PoolError> {
        let stopped = |signal| PoolError::Worker {
            worker: 0,
            message: format!("stopped by {}", quadsim_ipc::stop::signal_name(signal)),
        };
        if let Some(signal) = quadsim_ipc::stop::stop_signal() {
            return Err(stopped(signal));
        }
        let r = self.0.run_batch_observed(tasks, finished);
        match quadsim_ipc::stop::stop_signal() {
            Some(signal) if r.is_err() => Err(stopped(signal)),
            _ => r,
        }
    }

    fn workers(&self) -> usize {
        self.0.workers()
    }

    fn restarts(&self) -> u64 {
        self.0.restarts()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::scenario::Scenario;
    use std::sync::atomic::AtomicU64;

    fn setup() -> ControllerSetup {
        ControllerSetup {
            robot: RobotDescription::bundled(),
            sim: SimConfig::default(),
            obs: ObservationSpace::ImuContacts,
            gait: GaitConfig::default(),
            scaling: Default::default(),
        }
    }

    /// Six short tasks with different seeds, θ and records.
    fn tasks() -> Vec<RolloutTask> {
        let dim = ObservationSpace::ImuContacts.dim();
        (0..6u64)
            .map(|k| RolloutTask {
                theta: Arc::new(
                    (0..14 * dim)
                        .map(|i| 1e-3 * ((i as f64) * 0.37 + k as f64).sin())
                        .collect(),
                ),
                normalizer: Arc::new(Normalizer::new(dim)),
                spec: EpisodeSpec {
                    scenario: Scenario::flat(),
                    seed: 100 + k,
                    horizon_steps: 20 + 5 * k,
                    stop_at_distance_m: None,
                },
                record_observations: k % 2 == 0,
                record: [Record::Nothing, Record::Attitude, Record::Trace][k as usize % 3],
            })
            .collect()
    }

    #[test]
    fn outcomes_come_back_in_task_order_whatever_the_worker_count() {
        let tasks = tasks();
        let one = InProcessPool::new(&setup(), 1)
            .unwrap()
            .run_batch(&tasks)
            .unwrap();
        let calls = AtomicU64::new(0);
        let three = InProcessPool::new(&setup(), 3)
            .unwrap()
            .run_batch_observed(&tasks, &|_| {
                calls.fetch_add(1, Ordering::Relaxed);
            })
            .unwrap();
        assert_eq!(calls.into_inner(), 6, "one progress call per finished task");
        assert_eq!(one, three);
        for (task, outcome) in tasks.iter().zip(&one) {
            assert_eq!(
                outcome.result.steps, task.spec.horizon_steps,
                "slot = its task"
            );
            let n = task.spec.horizon_steps as usize;
            let (attitude, steps) = match task.record {
                Record::Nothing => (0, 0),
                Record::Attitude => (n, 0),
                Record::Trace => (n, n),
            };
            assert_eq!(outcome.recorded.attitude.len(), attitude);
            assert_eq!(outcome.recorded.steps.len(), steps);
            // Observation statistics only when asked: one per step's sample.
            let seen = if task.record_observations {
                n as u64
            } else {
                0
            };
            assert_eq!(outcome.observations.count, seen);
        }
    }

    #[test]
    fn a_task_with_a_wrong_theta_fails_by_its_index() {
        let mut tasks = tasks();
        tasks[4].theta = Arc::new(vec![0.0; 3]);
        let err = InProcessPool::new(&setup(), 2)
            .unwrap()
            .run_batch(&tasks)
            .unwrap_err();
        assert!(matches!(err, PoolError::Policy { task: 4, .. }), "{err}");
    }
}
