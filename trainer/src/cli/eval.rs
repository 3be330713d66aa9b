//! `trainer eval`: one of the paper's evaluations, with the open-loop gait beside the policy.

use anyhow::{Context, Result};
use evaluation::eval::{self, EvalInputs, EvalPlan, EvalReport, EvalSummary, PushRelease};
use evaluation::progress::EpisodeProgress;
use policy_runtime::PolicyFile;
use rollouts::backend::{make_backend, PoolVia};
use rollouts::pool::ControllerSetup;
use shared_types::cli::{CommonArgs, FrictionRange};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::Terrain;
use std::path::PathBuf;

/// `trainer eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Which experiment.
    pub experiment: evaluation::eval::Experiment,
    /// `zero` or a policy file.
    #[arg(long, default_value = "zero")]
    pub policy: String,
    /// Observation space of the zero policy.
    #[arg(long)]
    pub obs: Option<ObservationSpace>,
    /// Episodes (default: survival and adapt 20, slope 50, flat and push 1, sweep 48, i.e. 8
    /// per terrain height).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Step limit per episode (default: survival and adapt 50000, slope 6000, flat 1000,
    /// push 800, sweep 3000).
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Rollout workers.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Where the rollouts run: ipc (sim-server processes, the default) or inproc (threads).
    #[arg(long, value_enum, default_value = "ipc")]
    pub via: PoolVia,
    /// Base seed of the episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Survival and adapt only: the terrain instead of rough:0.104 (adapt: at 0.128/0.104 its
    /// height); on ref9 an episode ends at the patch's edge instead of at 100 m.
    #[arg(long, help = Terrain::help("Survival's terrain (survival and adapt only)"))]
    pub terrain: Option<Terrain>,
    /// Randomize masses (×[0.8, 1.2]) and ground friction per episode, drawn from the episode
    /// seed (so still paired), in every experiment; friction from --friction-range.
    #[arg(long)]
    pub randomize_dynamics: bool,
    /// With --randomize-dynamics: the friction range LOW,HIGH (ref. [9]: 0.8,1.5).
    #[arg(long, default_value = "0.6,1.0", requires = "randomize_dynamics")]
    pub friction_range: FrictionRange,
    /// Push only: release the ball at 3 s from −y (fixed, the paper's), at a time drawn in
    /// the policy's gait cycle after 3 s from a side drawn from the episode seed (drawn), or
    /// not at all (withheld: the no-ball twin of a drawn run, on the same seeds).
    #[arg(long, value_enum, default_value = "fixed")]
    pub push_release: PushReleaseArg,
    /// Run only the episodes with index ≡ k (mod n).
    #[arg(long)]
    pub shard: Option<evaluation::eval::Shard>,
    /// Write episodes.jsonl, summary.json and figures here. The folder is locked for the
    /// run; one that holds another evaluation's records is refused (see --force).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With --out: replace the evaluation already in the folder (its records, open-loop/,
    /// traces/ and figures are removed first).
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Also write every episode's full per-step trace (bincode) under OUT/traces.
    #[arg(long)]
    pub trace: bool,
    /// With --trace: also write a Rerun recording of every traced episode into this folder
    /// (`<trace name>.rrd`; needs a trainer built with `--features rerun`).
    #[arg(long, value_name = "DIR")]
    pub rerun: Option<PathBuf>,
    /// Do not run the open-loop gait (θ = 0) on the same episodes beside the policy (by
    /// default its row is in every table and figure, and its records in OUT/open-loop).
    #[arg(long)]
    pub no_open_loop: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `--push-release`: [`PushRelease`] without its numbers (the cycle is the policy's gait's).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PushReleaseArg {
    /// At 3 s, from −y.
    Fixed,
    /// Drawn in one gait cycle after 3 s, from a drawn side.
    Drawn,
    /// No ball.
    Withheld,
}

/// What an evaluation writes into its `--out` folder, beside the figures (`*.png`, `*.svg`).
const EVAL_OUTPUTS: [&str; 4] = ["episodes.jsonl", "summary.json", "open-loop", "traces"];

/// Locks `out` for this evaluation (creating it), and refuses it when it holds another
/// evaluation's records, unless `force`, which removes them: records of two runs never mix.
fn claim_out(out: &std::path::Path, force: bool) -> Result<ars::lock::RunLock> {
    std::fs::create_dir_all(out).with_context(|| format!("creating --out {}", out.display()))?;
    let lock = ars::lock::RunLock::acquire(out)?;
    let found: Vec<String> = std::fs::read_dir(out)
        .with_context(|| format!("reading --out {}", out.display()))?
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_owned))
        .filter(|n| EVAL_OUTPUTS.contains(&n.as_str()))
        .collect();
    if found.is_empty() {
        return Ok(lock);
    }
    anyhow::ensure!(
        force,
        "--out {}: holds another evaluation ({}); add --force to replace it, or choose another \
         --out",
        out.display(),
        found.join(", ")
    );
    for entry in std::fs::read_dir(out)?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let figure = name.ends_with(".png") || name.ends_with(".svg");
        if !(EVAL_OUTPUTS.contains(&name.as_str()) || figure) {
            continue;
        }
        let p = entry.path();
        let removed = if entry.file_type().is_ok_and(|t| t.is_dir()) {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        removed.with_context(|| format!("--force: removing {}", p.display()))?;
    }
    Ok(lock)
}

