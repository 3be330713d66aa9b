//! The training run: ARS iterations over a rollout backend, a run folder, checkpoints, resume.
//!
//! Run folder (`--out`):
//! - `config.json`: what was asked for (ARS settings, iterations, sim config, gait, robot file);
//! - `checkpoint.bin`: the whole training state after the last completed iteration (checksummed
//!   container, written atomically); `--resume` continues from it;
//! - `policy.json` (θ after the last iteration) and `best.json` (best evaluation so far);
//! - `curve.csv`: iteration, evaluation return per step and distance (means over the run's
//!   fixed evaluation seeds) and falls, mean and max of the rollouts' returns, simulated steps,
//!   wall seconds — the paper's Fig. 4 data;
//! - `curve.png`, `curve.svg` (written by the caller's plotting).
//!
//! Row `i` of the curve is the evaluation of θ_i, the policy after `i` updates (row 0: the
//! initial θ = 0, the open-loop gait). The evaluation rollouts (`eval_episodes` fixed seeds) run
//! in the same batch as the iteration's 2 × directions exploration rollouts; a last batch
//! evaluates θ_N. The best iteration is the one with the highest mean evaluation return.

use crate::checkpoint::{self, CHECKPOINT};
use crate::search::{self, ArsConfig, DirectionReturns, UpdateStats};
use policy_runtime::{GaitConfig, LinearPolicy, Normalizer, Policy, PolicyFile, Provenance};
use rollouts::container::{self, ContainerError};
use rollouts::pool::{
    ControllerSetup, PoolError, Record, RolloutBackend, RolloutOutcome, RolloutTask,
};
use rollouts::rollout::{EpisodeResult, EpisodeSpec};
use serde::{Deserialize, Serialize};
use shared_types::config::SimConfig;
use shared_types::fs::{FileError, FileOp};
use shared_types::robot::RobotDescription;
use shared_types::scenario::Scenario;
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

impl TrainPlan {
    /// What every worker builds its controller from: `robot` (the plan's robot, loaded), the
    /// plan's sim config, observation space, gait and action pipeline.
    pub fn controller_setup(&self, robot: RobotDescription) -> ControllerSetup {
        ControllerSetup {
            robot,
            sim: self.sim.clone(),
            obs: self.ars.obs,
            gait: self.gait.clone(),
            scaling: self.ars.action_scaling.clone(),
        }
    }
}

/// One row of `curve.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    /// θ_i has had `iteration` updates.
    pub iteration: u64,
    /// Evaluation return per step of θ_i as training scores it ([`crate::search::FallScoring`]):
    /// the mean over the run's evaluation seeds.
    pub eval_return_per_step: f64,
    /// Evaluation distance (m): the mean over the evaluation seeds.
    pub eval_distance_m: f64,
    /// Evaluation episodes that fell.
    pub eval_falls: u64,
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
    /// Its evaluation return per step (mean over the evaluation seeds).
    pub eval_return_per_step: f64,
    /// Its evaluation distance (m, mean over the evaluation seeds).
    pub eval_distance_m: f64,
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
    Config(#[from] search::ArsConfigError),
    /// The run folder is in the way or unusable.
    #[error("{path}: {message}")]
    Folder {
        /// The run folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A checkpoint could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] ContainerError),
    /// The run folder could not be made.
    #[error(transparent)]
    File(#[from] FileError),
    /// The checkpoint belongs to another plan.
    #[error("{path}: the checkpoint was made with other settings ({what}); resume with the same settings or use another --out")]
    Mismatch {
        /// The run folder.
        path: PathBuf,
        /// What is missing or differs.
        what: String,
    },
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
            normalizer: plan.ars.initial_normalizer(),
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
            scaling: self.plan.ars.action_scaling.clone(),
        };
        PolicyFile::from_policy(
            &policy,
            self.plan.gait.clone(),
            Provenance::new(self.plan.ars.seed, iteration),
        )
    }
}

