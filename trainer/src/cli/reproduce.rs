//! `trainer reproduce`: the three policies trained and evaluated, `report.md` written (the
//! work is [`evaluation::reproduce`]).

use anyhow::Result;
use evaluation::reproduce;
use rollouts::backend::PoolVia;
use shared_types::cli::CommonArgs;
use shared_types::config::SimConfig;
use shared_types::robot::RobotDescription;
use std::path::PathBuf;

/// `trainer reproduce`.
#[derive(clap::Args)]
pub struct ReproduceArgs {
    /// About 5–20 minutes on 2 cores (the default).
    #[arg(long, conflicts_with = "full")]
    pub quick: bool,
    /// The paper's scale (many hours; see the README).
    #[arg(long)]
    pub full: bool,
    /// Output folder (default runs/reproduce-quick or runs/reproduce-full).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Rollout workers.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where rollouts run.
    #[arg(long, value_enum, default_value = "ipc")]
    pub via: PoolVia,
    /// Override the scale's ARS iterations per policy.
    #[arg(long)]
    pub iterations: Option<u64>,
    /// Override the scale's steps per training episode.
    #[arg(long)]
    pub episode_steps: Option<u64>,
    /// Override the scale's survival and adaptability episodes per policy.
    #[arg(long)]
    pub survival_episodes: Option<u64>,
    /// Override their step limit.
    #[arg(long)]
    pub survival_max_steps: Option<u64>,
}

/// Runs the reproduction into its folder.
pub fn run(
    args: ReproduceArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    let ReproduceArgs {
        quick: _,
        full,
        out,
        workers,
        seed,
        via,
        iterations,
        episode_steps,
        survival_episodes,
        survival_max_steps,
    } = args;
    let mut scale = if full {
        reproduce::Scale::full()
    } else {
        reproduce::Scale::quick()
    };
    let custom = [
        iterations,
        episode_steps,
        survival_episodes,
        survival_max_steps,
    ]
    .iter()
    .any(Option::is_some);
    scale.iterations = iterations.unwrap_or(scale.iterations);
    scale.episode_steps = episode_steps.unwrap_or(scale.episode_steps);
    scale.survival_episodes = survival_episodes.unwrap_or(scale.survival_episodes);
    scale.survival_max_steps = survival_max_steps.unwrap_or(scale.survival_max_steps);
    if custom {
        scale.name = if full {
            "full, custom"
        } else {
            "quick, custom"
        };
    }
    let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/reproduce-{}", scale.name)));
    let robot_urdf = common.robot_urdf_text()?;
    let mut backend = super::backend_factory(via, workers, common.child_args());
    let mut log = super::minutes_log();
    let path = reproduce::run(reproduce::ReproduceInputs {
        scale,
        out: &out,
        seed,
        robot: desc,
        robot_urdf,
        sim: cfg,
        backend: &mut backend,
        log: &mut log,
    })?;
    println!("wrote {}", path.display());
    Ok(())
}
