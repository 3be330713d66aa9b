//! The training run: ARS iterations over a rollout backend, a run folder, checkpoints, resume.
//!
//! Run folder (`--out`):
//! - `config.json`: what was asked for (ARS settings, iterations, sim config, gait, robot file);
//! - `checkpoint.bin`: the whole training state after the last completed iteration (checksummed
//!   container, written atomically); `--resume` continues from it;
//! - `policy.json` (θ after the last iteration) and `best.json` (best evaluation so far);
//! - `curve.csv`: iteration, evaluation return per step, mean and max of the rollouts' returns,
//!   simulated steps, wall seconds — the paper's Fig. 4 data;
//! - `curve.png`, `curve.svg` (written by the caller's plotting).
//!
//! Row `i` of the curve is the evaluation of θ_i, the policy after `i` updates (row 0: the
//! initial θ = 0, the open-loop gait). The evaluation rollout runs in the same batch as the
//! iteration's 2 × directions exploration rollouts; a last batch evaluates θ_N.

use crate::ars::{self, ArsConfig, DirectionReturns, UpdateStats};
use crate::checkpoint::{self, ContainerError, CHECKPOINT};
use crate::pool::{PoolError, Record, RolloutBackend, RolloutTask};
use crate::rollout::EpisodeSpec;
use policy_runtime::{GaitConfig, LinearPolicy, Normalizer, Policy, PolicyFile, Provenance};
use serde::{Deserialize, Serialize};
use shared_types::config::SimConfig;
use shared_types::scenario::{DynamicsRandomization, Scenario, Terrain};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Everything that decides a run's result (workers do not).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainPlan {
    /// ARS settings.
    pub ars: ArsConfig,
    /// Iterations (updates) to run.
    pub iterations: u64,
    /// Gait of the policy.
    pub gait: GaitConfig,
    /// Sim config.
    pub sim: SimConfig,
    /// Robot file, or the bundled robot.
    pub robot: String,
}

/// One row of `curve.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    /// θ_i has had `iteration` updates.
    pub iteration: u64,
    /// Evaluation return per step of θ_i.
    pub eval_return_per_step: f64,
    /// Evaluation distance (m).
    pub eval_distance_m: f64,
    /// Mean return per step of the iteration's exploration rollouts (NaN for the last row).
    pub mean_return_per_step: f64,
    /// Max of them.
    pub max_return_per_step: f64,
    /// Simulated control steps in this row's batch.
    pub steps: u64,
    /// Wall time of the batch (s): reported, never fed back.
    pub wall_s: f64,
}

/// The best evaluation so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// Its iteration.
    pub iteration: u64,
    /// Its evaluation return per step.
    pub eval_return_per_step: f64,
    /// θ.
    pub theta: Vec<f64>,
    /// Normalizer.
    pub normalizer: Normalizer,
}

/// The training state saved in a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// The plan it belongs to.
    pub plan: TrainPlan,
    /// Completed updates.
    pub iterations_done: u64,
    /// θ_{iterations_done}.
    pub theta: Vec<f64>,
    /// Running normalizer.
    pub normalizer: Normalizer,
    /// Best so far.
    pub best: Option<Best>,
    /// Curve rows so far.
    pub curve: Vec<CurveRow>,
}

/// Why training stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Bad settings.
    #[error(transparent)]
    Config(#[from] ars::ArsConfigError),
    /// The run folder is in the way or unusable.
    #[error("{path}: {message}")]
    Folder { path: PathBuf, message: String },
    /// A checkpoint could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] ContainerError),
    /// The checkpoint belongs to another plan.
    #[error("{path}: the checkpoint was made with other settings ({what}); resume with the same settings or use another --out")]
    Mismatch { path: PathBuf, what: String },
    /// The workers failed.
    #[error(transparent)]
    Pool(#[from] PoolError),
    /// A policy file could not be written.
    #[error(transparent)]
    Policy(#[from] policy_runtime::PolicyFileError),
    /// Another process holds the run folder.
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
}

/// The files of a run folder.
#[derive(Clone, Debug)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// Held for the run's life: one writer per folder (see [`crate::lock`]).
    pub lock: Option<Arc<crate::lock::RunLock>>,
}

impl RunFolder {
    /// A path in the folder.
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// `checkpoint.bin`.
    pub fn checkpoint(&self) -> PathBuf {
        self.file("checkpoint.bin")
    }
}

impl TrainState {
    /// A fresh state: θ = 0, empty normalizer.
    pub fn new(plan: TrainPlan) -> Self {
        Self {
            theta: vec![0.0; plan.ars.theta_len()],
            normalizer: Normalizer::new(plan.ars.obs.dim()),
            plan,
            iterations_done: 0,
            best: None,
            curve: Vec::new(),
        }
    }

    /// Whether every iteration and the final evaluation are done.
    pub fn finished(&self) -> bool {
        self.iterations_done >= self.plan.iterations
            && self.curve.len() as u64 > self.plan.iterations
    }

    /// The current policy as a policy file.
    pub fn policy_file(
        &self,
        theta: &[f64],
        normalizer: &Normalizer,
        iteration: u64,
    ) -> PolicyFile {
        let policy = Policy {
            linear: LinearPolicy::from_theta(self.plan.ars.obs, theta.to_vec())
                .unwrap_or_else(|_| LinearPolicy::zeros(self.plan.ars.obs)),
            normalizer: normalizer.clone(),
            scaling: Default::default(),
        };
        PolicyFile::from_policy(
            &policy,
            self.plan.gait.clone(),
            Provenance::new(self.plan.ars.seed, iteration),
        )
    }
}

/// The training scenario of an episode: the heightfield of the plan's height, with randomized
/// dynamics if asked for.
pub fn training_scenario(ars: &ArsConfig) -> Scenario {
    Scenario {
        terrain: if ars.terrain_height_m > 0.0 {
            Terrain::Rough {
                max_height_m: ars.terrain_height_m,
            }
        } else {
            Terrain::Flat
        },
        ball: None,
        dynamics: ars.randomize_dynamics.then(DynamicsRandomization::default),
    }
}

/// What each iteration reports to the caller (for a progress bar).
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// The row just completed.
    pub row: CurveRow,
    /// Updates done.
    pub done: u64,
    /// Updates planned.
    pub total: u64,
    /// Simulated control steps per wall second in the batch.
    pub steps_per_s: f64,
}

