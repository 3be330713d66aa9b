//! `trainer study`: the multi-seed study of `docs/study/PLAN.md`, run or continued in pieces
//! (the work is [`evaluation::study`]).

use anyhow::Result;
use evaluation::eval::Shard;
use evaluation::study::{self, evaluate, StudyPlan};
use rollouts::backend::PoolVia;
use shared_types::cli::CommonArgs;
use shared_types::config::SimConfig;
use shared_types::robot::RobotDescription;
use std::path::PathBuf;
use std::time::Duration;

/// `trainer study`.
#[derive(clap::Args)]
pub struct StudyArgs {
    /// What to do.
    #[command(subcommand)]
    pub action: StudyAction,
}

/// `trainer study run` or `status`.
#[derive(clap::Subcommand)]
pub enum StudyAction {
    /// Run or continue the study: every training not finished, from its last checkpoint; once
    /// all have finished, the extension rule of PLAN.md §6, then the evaluations not yet run
    /// (DIR/evaluations/<subject>/<run>/).
    Run(RunArgs),
    /// Print where every training stands.
    Status(DirArg),
    /// Rebuild DIR/report.md and its figures from the committed state alone.
    Report(DirArg),
    /// Run committed evaluation episodes again and compare them with their records, bit for
    /// bit (every float, and each episode's final state hash); exits non-zero on a difference.
    Verify(VerifyArgs),
}

/// The study folder.
#[derive(clap::Args)]
pub struct DirArg {
    /// The study folder (holds plan.json; the trainings go to DIR/runs, the evaluations to
    /// DIR/evaluations).
    #[arg(long, default_value = "docs/study")]
    pub dir: PathBuf,
}

/// `trainer study run`.
#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub dir: DirArg,
    /// Stop this piece at the first iteration or evaluation-unit boundary after this many hours
    /// (wall clock; it decides where the piece stops, never what it computes).
    #[arg(long)]
    pub hours: Option<f64>,
    /// Stop this piece after this many iterations (of all trainings together).
    #[arg(long)]
    pub iterations: Option<u64>,
    /// Rollout workers.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Where rollouts run.
    #[arg(long, value_enum, default_value = "ipc")]
    pub via: PoolVia,
}

/// `trainer study verify`.
#[derive(clap::Args)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub dir: DirArg,
    /// Only this subject (`open-loop` or a training's name, e.g. `imu-1001`); default: all.
    #[arg(long)]
    pub subject: Option<String>,
    /// Only this run (survival, adapt, flat, push, push-twin, slope); default: all.
    #[arg(long)]
    pub run: Option<String>,
    /// Which episodes of each unit: those with index ≡ k (mod n); `0/1` reruns every episode.
    #[arg(long, default_value = "0/10")]
    pub shard: Shard,
    /// Rollout workers.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Where rollouts run.
    #[arg(long, value_enum, default_value = "ipc")]
    pub via: PoolVia,
}

/// Runs the subcommand.
pub fn run(
    args: StudyArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    match args.action {
        StudyAction::Status(d) => {
            let plan = StudyPlan::load(&d.dir)?;
            let trainings = study::status(&d.dir, &plan, &cfg, &desc)?;
            print_status(&trainings);
            println!("{}", left(&d.dir, &plan, &trainings)?);
            Ok(())
        }
        StudyAction::Report(d) => {
            let r = study::report(&d.dir, &cfg, &desc)?;
            study::figures(&r, &d.dir)?;
            let path = d.dir.join("report.md");
            rollouts::container::write_atomic(&path, study::render(&r).as_bytes())?;
            println!("wrote {}", path.display());
            Ok(())
        }
        StudyAction::Verify(v) => verify(v, common, desc, cfg),
        StudyAction::Run(r) => {
            anyhow::ensure!(r.workers > 0, "--workers 0: at least 1 worker is needed");
            let budget = match r.hours {
                Some(h) if h.is_finite() && h > 0.0 => Some(Duration::from_secs_f64(h * 3600.0)),
                Some(h) => anyhow::bail!("--hours {h}: must be a positive number"),
                None => None,
            };
            let mut backend = super::backend_factory(r.via, r.workers, common.child_args());
            let mut log = super::minutes_log();
            let report = study::run(study::StudyInputs {
                dir: &r.dir.dir,
                robot: desc,
                sim: cfg,
                backend: &mut backend,
                budget,
                max_iterations: r.iterations,
                log: &mut log,
            })?;
            print_status(&report.trainings);
            let plan = StudyPlan::load(&r.dir.dir)?;
            println!("{}", left(&r.dir.dir, &plan, &report.trainings)?);
            println!(
                "{} iterations and {} evaluation units run in this piece; trainings {}",
                report.iterations_run,
                report.evaluations_run,
                if report.trainings_done() {
                    "all finished"
                } else {
                    "not all finished: run `trainer study run` again to continue"
                }
            );
            Ok(())
        }
    }
}

