//! `trainer rollout`: one episode of a policy, in process, over IPC or through a policy-runtime
//! process; all three give the same state hash.

use anyhow::{bail, Context, Result};
use policy_runtime::PolicyFile;
use rollouts::ipc_link::{IpcLink, REQUEST_TIMEOUT};
use rollouts::pool::{Record, Recorder};
use rollouts::rollout::{run_episode, EpisodeResult, EpisodeSpec};
use rollouts::runtime::run_episode_runtime;
use rollouts::supervise::{self, SimWorker};
use shared_types::cli::CommonArgs;
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::{Scenario, Terrain};
use sim_server::Sim;
use std::path::PathBuf;

/// `trainer rollout`.
#[derive(clap::Args)]
pub struct RolloutArgs {
    /// `zero` (θ = 0: the open-loop Bezier gait) or a policy file.
    #[arg(long, default_value = "zero")]
    pub policy: String,
    /// Observation space of the zero policy (a file carries its own).
    #[arg(long)]
    pub obs: Option<ObservationSpace>,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Control steps, one per the config's `control_dt_s` (0.01 s by default).
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    // The help text lists the spellings from `shared_types::scenario::TERRAIN_SPELLINGS`.
    #[arg(long, default_value = "flat", help = Terrain::help("Terrain"))]
    pub terrain: Terrain,
    /// inproc: sim and controller here; ipc: a sim-server process, the controller here;
    /// runtime: a sim-server and a policy-runtime process. All three give the same hash.
    #[arg(long, value_enum, default_value = "inproc")]
    pub via: Via,
    /// How the sim-server waits for actions (--via ipc): event, spin or hybrid:US. The
    /// default spins 100 µs (the action follows the observation within microseconds when
    /// this side is awake), then blocks.
    #[arg(long, default_value = "hybrid:100")]
    pub wait: quadsim_ipc::WaitMode,
    /// How this process waits for observations (--via ipc): event, spin or hybrid:US. The
    /// default spins 400 µs, about one physics step, then blocks: one rollout is two
    /// processes on two cores, so neither steals the other's time.
    #[arg(long, default_value = "hybrid:400")]
    pub policy_wait: quadsim_ipc::WaitMode,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also write a Rerun recording of the episode to this .rrd file (--via inproc or ipc;
    /// needs a trainer built with `--features rerun`; view with `rerun FILE.rrd`).
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
}

/// Where a rollout's sim and controller run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Via {
    /// Both in this process.
    Inproc,
    /// The sim in a `sim-server serve` process over iceoryx2, the controller here.
    Ipc,
    /// The sim in `sim-server serve`, the controller in `policy-runtime run`.
    Runtime,
}

