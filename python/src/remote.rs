//! ARS training with the rollouts run elsewhere: the Rust side of `quadsim.ray_ars`.
//!
//! `trainer train`'s θ depends only on the outcomes of each iteration's batch, in task order
//! ([`ars::train::run`]). So a driver can hand the batch's tasks, serialized, to workers in
//! other processes or on other machines (Ray actors, each holding its own sim), put their
//! outcomes back in task order, and apply the ARS update with the same Rust code: the same
//! seed and settings give the same θ bits as `trainer train`, whatever the number of workers,
//! the order they finish in, or how often a lost task is rerun (a rollout depends only on its
//! task).
//!
//! - [`Driver`]: [`train::open`] + [`train::run`] over a [`RolloutBackend`]; the run folder is
//!   `trainer train`'s (`config.json`, `checkpoint.bin`, `policy.json`, `best.json`,
//!   `curve.csv`), so `trainer rollout --policy DIR/policy.json` and `--resume` work on it.
//! - [`CallbackBackend`]: a backend that sends a batch's [`encode_task`] messages to a
//!   function (the Python scheduler) and reads its [`encode_outcome`] messages back.
//! - [`RemoteWorker`]: one sim and controller, built from the driver's plan; runs one task
//!   message into an outcome message with [`rollouts::pool::run_task`], the in-process pool's
//!   worker code.
//!
//! Messages are bincode (the checkpoints' format) of a tag, the task's index in its batch and
//! the task or outcome; the index comes back with the outcome, so an outcome put in the wrong
//! slot is refused instead of silently changing θ.

use ars::search::{ArsConfig, FallScoring};
use ars::train::{self, Progress, RunFolder, TrainError, TrainPlan, TrainState};
use policy_runtime::{Controller, GaitConfig};
use rollouts::pool::{
    run_task, ControllerSetup, PoolError, RolloutBackend, RolloutOutcome, RolloutTask,
};
use serde::de::DeserializeOwned;
use serde::Serialize;
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::{RobotDescription, BUNDLED_URDF_NAME};
use shared_types::scenario::Terrain;
use sim_server::Sim;
use std::path::{Path, PathBuf};

/// First field of a task message.
const TASK_TAG: u32 = u32::from_le_bytes(*b"QSRT");
/// First field of an outcome message.
const OUTCOME_TAG: u32 = u32::from_le_bytes(*b"QSRO");

