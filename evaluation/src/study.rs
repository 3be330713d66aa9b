//! The multi-seed study of `docs/study/PLAN.md`: its machine-readable half (`plan.json`, frozen
//! with the plan), the runner that trains in resumable pieces, and the state it leaves in the
//! study folder (`runs/<space>-<seed>/`: config, checkpoint, curve, best and last policy; no
//! traces).
//!
//! A piece ends at an iteration boundary once its wall-clock budget is spent, or when it is
//! killed; the next piece, on this machine or another, resumes every training from its last
//! checkpoint. The clock only decides *where* a piece stops, never what an iteration computes:
//! a training run in pieces ends with the bits of one run uninterrupted (the checkpoints hold
//! the whole state, and [`ars::train`] resumes bit for bit).
//!
//! Trainings run seed-major (every space's seed s before any seed s + 1), so a study stopped
//! part-way holds balanced seeds.

use ars::search::ArsConfig;
use ars::train::{self, CurveRow, TrainPlan};
use rollouts::backend::BackendFactory;
use serde::{Deserialize, Serialize};
use shared_types::config::SimConfig;
use shared_types::fs::{FileError, FileOp};
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::{DynamicsRandomization, Terrain};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The plan's file in the study folder.
pub const PLAN_FILE: &str = "plan.json";
/// The trainings' folder in the study folder.
pub const RUNS_DIR: &str = "runs";

/// The machine-readable half of `PLAN.md` (§1, §2, §6): what is trained and evaluated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyPlan {
    /// The observation spaces compared.
    pub spaces: Vec<ObservationSpace>,
    /// Training base seeds, the same for every space (seed s of each space meets the same
    /// training terrains and noise streams).
    pub training_seeds: Vec<u64>,
    /// ARS iterations per training.
    pub iterations: u64,
    /// Training settings; `obs` and `seed` are set per training.
    pub ars: ArsConfig,
    /// The evaluations.
    pub evaluation: StudyEvaluation,
}

/// The study's evaluations (PLAN.md §1–§3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyEvaluation {
    /// Evaluation base seed: episode i's seed is `seed::derive(seed, Scenario, [i])`.
    pub seed: u64,
    /// Survival's terrain; adaptability's is its heights × [`crate::eval::ADAPT_HEIGHT_FACTOR`].
    pub terrain: Terrain,
    /// Survival episodes per policy, and as many adaptability episodes (paired: the same seeds).
    pub survival_episodes: u64,
    /// Their step limit.
    pub max_steps: u64,
    /// Flat-ground episodes.
    pub flat_episodes: u64,
    /// Push episodes (each also run without the ball).
    pub push_episodes: u64,
    /// Slope-course episodes.
    pub slope_episodes: u64,
    /// The dynamics every evaluation randomizes (drawn from the episode seed, so paired).
    pub dynamics: DynamicsRandomization,
}

/// One training of the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Training {
    /// Its observation space.
    pub space: ObservationSpace,
    /// Its base seed.
    pub seed: u64,
}

impl Training {
    /// Its folder's name under [`RUNS_DIR`]: `<space>-<seed>`.
    pub fn name(&self) -> String {
        format!("{}-{}", self.space, self.seed)
    }
}

/// Why the study cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// `plan.json` cannot be read.
    #[error(transparent)]
    Read(#[from] FileError),
    /// `plan.json` is not a study plan.
    #[error("{}: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: serde_json::Error,
    },
    /// The plan names no training, or an impossible one.
    #[error("{}: {what}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A training failed.
    #[error("training {name}: {source}")]
    Train {
        /// The training.
        name: String,
        /// The cause.
        #[source]
        source: ars::train::TrainError,
    },
    /// A rollout backend could not be made.
    #[error(transparent)]
    Pool(#[from] rollouts::pool::PoolError),
}

