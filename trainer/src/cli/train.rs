//! `trainer train`: an ARS run into a run folder, resumable.

use anyhow::Result;
use ars::search::ArsConfig;
use ars::train::{self, TrainPlan};
use indicatif::{ProgressBar, ProgressStyle};
use rollouts::backend::{make_backend, PoolVia};
use rollouts::ipc_pool::{CrashInjection, CrashVictim};
use shared_types::cli::{CommonArgs, FrictionRange};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::Terrain;
use std::path::PathBuf;

/// An action pipeline by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ActionPipeline {
    /// [`policy_runtime::ActionScaling::default`].
    Ours,
    /// [`policy_runtime::ActionScaling::ref9`].
    Ref9,
}

impl ActionPipeline {
    /// The scaling it names.
    pub fn scaling(self) -> policy_runtime::ActionScaling {
        match self {
            ActionPipeline::Ours => policy_runtime::ActionScaling::default(),
            ActionPipeline::Ref9 => policy_runtime::ActionScaling::ref9(),
        }
    }
}

/// `trainer train`.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// Observation space: imu, imu-force or imu-contacts.
    #[arg(long, default_value = "imu-contacts")]
    pub obs: ObservationSpace,
    /// ARS iterations (updates).
    #[arg(long, default_value_t = 20)]
    pub iterations: u64,
    /// Rollout workers (sim-server processes with --via ipc).
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Base seed: the run's result depends on it and the settings, not on --workers.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Control steps per training episode (paper: 5000, 50 s at the default `control_dt_s`;
    /// the default 2000 keeps the README's main job near 2 minutes on 2 cores).
    #[arg(long, default_value_t = 2000)]
    pub episode_steps: u64,
    /// Perturbation directions per iteration (paper: 16).
    #[arg(long, default_value_t = 16)]
    pub directions: usize,
    /// Directions kept for the update (paper: 16).
    #[arg(long, default_value_t = 16)]
    pub top_b: usize,
    /// Step size α (paper: 0.03).
    #[arg(long, default_value_t = 0.03)]
    pub step_size: f64,
    /// Exploration noise ν (paper: 0.05).
    #[arg(long, default_value_t = 0.05)]
    pub noise: f64,
    // rough:0.104 is the paper's heightfield; blocks:HEIGHT_M and ref9:HEIGHT_M (as PyBullet
    // builds it) are ref. [9]'s.
    #[arg(long, default_value = "rough:0.104", help = Terrain::help("Training terrain"))]
    pub terrain: Terrain,
    /// Evaluation episodes per iteration, on fixed seeds; the curve and the best iteration
    /// use their mean.
    #[arg(long, default_value_t = 4)]
    pub eval_episodes: usize,
    /// How a rollout that fell is scored: hold-last (its missing steps score the fall step's
    /// reward) or per-step-run (the paper's: reward sum / steps run).
    #[arg(long, value_enum, default_value = "hold-last")]
    pub fall_scoring: ars::search::FallScoring,
    /// Do not randomize masses and friction between episodes.
    #[arg(long)]
    pub no_randomize: bool,
    /// The range the randomized ground friction is drawn from, LOW,HIGH (ref. [9]: 0.8,1.5).
    #[arg(long, default_value = "0.6,1.0")]
    pub friction_range: FrictionRange,
    /// The action pipeline: ours (clip, no filter, residuals 0.03/0.02/0.02 m) or ref9
    /// (tanh, the 0.7 filter on the gait-shape pair, residuals 0.03 m, 21 muted steps).
    #[arg(long, value_enum, default_value = "ours")]
    pub actions: ActionPipeline,
    /// imu-contacts: pass the contact bits raw (0 / 1) instead of normalized, as ref. [9].
    #[arg(long)]
    pub raw_contacts: bool,
    /// The normalizer's floor on a slot's standard deviation (ref. [9]: 0.1).
    #[arg(long, default_value_t = 0.01)]
    pub normalizer_min_std: f64,
    /// Run folder (default: runs/<obs>-seed<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Stop after this many completed iterations, as if killed (tests of --resume).
    #[arg(long, hide = true)]
    pub stop_after: Option<u64>,
    /// Where the rollouts run: ipc (sim-server processes, the default) or inproc (threads).
    #[arg(long, value_enum, default_value = "ipc")]
    pub via: PoolVia,
    /// Test-only: kill the sim-server running rollout attempt N (counted from 0) after
    /// --inject-crash-steps steps, once, to exercise the restart path.
    #[arg(long, hide = true)]
    pub inject_crash: Option<u64>,
    #[arg(long, hide = true, default_value_t = 20)]
    pub inject_crash_steps: u64,
    /// Test-only: with --inject-crash, SIGKILL this process instead of the sim-server (a kill
    /// that lands mid-iteration, at a step the test chooses).
    #[arg(long, hide = true)]
    pub inject_crash_trainer: bool,
    /// No progress bar; print one JSON summary.
    #[arg(long)]
    pub json: bool,
}

