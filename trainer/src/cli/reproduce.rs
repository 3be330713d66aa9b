//! `trainer reproduce`: the paper's whole §III–V in one command — the GRF check of Tables I–II,
//! the three policies trained (Fig. 4), every evaluation on each (Tables III–IV, Figs. 5–9) —
//! and a `report.md` that puts our numbers beside the paper's.

use policy_runtime::PolicyFile;
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use sim_server::stand::StandReport;
use sim_server::Sim;
use std::path::{Path, PathBuf};
use std::time::Instant;
use trainer::ars::ArsConfig;
use trainer::eval::{self, EvalInputs, EvalPlan, EvalReport, Experiment};
use trainer::pool::{ControllerSetup, RolloutBackend};
use trainer::report;
use trainer::table::{self, SurvivalTable};
use trainer::train::{self, TrainPlan};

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
    pub backend: &'a mut dyn FnMut(&ControllerSetup) -> anyhow::Result<Box<dyn RolloutBackend>>,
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

fn stand_table(r: &StandReport, title: &str, paper_total: [f64; 3], paper_theta: f64) -> String {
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

/// Runs the reproduction and writes `report.md`; returns its path.
pub fn run(inp: ReproduceInputs<'_>) -> anyhow::Result<PathBuf> {
    let started = Instant::now();
    let out = inp.out;
    std::fs::create_dir_all(out)?;
    let mut md = format!(
        "# quadsim reproduction ({} scale)\n\nPaper: *Ground contact and reaction force sensing for linear policy control of quadruped robot*. \
         Base seed {}; robot {}; sim config: default unless given. Every number below was produced by this run.\n\n",
        inp.scale.name, inp.seed, inp.robot.source
    );

    // Tables I–II.
    (inp.log)("GRF verification (Tables I–II)");
    let mut sim = Sim::new(inp.robot.clone(), inp.sim.clone())?;
    let flat = sim_server::stand::stand(&mut sim, 0.0, 3.0);
    let incline = sim_server::stand::stand(&mut sim, 5f64.to_radians(), 3.0);
    md += "## GRF sensors (paper §III, Tables I–II)\n\n";
    md += &stand_table(
        &flat,
        "Flat ground (Table I)",
        [0.004, 0.001, 29.611],
        0.007,
    );
    md += &stand_table(
        &incline,
        "5° incline (Table II)",
        [2.593, 0.034, 29.519],
        5.020,
    );

    // Training.
    let spaces = [
        ObservationSpace::Imu,
        ObservationSpace::ImuForce,
        ObservationSpace::ImuContacts,
    ];
    let mut policies: Vec<(ObservationSpace, PolicyFile, Vec<train::CurveRow>)> = Vec::new();
    md += &format!(
        "## Training (paper §IV, Fig. 4)\n\nARS V2-t, {} iterations × {} directions × 2 rollouts × {} steps, step size 0.03, noise 0.05, \
         0.104 m heightfield with randomized masses (±20 %) and friction per episode.\n\n",
        inp.scale.iterations, inp.scale.directions, inp.scale.episode_steps
    );
    let mut rows = Vec::new();
    for space in spaces {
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
        let setup = ControllerSetup {
            robot: inp.robot.clone(),
            sim: inp.sim.clone(),
            obs: space,
            gait: plan.gait.clone(),
        };
        let mut backend = (inp.backend)(&setup)?;
        let t = Instant::now();
        train::run(backend.as_mut(), &folder, &mut state, None, |p| {
            (inp.log)(&format!(
                "  {space}: iteration {}/{} eval return/step {:+.4}",
                p.done, p.total, p.row.eval_return_per_step
            ))
        })?;
        let best = state.best.clone();
        let file = match &best {
            Some(b) => state.policy_file(&b.theta, &b.normalizer, b.iteration),
            None => state.policy_file(&state.theta, &state.normalizer, state.iterations_done),
        };
        rows.push(vec![
            space.to_string(),
            format!(
                "{:+.4}",
                state
                    .curve
                    .first()
                    .map_or(f64::NAN, |r| r.eval_return_per_step)
            ),
            format!(
                "{:+.4}",
                state
                    .curve
                    .last()
                    .map_or(f64::NAN, |r| r.eval_return_per_step)
            ),
            format!(
                "{} ({:+.4})",
                best.as_ref().map_or(0, |b| b.iteration),
                best.as_ref().map_or(f64::NAN, |b| b.eval_return_per_step)
            ),
            format!("{:.0} s", t.elapsed().as_secs_f64()),
        ]);
        report::training_curve(&[(&space.to_string(), &state.curve)], &folder.dir, "curve")?;
        policies.push((space, file, state.curve.clone()));
    }
    let curves: Vec<(String, &[train::CurveRow])> = policies
        .iter()
        .map(|(s, _, c)| (s.to_string(), c.as_slice()))
        .collect();
    let refs: Vec<(&str, &[train::CurveRow])> =
        curves.iter().map(|(s, c)| (s.as_str(), *c)).collect();
    report::training_curve(&refs, out, "fig4-training")?;
    md += &table::markdown_table(
        &[
            "policy",
            "eval return/step at iteration 0",
            "at the end",
            "best iteration (return)",
            "wall",
        ],
        &rows,
    );
    md += "\n![Fig. 4](fig4-training.png)\n\nEvaluations below use each policy's best iteration (`train/<obs>/best.json`).\n\n";

    // Evaluations.
    let mut reports: Vec<(Experiment, Vec<(String, EvalReport)>)> = Vec::new();
    for exp in Experiment::ALL {
        let (episodes, max_steps) = match exp {
            Experiment::Survival | Experiment::Adapt => {
                (inp.scale.survival_episodes, inp.scale.survival_max_steps)
            }
            Experiment::Slope => (inp.scale.slope_episodes, inp.scale.slope_max_steps),
            _ => (exp.default_episodes(), exp.default_max_steps()),
        };
        let mut per_policy = Vec::new();
        for (space, file, _) in &policies {
            (inp.log)(&format!("evaluating {space}: {}", exp.name()));
            let policy_json = file.to_json_string()?;
            let setup = ControllerSetup {
                robot: inp.robot.clone(),
                sim: inp.sim.clone(),
                obs: *space,
                gait: file.gait.clone(),
            };
            let mut backend = (inp.backend)(&setup)?;
            let inputs = EvalInputs {
                plan: EvalPlan {
                    experiment: exp,
                    episodes,
                    max_steps,
                    seed: inp.seed,
                    policy_hash: shared_types::hash::hex(trainer::trace::text_hash(&policy_json)),
                    config_hash: eval::config_hash(&inp.sim),
                },
                policy: file,
                policy_json: &policy_json,
                sim: &inp.sim,
                robot_urdf: &inp.robot_urdf,
                robot_source: &inp.robot.source,
                shard: None,
                trace_dir: None,
            };
            let r = eval::run(backend.as_mut(), &inputs)?;
            eval::write(
                &r,
                &out.join("eval").join(exp.name()).join(space.to_string()),
            )?;
            per_policy.push((space.to_string(), r));
        }
        let refs: Vec<(&str, &EvalReport)> =
            per_policy.iter().map(|(s, r)| (s.as_str(), r)).collect();
        report::figures(&refs, out)?;
        reports.push((exp, per_policy));
    }

    for (exp, per_policy) in &reports {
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
                let p0 = &per_policy[0].1.plan;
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
                    ],
                    _ => [
                        "policy",
                        "0–5 m dead",
                        "alive",
                        "5–90 m dead",
                        "alive",
                        ">90 m dead",
                        "alive",
                    ],
                };
                let mut rows = Vec::new();
                for (name, r) in per_policy {
                    if let Some(t) = report::survival_table(r) {
                        let mut row = vec![format!("{name} (ours)")];
                        row.extend(fmt_row(&ours_row(&t)));
                        rows.push(row);
                    }
                    if let Some((_, p)) = paper_rows.iter().find(|(n, _)| n == name) {
                        let mut row = vec![format!("{name} (paper)")];
                        row.extend(fmt_row(p));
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
                let title = if *exp == Experiment::Flat {
                    "## Flat-ground stability (Fig. 7)"
                } else {
                    "## Push recovery: 0.5 kg ball at 3.5 m/s along y (Figs. 8–9)"
                };
                md += &format!("{title}\n\n");
                let mut rows = Vec::new();
                for (name, r) in per_policy {
                    let v = eval::summary_json(r);
                    let f = |k: &str| v[k].as_f64().map_or("-".into(), |x| format!("{x:.2}"));
                    let mut row = vec![
                        name.clone(),
                        f("roll_rms_deg"),
                        f("pitch_rms_deg"),
                        f("roll_peak_deg"),
                        f("pitch_peak_deg"),
                    ];
                    if *exp == Experiment::Push {
                        row.push(f("mean_recovery_s"));
                        row.push(if v["dead"].as_u64() == Some(0) {
                            "no".into()
                        } else {
                            "yes".into()
                        });
                    }
                    rows.push(row);
                }
                let mut heads = vec![
                    "policy",
                    "roll RMS °",
                    "pitch RMS °",
                    "roll peak °",
                    "pitch peak °",
                ];
                if *exp == Experiment::Push {
                    heads.extend(["recovery s", "fell"]);
                }
                md += &table::markdown_table(&heads, &rows);
                let stem = exp.name();
                md += &format!("\n![roll]({stem}-roll.png)\n![pitch]({stem}-pitch.png)\n\n");
                if *exp == Experiment::Push {
                    md += "Paper: peak angles follow IMU > IMU+Contact > IMU+Force.\n\n";
                } else {
                    md += "Paper: IMU+Force has the lowest roll on flat ground.\n\n";
                }
            }
        }
    }
    md += &format!(
        "## Run\n\nWall time {:.1} min.\n",
        started.elapsed().as_secs_f64() / 60.0
    );
    let path = out.join("report.md");
    trainer::checkpoint::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}
