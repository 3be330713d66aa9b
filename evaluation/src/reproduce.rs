//! `trainer reproduce`: the paper's whole §III–V in one command — the GRF check of Tables I–II,
//! the three policies trained (Fig. 4), every evaluation on each (Tables III–IV, Figs. 5–9) —
//! and a `report.md` that puts our numbers beside the paper's.

use crate::eval::{self, EvalInputs, EvalPlan, EvalReport, EvalSummary, Experiment, PushRelease};
use crate::report;
use crate::table::{self, SurvivalTable};
use ars::search::ArsConfig;
use ars::train::{self, TrainPlan};
use policy_runtime::PolicyFile;
use rollouts::backend::BackendFactory;
use rollouts::pool::{ControllerSetup, PoolError};
use shared_types::config::{ForwardTerm, RateAxes, SimConfig};
use shared_types::fs::{FileError, FileOp};
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use sim_server::stand::StandReport;
use sim_server::Sim;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How big a reproduction is.
#[derive(Clone, Debug, PartialEq)]
pub struct Scale {
    /// Name in the report.
    pub name: &'static str,
    /// ARS iterations per policy.
    pub iterations: u64,
    /// Directions per iteration.
    pub directions: usize,
    /// Steps per training episode.
    pub episode_steps: u64,
    /// Episodes of survival and adapt.
    pub survival_episodes: u64,
    /// Their step limit.
    pub survival_max_steps: u64,
    /// Episodes of the slope course.
    pub slope_episodes: u64,
    /// Its step limit.
    pub slope_max_steps: u64,
    /// Episodes of the terrain-height sweep (a multiple of its 6 heights).
    pub sweep_episodes: u64,
    /// Their step limit.
    pub sweep_max_steps: u64,
}

impl Scale {
    /// About 10–15 minutes on 2 cores: the paper's 16 directions, 20 iterations of 20 s
    /// episodes, 20 survival episodes of at most 100 s, the paper's 50 slope episodes.
    pub fn quick() -> Self {
        Self {
            name: "quick",
            iterations: 20,
            directions: 16,
            episode_steps: 2000,
            survival_episodes: 20,
            survival_max_steps: 10_000,
            slope_episodes: 50,
            slope_max_steps: 3000,
            sweep_episodes: 24,
            sweep_max_steps: 3000,
        }
    }

    /// The paper's scale: 16 directions × 5000-step episodes, 1000 survival episodes of up to
    /// 50 000 steps, 50 slope episodes. The paper does not state its iteration count; 100.
    pub fn full() -> Self {
        Self {
            name: "full",
            iterations: 100,
            directions: 16,
            episode_steps: 5000,
            survival_episodes: 1000,
            survival_max_steps: 50_000,
            slope_episodes: 50,
            slope_max_steps: 50_000,
            sweep_episodes: 60,
            sweep_max_steps: 5000,
        }
    }
}

/// The paper's numbers, for the report's side-by-side tables.
mod paper {
    /// Table III rows: [0–5 dead, alive, 5–90 dead, alive, >90 dead, alive].
    pub const TABLE_III: [(&str, [u64; 6]); 3] = [
        ("imu", [352, 15, 276, 9, 0, 348]),
        ("imu-force", [194, 66, 207, 123, 0, 410]),
        ("imu-contacts", [281, 18, 199, 12, 0, 490]),
    ];
    /// Table IV rows: [0–1 dead, alive, 1–2 dead, alive, >2 dead, alive].
    pub const TABLE_IV: [(&str, [u64; 6]); 3] = [
        ("imu", [9, 4, 13, 0, 0, 24]),
        ("imu-force", [11, 0, 9, 0, 0, 30]),
        ("imu-contacts", [0, 0, 0, 0, 0, 50]),
    ];
}

/// The paper's rows of a survival-like table.
type PaperRows = &'static [(&'static str, [u64; 6])];