/// Trains, with a progress bar (or one line per iteration without a terminal), and prints the
/// curve.
pub fn run(
    args: TrainArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    let urdf = common.urdf.as_deref();
    let plan = TrainPlan {
        ars: ArsConfig {
            obs: args.obs,
            directions: args.directions,
            top_b: args.top_b,
            step_size: args.step_size,
            noise: args.noise,
            episode_steps: args.episode_steps,
            terrain: args.terrain,
            eval_episodes: args.eval_episodes,
            fall_scoring: args.fall_scoring,
            randomize_dynamics: !args.no_randomize,
            dynamics: args.friction_range.dynamics(),
            action_scaling: args.actions.scaling(),
            raw_contacts: args.raw_contacts,
            normalizer_min_std: args.normalizer_min_std,
            seed: args.seed,
        },
        iterations: args.iterations,
        gait: Default::default(),
        sim: cfg.clone(),
        robot: urdf.map_or_else(
            || shared_types::robot::BUNDLED_URDF_NAME.to_string(),
            |p| p.display().to_string(),
        ),
    };
    anyhow::ensure!(args.workers > 0, "--workers 0: at least 1 worker is needed");
    anyhow::ensure!(
        args.iterations > 0,
        "--iterations 0: at least 1 iteration is needed"
    );
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-seed{}", args.obs, args.seed)));
    let (folder, mut state) = train::open(&out, plan.clone(), args.resume)?;
    let resumed_from = state.iterations_done;
    let setup = plan.controller_setup(desc);
    let crash = args.inject_crash.map(|at| CrashInjection {
        at,
        after_steps: args.inject_crash_steps,
        victim: if args.inject_crash_trainer {
            CrashVictim::Trainer
        } else {
            CrashVictim::SimServer
        },
    });
    let mut backend = make_backend(args.via, &setup, args.workers, common.child_args(), crash)?;
    let bar = if args.json {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(plan.iterations);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} iteration {pos}/{len} [{bar:30}] {msg} (ETA {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b.set_position(state.iterations_done);
        b.enable_steady_tick(std::time::Duration::from_millis(200));
        b
    };
    if !args.json {
        bar.println(format!(
            "training {} on {} ({} directions x 2 rollouts x {} steps per iteration, {} workers) into {}",
            plan.ars.obs,
            train::training_scenario(&plan.ars).terrain,
            plan.ars.directions,
            plan.ars.episode_steps,
            args.workers,
            out.display()
        ));
    }
    let started = std::time::Instant::now();
    // Without a terminal (CI, nohup, a pod or Slurm log) the bar is hidden: print one line per
    // iteration instead, so a long run never looks hung.
    let lines = !args.json && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let ran = train::run(
        backend.as_mut(),
        &folder,
        &mut state,
        args.stop_after,
        |p| {
            bar.set_position(p.done);
            bar.set_message(format!(
                "eval return/step {:+.4}, distance {:.2} m, {:.0} sim steps/s",
                p.row.eval_return_per_step, p.row.eval_distance_m, p.steps_per_s
            ));
            if lines {
                eprintln!(
                    "iteration {}/{}: eval return/step {:+.4}, {:.0} sim steps/s, {:.0} s elapsed",
                    // The row's own iteration (row 0 is θ = 0), as curve.csv numbers it.
                    p.row.iteration,
                    p.total,
                    p.row.eval_return_per_step,
                    p.steps_per_s,
                    started.elapsed().as_secs_f64()
                );
            }
        },
    );
    if let Err(e) = ran {
        bar.abandon();
        if let Some(sig) = quadsim_ipc::stop::stop_signal() {
            return Err(anyhow::Error::new(e).context(format!(
                "stopped by {}; {} holds a consistent checkpoint after iteration {}: add --resume to continue",
                quadsim_ipc::stop::signal_name(sig),
                out.display(),
                state.iterations_done
            )));
        }
        return Err(e.into());
    }
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let label = plan.ars.obs.to_string();
    if let Err(e) =
        evaluation::report::training_figures(&[(&label, &state.curve)], &folder.dir, "curve")
    {
        // The run itself is complete and saved; a missing font only costs the figure.
        eprintln!("note: curve.png/curve.svg not written: {e}");
    }
    let best = state.best.as_ref();
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "out": out.display().to_string(),
                "iterations": state.iterations_done,
                "resumed_from_iteration": resumed_from,
                "final_eval_return_per_step": state.curve.last().map(|r| r.eval_return_per_step),
                "best_iteration": best.map(|b| b.iteration),
                "best_eval_return_per_step": best.map(|b| b.eval_return_per_step),
                "worker_restarts": backend.restarts(),
                "theta_hash": shared_types::hash::hex(shared_types::hash::of_bytes(
                    &train::theta_bytes(&state.theta)
                )),
                "wall_s": wall,
            })
        );
    } else {
        for r in &state.curve {
            println!(
                "iteration {:>3}: eval return/step {:+.4}, eval distance {:6.2} m, {} of {} fell",
                r.iteration,
                r.eval_return_per_step,
                r.eval_distance_m,
                r.eval_falls,
                plan.ars.eval_episodes
            );
        }
        println!(
            "done in {wall:.1} s; best iteration {} (return/step {:+.4}); files in {}",
            best.map_or(0, |b| b.iteration),
            best.map_or(f64::NAN, |b| b.eval_return_per_step),
            out.display()
        );
    }
    Ok(())
}