impl StudyPlan {
    /// Reads and checks `dir/plan.json`.
    pub fn load(dir: &Path) -> Result<Self, StudyError> {
        let path = dir.join(PLAN_FILE);
        let text = shared_types::fs::read_limited(&path, 1 << 20)
            .map_err(FileError::of(FileOp::Read, &path))?;
        let plan: StudyPlan = serde_json::from_str(&text).map_err(|source| StudyError::Parse {
            path: path.clone(),
            source,
        })?;
        let invalid = |what: String| StudyError::Invalid {
            path: path.clone(),
            what,
        };
        if plan.spaces.is_empty() || plan.training_seeds.is_empty() || plan.iterations == 0 {
            return Err(invalid(
                "spaces, training_seeds and iterations must each be non-empty / ≥ 1".into(),
            ));
        }
        let mut seeds = plan.training_seeds.clone();
        seeds.sort_unstable();
        seeds.dedup();
        if seeds.len() != plan.training_seeds.len() {
            return Err(invalid("training_seeds repeats a seed".into()));
        }
        for t in plan.trainings() {
            plan.ars_of(t)
                .validate()
                .map_err(|e| invalid(format!("training {}: {e}", t.name())))?;
        }
        Ok(plan)
    }

    /// Every training, seed-major.
    pub fn trainings(&self) -> Vec<Training> {
        self.training_seeds
            .iter()
            .flat_map(|&seed| {
                self.spaces
                    .iter()
                    .map(move |&space| Training { space, seed })
            })
            .collect()
    }

    /// A training's ARS settings.
    pub fn ars_of(&self, t: Training) -> ArsConfig {
        ArsConfig {
            obs: t.space,
            seed: t.seed,
            ..self.ars.clone()
        }
    }

    /// A training's whole plan.
    pub fn train_plan(&self, t: Training, sim: &SimConfig, robot: &RobotDescription) -> TrainPlan {
        TrainPlan {
            ars: self.ars_of(t),
            iterations: self.iterations,
            gait: Default::default(),
            sim: sim.clone(),
            robot: robot.source.clone(),
        }
    }
}

/// Everything a piece of the study needs.
pub struct StudyInputs<'a> {
    /// The study folder (holds `plan.json`).
    pub dir: &'a Path,
    /// Robot.
    pub robot: RobotDescription,
    /// Sim config.
    pub sim: SimConfig,
    /// Makes a rollout backend for a controller setup.
    pub backend: &'a mut BackendFactory<'a>,
    /// Wall-clock budget of this piece: no new iteration starts after it.
    pub budget: Option<Duration>,
    /// At most this many iterations in this piece.
    pub max_iterations: Option<u64>,
    /// Progress lines.
    pub log: &'a mut dyn FnMut(&str),
}

/// Where a training stands.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingStatus {
    /// The training.
    pub training: Training,
    /// Updates done.
    pub iterations_done: u64,
    /// Updates planned.
    pub iterations: u64,
    /// Every update and the final evaluation done.
    pub finished: bool,
    /// Its curve so far.
    pub curve: Vec<CurveRow>,
    /// The best iteration so far (the policy `best.json` holds).
    pub best_iteration: Option<u64>,
}

/// What a piece did.
#[derive(Clone, Debug, PartialEq)]
pub struct PieceReport {
    /// Iterations run in this piece.
    pub iterations_run: u64,
    /// Every training's state after it.
    pub trainings: Vec<TrainingStatus>,
}

impl PieceReport {
    /// Whether every training is finished.
    pub fn trainings_done(&self) -> bool {
        self.trainings.iter().all(|t| t.finished)
    }
}

/// A training's folder.
pub fn training_dir(dir: &Path, t: Training) -> PathBuf {
    dir.join(RUNS_DIR).join(t.name())
}