/// Runs the episode and prints what it did.
pub fn run(
    args: RolloutArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    let RolloutArgs {
        policy,
        obs,
        seed,
        steps,
        terrain,
        via,
        wait,
        policy_wait,
        json,
        rerun,
    } = args;
    shared_types::cli::episode_steps("--steps", steps)?;
    if let Some(out) = &rerun {
        evaluation::recording::ensure_available(out)?;
        anyhow::ensure!(
            via != Via::Runtime,
            "--rerun with --via runtime: the samples stay in the sim-server and policy-runtime \
             processes; use --via inproc or --via ipc (the same episode, bit for bit)"
        );
    }
    // Every step's sample and targets when a recording is asked for (the same steps a trace
    // holds); nothing otherwise.
    let record = if rerun.is_some() {
        Record::Trace
    } else {
        Record::Nothing
    };
    let mut recorded = Recorder::default();
    let file = PolicyFile::from_spec(&policy, obs)?;
    let spec = EpisodeSpec {
        scenario: Scenario::on(terrain),
        seed,
        horizon_steps: steps,
        stop_at_distance_m: None,
    };
    let kin = shared_types::kinematics::from_description(&desc);
    let mut controller = file.controller(&policy, &kin, cfg.control_dt_s)?;
    let robot_source = desc.source.clone();
    let sim_cfg = cfg.clone();
    // Each path times its episode alone (reset to end): process start-up is not a step.
    let (r, wall_s) = match via {
        Via::Inproc => {
            let mut sim = Sim::new(desc, cfg)?;
            let started = std::time::Instant::now();
            let r = run_episode(
                &mut rollouts::rollout::StopOnSignal(&mut sim),
                &mut controller,
                &spec,
                |s, q| recorded.push(record, s, q),
            )?;
            (r, started.elapsed().as_secs_f64())
        }
        Via::Ipc => {
            let instance = quadsim_ipc::shm::claim_owned_instance("rollout", std::process::id());
            let mut args = common.child_args();
            args.extend(["--wait".into(), wait.to_string().into()]);
            let mut w = SimWorker::start(&instance, &args).map_err(anyhow::Error::msg)?;
            let started = std::time::Instant::now();
            let mut link = IpcLink::new(&mut w.side, policy_wait);
            let r = run_episode(&mut link, &mut controller, &spec, |s, q| {
                recorded.push(record, s, q)
            })?;
            let wall = started.elapsed().as_secs_f64();
            w.shutdown();
            (r, wall)
        }
        Via::Runtime => rollout_runtime(&policy, &file, &spec, common)?,
    };
    if let Some(out) = &rerun {
        let trace = rollouts::trace::Trace {
            header: rollouts::trace::TraceHeader::of_episode(
                &file.to_json_string()?,
                spec,
                &sim_cfg,
                &common.robot_urdf_text()?,
                &robot_source,
                r.state_hash,
            ),
            steps: recorded.steps,
            result: r,
        };
        let what = format!(
            "`trainer rollout --policy {policy} --terrain {terrain} --seed {seed} --steps {steps}`"
        );
        let n = evaluation::recording::write(&trace, "rollout", &what, out)
            .with_context(|| format!("writing the recording {}", out.display()))?;
        // On stderr, so that --json's stdout stays one JSON object.
        eprintln!("wrote {n} steps to {}", out.display());
    }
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
    Ok(())
}

/// `--via runtime`: a sim-server and a policy-runtime process on one instance.
fn rollout_runtime(
    policy: &str,
    file: &PolicyFile,
    spec: &EpisodeSpec,
    common: &CommonArgs,
) -> Result<(EpisodeResult, f64)> {
    let instance = quadsim_ipc::shm::claim_owned_instance("runtime", std::process::id());
    let args = common.child_args();
    let mut sim = supervise::spawn_sim_server(&instance, &args).context("starting sim-server")?;
    let mut runtime = std::process::Command::new(supervise::sibling_binary("policy-runtime"));
    runtime
        .args(&args)
        .args(["run", "--instance", &instance, "--policy", policy]);
    if policy == "zero" {
        runtime.args(["--obs", &file.observation_space.to_string()]);
    }
    let mut rt = supervise::spawn_guarded(runtime).context("starting policy-runtime")?;
    let mut client = quadsim_ipc::ControlClient::create(&instance)?;
    // Either child failing is reported with its exit status and its stderr, not as a timeout.
    let children = |sim: &mut supervise::ChildGuard, rt: &mut supervise::ChildGuard| {
        let mut s = String::new();
        for (name, c) in [("sim-server", sim), ("policy-runtime", rt)] {
            if let Some(st) = c.exited() {
                s += &format!("\n  {name} exited with {}", supervise::describe_status(st));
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
        if sim.exited().is_some() || started_wait.elapsed() > REQUEST_TIMEOUT {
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
    let r = match run_episode_runtime(&mut client, spec) {
        Ok(r) => r,
        Err(e) => {
            std::thread::sleep(std::time::Duration::from_millis(20));
            // The controller refusing to act (a non-finite action, a refused sample) is why the
            // sim then ends the episode for want of an action: say that first.
            let cause = rt
                .stderr
                .last_starting_with("policy-runtime: episode ")
                .map(|l| format!("the controller gave no action (episode {l}), so: "))
                .unwrap_or_default();
            return Err(anyhow::anyhow!("{cause}{e}{}", children(&mut sim, &mut rt)));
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
