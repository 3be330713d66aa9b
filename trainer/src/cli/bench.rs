//! `trainer bench`: one paper-sized ARS iteration timed with 1 and 2 workers, over IPC and in
//! process (the harness is [`rollouts::bench`]).

use anyhow::Result;
use ars::search::ArsConfig;
use ars::train::{self, TrainPlan, TrainState};
use rollouts::backend::make_backend_with;
use rollouts::backend::PoolVia;
use rollouts::bench;
use shared_types::cli::CommonArgs;
use shared_types::config::SimConfig;
use shared_types::robot::RobotDescription;

/// `trainer bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// How the sim-servers wait for actions (event, spin, hybrid:US, futex, futex:US); default:
    /// the pool's choice, as in training (a futex, spinning first when each worker has two cores).
    #[arg(long)]
    pub sim_wait: Option<quadsim_ipc::WaitMode>,
    /// Never pin the IPC pool's workers (by default it pins each worker's controller thread
    /// and sim-server where this process's CPUs are exactly the workers').
    #[arg(long)]
    pub no_pin: bool,
    /// Which pools to time.
    #[arg(long, value_enum, default_value = "both")]
    pub via: BenchVia,
    /// Repeats of the four configurations (IPC 1, in-process 1, IPC 2, in-process 2).
    #[arg(long, default_value_t = 1)]
    pub repeats: usize,
    /// Directions (paper: 16).
    #[arg(long, default_value_t = 16)]
    pub directions: usize,
    /// Steps per episode (paper: 5000).
    #[arg(long, default_value_t = 5000)]
    pub episode_steps: u64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Which pools `trainer bench` times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchVia {
    /// sim-server processes over iceoryx2.
    Ipc,
    /// Threads of this process.
    Inproc,
    /// Both, interleaved.
    Both,
}

/// `trainer bench`: one iteration's batch, timed, with 1 and 2 workers (see `cli::bench`).
pub fn run(
    o: BenchArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    let plan = TrainPlan {
        ars: ArsConfig {
            directions: o.directions,
            top_b: o.directions,
            episode_steps: o.episode_steps,
            ..ArsConfig::default()
        },
        iterations: 1,
        gait: Default::default(),
        sim: cfg.clone(),
        robot: desc.source.clone(),
    };
    plan.ars.validate()?;
    let state = TrainState::new(plan.clone());
    let (tasks, _) = train::iteration_tasks(&state, true);
    let setup = plan.controller_setup(desc);
    let backends: &[PoolVia] = match o.via {
        BenchVia::Ipc => &[PoolVia::Ipc],
        BenchVia::Inproc => &[PoolVia::Inproc],
        BenchVia::Both => &[PoolVia::Ipc, PoolVia::Inproc],
    };
    let mut make = |backend: PoolVia, workers: usize| {
        let mut args = common.child_args();
        if let Some(w) = o.sim_wait {
            args.extend(["--wait".into(), w.to_string().into()]);
        }
        let pin = if o.no_pin {
            rollouts::ipc_pool::PinWorkers::Off
        } else {
            rollouts::ipc_pool::PinWorkers::Auto
        };
        make_backend_with(backend, &setup, workers, args, None, pin)
    };
    let r = bench::run(&tasks, o.repeats, backends, &mut make)?;
    if o.json {
        let mut v = serde_json::to_value(&r)?;
        // The keys of the older, IPC-only bench output, kept for scripts.
        if let (Some(a), Some(b)) = (r.get(PoolVia::Ipc, 1), r.get(PoolVia::Ipc, 2)) {
            v["iteration_s_1_worker"] = a.iteration_s.median.into();
            v["iteration_s_2_workers"] = b.iteration_s.median.into();
            v["steps_per_s_1_worker"] = a.steps_per_s.into();
            v["steps_per_s_2_workers"] = b.steps_per_s.into();
            v["scaling_2_over_1"] = r.scaling_ipc.median.into();
            v["simulated_steps"] = a.simulated_steps.into();
        }
        println!("{v}");
    } else {
        print!("{}", r.text(o.directions, o.episode_steps));
    }
    Ok(())
}
