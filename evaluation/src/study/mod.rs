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

pub mod ablations;
pub mod claims;
pub mod evaluate;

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
    /// The reward's forward term, replacing the sim config's (an ablation of `PLAN.md` §8:
    /// eq. 4 as printed); absent: the sim config's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forward_term: Option<shared_types::config::ForwardTerm>,
    /// Whether the extension rule of §6 applies (absent: it does; §8's ablations say no).
    #[serde(default = "yes", skip_serializing_if = "is_yes")]
    pub extension: bool,
    /// The evaluation runs, in order (absent: all of [`evaluate::Run::ALL`]; §8's ablations
    /// run survival and adaptability).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs: Option<Vec<evaluate::Run>>,
}

fn yes() -> bool {
    true
}

fn is_yes(b: &bool) -> bool {
    *b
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

impl StudyEvaluation {
    /// A smoke-sized evaluation on `terrain`: `survival_episodes` of at most `max_steps`,
    /// one episode of each other run, nominal dynamics, base seed 9000.
    pub fn smoke(terrain: Terrain, survival_episodes: u64, max_steps: u64) -> Self {
        Self {
            seed: 9000,
            terrain,
            survival_episodes,
            max_steps,
            flat_episodes: 1,
            push_episodes: 1,
            slope_episodes: 1,
            dynamics: DynamicsRandomization::default(),
        }
    }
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
    /// An evaluation failed.
    #[error("evaluating {name}: {source}")]
    Eval {
        /// The subject and run.
        name: String,
        /// The cause.
        #[source]
        source: crate::eval::EvalError,
    },
    /// A rollout backend could not be made.
    #[error(transparent)]
    Pool(#[from] rollouts::pool::PoolError),
}

impl StudyPlan {
    /// The main study's kind of plan: the sim config's forward term, the extension rule, every
    /// evaluation run.
    pub fn new(
        spaces: Vec<ObservationSpace>,
        training_seeds: Vec<u64>,
        iterations: u64,
        ars: ArsConfig,
        evaluation: StudyEvaluation,
    ) -> Self {
        Self {
            spaces,
            training_seeds,
            iterations,
            ars,
            evaluation,
            forward_term: None,
            extension: true,
            runs: None,
        }
    }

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

    /// The sim config its trainings and evaluations run: `sim` with the plan's forward term.
    pub fn sim(&self, sim: &SimConfig) -> SimConfig {
        let mut s = sim.clone();
        if let Some(f) = self.forward_term {
            s.reward.forward_term = f;
        }
        s
    }

    /// The evaluation runs of every subject.
    pub fn runs(&self) -> Vec<evaluate::Run> {
        self.runs
            .clone()
            .unwrap_or_else(|| evaluate::Run::ALL.to_vec())
    }

    /// A training's whole plan, to `iterations` ([`target_iterations`]).
    pub fn train_plan(
        &self,
        t: Training,
        iterations: u64,
        sim: &SimConfig,
        robot: &RobotDescription,
    ) -> TrainPlan {
        TrainPlan {
            ars: self.ars_of(t),
            iterations,
            gait: Default::default(),
            sim: self.sim(sim),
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
    /// Training iterations run in this piece.
    pub iterations_run: u64,
    /// Evaluation units ([`evaluate::run_units`]) run in this piece.
    pub evaluations_run: u64,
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

/// The pre-registered extension (`PLAN.md` §6): every training goes on to this many
/// iterations, once, when a space's learning curve was still rising at the plan's end.
pub const EXTENDED_ITERATIONS: u64 = 150;

/// The rise that extends: a space's mean evaluation distance over the last
/// [`EXTENSION_WINDOW`] iterations more than this share above that of the window before.
pub const EXTENSION_RISE: f64 = 0.02;

/// Iterations in each of the two windows the extension rule compares (71–85 and 86–100 of 100).
pub const EXTENSION_WINDOW: u64 = 15;

/// The extension rule's decision in the study folder, written once when it is taken.
pub const EXTENSION_FILE: &str = "extension.json";

/// The extension rule applied to one space.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtensionRow {
    /// The space.
    pub space: ObservationSpace,
    /// Mean over its seeds of each curve's mean evaluation distance over the earlier window (m).
    pub early_m: f64,
    /// The same over the last window (m).
    pub late_m: f64,
    /// `late_m / early_m − 1`.
    pub rise: f64,
}

/// The extension rule's decision (`extension.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Extension {
    /// The windows compared: `[first, last]` iteration of each, earlier first.
    pub windows: [[u64; 2]; 2],
    /// Per space, in the plan's order.
    pub spaces: Vec<ExtensionRow>,
    /// Whether any space rose by more than [`EXTENSION_RISE`].
    pub extend: bool,
    /// Every training's iterations from here on.
    pub iterations: u64,
}

/// The extension rule on trainings that have all run the plan's iterations; `None` while one
/// has not. A plan shorter than two windows is never extended.
pub fn decide_extension(plan: &StudyPlan, trainings: &[TrainingStatus]) -> Option<Extension> {
    let n = plan.iterations;
    if trainings.iter().any(|t| t.iterations_done < n) {
        return None;
    }
    let w = EXTENSION_WINDOW;
    let windows = [
        [n.saturating_sub(2 * w - 1), n.saturating_sub(w)],
        [n.saturating_sub(w - 1), n],
    ];
    if n < 2 * w || !plan.extension {
        return Some(Extension {
            windows,
            spaces: Vec::new(),
            extend: false,
            iterations: n,
        });
    }
    let window_mean = |t: &TrainingStatus, [a, b]: [u64; 2]| {
        let rows: Vec<f64> = t
            .curve
            .iter()
            .filter(|r| (a..=b).contains(&r.iteration))
            .map(|r| r.eval_distance_m)
            .collect();
        rows.iter().sum::<f64>() / rows.len().max(1) as f64
    };
    let spaces: Vec<ExtensionRow> = plan
        .spaces
        .iter()
        .map(|&space| {
            let of: Vec<&TrainingStatus> = trainings
                .iter()
                .filter(|t| t.training.space == space)
                .collect();
            let mean = |k: usize| {
                of.iter().map(|t| window_mean(t, windows[k])).sum::<f64>() / of.len() as f64
            };
            let (early_m, late_m) = (mean(0), mean(1));
            ExtensionRow {
                space,
                early_m,
                late_m,
                rise: late_m / early_m - 1.0,
            }
        })
        .collect();
    let extend = spaces.iter().any(|r| r.rise > EXTENSION_RISE);
    Some(Extension {
        windows,
        spaces,
        extend,
        iterations: if extend {
            EXTENDED_ITERATIONS.max(n)
        } else {
            n
        },
    })
}

/// The extension decision, if it has been taken.
pub fn read_extension(dir: &Path) -> Result<Option<Extension>, StudyError> {
    let path = dir.join(EXTENSION_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = shared_types::fs::read_limited(&path, 1 << 20)
        .map_err(FileError::of(FileOp::Read, &path))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|source| StudyError::Parse { path, source })
}

/// Every training's iterations: the plan's, or the extension's once it is decided.
pub fn target_iterations(dir: &Path, plan: &StudyPlan) -> Result<u64, StudyError> {
    Ok(read_extension(dir)?.map_or(plan.iterations, |e| e.iterations))
}

/// Runs or continues the study until it is done or the budget is spent: the trainings, the
/// extension rule once they have all run the plan's iterations (and the extension if it says
/// so), then the evaluations ([`evaluate`]), which start only after the rule is decided.
pub fn run(mut inp: StudyInputs<'_>) -> Result<PieceReport, StudyError> {
    let plan = StudyPlan::load(inp.dir)?;
    let started = Instant::now();
    let mut iterations_run = 0;
    let mut evaluations_run = 0;
    let budget = inp.budget;
    let max_iterations = inp.max_iterations;
    let spent = |run: u64| {
        budget.is_some_and(|b| started.elapsed() >= b) || max_iterations.is_some_and(|n| run >= n)
    };
    loop {
        let target = target_iterations(inp.dir, &plan)?;
        iterations_run += train_pieces(&mut inp, &plan, target, iterations_run, &spent)?;
        let trainings = status(inp.dir, &plan, &inp.sim, &inp.robot)?;
        if !trainings.iter().all(|t| t.finished) || spent(iterations_run) {
            break;
        }
        if read_extension(inp.dir)?.is_none() {
            let e = decide_extension(&plan, &trainings).expect("every training has finished");
            let text = serde_json::to_string_pretty(&e).expect("numbers serialize");
            let path = inp.dir.join(EXTENSION_FILE);
            rollouts::container::write_atomic(&path, text.as_bytes()).map_err(|e| {
                StudyError::Invalid {
                    path: path.clone(),
                    what: e.to_string(),
                }
            })?;
            (inp.log)(&format!(
                "extension rule: {} (rise per space: {})",
                if e.extend {
                    format!("every training goes on to {} iterations", e.iterations)
                } else {
                    "no extension".to_string()
                },
                e.spaces
                    .iter()
                    .map(|r| format!("{} {:+.1} %", r.space, 100.0 * r.rise))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
            if e.extend {
                continue;
            }
        }
        let sim = plan.sim(&inp.sim);
        evaluations_run = evaluate::run_units(
            evaluate::UnitInputs {
                dir: inp.dir,
                plan: &plan,
                robot: &inp.robot,
                sim: &sim,
                backend: &mut *inp.backend,
                log: &mut *inp.log,
            },
            &|_| spent(iterations_run),
        )?;
        break;
    }
    Ok(PieceReport {
        iterations_run,
        evaluations_run,
        trainings: status(inp.dir, &plan, &inp.sim, &inp.robot)?,
    })
}

/// Trains every unfinished training to `target` iterations, seed-major, one iteration per call
/// so that the budget is looked at between iterations. Returns the iterations run.
fn train_pieces(
    inp: &mut StudyInputs<'_>,
    plan: &StudyPlan,
    target: u64,
    already: u64,
    spent: &dyn Fn(u64) -> bool,
) -> Result<u64, StudyError> {
    let mut run = 0;
    for t in plan.trainings() {
        if spent(already + run) {
            break;
        }
        let name = t.name();
        let tp = plan.train_plan(t, target, &inp.sim, &inp.robot);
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
        // Each call continues the in-memory state exactly as one long call would.
        while !state.finished() && !spent(already + run) {
            let next = state.iterations_done + 1;
            train::run(backend.as_mut(), &folder, &mut state, Some(next), |p| {
                // Named by its row (θ after that many updates): an iteration's update and the
                // last row's evaluation both end at `done == total`.
                (inp.log)(&format!(
                    "  {name}: θ_{} of {} eval return/step {:+.4}, distance {:.2} m",
                    p.row.iteration, p.total, p.row.eval_return_per_step, p.row.eval_distance_m
                ))
            })
            .map_err(err)?;
            run += 1;
        }
    }
    Ok(run)
}

/// Every training's state, read from its checkpoint (a training not begun: 0 done).
pub fn status(
    dir: &Path,
    plan: &StudyPlan,
    sim: &SimConfig,
    robot: &RobotDescription,
) -> Result<Vec<TrainingStatus>, StudyError> {
    let target = target_iterations(dir, plan)?;
    plan.trainings()
        .into_iter()
        .map(|t| {
            let d = training_dir(dir, t);
            let tp = plan.train_plan(t, target, sim, robot);
            let (done, finished, curve, best) = if d.join("checkpoint.bin").exists() {
                let state = train::load_state(&d).map_err(|source| StudyError::Train {
                    name: t.name(),
                    source,
                })?;
                let best = state.best.as_ref().map(|b| b.iteration);
                // Finished to the study's target: a training the extension rule continues is
                // not, though its checkpoint's own plan (the old target) is.
                let finished = state.finished() && state.iterations_done >= tp.iterations;
                (state.iterations_done, finished, state.curve, best)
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
    /// Every training's iterations (the plan's, or the extension's).
    pub iterations: u64,
    /// The extension rule's decision, once taken.
    pub extension: Option<Extension>,
    /// Whether the plan has the extension rule at all (§8's ablations do not).
    pub extension_rule: bool,
    /// The evaluation base seed.
    pub evaluation_seed: u64,
    /// Training seeds per space.
    pub seeds_per_space: usize,
    /// Every subject's evaluation figures so far, open loop first.
    pub evaluations: Vec<(evaluate::Subject, evaluate::SubjectFigures)>,
    /// The claims of §5, once every training's every evaluation has run.
    pub claims: Option<Vec<claims::ClaimResult>>,
    /// The ablations of §8 under the folder's `ablations/`, by name.
    pub ablations: ablations::Ablations,
}

/// Reads the study's state from its folder.
pub fn report(
    dir: &Path,
    sim: &SimConfig,
    robot: &RobotDescription,
) -> Result<StudyReport, StudyError> {
    let plan = StudyPlan::load(dir)?;
    let evaluations = evaluate::subjects(&plan)
        .into_iter()
        .map(|s| Ok((s, evaluate::subject_figures(dir, s)?)))
        .collect::<Result<_, StudyError>>()?;
    let trainings = status(dir, &plan, sim, robot)?;
    let evaluated = trainings.iter().all(|t| {
        plan.runs()
            .into_iter()
            .all(|r| evaluate::unit_done(dir, evaluate::Subject::Policy(t.training), r))
    });
    // The claims need every run; a plan of fewer (an ablation of §8) has no claims.
    let claims = if evaluated && plan.runs.is_none() {
        let data = trainings
            .iter()
            .map(|t| Ok((t.training.space, claims::SeedData::read(dir, t)?)))
            .collect::<Result<Vec<_>, StudyError>>()?;
        Some(claims::test_claims(&plan, &data))
    } else {
        None
    };
    Ok(StudyReport {
        trainings,
        iterations: target_iterations(dir, &plan)?,
        extension: read_extension(dir)?,
        extension_rule: plan.extension,
        evaluation_seed: plan.evaluation.seed,
        seeds_per_space: plan.training_seeds.len(),
        evaluations,
        claims,
        ablations: ablations::ablations(dir, sim, robot)?,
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
         **State:** {done} of {} trainings finished ({} iterations each); {}. {}{} \
         Amendments to the frozen plan are listed in its §9 (1: the trainings run on \
         `ref9:0.08`, the height the calibration's policy was trained on; 2: a claim's p is the \
         hierarchical bootstrap's, since with 5 seeds a rank test cannot pass Holm over 19 \
         claims).\n\n\
         **Bits.** Every training resumes and re-runs bit for bit on the same platform: the physics \
         (rapier, nalgebra) and ARS's Gaussian noise (Box–Muller) call the platform's `ln`, `sin` \
         and `cos`, and the libm crate differs from glibc in 7 % of `ln` results, so the committed \
         state is for x86_64 Linux with glibc 2.36 (Debian 12) and the `Cargo.lock` of the repository.\n\n## Trainings\n\n",
        r.trainings.len(),
        r.iterations,
        match &r.extension {
            None => "the extension rule (§6) is not yet decided".to_string(),
            Some(e) => format!(
                "the extension rule (§6) decided: {}",
                if e.extend { "extend" } else { "no extension" }
            ),
        },
        {
            let units = r
                .evaluations
                .iter()
                .filter(|(_, f)| *f != evaluate::SubjectFigures::default())
                .count();
            if units == 0 {
                "No evaluation of §1–§3 has run yet. ".to_string()
            } else {
                format!("{units} of {} subjects have evaluations. ", r.evaluations.len())
            }
        },
        if r.claims.is_some() {
            "The claims of `PLAN.md` §5 are marked below."
        } else {
            "No claim of `PLAN.md` §5 is marked here yet: every verdict waits for all 15 \
             trainings and their evaluations."
        }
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
    if let Some(e) = r.extension.as_ref().filter(|e| e.spaces.is_empty()) {
        md += &if r.extension_rule {
            format!(
                "\n## The extension rule (§6)\n\nThe plan's {} iterations are fewer than two \
                 windows of {EXTENSION_WINDOW}: no extension.\n",
                e.iterations
            )
        } else {
            format!(
                "\n## The extension rule (§6)\n\nThis plan has none (`\"extension\": false`): \
                 its trainings end at {} iterations.\n",
                e.iterations
            )
        };
    }
    if let Some(e) = r.extension.as_ref().filter(|e| !e.spaces.is_empty()) {
        md += &format!(
            "\n## The extension rule (§6)\n\nMean over seeds of the evaluation distance over \
             iterations {}–{} and {}–{}: ",
            e.windows[0][0], e.windows[0][1], e.windows[1][0], e.windows[1][1]
        );
        let rows: Vec<String> = e
            .spaces
            .iter()
            .map(|x| {
                format!(
                    "{} {:.2} → {:.2} m ({:+.1} %)",
                    x.space,
                    x.early_m,
                    x.late_m,
                    100.0 * x.rise
                )
            })
            .collect();
        md += &format!(
            "{}. Decision: {}.\n",
            rows.join("; "),
            if e.extend {
                format!("every training goes on to {} iterations", e.iterations)
            } else {
                "no extension".to_string()
            }
        );
    }
    if r.evaluations
        .iter()
        .any(|(_, f)| *f != evaluate::SubjectFigures::default())
    {
        md += &evaluations_table(&r.evaluations, r.evaluation_seed);
    }
    if let Some(c) = &r.claims {
        let n = r.seeds_per_space;
        let floor = match crate::stats::smallest_exact_p(n, n) {
            Some(p) => format!("at least {p:.3}"),
            None => "normal approximation".to_string(),
        };
        md += &format!(
            "\n## The paper's claims (§5), tested as §4 and amendment 2 say\n\nPer comparison: \
             the difference of the first space's mean minus the second's (or the one space's \
             mean) with its hierarchical-bootstrap 95 % interval (10⁴ resamples of seeds, then \
             shared episodes) and two-sided p; the seed-level Mann–Whitney p ({n} against {n}: \
             {floor}) or sign test; the paired sign-flip p over the shared episodes. \
             A claim's p is the largest of its comparisons'; Holm over the 19 claims.\n\n"
        );
        md += &claims::claims_table(c);
    }
    md += &ablations::render(&r.ablations);
    md
}

/// The per-subject figures as a Markdown table; `-` where a unit has not run.
fn evaluations_table(rows: &[(evaluate::Subject, evaluate::SubjectFigures)], seed: u64) -> String {
    let share = |c: Option<(u64, u64)>| {
        c.map_or("-".into(), |(k, n)| {
            let (lo, hi) = crate::stats::wilson_95(k, n);
            format!("{k}/{n} [{:.0}, {:.0}] %", 100.0 * lo, 100.0 * hi)
        })
    };
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|(s, f)| {
            vec![
                s.name(),
                share(f.survival),
                f.survival_distance_m
                    .map_or("-".into(), |d| format!("{d:.2} m")),
                f.survival_stuck.map_or("-".into(), |k| k.to_string()),
                share(f.adapt),
                f.flat_rms_deg
                    .map_or("-".into(), |[r, p]| format!("{r:.2}° / {p:.2}°")),
                f.flat_speed_m_s
                    .map_or("-".into(), |v| format!("{v:.3} m/s")),
                f.push_added_deg.map_or("-".into(), |([r, p], n)| {
                    format!("{r:+.2}° / {p:+.2}° (n = {n})")
                }),
                share(f.push_falls),
                share(f.slope),
            ]
        })
        .collect();
    format!(
        "\n## Evaluations (§1–§3), per subject\n\nThe evaluated policy of a training is its best \
         iteration (`best.json`); every subject meets the same episode seeds (base {seed}) with \
         randomized dynamics. Shares with Wilson 95 % intervals; these are per-policy figures, \
         not the per-seed tests of §4.\n\n"
    ) + &crate::table::markdown_table(
        &[
            "subject",
            "survival (crossed)",
            "survival mean distance",
            "stuck",
            "adaptability (crossed)",
            "flat roll / pitch RMS",
            "flat speed",
            "push added roll / pitch",
            "push falls",
            "slope ≥ 2 m",
        ],
        &body,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> StudyPlan {
        StudyPlan::new(
            vec![ObservationSpace::Imu, ObservationSpace::ImuForce],
            vec![7, 8],
            2,
            ArsConfig::default(),
            StudyEvaluation::smoke(Terrain::Flat, 2, 100),
        )
    }

    #[test]
    fn the_ablation_plans_are_the_frozen_plan_with_one_change_each() {
        let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/study");
        let main = StudyPlan::load(&study).unwrap();
        assert!(main.extension && main.runs.is_none() && main.forward_term.is_none());
        let of = |name: &str| StudyPlan::load(&study.join("ablations").join(name)).unwrap();
        let common = |p: &StudyPlan| {
            assert_eq!(p.training_seeds, [2001, 2002, 2003]);
            assert_eq!((p.iterations, p.extension), (60, false));
            assert_eq!(p.runs(), [evaluate::Run::Survival, evaluate::Run::Adapt]);
            assert_eq!((&p.spaces, &p.evaluation), (&main.spaces, &main.evaluation));
        };
        let step = of("forward-step");
        common(&step);
        assert_eq!(
            step.forward_term,
            Some(shared_types::config::ForwardTerm::Step)
        );
        assert_eq!(step.ars, main.ars);
        let fall = of("per-step-run");
        common(&fall);
        assert_eq!(
            fall.ars,
            ArsConfig {
                fall_scoring: ars::search::FallScoring::PerStepRun,
                ..main.ars.clone()
            }
        );
        let former = of("former-pipeline");
        common(&former);
        assert_eq!(
            former.ars,
            ArsConfig {
                action_scaling: policy_runtime::ActionScaling::default(),
                raw_contacts: false,
                normalizer_min_std: 0.01,
                ..main.ars.clone()
            }
        );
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