/// Why a reproduction stopped.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// A folder could not be created (the OS's error is the cause).
    #[error(transparent)]
    Io(#[from] FileError),
    /// The sim could not be built (robot or config).
    #[error(transparent)]
    Sim(#[from] sim_server::sim::CreateError),
    /// A training failed.
    #[error(transparent)]
    Train(#[from] ars::train::TrainError),
    /// A rollout backend failed.
    #[error(transparent)]
    Pool(#[from] PoolError),
    /// An evaluation failed.
    #[error(transparent)]
    Eval(#[from] eval::EvalError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// A policy file could not be written.
    #[error(transparent)]
    Policy(#[from] policy_runtime::PolicyFileError),
    /// A file could not be written atomically.
    #[error(transparent)]
    File(#[from] rollouts::container::ContainerError),
}

/// Everything a reproduction needs.
pub struct ReproduceInputs<'a> {
    /// Scale.
    pub scale: Scale,
    /// Output folder.
    pub out: &'a Path,
    /// Base seed.
    pub seed: u64,
    /// Robot.
    pub robot: RobotDescription,
    /// Its URDF text and source (traces and records).
    pub robot_urdf: String,
    /// Sim config.
    pub sim: SimConfig,
    /// Makes a rollout backend for a controller setup.
    pub backend: &'a mut BackendFactory<'a>,
    /// Progress lines.
    pub log: &'a mut dyn FnMut(&str),
}

fn fmt_row(cells: &[u64; 6]) -> Vec<String> {
    cells.iter().map(|c| c.to_string()).collect()
}

fn ours_row(t: &SurvivalTable) -> [u64; 6] {
    let b = t.bins();
    let get = |i: usize| b.get(i).map_or((0, 0), |x| (x.dead, x.alive));
    let (a, b1, c) = (get(0), get(1), get(2));
    [a.0, a.1, b1.0, b1.1, c.0, c.1]
}

fn stand_table(check: &StandCheck) -> String {
    let StandCheck {
        title,
        report: r,
        paper_total_n: paper_total,
        paper_theta_deg: paper_theta,
    } = check;
    let mut rows: Vec<Vec<String>> = shared_types::LEGS
        .iter()
        .map(|l| {
            let f = r.feet_n[l.index()];
            vec![
                l.name().to_string(),
                format!("{:.3}", f[0]),
                format!("{:.3}", f[1]),
                format!("{:.3}", f[2]),
            ]
        })
        .collect();
    rows.push(vec![
        "Total".into(),
        format!("{:.3}", r.total_n[0]),
        format!("{:.3}", r.total_n[1]),
        format!("{:.3}", r.total_n[2]),
    ]);
    rows.push(vec![
        "Paper total".into(),
        format!("{:.3}", paper_total[0]),
        format!("{:.3}", paper_total[1]),
        format!("{:.3}", paper_total[2]),
    ]);
    format!(
        "**{title}** — resultant {:.3} N (weight {:.3} N), θ = atan(Fx/Fz) = {:.3}° (paper {paper_theta:.3}°); contact-impulse truth Fz = {:.3} N\n\n{}\n",
        r.resultant_n,
        r.weight_n,
        r.angle_deg,
        r.contact_total_n[2],
        table::markdown_table(&["Foot", "fx (N)", "fy (N)", "fz (N)"], &rows)
    )
}

/// The GRF check of one stance: what the sim read, beside the paper's figures.
#[derive(Clone, Debug)]
pub struct StandCheck {
    /// The table's title.
    pub title: &'static str,
    /// What the sim read.
    pub report: StandReport,
    /// The paper's total force (N, base frame).
    pub paper_total_n: [f64; 3],
    /// The paper's θ = atan(Fx/Fz) (°).
    pub paper_theta_deg: f64,
}

/// One observation space's training: its curve and best iteration.
#[derive(Clone, Debug)]
pub struct Training {
    /// The observation space.
    pub space: ObservationSpace,
    /// Every curve row (row 0: θ = 0, the open loop), of every invocation.
    pub curve: Vec<train::CurveRow>,
    /// The best iteration, if any was evaluated.
    pub best: Option<BestIteration>,
}

/// The iteration a policy's evaluations use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BestIteration {
    /// Its iteration.
    pub iteration: u64,
    /// Its evaluation return per step.
    pub eval_return_per_step: f64,
    /// Its evaluation distance (m).
    pub eval_distance_m: f64,
}

/// How the reproduction ran: its cost and the machine's share of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunFacts {
    /// Wall time summed over every invocation of this reproduction, resumes included (s).
    pub wall_s: f64,
    /// Simulated control steps, training and evaluation.
    pub total_steps: u64,
    /// The rollout workers of its backends.
    pub workers: usize,
    /// The CPUs this process could use.
    pub cpus: usize,
}

/// What a reproduction found: everything `report.md` says, as data
/// ([`Reproduction::markdown`] renders it).
#[derive(Clone, Debug)]
pub struct Reproduction {
    /// Its scale.
    pub scale: Scale,
    /// Base seed.
    pub seed: u64,
    /// Where the robot came from.
    pub robot_source: String,
    /// The sim config (its reward and terrain cells are described).
    pub sim: SimConfig,
    /// The ARS settings every training shared beyond the scale's.
    pub ars: ArsConfig,
    /// The GRF checks (Tables I–II): flat ground, then the 5° incline.
    pub stand: [StandCheck; 2],
    /// The three trainings, in the order of [`SPACES`].
    pub trainings: Vec<Training>,
    /// Every experiment's reports: the three policies and the open loop ([`OPEN_LOOP`]).
    pub evaluations: Vec<(Experiment, Vec<(String, EvalReport)>)>,
    /// How it ran.
    pub run: RunFacts,
}

/// The observation spaces a reproduction trains, in the report's order.
pub const SPACES: [ObservationSpace; 3] = [
    ObservationSpace::Imu,
    ObservationSpace::ImuForce,
    ObservationSpace::ImuContacts,
];

/// Runs the reproduction and writes `report.md`; returns its path.
pub fn run(inp: ReproduceInputs<'_>) -> Result<PathBuf, ReproduceError> {
    let out = inp.out.to_path_buf();
    let r = reproduce(inp)?;
    let path = out.join("report.md");
    rollouts::container::write_atomic(&path, r.markdown().as_bytes())?;
    Ok(path)
}

/// Runs the reproduction: the GRF checks, the three trainings (each resumed from its
/// checkpoint), every evaluation (a finished evaluation folder whose plan matches is read back
/// instead of re-run), their figures, and `wall.json`, the wall time over every invocation.
pub fn reproduce(inp: ReproduceInputs<'_>) -> Result<Reproduction, ReproduceError> {
    let started = Instant::now();
    let out = inp.out;
    std::fs::create_dir_all(out).map_err(FileError::of(FileOp::CreateFolder, out))?;
    let mut workers = 0;

    // Tables I–II.
    (inp.log)("GRF verification (Tables I–II)");
    let mut sim = Sim::new(inp.robot.clone(), inp.sim.clone())?;
    let stand = [
        StandCheck {
            title: "Flat ground (Table I)",
            report: sim_server::stand::stand(&mut sim, 0.0, 3.0),
            paper_total_n: [0.004, 0.001, 29.611],
            paper_theta_deg: 0.007,
        },
        StandCheck {
            title: "5° incline (Table II)",
            report: sim_server::stand::stand(&mut sim, 5f64.to_radians(), 3.0),
            paper_total_n: [2.593, 0.034, 29.519],
            paper_theta_deg: 5.020,
        },
    ];

    // Training.
    let mut policies: Vec<(ObservationSpace, PolicyFile)> = Vec::new();
    let mut trainings = Vec::new();
    let mut total_steps = 0u64;
    for space in SPACES {
        (inp.log)(&format!("training {space}"));
        let plan = TrainPlan {
            ars: ArsConfig {
                obs: space,
                directions: inp.scale.directions,
                top_b: inp.scale.directions,
                episode_steps: inp.scale.episode_steps,
                seed: inp.seed,
                ..ArsConfig::default()
            },
            iterations: inp.scale.iterations,
            gait: Default::default(),
            sim: inp.sim.clone(),
            robot: inp.robot.source.clone(),
        };
        let dir = out.join("train").join(space.to_string());
        let resume = dir.join("checkpoint.bin").exists();
        let (folder, mut state) = train::open(&dir, plan.clone(), resume)?;
        let setup = plan.controller_setup(inp.robot.clone());
        let mut backend = (inp.backend)(&setup)?;
        workers = workers.max(backend.workers());
        train::run(backend.as_mut(), &folder, &mut state, None, |p| {
            (inp.log)(&format!(
                "  {space}: iteration {}/{} eval return/step {:+.4}",
                p.done, p.total, p.row.eval_return_per_step
            ))
        })?;
        let file = match &state.best {
            Some(b) => state.policy_file(&b.theta, &b.normalizer, b.iteration),
            None => state.policy_file(&state.theta, &state.normalizer, state.iterations_done),
        };
        report::training_figures(&[(&space.to_string(), &state.curve)], &folder.dir, "curve")?;
        total_steps += state.curve.iter().map(|r| r.steps).sum::<u64>();
        policies.push((space, file));
        trainings.push(Training {
            space,
            best: state.best.as_ref().map(|b| BestIteration {
                iteration: b.iteration,
                eval_return_per_step: b.eval_return_per_step,
                eval_distance_m: b.eval_distance_m,
            }),
            curve: state.curve,
        });
    }
    let curves: Vec<(String, &[train::CurveRow])> = trainings
        .iter()
        .map(|t| (t.space.to_string(), t.curve.as_slice()))
        .collect();
    let refs: Vec<(&str, &[train::CurveRow])> =
        curves.iter().map(|(s, c)| (s.as_str(), *c)).collect();
    report::training_figures(&refs, out, "fig4-training")?;

    // Evaluations: the three policies and the open-loop gait (θ = 0, the policies' gait), every
    // experiment on the same episode seeds. A finished evaluation folder whose plan matches is
    // read back instead of re-run, so a killed reproduction resumes where it stopped.
    let mut entries: Vec<(String, ObservationSpace, PolicyFile)> = policies
        .iter()
        .map(|(s, f)| (s.to_string(), *s, f.clone()))
        .collect();
    if let Some((_, space, f)) = entries.last() {
        let ol = (OPEN_LOOP.to_string(), *space, f.open_loop());
        entries.push(ol);
    }
    let mut evaluations: Vec<(Experiment, Vec<(String, EvalReport)>)> = Vec::new();
    for exp in Experiment::ALL {
        let (episodes, max_steps) = match exp {
            Experiment::Survival | Experiment::Adapt => {
                (inp.scale.survival_episodes, inp.scale.survival_max_steps)
            }
            Experiment::Slope => (inp.scale.slope_episodes, inp.scale.slope_max_steps),
            Experiment::Sweep => (inp.scale.sweep_episodes, inp.scale.sweep_max_steps),
            Experiment::Flat | Experiment::Push => {
                (exp.default_episodes(), exp.default_max_steps())
            }
        };
        let mut per_policy = Vec::new();
        for (name, space, file) in &entries {
            let policy_json = file.to_json_string()?;
            let plan = EvalPlan {
                experiment: exp,
                episodes,
                max_steps,
                seed: inp.seed,
                policy_hash: shared_types::hash::hex(shared_types::hash::of_bytes(
                    policy_json.as_bytes(),
                )),
                config_hash: inp.sim.hash_hex(),
                control_dt_s: inp.sim.control_dt_s,
                terrain: None,
                dynamics: None,
                push: PushRelease::Fixed,
            };
            let dir = out.join("eval").join(exp.name()).join(name);
            if let Ok(done) = eval::read(&dir) {
                if done.plan == plan && done.records.len() as u64 == plan.episodes {
                    (inp.log)(&format!("{name}: {} already evaluated", exp.name()));
                    total_steps += done.records.iter().map(|r| r.result.steps).sum::<u64>();
                    per_policy.push((name.clone(), done));
                    continue;
                }
            }
            (inp.log)(&format!("evaluating {name}: {}", exp.name()));
            let setup = ControllerSetup {
                robot: inp.robot.clone(),
                sim: inp.sim.clone(),
                obs: *space,
                gait: file.gait.clone(),
                scaling: file.action_scaling.clone(),
            };
            let mut backend = (inp.backend)(&setup)?;
            workers = workers.max(backend.workers());
            let inputs = EvalInputs {
                plan,
                policy: file,
                policy_json: &policy_json,
                sim: &inp.sim,
                robot_urdf: &inp.robot_urdf,
                robot_source: &inp.robot.source,
                shard: None,
                trace_dir: None,
            };
            let r = {
                let p = crate::progress::EpisodeProgress::new(
                    &format!("{name}: {}", exp.name()),
                    eval::episode_indices(&inputs).len(),
                    false,
                );
                eval::run(backend.as_mut(), &inputs, &|n| p.finished(n))?
            };
            total_steps += r.records.iter().map(|r| r.result.steps).sum::<u64>();
            eval::write(&r, &dir)?;
            per_policy.push((name.clone(), r));
        }
        let refs: Vec<(&str, &EvalReport)> =
            per_policy.iter().map(|(s, r)| (s.as_str(), r)).collect();
        report::figures(&refs, out)?;
        evaluations.push((exp, per_policy));
    }

    // Wall time summed over every invocation of this reproduction (resumes included), kept in
    // `wall.json` beside the report.
    let wall_file = out.join("wall.json");
    let before: f64 = shared_types::fs::read_limited(&wall_file, 4096)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["wall_s"].as_f64())
        .unwrap_or(0.0);
    let wall_s = before + started.elapsed().as_secs_f64();
    rollouts::container::write_atomic(
        &wall_file,
        serde_json::json!({ "wall_s": wall_s })
            .to_string()
            .as_bytes(),
    )?;
    Ok(Reproduction {
        scale: inp.scale,
        seed: inp.seed,
        robot_source: inp.robot.source.clone(),
        sim: inp.sim,
        ars: ArsConfig::default(),
        stand,
        trainings,
        evaluations,
        run: RunFacts {
            wall_s,
            total_steps,
            workers,
            cpus: rollouts::ipc_pool::cores(),
        },
    })
}

impl Reproduction {
    /// `report.md`: our numbers beside the paper's, section by section.
    pub fn markdown(&self) -> String {
        let mut sections = vec![
            format!(
                "# quadsim reproduction ({} scale)\n\nPaper: *Ground contact and reaction force sensing for linear policy control of quadruped robot*. \
                 Base seed {}; robot {}; sim config: default unless given. Every number below was produced by this run.\n\n",
                self.scale.name, self.seed, self.robot_source
            ),
            "## GRF sensors (paper §III, Tables I–II)\n\n".to_string(),
        ];
        sections.extend(self.stand.iter().map(stand_table));
        sections.push(self.training_section());
        sections.extend(
            self.evaluations
                .iter()
                .map(|(exp, per_policy)| experiment_section(*exp, per_policy)),
        );
        sections.push(claims_section(&self.trainings, &self.evaluations));
        sections.push(run_section(&self.run));
        sections.concat()
    }

    /// Fig. 4: how the three policies trained, with the settings and the deviations.
    fn training_section(&self) -> String {
        let (scale, ars) = (&self.scale, &self.ars);
        let intro = format!(
            "## Training (paper §IV, Fig. 4)\n\nARS V2-t, {} iterations × {} directions × 2 rollouts × {} steps, step size {}, noise {}, \
             terrain `{}` with randomized masses (±20 %) and friction per episode; each iteration evaluates θ on {} fixed evaluation seeds \
             and the best iteration is the best mean. Reward: {}. A fallen training rollout is scored `{:?}`.\n\n\
             Deviations from the paper, each measured (see `docs/training.md`): the forward term is the displacement from the start \
             (ref. [9]'s code, not eq. 4's Δx), the rate term sums |ω_x| + |ω_y| (ref. [9]), a heading hold outside the policy \
             (yaw-rate command ∝ −yaw, ref. [9]), the heightfield's cells are {} m (our robot could not cross 0.25 m cells at 0.104 m), \
             and a fall's missing steps score the fall step's reward.\n\n",
            scale.iterations,
            scale.directions,
            scale.episode_steps,
            ars.step_size,
            ars.noise,
            ars.terrain,
            ars.eval_episodes,
            reward_text(&self.sim),
            ars.fall_scoring,
            self.sim.terrain.rough_cell_m,
        );
        let rows: Vec<Vec<String>> = self.trainings.iter().map(training_row).collect();
        let table = table::markdown_table(
            &[
                "policy",
                "eval return/step at iteration 0 (open loop)",
                "at the end",
                "best iteration (return)",
                "eval distance m: iteration 0 (open loop)",
                "best iteration",
                "wall",
            ],
            &rows,
        );
        intro
            + &table
            + "\n![Fig. 4](fig4-training.png)\n![distance](fig4-training-distance.png)\n\nRow 0 of every curve is θ = 0, the open-loop gait. \
               Evaluations below use each policy's best iteration (`train/<obs>/best.json`), on episode seeds the training never saw, \
               beside the open-loop gait (θ = 0, the same gait) on the same seeds.\n\n"
    }
}

/// The run's cost, and the machine it ran on.
fn run_section(run: &RunFacts) -> String {
    let RunFacts {
        wall_s,
        total_steps,
        workers,
        cpus,
    } = *run;
    format!(
        "## Run\n\nWall time {:.1} min (summed over resumed invocations) for {} simulated control steps: {:.0} steps/s \
         overall, training and evaluation, on this machine's {cpus} cores with `--workers {workers}`.\n",
        wall_s / 60.0,
        total_steps,
        total_steps as f64 / wall_s.max(1e-9)
    )
}

/// A training's row of the Fig. 4 table.
fn training_row(t: &Training) -> Vec<String> {
    let first = t.curve.first();
    vec![
        t.space.to_string(),
        format!("{:+.4}", first.map_or(f64::NAN, |r| r.eval_return_per_step)),
        format!(
            "{:+.4}",
            t.curve.last().map_or(f64::NAN, |r| r.eval_return_per_step)
        ),
        format!(
            "{} ({:+.4})",
            t.best.map_or(0, |b| b.iteration),
            t.best.map_or(f64::NAN, |b| b.eval_return_per_step)
        ),
        format!("{:.2}", first.map_or(f64::NAN, |r| r.eval_distance_m)),
        format!("{:.2}", t.best.map_or(f64::NAN, |b| b.eval_distance_m)),
        // Summed over the curve's rows, so a resumed or extended training counts every
        // invocation (the rows keep their own wall time).
        format!("{:.0} s", t.curve.iter().map(|r| r.wall_s).sum::<f64>()),
    ]
}

/// Label of the open-loop gait (θ = 0) in the report's tables and figures.
pub const OPEN_LOOP: &str = "open-loop";

fn reward_text(sim: &SimConfig) -> String {
    let r = &sim.reward;
    let forward = match r.forward_term {
        ForwardTerm::Displacement => "(x_t − x_0)",
        ForwardTerm::Step => "Δx",
    };
    let rates = match r.rate_axes {
        RateAxes::Xy => "|ω_x| + |ω_y|",
        RateAxes::Xyz => "Σ|ω|",
    };
    format!(
        "r_t = {} {forward} − {} (|r| + |p|) − {} ({rates})",
        r.forward_weight, r.tilt_weight, r.angular_velocity_weight
    )
}

/// One experiment's tables and figures, every policy and the open loop.
fn experiment_section(exp: Experiment, per_policy: &[(String, EvalReport)]) -> String {
    let mut md = String::new();
    let Some((_, first)) = per_policy.first() else {
        return md;
    };
    let p0 = &first.plan;
    match exp {
        Experiment::Survival | Experiment::Adapt | Experiment::Slope => {
            let (title, paper_rows, figs): (&str, PaperRows, &[&str]) = match exp {
                Experiment::Survival => (
                    "## Survival, 0.104 m terrain (Table III, Fig. 5)",
                    &paper::TABLE_III,
                    &["survival-distance", "survival-time"],
                ),
                Experiment::Adapt => (
                    "## Adaptability, 0.128 m terrain (Fig. 6)",
                    &[],
                    &["adapt-distance", "adapt-time"],
                ),
                _ => (
                    "## Slope course (Table IV)",
                    &paper::TABLE_IV,
                    &["slope-distance"],
                ),
            };
            md += &format!(
                "{title}\n\n{} episodes per policy, at most {} steps.\n\n",
                p0.episodes, p0.max_steps
            );
            let heads = match exp {
                Experiment::Slope => [
                    "policy",
                    "0–1 m dead",
                    "alive",
                    "1–2 m dead",
                    "alive",
                    ">2 m dead",
                    "alive",
                    "mean distance m",
                ],
                _ => [
                    "policy",
                    "0–5 m dead",
                    "alive",
                    "5–90 m dead",
                    "alive",
                    ">90 m dead",
                    "alive",
                    "mean distance m",
                ],
            };
            let mut rows = Vec::new();
            for (name, r) in per_policy {
                if let Some(Ok(t)) = r.survival_table() {
                    let mut row = vec![format!("{name} (ours)")];
                    row.extend(fmt_row(&ours_row(&t)));
                    row.push(format!("{:.2}", mean_distance(r)));
                    rows.push(row);
                }
                if let Some((_, p)) = paper_rows.iter().find(|(n, _)| n == name) {
                    let mut row = vec![format!("{name} (paper)")];
                    row.extend(fmt_row(p));
                    row.push("-".into());
                    rows.push(row);
                }
            }
            md += &table::markdown_table(&heads, &rows);
            md += "\n";
            for f in figs.iter() {
                md += &format!("![{f}]({f}.png)\n");
            }
            md += "\n";
        }
        Experiment::Flat | Experiment::Push => {
            let title = if exp == Experiment::Flat {
                "## Flat-ground stability (Fig. 7)"
            } else {
                "## Push recovery: 0.5 kg ball at 3.5 m/s along y at the base's top edge (Figs. 8–9)"
            };
            md += &format!("{title}\n\n");
            let refs: Vec<(&str, &EvalReport)> =
                per_policy.iter().map(|(s, r)| (s.as_str(), r)).collect();
            let (heads, rows) = report::attitude_rows(&refs, exp);
            md += &table::markdown_table(&heads, &rows);
            let stem = exp.name();
            md += &format!("\n![roll]({stem}-roll.png)\n![pitch]({stem}-pitch.png)\n\n");
            if exp == Experiment::Push {
                md += "Paper: peak angles follow IMU > IMU+Contact > IMU+Force.\n\n";
            } else {
                md += "Paper: IMU+Force has the lowest roll on flat ground.\n\n";
            }
        }
        Experiment::Sweep => {
            md += &format!(
                "## Terrain-height sweep (beyond the paper)\n\n{} episodes per policy ({} per height), at most {} steps.\n\n",
                p0.episodes,
                p0.episodes / eval::SWEEP_HEIGHTS_M.len() as u64,
                p0.max_steps
            );
            let refs: Vec<(&str, &EvalReport)> =
                per_policy.iter().map(|(s, r)| (s.as_str(), r)).collect();
            md += &table::markdown_table(&report::SWEEP_HEADINGS, &report::sweep_rows(&refs));
            md += "\n![sweep distance](sweep-distance.png)\n![sweep survival](sweep-survival.png)\n\n";
        }
    }
    md
}

fn mean_distance(r: &EvalReport) -> f64 {
    let n = r.records.len().max(1) as f64;
    r.records.iter().map(|e| e.result.distance_m).sum::<f64>() / n
}

fn report_of<'a>(
    reports: &'a [(Experiment, Vec<(String, EvalReport)>)],
    exp: Experiment,
    name: &str,
) -> Option<&'a EvalReport> {
    reports
        .iter()
        .find(|(e, _)| *e == exp)?
        .1
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, r)| r)
}