/// Why remote training or a remote rollout failed.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// A setting cannot be used.
    #[error("{field} = {value:?}: {reason}")]
    Setting {
        /// The setting's name (`trainer train`'s flag without `--`).
        field: &'static str,
        /// Its value.
        value: String,
        /// Why not.
        reason: String,
    },
    /// The robot or sim config could not be loaded.
    #[error("{what}: {message}")]
    Load {
        /// `robot` or `config`.
        what: &'static str,
        /// The loader's error.
        message: String,
    },
    /// A plan (the driver's `plan_json`) could not be read.
    #[error("plan: {0}")]
    Plan(String),
    /// A message is not a task or outcome message, or is cut short.
    #[error("malformed {what} message ({len} bytes): {message}")]
    Malformed {
        /// `task` or `outcome`.
        what: &'static str,
        /// The message's length.
        len: usize,
        /// What is wrong.
        message: String,
    },
    /// The rollout, or the batch, failed.
    #[error(transparent)]
    Pool(#[from] PoolError),
    /// Training failed (folder, checkpoint, settings, workers).
    #[error(transparent)]
    Train(#[from] TrainError),
}

fn encode<T: Serialize>(tag: u32, index: usize, body: &T) -> Vec<u8> {
    // Encoding plain data into a Vec cannot fail (no I/O, no maps with non-string keys).
    bincode::serde::encode_to_vec((tag, index as u64, body), bincode::config::standard())
        .unwrap_or_default()
}

fn decode<T: DeserializeOwned>(
    what: &'static str,
    tag: u32,
    message: &[u8],
) -> Result<(usize, T), RemoteError> {
    let bad = |why: String| RemoteError::Malformed {
        what,
        len: message.len(),
        message: why,
    };
    let config = bincode::config::standard();
    // The tag first, so that another kind of message is named as such, not as a decode error.
    let (found, head): (u32, usize) =
        bincode::serde::decode_from_slice(message, config).map_err(|e| bad(e.to_string()))?;
    if found != tag {
        return Err(bad(format!(
            "starts with tag {:?}, not {:?}",
            String::from_utf8_lossy(&found.to_le_bytes()),
            String::from_utf8_lossy(&tag.to_le_bytes())
        )));
    }
    let ((index, body), read): ((u64, T), usize) =
        bincode::serde::decode_from_slice(&message[head..], config)
            .map_err(|e| bad(e.to_string()))?;
    if head + read != message.len() {
        return Err(bad(format!(
            "{} bytes after the end",
            message.len() - head - read
        )));
    }
    Ok((index as usize, body))
}

/// Task `index` of a batch as a message for a [`RemoteWorker`].
pub fn encode_task(index: usize, task: &RolloutTask) -> Vec<u8> {
    encode(TASK_TAG, index, task)
}

/// The index and task of a task message.
pub fn decode_task(message: &[u8]) -> Result<(usize, RolloutTask), RemoteError> {
    decode("task", TASK_TAG, message)
}

/// The outcome of task `index` as a message for the driver.
pub fn encode_outcome(index: usize, outcome: &RolloutOutcome) -> Vec<u8> {
    encode(OUTCOME_TAG, index, outcome)
}

/// The index and outcome of an outcome message.
pub fn decode_outcome(message: &[u8]) -> Result<(usize, RolloutOutcome), RemoteError> {
    decode("outcome", OUTCOME_TAG, message)
}

/// `trainer train`'s settings that decide θ, by their flag names. [`Default`] is
/// `trainer train`'s defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainSettings {
    /// `--obs`.
    pub obs: String,
    /// `--iterations`.
    pub iterations: u64,
    /// `--seed`.
    pub seed: u64,
    /// `--episode-steps`.
    pub episode_steps: u64,
    /// `--directions`.
    pub directions: usize,
    /// `--top-b`.
    pub top_b: usize,
    /// `--step-size`.
    pub step_size: f64,
    /// `--noise`.
    pub noise: f64,
    /// `--terrain`.
    pub terrain: String,
    /// `--eval-episodes`.
    pub eval_episodes: usize,
    /// `--fall-scoring`.
    pub fall_scoring: String,
    /// Not `--no-randomize`.
    pub randomize: bool,
    /// `--urdf` (the bundled robot if unset).
    pub urdf: Option<PathBuf>,
    /// `--config` (the default sim config if unset).
    pub config: Option<PathBuf>,
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            obs: "imu-contacts".into(),
            iterations: 20,
            seed: 0,
            episode_steps: 2000,
            directions: 16,
            top_b: 16,
            step_size: 0.03,
            noise: 0.05,
            terrain: "rough:0.104".into(),
            eval_episodes: 4,
            fall_scoring: "hold-last".into(),
            randomize: true,
            urdf: None,
            config: None,
        }
    }
}

