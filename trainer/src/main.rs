//! `trainer`: rollouts, training and the paper's evaluations.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use policy_runtime::{Controller, PolicyFile};
use shared_types::config::SimConfig;
use shared_types::kinematics::RobotKinematics;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::{Scenario, Terrain};
use sim_server::Sim;
use std::path::PathBuf;
use trainer::ipc;

mod cli {
    pub mod bench;
    pub mod progress;
    pub mod reproduce;
}
use trainer::rollout::{run_episode, EpisodeSpec};

#[derive(Parser)]
#[command(
    name = "trainer",
    version,
    about = "quadsim's ARS trainer, rollouts and evaluations"
)]
struct Cli {
    /// Robot URDF file (default: the bundled quadsim_minimal robot).
    #[arg(long, global = true)]
    urdf: Option<PathBuf>,
    /// Simulation config, JSON (default: built-in; unknown fields are refused).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode of a policy and print what it did.
    Rollout {
        /// `zero` (θ = 0: the open-loop Bezier gait) or a policy file.
        #[arg(long, default_value = "zero")]
        policy: String,
        /// Observation space of the zero policy (a file carries its own).
        #[arg(long)]
        obs: Option<ObservationSpace>,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Control steps (100 per second).
        #[arg(long, default_value_t = 1000)]
        steps: u64,
        /// flat, slope, rough:HEIGHT_M or incline:DEG.
        #[arg(long, default_value = "flat")]
        terrain: Terrain,
        /// inproc: sim and controller here; ipc: a sim-server process, the controller here;
        /// runtime: a sim-server and a policy-runtime process. All three give the same hash.
        #[arg(long, value_enum, default_value = "inproc")]
        via: Via,
        /// How the sim-server waits for actions (--via ipc): event, spin or hybrid:US. The
        /// default spins 100 µs (the action follows the observation within microseconds when
        /// this side is awake), then blocks.
        #[arg(long, default_value = "hybrid:100")]
        wait: quadsim_ipc::WaitMode,
        /// How this process waits for observations (--via ipc): event, spin or hybrid:US. The
        /// default spins 400 µs, about one physics step, then blocks: one rollout is two
        /// processes on two cores, so neither steals the other's time.
        #[arg(long, default_value = "hybrid:400")]
        policy_wait: quadsim_ipc::WaitMode,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Train a policy with ARS (paper §IV). With no arguments: the imu-contacts policy on the
    /// 0.104 m heightfield, a short run (about 5 minutes on 2 cores).
    Train(TrainArgs),
    /// Run one of the paper's evaluations (§V) and print its table.
    Eval(EvalArgs),
    /// Re-run a recorded episode trace and confirm it is bit-identical.
    Replay {
        /// The trace file (written by `eval --trace`).
        file: PathBuf,
        /// Exit non-zero unless the replay is bit-identical.
        #[arg(long)]
        verify: bool,
        /// Also export the recorded trace as CSV to this file.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// Time one ARS iteration at the paper's size (16 directions × 2 rollouts × 5000 steps,
    /// plus the evaluation rollout) with 1 and with 2 workers, through sim-server processes
    /// (IPC) and in process, interleaved; reports the 1 → 2 worker scaling and the IPC cost.
    Bench {
        /// How the sim-servers wait for actions: event, spin or hybrid:US.
        #[arg(long, default_value = "hybrid:100")]
        sim_wait: quadsim_ipc::WaitMode,
        /// Which pools to time.
        #[arg(long, value_enum, default_value = "both")]
        via: BenchVia,
        /// Repeats of the four configurations (IPC 1, in-process 1, IPC 2, in-process 2).
        #[arg(long, default_value_t = 1)]
        repeats: usize,
        /// Directions (paper: 16).
        #[arg(long, default_value_t = 16)]
        directions: usize,
        /// Steps per episode (paper: 5000).
        #[arg(long, default_value_t = 5000)]
        episode_steps: u64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Train the three policies and run every evaluation on each, then write report.md with
    /// our tables beside the paper's (Tables I–IV), the figures, settings, seeds and wall time.
    Reproduce {
        /// About 5–20 minutes on 2 cores (the default).
        #[arg(long, conflicts_with = "full")]
        quick: bool,
        /// The paper's scale (many hours; see the README).
        #[arg(long)]
        full: bool,
        /// Output folder (default runs/reproduce-quick or runs/reproduce-full).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Rollout workers.
        #[arg(long, default_value_t = 2)]
        workers: usize,
        /// Base seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where rollouts run.
        #[arg(long, value_enum, default_value = "ipc")]
        via: PoolVia,
        /// Override the scale's ARS iterations per policy.
        #[arg(long)]
        iterations: Option<u64>,
        /// Override the scale's steps per training episode.
        #[arg(long)]
        episode_steps: Option<u64>,
        /// Override the scale's survival and adaptability episodes per policy.
        #[arg(long)]
        survival_episodes: Option<u64>,
        /// Override their step limit.
        #[arg(long)]
        survival_max_steps: Option<u64>,
    },
    /// Join the folders of a sharded evaluation (`eval --shard k/n --out DIR`) into the table an
    /// unsharded run prints.
    Merge {
        /// Shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Write the merged episodes and summary here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// Which pools `trainer bench` times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum BenchVia {
    /// sim-server processes over iceoryx2.
    Ipc,
    /// Threads of this process.
    Inproc,
    /// Both, interleaved.
    Both,
}

/// Where a batch of rollouts runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum PoolVia {
    /// `sim-server serve` processes over iceoryx2, one per worker.
    Ipc,
    /// Threads of this process, one sim each.
    Inproc,
}

/// The rollout backend a command asked for.
fn make_backend(
    via: PoolVia,
    setup: &trainer::pool::ControllerSetup,
    workers: usize,
    sim_args: Vec<std::ffi::OsString>,
    crash: Option<ipc::CrashInjection>,
) -> Result<Box<dyn trainer::pool::RolloutBackend>> {
    anyhow::ensure!(workers > 0, "--workers 0: at least 1 worker is needed");
    let inner: Box<dyn trainer::pool::RolloutBackend> = match via {
        PoolVia::Inproc => Box::new(trainer::pool::InProcessPool::new(setup, workers)?),
        PoolVia::Ipc => Box::new(ipc::IpcPool::new(setup, workers, sim_args, crash)?),
    };
    Ok(Box::new(ipc::StopAware(inner)))
}

#[derive(clap::Args)]
struct EvalArgs {
    /// Which experiment.
    experiment: trainer::eval::Experiment,
    /// `zero` or a policy file.
    #[arg(long, default_value = "zero")]
    policy: String,
    /// Observation space of the zero policy.
    #[arg(long)]
    obs: Option<ObservationSpace>,
    /// Episodes (default: the experiment's; see `eval --help`).
    #[arg(long)]
    episodes: Option<u64>,
    /// Step limit per episode (default: the experiment's).
    #[arg(long)]
    max_steps: Option<u64>,
    /// Rollout workers.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Where the rollouts run: ipc (sim-server processes, the default) or inproc (threads).
    #[arg(long, value_enum, default_value = "ipc")]
    via: PoolVia,
    /// Base seed of the episodes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Run only the episodes with index ≡ k (mod n).
    #[arg(long)]
    shard: Option<trainer::eval::Shard>,
    /// Write episodes.jsonl, summary.json and figures here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write every episode's full per-step trace (bincode) under OUT/traces.
    #[arg(long)]
    trace: bool,
    /// Do not run the open-loop gait (θ = 0) on the same episodes beside the policy (by
    /// default its row is in every table and figure, and its records in OUT/open-loop).
    #[arg(long)]
    no_open_loop: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// Observation space: imu, imu-force or imu-contacts.
    #[arg(long, default_value = "imu-contacts")]
    obs: ObservationSpace,
    /// ARS iterations (updates).
    #[arg(long, default_value_t = 20)]
    iterations: u64,
    /// Rollout workers (sim-server processes with --via ipc).
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Base seed: the run's result depends on it and the settings, not on --workers.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Control steps per training episode (paper: 5000 = 50 s; the default 2000 keeps the
    /// README's main job near 5 minutes).
    #[arg(long, default_value_t = 2000)]
    episode_steps: u64,
    /// Perturbation directions per iteration (paper: 16).
    #[arg(long, default_value_t = 16)]
    directions: usize,
    /// Directions kept for the update (paper: 16).
    #[arg(long, default_value_t = 16)]
    top_b: usize,
    /// Step size α (paper: 0.03).
    #[arg(long, default_value_t = 0.03)]
    step_size: f64,
    /// Exploration noise ν (paper: 0.05).
    #[arg(long, default_value_t = 0.05)]
    noise: f64,
    /// Training terrain: rough:HEIGHT_M (the paper's 0.104 m heightfield), blocks:HEIGHT_M
    /// (ref. [9]'s), flat, slope or incline:DEG.
    #[arg(long, default_value = "rough:0.104")]
    terrain: Terrain,
    /// Evaluation episodes per iteration, on fixed seeds; the curve and the best iteration
    /// use their mean.
    #[arg(long, default_value_t = 4)]
    eval_episodes: usize,
    /// How a rollout that fell is scored: hold-last (its missing steps score the fall step's
    /// reward) or per-step-run (the paper's: reward sum / steps run).
    #[arg(long, value_enum, default_value = "hold-last")]
    fall_scoring: trainer::ars::FallScoring,
    /// Do not randomize masses and friction between episodes.
    #[arg(long)]
    no_randomize: bool,
    /// Run folder (default: runs/<obs>-seed<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    resume: bool,
    /// Stop after this many completed iterations, as if killed (tests of --resume).
    #[arg(long, hide = true)]
    stop_after: Option<u64>,
    /// Where the rollouts run: ipc (sim-server processes, the default) or inproc (threads).
    #[arg(long, value_enum, default_value = "ipc")]
    via: PoolVia,
    /// Test-only: kill the sim-server running rollout attempt N (counted from 0) after
    /// --inject-crash-steps steps, once, to exercise the restart path.
    #[arg(long, hide = true)]
    inject_crash: Option<u64>,
    #[arg(long, hide = true, default_value_t = 20)]
    inject_crash_steps: u64,
    /// No progress bar; print one JSON summary.
    #[arg(long)]
    json: bool,
}

/// Where a rollout's sim and controller run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Via {
    /// Both in this process.
    Inproc,
    /// The sim in a `sim-server serve` process over iceoryx2, the controller here.
    Ipc,
    /// The sim in `sim-server serve`, the controller in `policy-runtime run`.
    Runtime,
}

/// The `--urdf` / `--config` arguments to hand to child processes.
fn sim_args(urdf: &Option<PathBuf>, config: &Option<PathBuf>) -> Vec<std::ffi::OsString> {
    let mut a = Vec::new();
    if let Some(u) = urdf {
        a.push("--urdf".into());
        a.push(u.clone().into_os_string());
    }
    if let Some(c) = config {
        a.push("--config".into());
        a.push(c.clone().into_os_string());
    }
    a
}

/// `--via runtime`: a sim-server and a policy-runtime process on one instance.
fn rollout_runtime(
    policy: &str,
    file: &PolicyFile,
    spec: &EpisodeSpec,
    urdf: &Option<PathBuf>,
    config: &Option<PathBuf>,
) -> Result<(trainer::rollout::EpisodeResult, f64)> {
    let instance = quadsim_ipc::owned_instance("runtime", std::process::id());
    let args = sim_args(urdf, config);
    let mut sim = ipc::spawn_sim_server(&instance, &args).context("starting sim-server")?;
    let mut runtime = std::process::Command::new(ipc::sibling_binary("policy-runtime"));
    runtime
        .args(&args)
        .args(["run", "--instance", &instance, "--policy", policy]);
    if policy == "zero" {
        runtime.args(["--obs", &file.observation_space.to_string()]);
    }
    let mut rt = ipc::spawn_guarded(runtime).context("starting policy-runtime")?;
    let mut client = quadsim_ipc::ControlClient::create(&instance)?;
    // Either child failing is reported with its exit status and its stderr, not as a timeout.
    let children = |sim: &mut ipc::ChildGuard, rt: &mut ipc::ChildGuard| {
        let mut s = String::new();
        for (name, c) in [("sim-server", sim), ("policy-runtime", rt)] {
            if let Some(st) = c.exited() {
                s += &format!("\n  {name} exited with {}", ipc::describe_status(st));
            }
            let tail = c.stderr.text();
            if !tail.is_empty() {
                s += &format!("\n  {name} stderr:{tail}");
            }
        }
        s
    };
    let started_wait = std::time::Instant::now();
    while !client.server_present() {
        if sim.exited().is_some() || started_wait.elapsed() > ipc::REQUEST_TIMEOUT {
            std::thread::sleep(std::time::Duration::from_millis(20));
            bail!(
                "sim-server did not serve instance `{instance}`{}",
                children(&mut sim, &mut rt)
            );
        }
        if let Some(sig) = quadsim_ipc::stop::stop_signal() {
            bail!("stopped by {}", quadsim_ipc::stop::signal_name(sig));
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let started = std::time::Instant::now();
    let r = match ipc::run_episode_runtime(&mut client, spec) {
        Ok(r) => r,
        Err(e) => {
            std::thread::sleep(std::time::Duration::from_millis(20));
            return Err(anyhow::anyhow!("{e}{}", children(&mut sim, &mut rt)));
        }
    };
    let episode_s = started.elapsed().as_secs_f64();
    let _ = client.request(
        &shared_types::wire::ControlRequest::shutdown(),
        std::time::Duration::from_secs(2),
    );
    drop(client);
    // Both children exit by themselves once the sim has shut down; reap them before anything
    // is killed, so they clean up their shared memory.
    let _ = sim.wait_timeout(std::time::Duration::from_secs(5));
    let _ = rt.wait_timeout(std::time::Duration::from_secs(5));
    Ok((r, episode_s))
}

/// The robot's URDF text, as stored in traces: the file's, or the bundled robot's.
fn robot_urdf_text(urdf: Option<&std::path::Path>) -> Result<String> {
    match urdf {
        Some(p) => shared_types::config::read_limited(p, 16 << 20)
            .with_context(|| format!("reading {}", p.display())),
        None => Ok(shared_types::robot::BUNDLED_URDF.to_string()),
    }
}

/// Loads `zero` or a policy file, checking the requested observation space against it.
fn load_policy(spec: &str, obs: Option<ObservationSpace>) -> Result<PolicyFile> {
    if spec == "zero" {
        return Ok(PolicyFile::zero(
            obs.unwrap_or(ObservationSpace::ImuContacts),
            Default::default(),
        ));
    }
    let path = PathBuf::from(spec);
    let file = PolicyFile::load(&path)?;
    if let Some(want) = obs {
        if want != file.observation_space {
            bail!(
                "{spec}: the policy uses observation space {} but --obs {want} was asked for",
                file.observation_space
            );
        }
    }
    Ok(file)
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
            eprintln!("Error: {e:?}");
            match quadsim_ipc::stop::stop_signal() {
                Some(sig) => std::process::ExitCode::from((128 + sig).clamp(0, 255) as u8),
                None => std::process::ExitCode::FAILURE,
            }
        }
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    quadsim_ipc::quiet_logging();
    ipc::remove_orphaned_instances();
    let desc = RobotDescription::load(cli.urdf.as_deref()).context("loading the robot")?;
    let cfg = SimConfig::load(cli.config.as_deref()).context("loading the config")?;
    match cli.command {
        Command::Rollout {
            policy,
            obs,
            seed,
            steps,
            terrain,
            via,
            wait,
            policy_wait,
            json,
        } => {
            anyhow::ensure!(steps > 0, "--steps 0: an episode needs at least 1 step");
            let file = load_policy(&policy, obs)?;
            let spec = EpisodeSpec {
                scenario: Scenario::on(terrain),
                seed,
                horizon_steps: steps,
                stop_at_distance_m: None,
            };
            let kin = RobotKinematics::from_description(&desc);
            let mut controller = Controller::new(
                &kin,
                file.to_policy(&policy)?,
                file.gait.clone(),
                cfg.control_dt_s,
            )?;
            // Each path times its episode alone (reset to end): process start-up is not a step.
            let (r, wall_s) = match via {
                Via::Inproc => {
                    let mut sim = Sim::new(desc, cfg)?;
                    let started = std::time::Instant::now();
                    let r = run_episode(&mut sim, &mut controller, &spec, |_, _| {})?;
                    (r, started.elapsed().as_secs_f64())
                }
                Via::Ipc => {
                    let instance = quadsim_ipc::owned_instance("rollout", std::process::id());
                    let mut args = sim_args(&cli.urdf, &cli.config);
                    args.extend(["--wait".into(), wait.to_string().into()]);
                    let mut w =
                        ipc::SimWorker::start(&instance, &args).map_err(anyhow::Error::msg)?;
                    let started = std::time::Instant::now();
                    let r = ipc::run_episode_ipc(
                        &mut w.side,
                        &mut controller,
                        &spec,
                        policy_wait,
                        |_, _| {},
                        None,
                    )?;
                    let wall = started.elapsed().as_secs_f64();
                    w.shutdown();
                    (r, wall)
                }
                Via::Runtime => rollout_runtime(&policy, &file, &spec, &cli.urdf, &cli.config)?,
            };
            if json {
                let mut v = r.to_json();
                v["via"] = format!("{via:?}").to_lowercase().into();
                v["wall_s"] = wall_s.into();
                v["steps_per_s"] = (r.steps as f64 / wall_s.max(1e-9)).into();
                println!("{v}");
            } else {
                println!(
                    "{policy} ({}) on {terrain}, seed {seed}, via {}: {} steps, {:.3} m forward, {:.3} m sideways, fallen {}, return/step {:.4}, state hash {}",
                    file.observation_space,
                    format!("{via:?}").to_lowercase(),
                    r.steps,
                    r.distance_m,
                    r.lateral_m,
                    r.fallen,
                    r.return_per_step,
                    shared_types::hash::hex(r.state_hash)
                );
            }
        }
        Command::Train(args) => train(args, desc, cfg, cli.urdf.as_deref(), &cli.config)?,
        Command::Eval(args) => eval(args, desc, cfg, cli.urdf.as_deref(), &cli.config)?,
        Command::Replay { file, verify, csv } => {
            // The trace stores the robot and config it ran with; other ones would be ignored.
            if let Some(flag) = [("--urdf", &cli.urdf), ("--config", &cli.config)]
                .iter()
                .find_map(|(f, v)| v.as_ref().map(|_| *f))
            {
                bail!(
                    "replay: {flag} is not used: a trace is re-run with the robot and config \
                     stored in it (see `trainer replay --help`); drop {flag}"
                );
            }
            let name = file.display().to_string();
            let t = trainer::trace::load(&file)?;
            if let Some(out) = csv {
                trainer::checkpoint::write_atomic(&out, trainer::trace::to_csv(&t).as_bytes())?;
                println!("wrote {} steps to {}", t.steps.len(), out.display());
            }
            let r = trainer::trace::replay(&t, &name)?;
            println!("{name}: {}", trainer::trace::describe(&r));
            if verify && !r.identical() {
                bail!("{name}: replay is not bit-identical");
            }
        }
        Command::Bench {
            sim_wait,
            via,
            repeats,
            directions,
            episode_steps,
            json,
        } => bench(
            desc,
            cfg,
            &cli.urdf,
            &cli.config,
            BenchOptions {
                sim_wait,
                via,
                repeats,
                directions,
                episode_steps,
                json,
            },
        )?,
        Command::Reproduce {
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
        } => {
            let mut scale = if full {
                cli::reproduce::Scale::full()
            } else {
                cli::reproduce::Scale::quick()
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
            let out =
                out.unwrap_or_else(|| PathBuf::from(format!("runs/reproduce-{}", scale.name)));
            let robot_urdf = robot_urdf_text(cli.urdf.as_deref())?;
            let args = sim_args(&cli.urdf, &cli.config);
            let mut backend = |setup: &trainer::pool::ControllerSetup| {
                make_backend(via, setup, workers, args.clone(), None)
            };
            let started = std::time::Instant::now();
            let mut log = |line: &str| {
                eprintln!(
                    "[{:>6.1} min] {line}",
                    started.elapsed().as_secs_f64() / 60.0
                )
            };
            let path = cli::reproduce::run(cli::reproduce::ReproduceInputs {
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
        }
        Command::Merge { dirs, out, json } => {
            let refs: Vec<&std::path::Path> = dirs.iter().map(|d| d.as_path()).collect();
            let report = trainer::eval::merge(&refs)?;
            if let Some(out) = out {
                trainer::eval::write(&report, &out)?;
            }
            print_summary(&report, json);
        }
    }
    Ok(())
}

struct BenchOptions {
    sim_wait: quadsim_ipc::WaitMode,
    via: BenchVia,
    repeats: usize,
    directions: usize,
    episode_steps: u64,
    json: bool,
}

/// `trainer bench`: one iteration's batch, timed, with 1 and 2 workers (see `cli::bench`).
fn bench(
    desc: RobotDescription,
    cfg: SimConfig,
    urdf: &Option<PathBuf>,
    config: &Option<PathBuf>,
    o: BenchOptions,
) -> Result<()> {
    use cli::bench::Backend;
    use trainer::ars::ArsConfig;
    use trainer::pool::ControllerSetup;
    use trainer::train::{self, TrainPlan, TrainState};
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
    let setup = ControllerSetup {
        robot: desc,
        sim: cfg,
        obs: plan.ars.obs,
        gait: plan.gait.clone(),
    };
    let backends: &[Backend] = match o.via {
        BenchVia::Ipc => &[Backend::Ipc],
        BenchVia::Inproc => &[Backend::Inproc],
        BenchVia::Both => &[Backend::Ipc, Backend::Inproc],
    };
    let mut make = |backend: Backend, workers: usize| {
        let mut args = sim_args(urdf, config);
        args.extend(["--wait".into(), o.sim_wait.to_string().into()]);
        let via = match backend {
            Backend::Ipc => PoolVia::Ipc,
            Backend::Inproc => PoolVia::Inproc,
        };
        make_backend(via, &setup, workers, args, None)
    };
    let r = cli::bench::run(&tasks, o.repeats, backends, &mut make)?;
    if o.json {
        let mut v = serde_json::to_value(&r)?;
        // The keys of the IPC-only bench before issue 10, kept for scripts.
        if let (Some(a), Some(b)) = (r.get(Backend::Ipc, 1), r.get(Backend::Ipc, 2)) {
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

fn print_summary(report: &trainer::eval::EvalReport, json: bool) {
    let v = trainer::eval::summary_json(report);
    if json {
        println!("{v}");
    } else {
        println!("{}", trainer::report::summary_text(report));
    }
}

fn eval(
    args: EvalArgs,
    desc: RobotDescription,
    cfg: SimConfig,
    urdf: Option<&std::path::Path>,
    config: &Option<PathBuf>,
) -> Result<()> {
    use trainer::eval::{self, EvalInputs, EvalPlan};
    use trainer::pool::ControllerSetup;
    anyhow::ensure!(
        args.episodes != Some(0),
        "--episodes 0: at least 1 episode is needed"
    );
    anyhow::ensure!(
        args.max_steps != Some(0),
        "--max-steps 0: an episode needs at least 1 step"
    );
    anyhow::ensure!(args.workers > 0, "--workers 0: at least 1 worker is needed");
    let file = load_policy(&args.policy, args.obs)?;
    let policy_json = file.to_json_string()?;
    let exp = args.experiment;
    let plan = EvalPlan {
        experiment: exp,
        episodes: args.episodes.unwrap_or(exp.default_episodes()),
        max_steps: args.max_steps.unwrap_or(exp.default_max_steps()),
        seed: args.seed,
        policy_hash: shared_types::hash::hex(trainer::trace::text_hash(&policy_json)),
        config_hash: eval::config_hash(&cfg),
    };
    let robot_urdf = robot_urdf_text(urdf)?;
    let trace_dir = if args.trace {
        let out = args
            .out
            .as_ref()
            .context("--trace needs --out DIR (the traces go to DIR/traces)")?;
        let d = out.join("traces");
        std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
        Some(d)
    } else {
        None
    };
    let setup = ControllerSetup {
        robot: desc,
        sim: cfg.clone(),
        obs: file.observation_space,
        gait: file.gait.clone(),
    };
    let mut backend = make_backend(
        args.via,
        &setup,
        args.workers,
        sim_args(&urdf.map(PathBuf::from), config),
        None,
    )?;
    let inputs = EvalInputs {
        plan,
        policy: &file,
        policy_json: &policy_json,
        sim: &cfg,
        robot_urdf: &robot_urdf,
        robot_source: &setup.robot.source,
        shard: args.shard,
        trace_dir: trace_dir.as_deref(),
    };
    let episodes = eval::episode_indices(&inputs).len();
    let report = {
        let p = cli::progress::EpisodeProgress::new(
            &format!("{} policy", exp.name()),
            episodes,
            args.json,
        );
        eval::run(backend.as_mut(), &inputs, &|n| p.finished(n))?
    };
    // The open-loop gait (θ = 0, the same gait) on the same episodes: what the policy adds.
    let open_loop = if args.no_open_loop || file.is_open_loop() {
        None
    } else {
        let ol = file.open_loop();
        let ol_json = ol.to_json_string()?;
        let ol_inputs = EvalInputs {
            plan: EvalPlan {
                policy_hash: shared_types::hash::hex(trainer::trace::text_hash(&ol_json)),
                ..inputs.plan.clone()
            },
            policy: &ol,
            policy_json: &ol_json,
            trace_dir: None,
            ..inputs
        };
        let p = cli::progress::EpisodeProgress::new(
            &format!("{} open loop", exp.name()),
            episodes,
            args.json,
        );
        Some(eval::run(backend.as_mut(), &ol_inputs, &|n| p.finished(n))?)
    };
    let mut runs: Vec<(&str, &trainer::eval::EvalReport)> = vec![("policy", &report)];
    if let Some(ol) = &open_loop {
        runs.push(("open loop", ol));
    }
    if let Some(out) = &args.out {
        eval::write(&report, out)?;
        if let Some(ol) = &open_loop {
            eval::write(ol, &out.join("open-loop"))?;
        }
        trainer::report::figures(&runs, out)?;
    }
    if args.json {
        let mut v = trainer::eval::summary_json(&report);
        if let Some(ol) = &open_loop {
            v["open_loop"] = trainer::eval::summary_json(ol);
        }
        println!("{v}");
    } else {
        println!("{}", trainer::report::summary_text_of(&runs));
    }
    Ok(())
}

fn train(
    args: TrainArgs,
    desc: RobotDescription,
    cfg: SimConfig,
    urdf: Option<&std::path::Path>,
    config: &Option<PathBuf>,
) -> Result<()> {
    use indicatif::{ProgressBar, ProgressStyle};
    use trainer::ars::ArsConfig;
    use trainer::pool::ControllerSetup;
    use trainer::train::{self, TrainPlan};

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
    let setup = ControllerSetup {
        robot: desc,
        sim: cfg,
        obs: plan.ars.obs,
        gait: plan.gait.clone(),
    };
    let crash = args.inject_crash.map(|at| ipc::CrashInjection {
        at,
        after_steps: args.inject_crash_steps,
    });
    let mut backend = make_backend(
        args.via,
        &setup,
        args.workers,
        sim_args(&urdf.map(PathBuf::from), config),
        crash,
    )?;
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
                    p.done,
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
        trainer::report::training_figures(&[(&label, &state.curve)], &folder.dir, "curve")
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
                "theta_hash": shared_types::hash::hex({
                    let mut h = shared_types::hash::StateHasher::new();
                    h.bytes(&train::theta_bytes(&state.theta));
                    h.finish()
                }),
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