/// Episodes alive in the last bin (≥ 90 m) of a survival-like report: the table's `>90` column,
/// so the claims and the table count the same episodes (90.0 m exactly included).
fn past_90(r: &EvalReport) -> u64 {
    match r.survival_table() {
        Some(Ok(t)) => t.bins().last().map_or(0, |b| b.alive),
        _ => 0,
    }
}

/// The farthest an episode of `exp` could have walked within its step limit at the fastest
/// mean speed any of its episodes walked (m).
fn reachable_m(reports: &[(Experiment, Vec<(String, EvalReport)>)], exp: Experiment) -> f64 {
    let Some((_, runs)) = reports.iter().find(|(e, _)| *e == exp) else {
        return 0.0;
    };
    let fastest = runs
        .iter()
        .flat_map(|(_, r)| &r.records)
        .filter(|e| e.result.steps > 0)
        .map(|e| e.result.distance_m / e.result.steps as f64)
        .fold(0.0, f64::max);
    runs.first()
        .map_or(0.0, |(_, r)| fastest * r.plan.max_steps as f64)
}

fn reach_note(reports: &[(Experiment, Vec<(String, EvalReport)>)], exp: Experiment) -> String {
    let reach = reachable_m(reports, exp);
    if reach < 90.0 {
        format!(" (the step limit allows at most ≈ {reach:.0} m at the fastest speed walked)")
    } else {
        String::new()
    }
}