/// Runs or continues the study's trainings until they are done or the budget is spent.
pub fn run(inp: StudyInputs<'_>) -> Result<PieceReport, StudyError> {
    let plan = StudyPlan::load(inp.dir)?;
    let started = Instant::now();
    let mut iterations_run = 0;
    let spent = |run: u64| {
        inp.budget.is_some_and(|b| started.elapsed() >= b)
            || inp.max_iterations.is_some_and(|n| run >= n)
    };
    for t in plan.trainings() {
        if spent(iterations_run) {
            break;
        }
        let name = t.name();
        let tp = plan.train_plan(t, &inp.sim, &inp.robot);
        let dir = training_dir(inp.dir, t);
        let resume = dir.join("checkpoint.bin").exists();
        let err = |source| StudyError::Train {
            name: name.clone(),
            source,
        };
        let (folder, mut state) = train::open(&dir, tp.clone(), resume).map_err(err)?;
        if state.finished() {
            continue;
        }
        (inp.log)(&format!(
            "training {name}: {} of {} iterations done",
            state.iterations_done, tp.iterations
        ));
        let setup = tp.controller_setup(inp.robot.clone());
        let mut backend = (inp.backend)(&setup)?;
        // One iteration per call, so that the budget is looked at between iterations; each
        // call continues the in-memory state exactly as one long call would.
        while !state.finished() && !spent(iterations_run) {
            let next = state.iterations_done + 1;
            train::run(backend.as_mut(), &folder, &mut state, Some(next), |p| {
                (inp.log)(&format!(
                    "  {name}: iteration {}/{} eval return/step {:+.4}, distance {:.2} m",
                    p.done, p.total, p.row.eval_return_per_step, p.row.eval_distance_m
                ))
            })
            .map_err(err)?;
            iterations_run += 1;
        }
    }
    Ok(PieceReport {
        iterations_run,
        trainings: status(inp.dir, &plan, &inp.sim, &inp.robot)?,
    })
}

/// Every training's state, read from its checkpoint (a training not begun: 0 done).
pub fn status(
    dir: &Path,
    plan: &StudyPlan,
    sim: &SimConfig,
    robot: &RobotDescription,
) -> Result<Vec<TrainingStatus>, StudyError> {
    plan.trainings()
        .into_iter()
        .map(|t| {
            let d = training_dir(dir, t);
            let tp = plan.train_plan(t, sim, robot);
            let (done, finished, curve, best) = if d.join("checkpoint.bin").exists() {
                let state = train::load_state(&d).map_err(|source| StudyError::Train {
                    name: t.name(),
                    source,
                })?;
                let best = state.best.as_ref().map(|b| b.iteration);
                (state.iterations_done, state.finished(), state.curve, best)
            } else {
                (0, false, Vec::new(), None)
            };
            Ok(TrainingStatus {
                training: t,
                iterations_done: done,
                iterations: tp.iterations,
                finished,
                curve,
                best_iteration: best,
            })
        })
        .collect()
}

/// The study's report as data: what [`render`] turns into `report.md`.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyReport {
    /// Every training's state.
    pub trainings: Vec<TrainingStatus>,
    /// The plan's iterations per training.
    pub iterations: u64,
}

/// Reads the study's state from its folder.
pub fn report(
    dir: &Path,
    sim: &SimConfig,
    robot: &RobotDescription,
) -> Result<StudyReport, StudyError> {
    let plan = StudyPlan::load(dir)?;
    Ok(StudyReport {
        trainings: status(dir, &plan, sim, robot)?,
        iterations: plan.iterations,
    })
}

/// The figures of the report into `dir`: every training's curve, one line per training seed.
pub fn figures(r: &StudyReport, dir: &Path) -> Result<(), crate::plot::PlotError> {
    let names: Vec<String> = r.trainings.iter().map(|t| t.training.name()).collect();
    let runs: Vec<(&str, &[CurveRow])> = names
        .iter()
        .zip(&r.trainings)
        .filter(|(_, t)| !t.curve.is_empty())
        .map(|(n, t)| (n.as_str(), t.curve.as_slice()))
        .collect();
    if runs.is_empty() {
        return Ok(());
    }
    crate::report::training_figures(&runs, dir, "training")
}