/// The training scenario of an episode: the plan's terrain, with randomized dynamics if asked
/// for.
pub fn training_scenario(ars: &ArsConfig) -> Scenario {
    Scenario {
        terrain: ars.terrain,
        ball: None,
        dynamics: ars.randomize_dynamics.then_some(ars.dynamics),
    }
}

/// The state in a run folder's checkpoint, read without taking the folder's lock (to look,
/// not to train).
pub fn load_state(dir: &Path) -> Result<TrainState, TrainError> {
    Ok(container::load(CHECKPOINT, &dir.join("checkpoint.bin"))?)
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
        std::fs::create_dir_all(dir).map_err(FileError::of(FileOp::CreateFolder, dir))?;
        Some(Arc::new(crate::lock::RunLock::acquire(dir)?))
    };
    let folder = RunFolder {
        dir: dir.to_path_buf(),
        lock,
    };
    let ckpt = folder.checkpoint();
    if resume {
        let state: TrainState = container::load(CHECKPOINT, &ckpt)?;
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
            // The old final evaluation row goes: the next batch evaluates the same θ again
            // (the same numbers) beside that update's exploration, which the row then holds.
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
    std::fs::create_dir_all(dir).map_err(FileError::of(FileOp::CreateFolder, dir))?;
    let config = serde_json::to_vec_pretty(&plan).map_err(|e| TrainError::Folder {
        path: folder.file("config.json"),
        message: e.to_string(),
    })?;
    container::write_atomic(&folder.file("config.json"), &config)?;
    Ok((folder, TrainState::new(plan)))
}

/// The batch of the next iteration: the `eval_episodes` evaluation rollouts of θ, then (with
/// `explore`) the 2 × directions perturbed rollouts in (direction, +/−) order; and the
/// directions' noise.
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
    let theta = Arc::new(state.theta.clone());
    let mut tasks: Vec<RolloutTask> = (0..ars.eval_episodes as u64)
        .map(|j| RolloutTask {
            theta: theta.clone(),
            normalizer: normalizer.clone(),
            spec: spec(search::evaluation_episode_seed(ars.seed, j)),
            record_observations: false,
            record: Record::Nothing,
        })
        .collect();
    let mut noise = Vec::new();
    if explore {
        for k in 0..ars.directions as u64 {
            let mut delta = vec![0.0; state.theta.len()];
            search::direction_noise(ars.seed, it, k, &mut delta);
            let seed = search::direction_episode_seed(ars.seed, it, k);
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
    container::save(CHECKPOINT, state, &folder.checkpoint())?;
    let last = state.policy_file(&state.theta, &state.normalizer, state.iterations_done);
    container::write_atomic(
        &folder.file("policy.json"),
        last.to_json_string()?.as_bytes(),
    )?;
    if let Some(b) = &state.best {
        let best = state.policy_file(&b.theta, &b.normalizer, b.iteration);
        container::write_atomic(&folder.file("best.json"), best.to_json_string()?.as_bytes())?;
    }
    container::write_atomic(
        &folder.file("curve.csv"),
        curve_csv(&state.curve).as_bytes(),
    )?;
    Ok(())
}

/// The curve as CSV text.
pub fn curve_csv(rows: &[CurveRow]) -> String {
    let mut s = String::from(
        "iteration,eval_return_per_step,eval_distance_m,eval_falls,mean_return_per_step,max_return_per_step,steps,wall_s\n",
    );
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{},{},{:.3}\n",
            r.iteration,
            r.eval_return_per_step,
            r.eval_distance_m,
            r.eval_falls,
            r.mean_return_per_step,
            r.max_return_per_step,
            r.steps,
            r.wall_s
        );
    }
    s
}

/// A curve row's evaluation figures: over the fixed evaluation episodes of one θ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalFigures {
    /// Mean score per step, as the plan's fall scoring scores an episode.
    pub return_per_step: f64,
    /// Mean forward distance (m).
    pub distance_m: f64,
    /// Episodes that fell.
    pub falls: u64,
}

