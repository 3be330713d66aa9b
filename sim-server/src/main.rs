//! `sim-server`: the quadruped's world as a command.
//!
//! - `stand`: the GRF verification of paper Tables I–II; `stand --walk`: the walking GRF check.
//! - `bench`: single-thread control steps per second (physics + sensors), interleaved
//!   comparisons, and instructions per step under callgrind.
//! - `serve`: the long-running shared-memory service (see `serve` module docs).

use anyhow::{Context, Result};
use clap::Subcommand;
use shared_types::cli::{Cli, CommonArgs};
use shared_types::config::SimConfig;
use shared_types::scenario::{Scenario, Terrain};
use sim_server::{bench, callgrind, stand, walk, Sim};
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
enum Command {
    /// Drop the robot, let it settle, and print the per-foot GRFs like the paper's Table I/II.
    /// With --walk: the walking GRF check instead (open-loop gait on flat ground; RMS of the
    /// foot-joint reading minus the contact truth, base frame, as % of the weight).
    Stand {
        /// Tilt the ground by DEG about the y axis (the robot faces uphill).
        #[arg(long, default_value_t = 0.0, conflicts_with = "walk")]
        incline: f64,
        /// How long to stand (s, default 3; forces are averaged over the last 0.5 s), or to
        /// walk with --walk (default 10 s = 1000 control steps).
        #[arg(long)]
        seconds: Option<f64>,
        /// Walk the open-loop gait (θ = 0) instead of standing.
        #[arg(long)]
        walk: bool,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Measure control steps per second (physics + sensors) on flat ground, then on the
    /// 0.104 m heightfield, with gait-like joint targets.
    Bench {
        /// Control steps per terrain.
        #[arg(long, default_value_t = 5000)]
        steps: u64,
        /// Run only this terrain, untimed (what the --callgrind children run).
        #[arg(long)]
        only: Option<Terrain>,
        /// Also count instructions per control step: re-run this binary under valgrind's
        /// callgrind for two step counts per terrain and subtract (needs valgrind).
        #[arg(long)]
        callgrind: bool,
        /// The two step counts --callgrind subtracts.
        #[arg(long, value_delimiter = ',', num_args = 2, default_values_t = [100u64, 300])]
        callgrind_steps: Vec<u64>,
        /// Hold the callgrind count to this committed reference (implies --callgrind): exit 1
        /// when the mean instructions per step exceed this build profile's entry by more
        /// than --max-growth. CI runs it on the test build with
        /// `sim-server/callgrind-reference.json`.
        #[arg(long)]
        reference: Option<PathBuf>,
        /// The growth --reference allows, in percent.
        #[arg(long, default_value_t = 3.0, value_parser = parse_growth_percent)]
        max_growth_percent: f64,
        /// Write this run's count into --reference as this build profile's entry (after a
        /// change that is meant to move it), instead of checking against it.
        #[arg(long, requires = "reference")]
        update_reference: bool,
        /// Compare against this config (B; A is --config or the default): timings interleaved
        /// A B A B …, each ratio B/A reported as median and spread.
        #[arg(long)]
        compare: Option<PathBuf>,
        /// Timed runs per terrain (pairs with --compare).
        #[arg(long, default_value_t = 1)]
        repeats: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Serve episodes over iceoryx2 shared memory until a shutdown request (see the library's
    /// `serve` module): control requests reset / stats / shutdown; one observation sample per
    /// control step on quadsim/<instance>/observation, actions on quadsim/<instance>/action.
    /// With --episodes N it runs N episodes by itself (no control client needed) and exits.
    ///
    /// SIGINT / SIGTERM: the episode in hand is abandoned, the instance's shared memory is
    /// removed and the server exits 0; a second signal exits at once (130 / 143).
    ///
    /// Exit codes: 0 after a shutdown request, a stop signal or the last --episodes episode;
    /// 1 on an error (e.g. the instance is already served; the message names the pid).
    Serve {
        /// Instance name: every service name carries it, so instances never meet.
        #[arg(long)]
        instance: String,
        /// lockstep: step when the step's action arrives (deterministic); realtime: wall clock.
        #[arg(long, value_enum, default_value = "lockstep")]
        mode: sim_server::serve::Pacing,
        /// Realtime control rate (Hz). Default: one step per the config's `control_dt_s`
        /// (100 Hz by default), so sim time keeps pace with the wall clock; another rate runs
        /// the sim faster or slower than real time.
        #[arg(long)]
        rate_hz: Option<f64>,
        /// Lockstep: seconds without an action before the peer counts as lost.
        #[arg(long, default_value_t = 5.0)]
        peer_timeout_s: f64,
        /// event: block on iceoryx2 events; spin: busy-poll (needs a free core); hybrid:US:
        /// busy-poll that many microseconds, then block on the event; futex, futex:US: the same
        /// on the instance's futex word, no socket. The default, hybrid:100, catches an awake
        /// policy's answer without a sleep and wake-up (measured: one trainer worker 37.5 →
        /// 31.8 s per paper-sized iteration) and costs at most 100 µs per step; the trainer's
        /// pool passes its own (futex).
        #[arg(long, default_value = "hybrid:100")]
        wait: quadsim_ipc::WaitMode,
        /// Self-driving: run this many episodes without control requests, each as soon as a
        /// policy side (e.g. `policy-runtime run`) is attached, then exit.
        #[arg(long)]
        episodes: Option<u64>,
        // The help text lists the spellings from `shared_types::scenario::TERRAIN_SPELLINGS`.
        #[arg(
            long,
            default_value = "flat",
            requires = "episodes",
            help = Terrain::help("Self-driving: terrain of the episodes")
        )]
        terrain: Terrain,
        /// Self-driving: seed of the first episode; episode i uses SEED + i.
        #[arg(long, default_value_t = 0, requires = "episodes")]
        seed: u64,
        /// Self-driving: control steps per episode (an episode also ends when the robot falls).
        #[arg(long, default_value_t = 1000, requires = "episodes")]
        steps: u64,
        /// Self-driving: seconds to wait for a policy side before each episode.
        #[arg(long, default_value_t = 60.0, requires = "episodes")]
        attach_timeout_s: f64,
        /// Realtime: sleep to this many µs before each deadline, then spin to it (0: sleep to
        /// the deadline). The sleep is absolute (`clock_nanosleep`, `TIMER_ABSTIME`) with a
        /// 1 µs timer slack either way.
        #[arg(long, default_value_t = 0)]
        spin_us: u64,
        /// SCHED_FIFO at --rt-priority and mlockall (and --cpu's pin): each thing the OS
        /// refuses is said in one line and the server carries on.
        #[arg(long)]
        rt: bool,
        /// The SCHED_FIFO priority of --rt (1–99).
        #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
        rt_priority: i32,
        /// Pin the server to this CPU.
        #[arg(long)]
        cpu: Option<usize>,
        /// Realtime: write each episode's trace to DIR/episode-<i>.trace (what the servos got
        /// at every step; `trainer replay FILE --verify` re-runs it without a clock).
        #[arg(long, value_name = "DIR")]
        trace: Option<PathBuf>,
        /// Print the exit report as one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// List the quadsim instances on this machine (name, server pid, alive or dead, files,
    /// bytes); with --clean, remove the files of the dead ones.
    Instances {
        /// Remove the files of every instance no live process uses.
        #[arg(long)]
        clean: bool,
        /// Print one JSON array.
        #[arg(long)]
        json: bool,
    },
    /// Run one headless episode with gait-like joint targets (no controller) and print its
    /// final state hash: the sim's determinism check across runs and processes.
    Run {
        /// Episode seed (terrain, randomized dynamics).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Control steps.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        // The help text lists the spellings from `shared_types::scenario::TERRAIN_SPELLINGS`.
        #[arg(long, default_value = "flat", help = Terrain::help("Terrain"))]
        terrain: Terrain,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

fn load(common: &CommonArgs) -> Result<Sim> {
    let desc = common.robot().context("loading the robot")?;
    let cfg = common.sim_config().context("loading the config")?;
    Ok(Sim::new(desc, cfg)?)
}

/// `sim-server instances [--clean]`.
fn instances(clean: bool, json: bool) -> Result<()> {
    use quadsim_ipc::instances;
    quadsim_ipc::quiet_logging();
    let list = instances::list()?;
    let mut removed = Vec::new();
    if clean {
        for i in list.iter().filter(|i| !i.alive()) {
            removed.push((i.name.clone(), instances::clean(i)));
        }
    }
    if json {
        let v: Vec<serde_json::Value> = list
            .iter()
            .map(|i| {
                let r = removed.iter().find(|(n, _)| *n == i.name).map(|(_, r)| r);
                serde_json::json!({
                    "name": i.name,
                    "server_pid": i.server_pid,
                    "alive": i.alive(),
                    "live_pids": i.live_pids,
                    "dead_nodes": i.dead_nodes,
                    "files": i.files.len(),
                    "bytes": i.bytes(),
                    "removed_files": r.map(|r| r.removed),
                    "left_files": r.map(|r| r.left.len()),
                })
            })
            .collect();
        println!("{}", serde_json::Value::Array(v));
        return clean_outcome(&removed);
    }
    if list.is_empty() {
        println!("no quadsim instances (root {})", quadsim_ipc::ipc_root()?);
        return Ok(());
    }
    println!(
        "{:<40} {:>10} {:<6} {:>6} {:>10}",
        "instance", "server pid", "state", "files", "bytes"
    );
    for i in &list {
        println!(
            "{:<40} {:>10} {:<6} {:>6} {:>10}",
            i.name,
            i.server_pid.map_or("-".to_string(), |p| p.to_string()),
            if i.alive() { "alive" } else { "dead" },
            i.files.len(),
            i.bytes()
        );
    }
    for (name, r) in &removed {
        println!("removed {name}: {} files", r.removed);
        for (path, e) in &r.left {
            println!("  left {path}: {e}");
        }
    }
    clean_outcome(&removed)
}

/// `--clean` fails when it could not remove every file it meant to, so that a script sees it.
fn clean_outcome(removed: &[(String, quadsim_ipc::instances::CleanReport)]) -> Result<()> {
    let left: usize = removed.iter().map(|(_, r)| r.left.len()).sum();
    anyhow::ensure!(
        left == 0,
        "--clean: {left} files of {} instances could not be removed (listed above); \
         remove them as their owner or as root",
        removed.iter().filter(|(_, r)| !r.left.is_empty()).count()
    );
    Ok(())
}

/// `--max-growth-percent`: a finite, non-negative percentage.
fn parse_growth_percent(text: &str) -> Result<f64, String> {
    let v: f64 = text.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not a percentage >= 0"))
    }
}

/// What `--reference` asks of the callgrind count.
struct ReferenceArgs<'a> {
    path: &'a Path,
    max_growth_percent: f64,
    update: bool,
}

struct BenchArgs<'a> {
    steps: u64,
    callgrind: bool,
    callgrind_steps: [u64; 2],
    reference: Option<ReferenceArgs<'a>>,
    compare: Option<&'a Path>,
    repeats: usize,
    json: bool,
}

/// `sim-server bench`: flat then rough, timed (interleaved with `--compare` when given), then
/// the callgrind counts when asked.
fn run_bench(common: &CommonArgs, sim: &mut Sim, args: BenchArgs) -> Result<()> {
    let real_time = 1.0 / sim.config().control_dt_s;
    let names = ["flat", "rough"];
    let mut other = match args.compare {
        Some(path) => {
            let desc = common.robot().context("loading the robot")?;
            let cfg = SimConfig::from_file(path).context("loading the --compare config")?;
            Some(Sim::new(desc, cfg)?)
        }
        None => None,
    };
    let mut timed = serde_json::Map::new();
    let mut text = format!(
        "control steps per second (physics + sensors, one thread, {} steps each, {} repeats)\n",
        args.steps, args.repeats
    );
    for (name, terrain) in names.iter().zip(bench::TERRAINS) {
        match other.as_mut() {
            None => {
                let s = bench::repeated(sim, terrain, args.steps, args.repeats);
                text += &format!(
                    "  {name:<6} {:>8.0} steps/s = {:>6.1} x real time  (median; {:.0}–{:.0})\n",
                    s.median,
                    s.median / real_time,
                    s.min,
                    s.max
                );
                timed.insert(format!("{name}_steps_per_s"), serde_json::json!(s.median));
                timed.insert(format!("{name}_steps_per_s_spread"), serde_json::json!(s));
            }
            Some(b) => {
                let c = bench::interleaved(sim, b, terrain, args.steps, args.repeats);
                let r = &c.speedup_b_over_a;
                text += &format!(
                    "  {name:<6} A {:>8.0}  B {:>8.0} steps/s (medians); B/A {:.3} (median of {} interleaved pairs, {:.3}–{:.3})\n",
                    c.a_steps_per_s.median,
                    c.b_steps_per_s.median,
                    r.median,
                    r.values.len(),
                    r.min,
                    r.max
                );
                timed.insert(
                    format!("{name}_steps_per_s"),
                    serde_json::json!(c.a_steps_per_s.median),
                );
                timed.insert(format!("{name}_comparison"), serde_json::json!(c));
            }
        }
    }
    timed.insert("real_time_steps_per_s".into(), serde_json::json!(real_time));
    if args.callgrind {
        let exe = std::env::current_exe().context("locating this binary")?;
        let a = callgrind::per_step(&exe, common.config.as_deref(), args.callgrind_steps)?;
        text += &format!(
            "instructions per control step (callgrind, {} minus {} steps): flat {:.3} M, rough {:.3} M, mean {:.3} M\n",
            a.steps[1],
            a.steps[0],
            a.flat / 1e6,
            a.rough / 1e6,
            a.mean / 1e6
        );
        timed.insert("instructions_per_step".into(), serde_json::json!(a));
        if let Some(r) = &args.reference {
            let mut reference = callgrind::Reference::read(r.path)?;
            if r.update {
                *reference.entry_mut(callgrind::PROFILE) = Some(a.clone());
                reference.write(r.path)?;
                text += &format!(
                    "  recorded as the {} entry of {}\n",
                    callgrind::PROFILE,
                    r.path.display()
                );
            } else {
                let c = callgrind::check(
                    &a,
                    &reference,
                    r.path,
                    callgrind::PROFILE,
                    r.max_growth_percent / 100.0,
                )?;
                text += &format!(
                    "  reference ({}, {} build): mean {:.3} M; this run / reference {:.4} (at most {:.4})\n",
                    r.path.display(),
                    callgrind::PROFILE,
                    c.reference / 1e6,
                    c.ratio,
                    1.0 + r.max_growth_percent / 100.0
                );
                timed.insert("reference".into(), serde_json::json!(c));
            }
        }
        if let Some(path) = args.compare {
            let b = callgrind::per_step(&exe, Some(path), args.callgrind_steps)?;
            text += &format!(
                "  B ({}): flat {:.3} M, rough {:.3} M, mean {:.3} M; A/B {:.3}\n",
                path.display(),
                b.flat / 1e6,
                b.rough / 1e6,
                b.mean / 1e6,
                a.mean / b.mean
            );
            timed.insert("compare_instructions_per_step".into(), serde_json::json!(b));
        }
    } else if !args.json {
        let hint = if callgrind::available() {
            "add --callgrind for instructions per step (valgrind is installed)"
        } else {
            "instructions per step need valgrind (then: --callgrind)"
        };
        text += &format!("  ({hint})\n");
    }
    if args.json {
        println!("{}", serde_json::Value::Object(timed));
    } else {
        print!("{text}");
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    shared_types::cli::exit_code(try_main())
}

fn try_main() -> Result<()> {
    let cli = Cli::<Command>::parse_as(
        "sim-server",
        "quadsim's simulated quadruped: physics, terrain and emulated sensors",
    );
    match cli.command {
        Command::Stand {
            incline,
            seconds,
            walk,
            json,
        } => {
            anyhow::ensure!(
                incline.is_finite() && incline.abs() < 45.0,
                "--incline {incline}: must be a finite angle below 45 degrees"
            );
            let seconds = shared_types::cli::seconds_in(
                "--seconds",
                seconds.unwrap_or(if walk { 10.0 } else { 3.0 }),
                shared_types::cli::MAX_SIM_SECONDS,
            )?;
            let mut sim = load(&cli.common)?;
            if walk {
                let steps = (seconds / sim.config().control_dt_s).round() as u64;
                let r = walk::walk(&mut sim, steps)?;
                if json {
                    println!("{}", serde_json::to_string(&r)?);
                } else {
                    print!("{}", r.text());
                }
                return Ok(());
            }
            let r = stand::stand(&mut sim, incline.to_radians(), seconds);
            if json {
                let feet: serde_json::Map<String, serde_json::Value> = shared_types::LEGS
                    .iter()
                    .map(|l| (l.name().to_string(), serde_json::json!(r.feet_n[l.index()])))
                    .collect();
                let v = serde_json::json!({
                    "weight_n": r.weight_n,
                    "feet": feet,
                    "total_n": r.total_n,
                    "resultant_n": r.resultant_n,
                    "angle_deg": r.angle_deg,
                    "contact_total_n": r.contact_total_n,
                    "base_height_m": r.base_height_m,
                    "creep_last_s_m": r.creep_last_s_m,
                });
                println!("{v}");
            } else {
                let title = if incline == 0.0 {
                    "GRFs for the robot standing on flat ground (cf. paper Table I)".to_string()
                } else {
                    format!(
                        "GRFs for the robot standing on a {incline}° incline (cf. paper Table II)"
                    )
                };
                print!("{}", r.table(&title));
            }
        }
        Command::Bench {
            steps,
            only,
            callgrind,
            callgrind_steps,
            reference,
            max_growth_percent,
            update_reference,
            compare,
            repeats,
            json,
        } => {
            let mut sim = load(&cli.common)?;
            if let Some(terrain) = only {
                bench::run_steps(&mut sim, terrain, bench::SEED, steps);
                return Ok(());
            }
            run_bench(
                &cli.common,
                &mut sim,
                BenchArgs {
                    steps,
                    callgrind: callgrind || reference.is_some(),
                    callgrind_steps: [callgrind_steps[0], callgrind_steps[1]],
                    reference: reference.as_deref().map(|path| ReferenceArgs {
                        path,
                        max_growth_percent,
                        update: update_reference,
                    }),
                    compare: compare.as_deref(),
                    repeats,
                    json,
                },
            )?;
        }
        Command::Serve {
            instance,
            mode,
            rate_hz,
            peer_timeout_s,
            wait,
            episodes,
            terrain,
            seed,
            steps,
            attach_timeout_s,
            spin_us,
            rt,
            rt_priority,
            cpu,
            trace,
            json,
        } => {
            if let Some(rate_hz) = rate_hz {
                anyhow::ensure!(
                    rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 10_000.0,
                    "--rate-hz {rate_hz}: must be in (0, 10000]"
                );
            }
            let peer_timeout = shared_types::cli::timeout("--peer-timeout-s", peer_timeout_s)?;
            let attach_timeout =
                shared_types::cli::timeout("--attach-timeout-s", attach_timeout_s)?;
            if let Some(n) = episodes {
                anyhow::ensure!(n > 0, "--episodes 0: must be at least 1");
                shared_types::cli::episode_steps("--steps", steps)?;
            }
            // Before anything slow, so a stop during start-up is a clean stop too.
            quadsim_ipc::stop::install_handlers().context("installing signal handlers")?;
            quadsim_ipc::quiet_logging();
            let realtime = mode == sim_server::serve::Pacing::Realtime;
            anyhow::ensure!(
                trace.is_none() || realtime,
                "--trace: only realtime episodes are traced by the server (lockstep ones by the \
                 trainer: `trainer eval --trace`); add --mode realtime"
            );
            let mut sim = load(&cli.common)?;
            let rate_hz = rate_hz.unwrap_or(1.0 / sim.config().control_dt_s);
            let period_us = 1e6 / rate_hz;
            anyhow::ensure!(
                (spin_us as f64) < period_us,
                "--spin-us {spin_us}: must be shorter than the period ({period_us:.0} µs)"
            );
            let request = if rt {
                quadsim_ipc::rt::RtRequest::full(rt_priority, cpu)
            } else {
                quadsim_ipc::rt::RtRequest {
                    cpu,
                    ..Default::default()
                }
            };
            let scheduling = quadsim_ipc::rt::apply(&request, |line| {
                eprintln!("sim-server[{instance}]: {line}")
            });
            let trace = match trace {
                Some(dir) => {
                    std::fs::create_dir_all(&dir)
                        .with_context(|| format!("--trace {}: cannot create it", dir.display()))?;
                    let desc = cli.common.robot().context("loading the robot")?;
                    Some(sim_server::serve::TraceOptions {
                        dir,
                        robot_urdf: cli
                            .common
                            .robot_urdf_text()
                            .context("reading the robot's URDF")?,
                        robot_source: desc.source.clone(),
                    })
                }
                None => None,
            };
            let opts = sim_server::serve::ServeOptions {
                instance: instance.clone(),
                pacing: mode,
                rate_hz,
                peer_timeout,
                wait,
                spin: std::time::Duration::from_micros(spin_us),
                trace,
                scheduling: scheduling.describe(),
                drive: episodes.map(|n| sim_server::serve::DriveOptions {
                    episodes: n,
                    scenario: Scenario::on(terrain),
                    seed,
                    horizon_steps: steps,
                    attach_timeout,
                }),
            };
            let summary = sim_server::serve::serve(&mut sim, &opts, |line| {
                eprintln!("sim-server[{instance}]: {line}")
            })
            .with_context(|| format!("serving instance '{instance}'"))?;
            let how = summary.stopped_by.map_or(String::new(), |s| {
                format!(" (stopped by {})", quadsim_ipc::stop::signal_name(s))
            });
            eprintln!(
                "sim-server[{instance}]: {} episodes, {} steps, {} peer lost, {} deadline misses{how}",
                summary.episodes, summary.steps, summary.peer_lost, summary.deadline_misses
            );
            let rt_stats = &summary.realtime;
            let (p, l) = (
                rt_stats.period.percentiles_us(),
                rt_stats.latency.percentiles_us(),
            );
            if realtime && rt_stats.period.count() > 0 {
                eprintln!(
                    "sim-server[{instance}]: period (wake-up to wake-up) p50 {:.1} µs, p99 {:.1}, p99.9 {:.1}, max {:.1}; jitter (p99 − p50) {:.1} µs, (p99.9 − p50) {:.1} µs\n\
                     sim-server[{instance}]: observation out → action in: p50 {:.1} µs, p99 {:.1}, p99.9 {:.1}, max {:.1}\n\
                     sim-server[{instance}]: wait {wait}, spin {spin_us} µs, {}",
                    p.p50, p.p99, p.p999, p.max, p.jitter_us(), p.jitter_p999_us(),
                    l.p50, l.p99, l.p999, l.max,
                    scheduling.describe()
                );
            }
            if json {
                let report = sim_server::serve::report_json(
                    &summary,
                    &sim_server::serve::RunShape {
                        mode,
                        rate_hz,
                        wait,
                        spin_us,
                    },
                    &scheduling,
                );
                println!("{report}");
            }
        }
        Command::Instances { clean, json } => instances(clean, json)?,
        Command::Run {
            seed,
            steps,
            terrain,
            json,
        } => {
            shared_types::cli::episode_steps("--steps", steps)?;
            let mut sim = load(&cli.common)?;
            sim.reset(&Scenario::on(terrain), seed);
            let stand = sim.stand_targets();
            let dt = sim.config().control_dt_s;
            for k in 0..steps {
                sim.step(&bench::gait_like_targets(&stand, k, dt))?;
            }
            let s = sim.sample();
            let hash = shared_types::hash::hex(sim.state_hash());
            if json {
                println!(
                    "{}",
                    serde_json::json!({
                        "terrain": terrain.to_string(),
                        "seed": seed,
                        "steps": s.step,
                        "state_hash": hash,
                        "base_pos_m": s.truth.base_pos_f_world,
                        "fallen": s.has_fallen(),
                    })
                );
            } else {
                let p = s.truth.base_pos_f_world;
                println!(
                    "{terrain} seed {seed}: {} steps, base at ({:.3}, {:.3}, {:.3}) m, fallen {}, state hash {hash}",
                    s.step,
                    p[0],
                    p[1],
                    p[2],
                    s.has_fallen()
                );
            }
        }
    }
    Ok(())
}