impl TrainSettings {
    /// The plan `trainer train` makes of the same flags.
    pub fn plan(&self) -> Result<TrainPlan, RemoteError> {
        let setting = |field, value: &str, reason: String| RemoteError::Setting {
            field,
            value: value.to_string(),
            reason,
        };
        let obs: ObservationSpace = self
            .obs
            .parse()
            .map_err(|e| setting("obs", &self.obs, format!("{e}")))?;
        let terrain: Terrain = self
            .terrain
            .parse()
            .map_err(|e| setting("terrain", &self.terrain, format!("{e}")))?;
        let fall_scoring: FallScoring = serde_json::from_value(serde_json::Value::String(
            self.fall_scoring.clone(),
        ))
        .map_err(|_| {
            setting(
                "fall-scoring",
                &self.fall_scoring,
                "expected hold-last or per-step-run".into(),
            )
        })?;
        if self.iterations == 0 {
            return Err(setting(
                "iterations",
                "0",
                "at least 1 iteration is needed".into(),
            ));
        }
        let sim = SimConfig::load(self.config.as_deref()).map_err(|e| RemoteError::Load {
            what: "config",
            message: shared_types::fs::error_chain(&e),
        })?;
        Ok(TrainPlan {
            ars: ArsConfig {
                obs,
                directions: self.directions,
                top_b: self.top_b,
                step_size: self.step_size,
                noise: self.noise,
                episode_steps: self.episode_steps,
                terrain,
                eval_episodes: self.eval_episodes,
                fall_scoring,
                randomize_dynamics: self.randomize,
                seed: self.seed,
                ..ArsConfig::default()
            },
            iterations: self.iterations,
            gait: GaitConfig::default(),
            sim,
            robot: self.urdf.as_deref().map_or_else(
                || BUNDLED_URDF_NAME.to_string(),
                |p| p.display().to_string(),
            ),
        })
    }
}

/// The workers' setup of a plan: its robot (loaded from the plan's robot file, or the bundled
/// one), sim config, observation space and gait.
pub fn setup_of(plan: &TrainPlan) -> Result<ControllerSetup, RemoteError> {
    let path = (plan.robot != BUNDLED_URDF_NAME).then(|| Path::new(&plan.robot));
    let robot = RobotDescription::load(path).map_err(|e| RemoteError::Load {
        what: "robot",
        message: shared_types::fs::error_chain(&e),
    })?;
    Ok(plan.controller_setup(robot))
}

/// One sim and controller that run task messages (a Ray actor holds one).
pub struct RemoteWorker {
    sim: Sim,
    controller: Controller,
}

impl RemoteWorker {
    /// A worker for the plan a [`Driver::plan_json`] gave.
    pub fn from_plan_json(plan_json: &str) -> Result<Self, RemoteError> {
        let plan: TrainPlan =
            serde_json::from_str(plan_json).map_err(|e| RemoteError::Plan(e.to_string()))?;
        let (sim, controller) = setup_of(&plan)?.worker(0)?;
        Ok(Self { sim, controller })
    }

    /// Runs a task message; returns its outcome message.
    pub fn run(&mut self, task: &[u8]) -> Result<Vec<u8>, RemoteError> {
        let (index, task) = decode_task(task)?;
        let outcome = run_task(&mut self.sim, &mut self.controller, &task, index)?;
        Ok(encode_outcome(index, &outcome))
    }
}

/// A batch run by a function: task messages in, outcome messages out in the same order (its
/// error is a message for the batch's [`PoolError`]).
pub struct CallbackBackend<F> {
    run: F,
    workers: usize,
}

impl<F: FnMut(Vec<Vec<u8>>) -> Result<Vec<Vec<u8>>, String>> CallbackBackend<F> {
    /// `run` runs a batch on `workers` workers (reported, never used for a result).
    pub fn new(workers: usize, run: F) -> Self {
        Self { run, workers }
    }
}

