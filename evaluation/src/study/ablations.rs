//! The ablations of `PLAN.md` §8, beside the main study.
//!
//! Each ablation is a study folder of its own, `ablations/<name>/` under the main study's, whose
//! `plan.json` is the frozen plan with one change (run and continued by `trainer study run
//! --dir <that folder>`, reported alone by `trainer study report --dir`). The main report
//! compares each with the main study's first three training seeds (1001–1003) of the same
//! observation space, on the
//! share of survival and of adaptability episodes that crossed the patch: both read the same
//! evaluation seeds, so the episodes pair. Pilots: an interval each, no Holm family, no verdict.

use super::evaluate::{self, Run, Subject};
use super::{status, StudyError, StudyPlan, Training, TrainingStatus, PLAN_FILE};
use crate::stats::{self, Bootstrap};
use shared_types::config::SimConfig;
use shared_types::fs::{FileError, FileOp};
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use std::path::Path;

/// The folder of the ablations, under the main study's.
pub const ABLATIONS_DIR: &str = "ablations";

/// How many of the main study's training seeds, the first, an ablation is compared with (§8:
/// 1001–1003).
pub const MAIN_SEEDS: usize = 3;

/// The runs an ablation is compared on.
pub const RUNS: [Run; 2] = [Run::Survival, Run::Adapt];

/// Resamples of each comparison's bootstrap.
pub const RESAMPLES: usize = 10_000;

/// One ablation's state and comparisons.
#[derive(Clone, Debug, PartialEq)]
pub struct Ablation {
    /// Its folder's name.
    pub name: String,
    /// Its training seeds.
    pub seeds: Vec<u64>,
    /// Its trainings' iterations.
    pub iterations: u64,
    /// Its trainings' state.
    pub trainings: Vec<TrainingStatus>,
    /// One row per observation space and run, in the plan's space order.
    pub rows: Vec<AblationRow>,
}

/// One space's share crossed on one run: the ablation's, the main seeds', and the difference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AblationRow {
    /// The observation space.
    pub space: ObservationSpace,
    /// The run.
    pub run: Run,
    /// The ablation's share crossed over its seeds (`None` until every seed's unit has run).
    pub ablation: Option<Bootstrap>,
    /// The main study's first [`MAIN_SEEDS`] seeds (`None` until each has run).
    pub main: Option<Bootstrap>,
    /// Ablation minus main, seeds resampled in each group and the shared episodes alike.
    pub difference: Option<Bootstrap>,
}

/// Per training seed, per episode: crossed (1) or not (0); `None` until every seed's unit ran.
fn crossed(
    dir: &Path,
    space: ObservationSpace,
    seeds: &[u64],
    run: Run,
) -> Result<Option<Vec<Vec<f64>>>, StudyError> {
    let mut rows = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        let subject = Subject::Policy(Training { space, seed });
        if !evaluate::unit_done(dir, subject, run) {
            return Ok(None);
        }
        let report = evaluate::read_unit(dir, subject, run)?;
        rows.push(
            report
                .records
                .iter()
                .map(|e| if evaluate::crossed(e) { 1.0 } else { 0.0 })
                .collect(),
        );
    }
    Ok(Some(rows))
}

/// The ablations of a study and the main seeds they are compared with.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ablations {
    /// The main study's seeds of the comparisons.
    pub main_seeds: Vec<u64>,
    /// Every ablation, by folder name.
    pub ablations: Vec<Ablation>,
}