/// The evaluation figures of the outcomes of [`iteration_tasks`]' evaluation episodes (the
/// batch's first `eval_episodes`), summed in task order: the same bits at any worker count.
pub fn evaluation_figures(ars: &ArsConfig, evals: &[RolloutOutcome]) -> EvalFigures {
    let n = evals.len() as f64;
    EvalFigures {
        return_per_step: evals
            .iter()
            .map(|o| ars.fall_scoring.score(&o.result, ars.episode_steps))
            .sum::<f64>()
            / n,
        distance_m: evals.iter().map(|o| o.result.distance_m).sum::<f64>() / n,
        falls: evals.iter().filter(|o| o.result.fallen).count() as u64,
    }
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
        let ars = state.plan.ars.clone();
        let score = |r: &EpisodeResult| ars.fall_scoring.score(r, ars.episode_steps);
        let (evals, explored) = outcomes.split_at(ars.eval_episodes);
        let EvalFigures {
            return_per_step: eval_return,
            distance_m: eval_distance,
            falls: eval_falls,
        } = evaluation_figures(&ars, evals);
        let mut row = CurveRow {
            iteration: state.iterations_done,
            eval_return_per_step: eval_return,
            eval_distance_m: eval_distance,
            eval_falls,
            mean_return_per_step: f64::NAN,
            max_return_per_step: f64::NAN,
            steps,
            wall_s,
        };
        if state
            .best
            .as_ref()
            .is_none_or(|b| eval_return > b.eval_return_per_step)
        {
            state.best = Some(Best {
                iteration: state.iterations_done,
                eval_return_per_step: eval_return,
                eval_distance_m: eval_distance,
                theta: state.theta.clone(),
                normalizer: state.normalizer.clone(),
            });
        }
        if explore {
            let returns: Vec<DirectionReturns> = explored
                .chunks(2)
                .map(|p| DirectionReturns {
                    plus: score(&p[0].result),
                    minus: score(&p[1].result),
                })
                .collect();
            let stats: UpdateStats =
                search::update(&state.plan.ars, &mut state.theta, &noise, &returns);
            let batch: Vec<Normalizer> = explored.iter().map(|o| o.observations.clone()).collect();
            search::merge_observations(&mut state.normalizer, &batch);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_csv_has_a_column_per_field() {
        let row = CurveRow {
            iteration: 3,
            eval_return_per_step: 0.5,
            eval_distance_m: 2.25,
            eval_falls: 1,
            mean_return_per_step: -0.5,
            max_return_per_step: 1.5,
            steps: 1000,
            wall_s: 1.25,
        };
        let text = curve_csv(&[row]);
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let cells: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(head.len(), cells.len());
        let get = |name: &str| cells[head.iter().position(|h| *h == name).unwrap()];
        assert_eq!(get("iteration"), "3");
        assert_eq!(get("eval_distance_m"), "2.25");
        assert_eq!(get("eval_falls"), "1");
        assert_eq!(get("wall_s"), "1.250");
    }

    #[test]
    fn evaluation_seeds_are_fixed_and_distinct() {
        let plan = TrainPlan {
            ars: ArsConfig {
                eval_episodes: 4,
                directions: 2,
                top_b: 2,
                ..ArsConfig::default()
            },
            iterations: 3,
            gait: Default::default(),
            sim: SimConfig::default(),
            robot: "bundled".into(),
        };
        let mut state = TrainState::new(plan);
        let (a, _) = iteration_tasks(&state, true);
        state.iterations_done = 2;
        let (b, _) = iteration_tasks(&state, true);
        assert_eq!(a.len(), 4 + 2 * 2);
        let seeds = |t: &[RolloutTask]| t.iter().map(|t| t.spec.seed).collect::<Vec<_>>();
        // The 4 evaluation seeds: the same every iteration, all different, and never an
        // exploration seed.
        assert_eq!(seeds(&a)[..4], seeds(&b)[..4]);
        let mut e = seeds(&a)[..4].to_vec();
        e.sort_unstable();
        e.dedup();
        assert_eq!(e.len(), 4);
        assert!(seeds(&a)[4..].iter().all(|s| !e.contains(s)));
        assert_ne!(seeds(&a)[4..], seeds(&b)[4..]);
    }
}