impl<F: FnMut(Vec<Vec<u8>>) -> Result<Vec<Vec<u8>>, String>> RolloutBackend for CallbackBackend<F> {
    fn run_batch_observed(
        &mut self,
        tasks: &[RolloutTask],
        finished: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RolloutOutcome>, PoolError> {
        let fail = |message| PoolError::Worker { worker: 0, message };
        let messages = tasks
            .iter()
            .enumerate()
            .map(|(i, t)| encode_task(i, t))
            .collect();
        let replies = (self.run)(messages).map_err(fail)?;
        if replies.len() != tasks.len() {
            return Err(fail(format!(
                "{} outcomes came back for {} tasks",
                replies.len(),
                tasks.len()
            )));
        }
        let mut outcomes = Vec::with_capacity(tasks.len());
        for (slot, reply) in replies.iter().enumerate() {
            let (index, outcome) = decode_outcome(reply).map_err(|e| fail(e.to_string()))?;
            if index != slot {
                return Err(fail(format!(
                    "the outcome of task {index} came back in slot {slot}: outcomes must be in task order"
                )));
            }
            outcomes.push(outcome);
            finished(slot + 1);
        }
        Ok(outcomes)
    }

    fn workers(&self) -> usize {
        self.workers
    }
}

/// A training run whose batches a [`RolloutBackend`] runs: `trainer train`'s loop and run
/// folder.
pub struct Driver {
    folder: RunFolder,
    state: TrainState,
    resumed_from: u64,
}

impl Driver {
    /// Opens the run folder `out` as `trainer train --out OUT [--resume]` does.
    pub fn open(settings: &TrainSettings, out: &Path, resume: bool) -> Result<Self, RemoteError> {
        let plan = settings.plan()?;
        // The robot must load here too: a bad --urdf fails before any worker is started.
        setup_of(&plan)?;
        let (folder, state) = train::open(out, plan, resume)?;
        Ok(Self {
            folder,
            resumed_from: state.iterations_done,
            state,
        })
    }

    /// The plan as JSON, for [`RemoteWorker::from_plan_json`].
    pub fn plan_json(&self) -> String {
        serde_json::to_string(&self.state.plan).unwrap_or_default()
    }

    /// Runs the remaining iterations and the final evaluation (or stops after `stop_after`
    /// completed iterations), checkpointing after each. The curve is `curve.csv`: the wheel
    /// links no plotting, so the figures are `trainer train`'s alone.
    pub fn run(
        &mut self,
        backend: &mut dyn RolloutBackend,
        stop_after: Option<u64>,
        on_progress: impl FnMut(&Progress),
    ) -> Result<(), RemoteError> {
        train::run(
            backend,
            &self.folder,
            &mut self.state,
            stop_after,
            on_progress,
        )?;
        Ok(())
    }

    /// The training state (θ, normalizer, curve, best).
    pub fn state(&self) -> &TrainState {
        &self.state
    }

    /// The iteration the run was opened at (0 unless resumed).
    pub fn resumed_from(&self) -> u64 {
        self.resumed_from
    }