/// The `--json` line: the summary, with the open loop's under `open_loop`.
fn summary_json(report: &EvalReport, open_loop: Option<&EvalReport>) -> String {
    /// The summary with the open loop's beside it.
    #[derive(serde::Serialize)]
    struct WithOpenLoop {
        #[serde(flatten)]
        summary: EvalSummary,
        #[serde(skip_serializing_if = "Option::is_none")]
        open_loop: Option<EvalSummary>,
    }
    serde_json::to_string(&WithOpenLoop {
        summary: EvalSummary::of(report),
        open_loop: open_loop.map(EvalSummary::of),
    })
    .unwrap_or_default()
}

/// Prints an evaluation's summary: its table, or one JSON object.
pub fn print_summary(report: &evaluation::eval::EvalReport, json: bool) {
    if json {
        println!("{}", summary_json(report, None));
    } else {
        println!("{}", evaluation::report::summary_text(report));
    }
}

/// One recording per traced episode, made from the trace file `eval::run` wrote.
fn write_recordings(report: &EvalReport, dir: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = 0;
    for trace_file in report
        .records
        .iter()
        .filter_map(|r| r.trace_file.as_deref())
    {
        let path = std::path::Path::new(trace_file);
        let t = rollouts::trace::load(path)?;
        let stem = path.file_stem().unwrap_or_default().to_string_lossy();
        let out = dir.join(format!("{stem}.rrd"));
        evaluation::recording::write(&t, trace_file, &format!("trace `{trace_file}`"), &out)
            .with_context(|| format!("writing the recording {}", out.display()))?;
        written += 1;
    }
    eprintln!("wrote {written} recordings to {}", dir.display());
    Ok(())
}

/// Runs the evaluation (and the open loop beside it), writes its folder, prints its table.
pub fn run(
    args: EvalArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    anyhow::ensure!(
        args.episodes != Some(0),
        "--episodes 0: at least 1 episode is needed"
    );
    anyhow::ensure!(
        args.max_steps != Some(0),
        "--max-steps 0: an episode needs at least 1 step"
    );
    anyhow::ensure!(args.workers > 0, "--workers 0: at least 1 worker is needed");
    if let Some(dir) = &args.rerun {
        evaluation::recording::ensure_available(dir)?;
        anyhow::ensure!(
            args.trace,
            "--rerun {}: recordings are made from the episodes' traces; add --trace",
            dir.display()
        );
    }
    if let Some(t) = args.terrain {
        args.experiment
            .check_terrain(t)
            .map_err(anyhow::Error::msg)?;
    }
    let file = PolicyFile::from_spec(&args.policy, args.obs)?;
    let policy_json = file.to_json_string()?;
    // Held until the folder is written: a second evaluation into it is refused meanwhile.
    let _out_lock = match &args.out {
        Some(out) => Some(claim_out(out, args.force)?),
        None => None,
    };
    let exp = args.experiment;
    let plan = EvalPlan {
        experiment: exp,
        episodes: args.episodes.unwrap_or(exp.default_episodes()),
        max_steps: args.max_steps.unwrap_or(exp.default_max_steps()),
        seed: args.seed,
        policy_hash: shared_types::hash::hex(shared_types::hash::of_bytes(policy_json.as_bytes())),
        config_hash: cfg.hash_hex(),
        control_dt_s: cfg.control_dt_s,
        terrain: args.terrain,
        dynamics: args
            .randomize_dynamics
            .then_some(args.friction_range.dynamics()),
        push: match args.push_release {
            PushReleaseArg::Fixed => PushRelease::Fixed,
            PushReleaseArg::Drawn => PushRelease::Drawn {
                cycle_s: file.gait.cycle_period_s(),
            },
            PushReleaseArg::Withheld => PushRelease::Withheld,
        },
    };
    let robot_urdf = common.robot_urdf_text()?;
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
        scaling: file.action_scaling.clone(),
    };
    let mut backend = make_backend(args.via, &setup, args.workers, common.child_args(), None)?;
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
        let p = EpisodeProgress::new(&format!("{} policy", exp.name()), episodes, args.json);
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
                policy_hash: shared_types::hash::hex(shared_types::hash::of_bytes(
                    ol_json.as_bytes(),
                )),
                ..inputs.plan.clone()
            },
            policy: &ol,
            policy_json: &ol_json,
            trace_dir: None,
            ..inputs
        };
        let p = EpisodeProgress::new(&format!("{} open loop", exp.name()), episodes, args.json);
        Some(eval::run(backend.as_mut(), &ol_inputs, &|n| p.finished(n))?)
    };
    let mut runs: Vec<(&str, &evaluation::eval::EvalReport)> = vec![("policy", &report)];
    if let Some(ol) = &open_loop {
        runs.push(("open loop", ol));
    }
    if let Some(dir) = &args.rerun {
        write_recordings(&report, dir)?;
    }
    if let Some(out) = &args.out {
        eval::write(&report, out)?;
        if let Some(ol) = &open_loop {
            eval::write(ol, &out.join("open-loop"))?;
        }
        evaluation::report::figures(&runs, out)?;
    }
    if args.json {
        println!("{}", summary_json(&report, open_loop.as_ref()));
    } else {
        println!("{}", evaluation::report::summary_text_of(&runs));
    }
    Ok(())
}
