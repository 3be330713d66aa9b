//! `trainer study`: the multi-seed study of `docs/study/PLAN.md`, run or continued in pieces
//! (the work is [`evaluation::study`]).

use anyhow::Result;
use evaluation::study::{self, StudyPlan};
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
            print_status(&study::status(&d.dir, &plan, &cfg, &desc)?);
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