/// Opens the run folder: a fresh one (refusing to overwrite a run) or, with `resume`, the state
/// of its checkpoint (refusing one made with another plan).
pub fn open(
    dir: &Path,
    plan: TrainPlan,
    resume: bool,
) -> Result<(RunFolder, TrainState), TrainError> {
    plan.ars.validate()?;
    let lock = if resume && !dir.exists() {
        None // nothing to resume: the checkpoint read below names the missing file
    } else {
        std::fs::create_dir_all(dir).map_err(|e| TrainError::Folder {
            path: dir.to_path_buf(),
            message: format!("cannot create: {e}"),
        })?;
        Some(Arc::new(crate::lock::RunLock::acquire(dir)?))
    };
    let folder = RunFolder {
        dir: dir.to_path_buf(),
        lock,
    };
    let ckpt = folder.checkpoint();
    if resume {
        let state: TrainState = checkpoint::load(CHECKPOINT, &ckpt)?;
        let old = &state.plan;
        let mut what = Vec::new();
        checkpoint::name_differences(&mut what, "ARS settings", &old.ars, &plan.ars);
        checkpoint::name_differences(&mut what, "gait", &old.gait, &plan.gait);
        checkpoint::name_differences(&mut what, "sim config", &old.sim, &plan.sim);
        checkpoint::name_differences(&mut what, "robot", &old.robot, &plan.robot);
        if !what.is_empty() {
            return Err(TrainError::Mismatch {
                path: ckpt,
                what: what.join(", "),
            });
        }
        // More iterations than before is allowed: the plan's count is the new target.
        let mut state = state;
        if plan.iterations < state.iterations_done {
            return Err(TrainError::Mismatch {
                path: ckpt,
                what: format!(
                    "--iterations {} is below the {} already done",
                    plan.iterations, state.iterations_done
                ),
            });
        }
        if plan.iterations > state.plan.iterations {
            // The old final evaluation row stays: it is θ at that iteration, still true.
            state.curve.truncate(state.iterations_done as usize);
        }
        state.plan.iterations = plan.iterations;
        return Ok((folder, state));
    }
    if ckpt.exists() {
        return Err(TrainError::Folder {
            path: dir.to_path_buf(),
            message: "holds a training run already; pass --resume to continue it, or another --out"
                .into(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|e| TrainError::Folder {
        path: dir.to_path_buf(),
        message: format!("cannot create: {e}"),
    })?;
    let config = serde_json::to_vec_pretty(&plan).map_err(|e| TrainError::Folder {
        path: folder.file("config.json"),
        message: e.to_string(),
    })?;
    checkpoint::write_atomic(&folder.file("config.json"), &config)?;
    Ok((folder, TrainState::new(plan)))
}

/// The batch of the next iteration: the evaluation rollout of θ, then (with `explore`) the
/// 2 × directions perturbed rollouts in (direction, +/−) order; and the directions' noise.
pub fn iteration_tasks(state: &TrainState, explore: bool) -> (Vec<RolloutTask>, Vec<Vec<f64>>) {
    let ars = &state.plan.ars;
    let it = state.iterations_done;
    let scenario = training_scenario(ars);
    let normalizer = Arc::new(state.normalizer.clone());
    let spec = |seed| EpisodeSpec {
        scenario,
        seed,
        horizon_steps: ars.episode_steps,
        stop_at_distance_m: None,
    };
    let mut tasks = vec![RolloutTask {
        theta: Arc::new(state.theta.clone()),
        normalizer: normalizer.clone(),
        spec: spec(ars::evaluation_episode_seed(ars.seed)),
        record_observations: false,
        record: Record::Nothing,
    }];
    let mut noise = Vec::new();
    if explore {
        for k in 0..ars.directions as u64 {
            let mut delta = vec![0.0; state.theta.len()];
            ars::direction_noise(ars.seed, it, k, &mut delta);
            let seed = ars::direction_episode_seed(ars.seed, it, k);
            for sign in [1.0, -1.0] {
                let theta: Vec<f64> = state
                    .theta
                    .iter()
                    .zip(&delta)
                    .map(|(t, d)| t + sign * ars.noise * d)
                    .collect();
                tasks.push(RolloutTask {
                    theta: Arc::new(theta),
                    normalizer: normalizer.clone(),
                    spec: spec(seed),
                    record_observations: true,
                    record: Record::Nothing,
                });
            }
            noise.push(delta);
        }
    }
    (tasks, noise)
}

fn save_files(folder: &RunFolder, state: &TrainState) -> Result<(), TrainError> {
    checkpoint::save(CHECKPOINT, state, &folder.checkpoint())?;
    let last = state.policy_file(&state.theta, &state.normalizer, state.iterations_done);
    checkpoint::write_atomic(
        &folder.file("policy.json"),
        last.to_json_string()?.as_bytes(),
    )?;
    if let Some(b) = &state.best {
        let best = state.policy_file(&b.theta, &b.normalizer, b.iteration);
        checkpoint::write_atomic(&folder.file("best.json"), best.to_json_string()?.as_bytes())?;
    }
    checkpoint::write_atomic(
        &folder.file("curve.csv"),
        curve_csv(&state.curve).as_bytes(),
    )?;
    Ok(())
}

/// The curve as CSV text.
pub fn curve_csv(rows: &[CurveRow]) -> String {
    let mut s = String::from(
        "iteration,eval_return_per_step,eval_distance_m,mean_return_per_step,max_return_per_step,steps,wall_s\n",
    );
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{},{:.3}\n",
            r.iteration,
            r.eval_return_per_step,
            r.eval_distance_m,
            r.mean_return_per_step,
            r.max_return_per_step,
            r.steps,
            r.wall_s
        );
    }
    s
}

/// Runs the remaining iterations (and the final evaluation), checkpointing after each.
/// `stop_after` ends early after that many completed iterations (used to emulate a killed run).
pub fn run(
    backend: &mut dyn RolloutBackend,
    folder: &RunFolder,
    state: &mut TrainState,
    stop_after: Option<u64>,
    mut on_progress: impl FnMut(&Progress),
) -> Result<(), TrainError> {
    while !state.finished() {
        if stop_after.is_some_and(|n| state.iterations_done >= n) {
            return Ok(());
        }
        let explore = state.iterations_done < state.plan.iterations;
        let (tasks, noise) = iteration_tasks(state, explore);
        let start = Instant::now();
        let outcomes = backend.run_batch(&tasks)?;
        let wall_s = start.elapsed().as_secs_f64();
        let steps: u64 = outcomes.iter().map(|o| o.result.steps).sum();
        let eval = outcomes[0].result;
        let mut row = CurveRow {
            iteration: state.iterations_done,
            eval_return_per_step: eval.return_per_step,
            eval_distance_m: eval.distance_m,
            mean_return_per_step: f64::NAN,
            max_return_per_step: f64::NAN,
            steps,
            wall_s,
        };
        if state
            .best
            .as_ref()
            .is_none_or(|b| eval.return_per_step > b.eval_return_per_step)
        {
            state.best = Some(Best {
                iteration: state.iterations_done,
                eval_return_per_step: eval.return_per_step,
                theta: state.theta.clone(),
                normalizer: state.normalizer.clone(),
            });
        }
        if explore {
            let returns: Vec<DirectionReturns> = outcomes[1..]
                .chunks(2)
                .map(|p| DirectionReturns {
                    plus: p[0].result.return_per_step,
                    minus: p[1].result.return_per_step,
                })
                .collect();
            let stats: UpdateStats =
                ars::update(&state.plan.ars, &mut state.theta, &noise, &returns);
            let batch: Vec<Normalizer> = outcomes[1..]
                .iter()
                .map(|o| o.observations.clone())
                .collect();
            ars::merge_observations(&mut state.normalizer, &batch);
            row.mean_return_per_step = stats.mean_return;
            row.max_return_per_step = stats.max_return;
            state.iterations_done += 1;
        }
        state.curve.push(row);
        save_files(folder, state)?;
        on_progress(&Progress {
            row,
            done: state.iterations_done,
            total: state.plan.iterations,
            steps_per_s: steps as f64 / wall_s.max(1e-9),
        });
    }
    Ok(())
}

/// The exact bytes of θ (little-endian f64s), for comparing runs.
pub fn theta_bytes(theta: &[f64]) -> Vec<u8> {
    theta.iter().flat_map(|t| t.to_le_bytes()).collect()
}