/// Every ablation under `study_dir`, by folder name; none where the folder is absent.
pub fn ablations(
    study_dir: &Path,
    sim: &SimConfig,
    robot: &RobotDescription,
) -> Result<Ablations, StudyError> {
    let main_plan = StudyPlan::load(study_dir)?;
    let main_seeds = &main_plan.training_seeds[..MAIN_SEEDS.min(main_plan.training_seeds.len())];
    let root = study_dir.join(ABLATIONS_DIR);
    let entries = match std::fs::read_dir(&root) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Ablations {
                main_seeds: main_seeds.to_vec(),
                ablations: Vec::new(),
            })
        }
        Err(e) => return Err(FileError::of(FileOp::Read, &root)(e).into()),
    };
    let mut names = Vec::new();
    for entry in entries {
        let entry = entry.map_err(FileError::of(FileOp::Read, &root))?;
        if entry.path().join(PLAN_FILE).is_file() {
            names.push(entry.file_name().to_string_lossy().into_owned());
        }
    }
    // read_dir's order is the file system's: sorted, the report is the same everywhere.
    names.sort();
    let mut out = Vec::with_capacity(names.len());
    for (a, name) in names.into_iter().enumerate() {
        let dir = root.join(&name);
        let plan = StudyPlan::load(&dir)?;
        let trainings = status(&dir, &plan, sim, robot)?;
        let mut rows = Vec::new();
        for (s, &space) in plan.spaces.iter().enumerate() {
            for (r, &run) in RUNS.iter().enumerate() {
                let x = crossed(&dir, space, &plan.training_seeds, run)?;
                let y = crossed(study_dir, space, main_seeds, run)?;
                if let (Some(x), Some(y)) = (&x, &y) {
                    if x[0].len() != y[0].len() {
                        return Err(StudyError::Invalid {
                            path: dir.join(PLAN_FILE),
                            what: format!(
                                "{space} {}: {} episodes against the main study's {}; an \
                                 ablation evaluates the main study's episodes",
                                run.name(),
                                x[0].len(),
                                y[0].len()
                            ),
                        });
                    }
                }
                // One key per comparison, so every row's resamples are its own and repeat.
                let key = 0xab1a_0000 + ((a * 16 + s) * 4 + r) as u64;
                let boot = |g: &Option<Vec<Vec<f64>>>, k| {
                    g.as_deref()
                        .map(|g| stats::hierarchical_bootstrap(g, None, RESAMPLES, k))
                };
                rows.push(AblationRow {
                    space,
                    run,
                    ablation: boot(&x, key * 3),
                    main: boot(&y, key * 3 + 1),
                    difference: x.as_deref().zip(y.as_deref()).map(|(x, y)| {
                        stats::hierarchical_bootstrap(x, Some(y), RESAMPLES, key * 3 + 2)
                    }),
                });
            }
        }
        out.push(Ablation {
            name,
            seeds: plan.training_seeds.clone(),
            iterations: plan.iterations,
            trainings,
            rows,
        });
    }
    Ok(Ablations {
        main_seeds: main_seeds.to_vec(),
        ablations: out,
    })
}

/// The ablations as a report section; empty where there are none.
pub fn render(a: &Ablations) -> String {
    if a.ablations.is_empty() {
        return String::new();
    }
    let seeds = a
        .main_seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    let pct = |b: &Option<Bootstrap>| {
        b.map_or("-".into(), |b| {
            format!(
                "{:.1} [{:.1}, {:.1}] %",
                100.0 * b.estimate,
                100.0 * b.lo,
                100.0 * b.hi
            )
        })
    };
    let mut md = format!(
        "\n## Ablations (§8)\n\nPilots, not claims: each is the frozen plan with one change \
         (`ablations/<name>/plan.json`), trained on seeds of its own and evaluated on the main \
         study's survival and adaptability episodes. Share crossed, with hierarchical-bootstrap 95 % \
         intervals ({RESAMPLES} resamples of seeds, then shared episodes), beside the main \
         study's seeds {seeds} of the same space; no Holm family, no verdict.\n\n"
    );
    let mut body = Vec::new();
    for a in &a.ablations {
        let done = a.trainings.iter().filter(|t| t.finished).count();
        for row in &a.rows {
            body.push(vec![
                a.name.clone(),
                format!(
                    "{} × {} it.",
                    a.seeds
                        .iter()
                        .map(u64::to_string)
                        .collect::<Vec<_>>()
                        .join(", "),
                    a.iterations
                ),
                format!("{done}/{}", a.trainings.len()),
                row.space.to_string(),
                row.run.name().to_string(),
                pct(&row.ablation),
                pct(&row.main),
                row.difference.map_or("-".into(), |d| {
                    format!(
                        "{:+.1} [{:+.1}, {:+.1}] pp (p = {:.3})",
                        100.0 * d.estimate,
                        100.0 * d.lo,
                        100.0 * d.hi,
                        d.p
                    )
                }),
            ]);
        }
    }
    let main_header = format!("main seeds {seeds}");
    md += &crate::table::markdown_table(
        &[
            "ablation",
            "seeds × iterations",
            "trainings finished",
            "space",
            "run",
            "ablation crossed",
            main_header.as_str(),
            "difference",
        ],
        &body,
    );
    md
}