fn verify(
    v: VerifyArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    anyhow::ensure!(v.workers > 0, "--workers 0: at least 1 worker is needed");
    let plan = StudyPlan::load(&v.dir.dir)?;
    let subjects = evaluate::subjects(&plan);
    if let Some(name) = &v.subject {
        anyhow::ensure!(
            subjects.iter().any(|s| &s.name() == name),
            "--subject {name}: not a subject of {} (one of: {})",
            v.dir.dir.join(study::PLAN_FILE).display(),
            subjects
                .iter()
                .map(|s| s.name())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(name) = &v.run {
        anyhow::ensure!(
            plan.runs().iter().any(|r| r.name() == name),
            "--run {name}: not a run of {} (one of: {})",
            v.dir.dir.join(study::PLAN_FILE).display(),
            plan.runs()
                .iter()
                .map(|r| r.name())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let sim = plan.sim(&cfg);
    let mut backend = super::backend_factory(v.via, v.workers, common.child_args());
    let mut log = |_: &str| {};
    let mut inp = evaluate::UnitInputs {
        dir: &v.dir.dir,
        plan: &plan,
        robot: &desc,
        sim: &sim,
        backend: &mut backend,
        log: &mut log,
    };
    let chosen = |s: evaluate::Subject, r: evaluate::Run| {
        v.subject.as_ref().is_none_or(|n| &s.name() == n)
            && v.run.as_ref().is_none_or(|n| r.name() == n)
    };
    let shard = v.shard;
    let checks = evaluate::verify_units(&mut inp, &chosen, Some(shard), &mut |c| {
        let n = c.mismatches.len();
        println!(
            "{} {}: {} of {} episodes rerun: {}",
            c.subject.name(),
            c.run.name(),
            c.episodes.len(),
            c.of,
            if n > 0 {
                format!("{n} difference{}", if n == 1 { "" } else { "s" })
            } else if c.episodes.is_empty() {
                format!(
                    "none of its episodes is in shard {}/{}",
                    shard.index, shard.count
                )
            } else {
                "the committed bits".to_string()
            }
        );
        for m in &c.mismatches {
            match m.index {
                Some(i) => println!("  episode {i}: {}", m.what),
                None => println!("  {}", m.what),
            }
        }
    })?;
    anyhow::ensure!(
        !checks.is_empty(),
        "{}: no committed evaluation unit matches (run `trainer study run` first)",
        v.dir.dir.display()
    );
    let bad = checks.iter().filter(|c| !c.mismatches.is_empty()).count();
    anyhow::ensure!(
        bad == 0,
        "{bad} of {} units differ from their committed records",
        checks.len()
    );
    anyhow::ensure!(
        checks.iter().any(|c| !c.episodes.is_empty()),
        "--shard {}/{}: holds no episode of the {} units chosen (their episodes: {})",
        shard.index,
        shard.count,
        checks.len(),
        checks
            .iter()
            .map(|c| c.of.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// The iterations whose median wall time estimates what is left.
const RECENT_ROWS: usize = 30;

/// What is left of the study, with a time estimate from the wall times its curves recorded (a
/// clock figure for planning pieces; nothing computed reads it).
fn left(
    dir: &std::path::Path,
    plan: &StudyPlan,
    trainings: &[study::TrainingStatus],
) -> Result<String> {
    let iterations: u64 = trainings
        .iter()
        .map(|t| t.iterations.saturating_sub(t.iterations_done))
        .sum();
    // Trainings run in plan order to the current target, so a row is newer than every row of
    // the trainings after it when its iteration is at least as far as any of them has got
    // (after an extension, a training's rows up to the old target are older than the later
    // trainings' rows). Those rows, in plan order, end with the latest: the rate of the
    // machine as it is now, not of pieces that ran beside builds. A training's final row is an
    // evaluation alone, not an iteration.
    let mut later_done = 0;
    let mut recent: Vec<Vec<f64>> = Vec::with_capacity(trainings.len());
    for t in trainings.iter().rev() {
        recent.push(
            t.curve
                .iter()
                .filter(|r| r.iteration >= later_done)
                .filter(|r| r.mean_return_per_step.is_finite() && r.wall_s > 0.0)
                .map(|r| r.wall_s)
                .collect(),
        );
        later_done = later_done.max(t.iterations_done);
    }
    let all: Vec<f64> = recent.into_iter().rev().flatten().collect();
    let mut walls = all[all.len().saturating_sub(RECENT_ROWS)..].to_vec();
    walls.sort_by(f64::total_cmp);
    let per_iteration = walls.get(walls.len() / 2).copied();
    let units = evaluate::subjects(plan)
        .into_iter()
        .flat_map(|s| plan.runs().into_iter().map(move |r| (s, r)))
        .filter(|&(s, r)| !evaluate::unit_done(dir, s, r))
        .count();
    let mut line = format!("left: {iterations} training iterations");
    if let (Some(w), true) = (per_iteration, iterations > 0) {
        line += &format!(
            " (≈ {:.1} h at the median {w:.1} s of the last {} iterations)",
            iterations as f64 * w / 3600.0,
            walls.len()
        );
    }
    if plan.extension && study::read_extension(dir)?.is_none() {
        line += "; then the extension rule (§6), which may continue every training";
    }
    line += &format!("; {units} evaluation units");
    Ok(line)
}

fn print_status(trainings: &[study::TrainingStatus]) {
    for t in trainings {
        let last = t.curve.last();
        println!(
            "{:<18} {:>4}/{:<4} {:<9} last eval return/step {:>8} distance {:>7}",
            t.training.name(),
            t.iterations_done,
            t.iterations,
            if t.finished { "finished" } else { "" },
            last.map_or("-".into(), |r| format!("{:+.4}", r.eval_return_per_step)),
            last.map_or("-".into(), |r| format!("{:.2} m", r.eval_distance_m)),
        );
    }
}
