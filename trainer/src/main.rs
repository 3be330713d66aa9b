//! `trainer`: rollouts, training and the paper's evaluations. Each subcommand is a module of
//! [`cli`]: its arguments and a thin body over the `trainer` library.

use anyhow::{Context, Result};
use clap::Subcommand;
use shared_types::cli::Cli;

mod cli;

#[derive(Subcommand)]
enum Command {
    /// Run one episode of a policy and print what it did.
    Rollout(cli::rollout::RolloutArgs),
    /// Train a policy with ARS (paper §IV). With no arguments: the imu-contacts policy on the
    /// 0.104 m heightfield, a short run (about 2 minutes on 2 cores).
    Train(cli::train::TrainArgs),
    /// Run one of the paper's evaluations (§V) and print its table.
    Eval(cli::eval::EvalArgs),
    /// Re-run a recorded episode trace and confirm it is bit-identical.
    Replay(cli::replay::ReplayArgs),
    /// Time one ARS iteration at the paper's size (16 directions × 2 rollouts × 5000 steps,
    /// plus the evaluation rollout) with 1 and with 2 workers, through sim-server processes
    /// (IPC) and in process, interleaved; reports the 1 → 2 worker scaling and the IPC cost.
    Bench(cli::bench::BenchArgs),
    /// Train the three policies and run every evaluation on each, then write report.md with
    /// our tables beside the paper's (Tables I–IV), the figures, settings, seeds and wall time.
    Reproduce(cli::reproduce::ReproduceArgs),
    /// Export a policy for the robot's controller core: its policy blob (`--format bin`), the
    /// blob as a C array (`--format c`), or a trace's readings and targets (`--format vectors`)
    /// for the C API's bit-for-bit test (controller/c-test).
    Export(cli::export::ExportArgs),
    /// The multi-seed study of docs/study/PLAN.md: `run` trains (and continues) every
    /// training of its plan.json in resumable pieces, `status` says where each stands.
    Study(cli::study::StudyArgs),
    /// Join the folders of a sharded evaluation (`eval --shard k/n --out DIR`) into the table an
    /// unsharded run prints.
    Merge(cli::merge::MergeArgs),
    /// Draw a real-time run's period and latency histograms (log-scale counts) to PNG and SVG,
    /// from the JSON report of `sim-server serve --mode realtime --json` or `policy-runtime run
    /// --json`.
    PlotTiming(cli::plot_timing::PlotTimingArgs),
}

/// Exit codes: 0 done; 1 an error; 130 / 143 stopped by SIGINT / SIGTERM (work in hand
/// abandoned; a training run is saved after its last completed iteration and `--resume`
/// continues it). A second signal exits at once with the same code.
fn main() -> std::process::ExitCode {
    if let Err(e) = quadsim_ipc::stop::install_handlers() {
        eprintln!("Error: installing signal handlers: {e}");
        return std::process::ExitCode::FAILURE;
    }
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The message and its causes on one line (`a: b: c`).
            eprintln!("Error: {}", shared_types::fs::error_chain(&*e));
            match quadsim_ipc::stop::stop_signal() {
                Some(sig) => std::process::ExitCode::from((128 + sig).clamp(0, 255) as u8),
                None => std::process::ExitCode::FAILURE,
            }
        }
    }
}

fn run() -> Result<()> {
    let cli =
        Cli::<Command>::parse_as("trainer", "quadsim's ARS trainer, rollouts and evaluations");
    quadsim_ipc::quiet_logging();
    rollouts::janitor::remove_orphaned_instances();
    let common = &cli.common;
    let desc = common.robot().context("loading the robot")?;
    let cfg = common.sim_config().context("loading the config")?;
    match cli.command {
        Command::Rollout(args) => cli::rollout::run(args, common, desc, cfg),
        Command::Train(args) => cli::train::run(args, common, desc, cfg),
        Command::Eval(args) => cli::eval::run(args, common, desc, cfg),
        Command::Replay(args) => cli::replay::run(args, common),
        Command::Bench(args) => cli::bench::run(args, common, desc, cfg),
        Command::Reproduce(args) => cli::reproduce::run(args, common, desc, cfg),
        Command::Export(args) => cli::export::run(args, common, desc, cfg),
        Command::Merge(args) => cli::merge::run(args),
        Command::PlotTiming(args) => cli::plot_timing::run(args),
        Command::Study(args) => cli::study::run(args, common, desc, cfg),
    }
}