/// A verdict on a claim about episodes past 90 m: "not measurable" when the step limit cannot
/// reach 90 m.
fn mark_reach(
    reports: &[(Experiment, Vec<(String, EvalReport)>)],
    exp: Experiment,
    ok: bool,
) -> String {
    if reachable_m(reports, exp) < 90.0 {
        "not measurable at this step limit".into()
    } else if ok {
        "reproduced".into()
    } else {
        "not reproduced".into()
    }
}

/// Each of the paper's claims beside our figures, marked reproduced or not. The orderings
/// are by the figure each claim names; ties count as not reproduced.
fn claims_section(
    trainings: &[Training],
    reports: &[(Experiment, Vec<(String, EvalReport)>)],
) -> String {
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mark = |ok: bool| if ok { "reproduced" } else { "not reproduced" }.to_string();
    let name = |s: ObservationSpace| s.to_string();
    let (imu, force, contacts) = (
        name(ObservationSpace::Imu),
        name(ObservationSpace::ImuForce),
        name(ObservationSpace::ImuContacts),
    );
    // Fig. 4: reward per step after the first iteration, IMU+Force > IMU+Contacts > IMU.
    let after_first = |s: &str| {
        trainings
            .iter()
            .find(|t| t.space.to_string() == s)
            .and_then(|t| t.curve.get(1))
            .map_or(f64::NAN, |r| r.eval_return_per_step)
    };
    let (a, b, c) = (
        after_first(&force),
        after_first(&contacts),
        after_first(&imu),
    );
    rows.push(vec![
        "Fig. 4: reward/step after the first iteration, IMU+Force > IMU+Contacts > IMU".into(),
        format!("{force} {a:+.3}, {contacts} {b:+.3}, {imu} {c:+.3}"),
        mark(a > b && b > c),
    ]);
    // Table III / Fig. 5: augmented policies outperform IMU in survival and distance.
    let metric = |exp, n: &str| -> (f64, u64, u64) {
        report_of(reports, exp, n).map_or((f64::NAN, 0, 0), |r| {
            (
                mean_distance(r),
                r.records.iter().filter(|e| !e.alive()).count() as u64,
                past_90(r),
            )
        })
    };
    let s_imu = metric(Experiment::Survival, &imu);
    let s_force = metric(Experiment::Survival, &force);
    let s_cont = metric(Experiment::Survival, &contacts);
    let s_ol = metric(Experiment::Survival, OPEN_LOOP);
    rows.push(vec![
        "Table III/Fig. 5: IMU+Force and IMU+Contacts outperform IMU in distance and survival"
            .into(),
        format!(
            "mean distance / falls: {imu} {:.2} m / {}, {force} {:.2} m / {}, {contacts} {:.2} m / {}, open loop {:.2} m / {}",
            s_imu.0, s_imu.1, s_force.0, s_force.1, s_cont.0, s_cont.1, s_ol.0, s_ol.1
        ),
        mark(
            s_force.0 > s_imu.0 && s_cont.0 > s_imu.0 && s_force.1 <= s_imu.1 && s_cont.1 <= s_imu.1,
        ),
    ]);
    // A claim that episodes past 90 m order IMU+Contacts > IMU+Force > IMU: `ours` is the
    // figures, `(contacts, force, imu)` their metrics.
    let past_90_row = |claim: &str, exp, ours: String, m: [(f64, u64, u64); 3]| {
        let [c, f, i] = m;
        vec![
            claim.into(),
            ours + &reach_note(reports, exp),
            mark_reach(reports, exp, c.2 > f.2 && f.2 > i.2),
        ]
    };
    rows.push(past_90_row(
        "Table III: most episodes past 90 m for IMU+Contacts, then IMU+Force, then IMU",
        Experiment::Survival,
        format!(
            "past 90 m: {contacts} {}, {force} {}, {imu} {}",
            s_cont.2, s_force.2, s_imu.2
        ),
        [s_cont, s_force, s_imu],
    ));
    let a_imu = metric(Experiment::Adapt, &imu);
    let a_force = metric(Experiment::Adapt, &force);
    let a_cont = metric(Experiment::Adapt, &contacts);
    rows.push(past_90_row(
        "Fig. 6: on 0.128 m, episodes completing 100 m IMU+Contacts > IMU+Force > IMU",
        Experiment::Adapt,
        format!(
            "past 90 m: {contacts} {}, {force} {}, {imu} {}; mean distance {:.2} / {:.2} / {:.2} m",
            a_cont.2, a_force.2, a_imu.2, a_cont.0, a_force.0, a_imu.0
        ),
        [a_cont, a_force, a_imu],
    ));
    let slope_ok = |n: &str| {
        report_of(reports, Experiment::Slope, n).map_or((0, 0), |r| {
            (
                r.records
                    .iter()
                    .filter(|e| e.alive() && e.result.distance_m > 2.0)
                    .count() as u64,
                r.records.len() as u64,
            )
        })
    };
    let (sc, si, sf, so) = (
        slope_ok(&contacts),
        slope_ok(&imu),
        slope_ok(&force),
        slope_ok(OPEN_LOOP),
    );
    rows.push(vec![
        "Table IV: IMU+Contacts crosses the slope in every episode, more than IMU+Force and IMU"
            .into(),
        format!(
            "crossed (alive past 2 m): {contacts} {}/{}, {force} {}/{}, {imu} {}/{}, open loop {}/{}",
            sc.0, sc.1, sf.0, sf.1, si.0, si.1, so.0, so.1
        ),
        mark(sc.0 == sc.1 && sc.1 > 0 && sc.0 > sf.0 && sc.0 > si.0),
    ]);
    let peak = |n: &str| {
        report_of(reports, Experiment::Push, n)
            .map(EvalSummary::of)
            .map_or(f64::NAN, |v| {
                v.roll_peak_deg.unwrap_or(f64::NAN) + v.pitch_peak_deg.unwrap_or(f64::NAN)
            })
    };
    let (pi, pc, pf, po) = (peak(&imu), peak(&contacts), peak(&force), peak(OPEN_LOOP));
    rows.push(vec![
        "Figs. 8–9: peak roll + pitch after the push IMU > IMU+Contacts > IMU+Force".into(),
        format!("{imu} {pi:.2}°, {contacts} {pc:.2}°, {force} {pf:.2}°, open loop {po:.2}°"),
        mark(pi > pc && pc > pf),
    ]);
    let flat_roll = |n: &str| {
        report_of(reports, Experiment::Flat, n)
            .map(EvalSummary::of)
            .map_or(f64::NAN, |v| v.roll_rms_deg.unwrap_or(f64::NAN))
    };
    let (fi, fc, ff) = (flat_roll(&imu), flat_roll(&contacts), flat_roll(&force));
    rows.push(vec![
        "Fig. 7: IMU+Force has the lowest roll on flat ground".into(),
        format!("roll RMS {imu} {fi:.2}°, {contacts} {fc:.2}°, {force} {ff:.2}°"),
        mark(ff < fi && ff < fc),
    ]);
    format!(
        "## The paper's claims beside ours\n\n{}\n",
        table::markdown_table(&["claim", "ours", "verdict"], &rows)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A survival report of `(distance, steps, fallen)` episodes.
    fn survival(max_steps: u64, episodes: &[(f64, u64, bool)]) -> EvalReport {
        let exp = Experiment::Survival;
        let records = (0u64..)
            .zip(episodes)
            .map(|(i, &(d, steps, fallen))| {
                crate::test_support::record(exp, i, max_steps, d, steps, fallen)
            })
            .collect();
        crate::test_support::report(exp, max_steps, records)
    }

    #[test]
    fn the_run_section_says_what_the_run_had() {
        let s = run_section(&RunFacts {
            wall_s: 120.0,
            total_steps: 6000,
            workers: 3,
            cpus: 4,
        });
        assert!(s.starts_with("## Run\n\nWall time 2.0 min"), "{s}");
        assert!(
            s.contains("6000 simulated control steps: 50 steps/s"),
            "{s}"
        );
        assert!(
            s.contains("this machine's 4 cores with `--workers 3`"),
            "{s}"
        );
    }

    #[test]
    fn scales_are_consistent() {
        for s in [Scale::quick(), Scale::full()] {
            assert_eq!(
                s.sweep_episodes % 6,
                0,
                "{}: whole sweeps of the 6 heights",
                s.name
            );
            assert!(s.iterations > 0 && s.directions > 0 && s.episode_steps > 0);
        }
        assert_eq!(Scale::full().survival_episodes, 1000, "the paper's 1000");
        assert_eq!(
            Scale::full().survival_max_steps,
            50_000,
            "the paper's 500 s"
        );
    }

    #[test]
    fn past_90_counts_the_tables_last_bin() {
        let r = survival(
            50_000,
            &[
                (95.0, 50_000, false),
                (91.0, 3_000, true),
                (90.0, 50_000, false),
            ],
        );
        assert_eq!(
            past_90(&r),
            2,
            "exactly 90 m counts, as in the table's >90 bin; a fall past 90 m does not"
        );
        assert_eq!(mean_distance(&r), 92.0);
        assert_eq!(
            ours_row(&r.survival_table().unwrap().unwrap()),
            [0, 0, 0, 0, 1, 2]
        );
    }

    #[test]
    fn claims_beyond_the_step_limit_are_not_measurable() {
        // Fastest: 0.3 m in 100 steps; 10 000 steps reach 30 m, never 90 m.
        let short = vec![(
            Experiment::Survival,
            vec![("imu".to_string(), survival(10_000, &[(0.3, 100, true)]))],
        )];
        assert!((reachable_m(&short, Experiment::Survival) - 30.0).abs() < 1e-9);
        assert_eq!(
            mark_reach(&short, Experiment::Survival, true),
            "not measurable at this step limit"
        );
        assert!(reach_note(&short, Experiment::Survival).contains("≈ 30 m"));
        // 1 m per 100 steps over 50 000 steps reaches 500 m: the verdict stands.
        let long = vec![(
            Experiment::Survival,
            vec![("imu".to_string(), survival(50_000, &[(1.0, 100, true)]))],
        )];
        assert_eq!(mark_reach(&long, Experiment::Survival, true), "reproduced");
        assert_eq!(
            mark_reach(&long, Experiment::Survival, false),
            "not reproduced"
        );
        assert_eq!(reach_note(&long, Experiment::Survival), "");
        assert_eq!(reachable_m(&long, Experiment::Slope), 0.0, "no slope run");
        assert!(report_of(&long, Experiment::Survival, "imu").is_some());
        assert!(report_of(&long, Experiment::Survival, "imu-force").is_none());
    }
}