    /// `trainer train --json`'s `theta_hash` of θ now.
    pub fn theta_hash(&self) -> String {
        shared_types::hash::hex(shared_types::hash::of_bytes(&train::theta_bytes(
            &self.state.theta,
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rollouts::pool::InProcessPool;

    fn small() -> TrainSettings {
        TrainSettings {
            iterations: 2,
            seed: 7,
            episode_steps: 40,
            directions: 3,
            top_b: 2,
            eval_episodes: 2,
            ..TrainSettings::default()
        }
    }

    /// θ of `trainer train --via inproc` with the same settings: its loop over the in-process
    /// pool.
    fn in_process_theta(settings: &TrainSettings, dir: &Path) -> Vec<f64> {
        let plan = settings.plan().unwrap();
        let mut pool = InProcessPool::new(&setup_of(&plan).unwrap(), 2).unwrap();
        let (folder, mut state) = train::open(dir, plan, false).unwrap();
        train::run(&mut pool, &folder, &mut state, None, |_| {}).unwrap();
        state.theta
    }

    #[test]
    fn workers_running_the_messages_in_any_order_give_the_in_process_theta() {
        let dir = tempfile::tempdir().unwrap();
        let settings = small();
        let want = in_process_theta(&settings, &dir.path().join("inproc"));
        let mut driver = Driver::open(&settings, &dir.path().join("remote"), false).unwrap();
        let plan = driver.plan_json();
        let mut workers: Vec<RemoteWorker> = (0..2)
            .map(|_| RemoteWorker::from_plan_json(&plan).unwrap())
            .collect();
        let mut backend = CallbackBackend::new(2, |tasks: Vec<Vec<u8>>| {
            // Last task first, alternating workers: the order of work must not matter.
            let mut out = vec![Vec::new(); tasks.len()];
            for (k, i) in (0..tasks.len()).rev().enumerate() {
                out[i] = workers[k % 2].run(&tasks[i]).map_err(|e| e.to_string())?;
            }
            Ok(out)
        });
        driver.run(&mut backend, None, |_| {}).unwrap();
        assert_eq!(
            train::theta_bytes(&driver.state().theta),
            train::theta_bytes(&want)
        );
        assert!(driver.state().theta.iter().any(|t| *t != 0.0), "θ moved");
        for f in ["policy.json", "best.json", "curve.csv", "checkpoint.bin"] {
            assert!(dir.path().join("remote").join(f).exists(), "{f}");
        }
    }

    #[test]
    fn outcomes_out_of_task_order_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut driver = Driver::open(&small(), dir.path(), false).unwrap();
        let mut worker = RemoteWorker::from_plan_json(&driver.plan_json()).unwrap();
        let mut backend = CallbackBackend::new(1, |tasks: Vec<Vec<u8>>| {
            let mut out: Vec<Vec<u8>> = tasks.iter().map(|t| worker.run(t).unwrap()).collect();
            out.swap(0, 1);
            Ok(out)
        });
        let err = driver.run(&mut backend, None, |_| {}).unwrap_err();
        assert!(
            err.to_string()
                .contains("the outcome of task 1 came back in slot 0"),
            "{err}"
        );
    }

    #[test]
    fn malformed_messages_are_refused_with_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let driver = Driver::open(&small(), dir.path(), false).unwrap();
        let mut worker = RemoteWorker::from_plan_json(&driver.plan_json()).unwrap();
        let err = worker.run(b"not a task").unwrap_err();
        assert!(
            matches!(
                err,
                RemoteError::Malformed {
                    what: "task",
                    len: 10,
                    ..
                }
            ),
            "{err}"
        );
        // An outcome message is not a task message.
        let (tasks, _) = train::iteration_tasks(driver.state(), true);
        let outcome = worker.run(&encode_task(0, &tasks[0])).unwrap();
        let err = worker.run(&outcome).unwrap_err().to_string();
        assert!(err.contains("not \"QSRT\""), "{err}");
        let mut long = encode_task(0, &tasks[0]);
        long.push(0);
        let err = worker.run(&long).unwrap_err().to_string();
        assert!(err.contains("1 bytes after the end"), "{err}");
        // A task whose θ does not fit the plan's observation space fails by its index.
        let mut wrong = tasks[0].clone();
        wrong.theta = std::sync::Arc::new(vec![0.0; 3]);
        let err = worker.run(&encode_task(5, &wrong)).unwrap_err();
        assert!(
            matches!(err, RemoteError::Pool(PoolError::Policy { task: 5, .. })),
            "{err}"
        );
    }

    #[test]
    fn bad_settings_name_the_flag() {
        let bad = |s: TrainSettings| TrainSettings::plan(&s).unwrap_err().to_string();
        let e = bad(TrainSettings {
            obs: "imu-legs".into(),
            ..small()
        });
        assert!(e.starts_with("obs = \"imu-legs\""), "{e}");
        let e = bad(TrainSettings {
            fall_scoring: "never".into(),
            ..small()
        });
        assert!(e.starts_with("fall-scoring = \"never\""), "{e}");
        let e = bad(TrainSettings {
            iterations: 0,
            ..small()
        });
        assert!(e.starts_with("iterations = \"0\""), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = Driver::open(
            &TrainSettings {
                top_b: 9,
                ..small()
            },
            dir.path(),
            false,
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("top_b"), "{e}");
    }
}