/// `report.md` for the state read: the trainings' progress and learning curves so far.
pub fn render(r: &StudyReport) -> String {
    let done = r.trainings.iter().filter(|t| t.finished).count();
    let mut md = format!(
        "# The multi-seed study: report\n\nBuilt by `trainer study report` from the committed state \
         under `docs/study/runs/` alone; the plan is `PLAN.md` (frozen) and `plan.json`.\n\n\
         **State:** {done} of {} trainings finished ({} iterations each). No evaluation of §1–§3 \
         has run yet, so no claim of `PLAN.md` §5 is marked here: every verdict waits for all \
         15 trainings and their evaluations. Amendments to the frozen plan are listed in its §9 \
         (1: the trainings run on `ref9:0.08`, the height the calibration's policy was trained on).\n\n\
         **Bits.** Every training resumes and re-runs bit for bit on the same platform: the physics \
         (rapier, nalgebra) and ARS's Gaussian noise (Box–Muller) call the platform's `ln`, `sin` \
         and `cos`, and the libm crate differs from glibc in 7 % of `ln` results, so the committed \
         state is for x86_64 Linux with glibc 2.36 (Debian 12) and the `Cargo.lock` of the repository.\n\n## Trainings\n\n",
        r.trainings.len(),
        r.iterations
    );
    let rows: Vec<Vec<String>> = r
        .trainings
        .iter()
        .map(|t| {
            let best = t
                .best_iteration
                .and_then(|b| t.curve.iter().find(|c| c.iteration == b));
            let wall: f64 = t.curve.iter().map(|c| c.wall_s).sum();
            vec![
                t.training.name(),
                format!("{}/{}", t.iterations_done, t.iterations),
                t.curve
                    .first()
                    .map_or("-".into(), |c| format!("{:+.3}", c.eval_return_per_step)),
                best.map_or("-".into(), |c| {
                    format!(
                        "{} ({:+.3}, {:.2} m)",
                        c.iteration, c.eval_return_per_step, c.eval_distance_m
                    )
                }),
                t.curve.last().map_or("-".into(), |c| {
                    format!("{:+.3}, {:.2} m", c.eval_return_per_step, c.eval_distance_m)
                }),
                if t.curve.is_empty() {
                    "-".into()
                } else {
                    format!("{wall:.0} s")
                },
            ]
        })
        .collect();
    md += &crate::table::markdown_table(
        &[
            "training",
            "iterations",
            "eval return/step at θ = 0",
            "best iteration (return, distance)",
            "last row (return, distance)",
            "wall",
        ],
        &rows,
    );
    md += "\nThe evaluation figures of a row are the training's own 4 fixed evaluation episodes \
           (training-terrain seeds), not the study's evaluation seeds.\n\n\
           ![return](training.png)\n![distance](training-distance.png)\n";
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> StudyPlan {
        StudyPlan {
            spaces: vec![ObservationSpace::Imu, ObservationSpace::ImuForce],
            training_seeds: vec![7, 8],
            iterations: 2,
            ars: ArsConfig::default(),
            evaluation: StudyEvaluation {
                seed: 9000,
                terrain: Terrain::Flat,
                survival_episodes: 2,
                max_steps: 100,
                flat_episodes: 1,
                push_episodes: 1,
                slope_episodes: 1,
                dynamics: DynamicsRandomization::default(),
            },
        }
    }

    #[test]
    fn trainings_run_seed_major() {
        let names: Vec<String> = plan().trainings().iter().map(Training::name).collect();
        assert_eq!(names, ["imu-7", "imu-force-7", "imu-8", "imu-force-8"]);
    }

    #[test]
    fn a_plan_with_a_repeated_seed_or_an_unknown_field_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = StudyPlan::load(dir.path()).unwrap_err();
        assert!(e.to_string().ends_with("plan.json: cannot read"), "{e}");
        assert!(
            std::error::Error::source(&e).is_some(),
            "the OS error is kept as the cause"
        );
        let mut p = plan();
        p.training_seeds = vec![7, 7];
        std::fs::write(
            dir.path().join(PLAN_FILE),
            serde_json::to_string(&p).unwrap(),
        )
        .unwrap();
        let e = StudyPlan::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("plan.json") && e.contains("repeats"), "{e}");
        let mut v = serde_json::to_value(plan()).unwrap();
        v["budget_hours"] = 3.into();
        std::fs::write(dir.path().join(PLAN_FILE), v.to_string()).unwrap();
        let e = StudyPlan::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("unknown field `budget_hours`"), "{e}");
    }
}
