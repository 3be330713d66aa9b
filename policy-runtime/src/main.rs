//! `policy-runtime`: the controller as a separate real-time process.
//!
//! - `run`: subscribes to an instance's observations, computes the joint targets, publishes the
//!   actions; on exit (SIGINT/SIGTERM, or the sim-server going away) prints the loop's latency
//!   histogram, jitter and deadline misses.
//! - `bench`: round trip of one observation out and one action back between two processes, over
//!   iceoryx2 (event, futex, futex after a spin, spinning) and a Unix socket baseline, in the
//!   same run (the blocking ones in interleaved rounds), and the controller's cost per step;
//!   `bench --realtime`, the real-time loop against its bare pacing floor. Rollout rates are the trainer's to measure (`trainer bench`,
//!   `trainer rollout --json`): this binary never starts the trainer, only the trainer starts it.

use anyhow::{bail, Context, Result};
use clap::Subcommand;
use policy_runtime::bench::{self as ipc_bench, BenchConfig, Endpoint, LatencySummary, Transport};
use policy_runtime::latency::LatencyHistogram;
use policy_runtime::{Controller, PolicyFile};
use quadsim_ipc::{stop, PolicySide, WaitError, WaitMode};
use shared_types::cli::Cli;
use shared_types::observation::ObservationSpace;
use std::time::{Duration, Instant};

#[derive(Subcommand)]
enum Command {
    /// Serve as the policy side of a sim-server instance until interrupted or the sim goes.
    ///
    /// SIGINT / SIGTERM (also while waiting for the sim-server to appear) end the loop at its
    /// next wake-up; the latency report is printed and the process exits 0. A second signal
    /// exits at once (130 / 143). SIGSTOP / SIGCONT are survived: the loop carries on.
    ///
    /// Exit codes: 0 when stopped by a signal or when the sim-server goes away; 1 on an error
    /// (no sim-server within --connect-timeout-s, a bad policy file, ...).
    Run {
        /// Instance name of the sim-server.
        #[arg(long)]
        instance: String,
        /// `zero` (θ = 0, the open-loop gait) or a policy file.
        #[arg(long, default_value = "zero")]
        policy: String,
        /// Observation space of the zero policy (default imu-contacts); with a policy file it
        /// must match the file's.
        #[arg(long)]
        obs: Option<ObservationSpace>,
        /// How to wait for observations: event (default: costs no CPU while waiting), spin
        /// (busy-poll; use with --cpu on a machine with a core to spare) or hybrid:US.
        #[arg(long, default_value = "event")]
        wait: WaitMode,
        /// Pin this process to one CPU.
        #[arg(long)]
        cpu: Option<usize>,
        /// SCHED_FIFO at --rt-priority and mlockall (with --cpu's pin): each thing the OS
        /// refuses is said in one line and the runtime carries on.
        #[arg(long)]
        rt: bool,
        /// The SCHED_FIFO priority of --rt (1–99).
        #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
        rt_priority: i32,
        /// Deadline per step (µs): a step whose compute-and-publish takes longer is a miss.
        #[arg(long, default_value_t = 10_000)]
        deadline_us: u64,
        /// Seconds to wait for the sim-server to appear.
        #[arg(long, default_value_t = 30.0)]
        connect_timeout_s: f64,
        /// Print the exit report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure round-trip latency (iceoryx2 event, futex, futex after a 50 µs spin, spin pinned;
    /// the Unix socket as the baseline) and the controller's cost per step.
    Bench {
        /// Round trips per transport.
        #[arg(long, default_value_t = 20_000)]
        iterations: usize,
        /// The blocking transports (event, futex, futex with spin, socket) are measured in this
        /// many interleaved rounds of --iterations / --rounds round trips each, pooled.
        #[arg(long, default_value_t = 5, conflicts_with = "realtime")]
        rounds: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Instead: the real-time loop against its floor. Interleaves --repeats runs each of a
        /// bare pacing loop (the sim-server's pacing code, no sim, no IPC) and the real loop
        /// (the sim-server's realtime serve and a `run`, --periods periods at --rate-hz) and
        /// prints both period jitters (p99 − p50, p99.9 − p50) and the median of what the real
        /// loop adds.
        #[arg(long)]
        realtime: bool,
        /// SCHED_FIFO, mlockall and a CPU each: with --realtime, pacing and server on 0, runtime
        /// on 1; for the round trips, this side on 0 and the echo on 1.
        #[arg(long)]
        rt: bool,
        /// The blocking round trips with both sides on core 0: a lockstep exchange is sequential,
        /// so one core costs it no parallelism, and a wake-up is a context switch on that core
        /// instead of an interrupt to the other one. (The spinning round trip keeps a core each.)
        #[arg(long, conflicts_with = "realtime")]
        same_core: bool,
        /// --realtime: repeats of each loop.
        #[arg(long, default_value_t = 3, requires = "realtime")]
        repeats: usize,
        /// --realtime: periods per run.
        #[arg(long, default_value_t = 1000, requires = "realtime")]
        periods: u64,
        /// --realtime: the rate (Hz).
        #[arg(long, default_value_t = 100.0, requires = "realtime")]
        rate_hz: f64,
        /// --realtime: the final spin before each deadline (µs).
        #[arg(long, default_value_t = 0, requires = "realtime")]
        spin_us: u64,
        /// --realtime: how the server and the runtime wait.
        #[arg(long, default_value = "futex", requires = "realtime")]
        wait: WaitMode,
    },
    /// The bare pacing loop of `bench --realtime` (started by it).
    #[command(hide = true)]
    Pace {
        #[command(flatten)]
        run: realtime::ChildRun,
    },
    /// The sim-server's realtime serve, for `bench --realtime` (started by it).
    #[command(hide = true)]
    ServeSim {
        #[arg(long)]
        instance: String,
        #[command(flatten)]
        run: realtime::ChildRun,
    },
    /// The echo side of `bench` (started by it).
    #[command(hide = true)]
    Echo {
        #[arg(long)]
        transport: String,
        #[arg(long)]
        instance: String,
        #[arg(long)]
        cpu: Option<usize>,
        /// SCHED_FIFO and mlockall (on --cpu).
        #[arg(long)]
        rt: bool,
    },
}

/// Pins the calling thread's process to `cpu`.
fn pin(cpu: usize) -> Result<()> {
    // Any core of the machine, not only those of the inherited mask: `bench` pins itself to
    // core 0 and then starts its echo peer, which must be able to move to core 1.
    anyhow::ensure!(
        core_affinity::set_for_current(core_affinity::CoreId { id: cpu }),
        "--cpu {cpu}: cannot run on that core: {}",
        std::io::Error::last_os_error()
    );
    Ok(())
}

mod realtime;

fn main() -> std::process::ExitCode {
    shared_types::cli::exit_code(try_main())
}

fn try_main() -> Result<()> {
    let cli = Cli::<Command>::parse_as(
        "policy-runtime",
        "quadsim's controller as a real-time process",
    );
    match cli.command {
        Command::Run {
            instance,
            policy,
            obs,
            wait,
            cpu,
            rt,
            rt_priority,
            deadline_us,
            connect_timeout_s,
            json,
        } => {
            // First, so that a signal during start-up or while waiting for the server is a
            // clean stop.
            quadsim_ipc::stop::install_handlers().context("installing signal handlers")?;
            if let Some(c) = cpu {
                pin(c)?;
            }
            let request = if rt {
                quadsim_ipc::rt::RtRequest::full(rt_priority, None)
            } else {
                quadsim_ipc::rt::RtRequest::default()
            };
            let scheduling =
                quadsim_ipc::rt::apply(&request, |line| eprintln!("policy-runtime: {line}"));
            shared_types::cli::timeout("--connect-timeout-s", connect_timeout_s)?;
            let desc = cli.common.robot().context("loading the robot")?;
            let cfg = cli.common.sim_config().context("loading the config")?;
            let file = PolicyFile::from_spec(&policy, obs)?;
            let kin = shared_types::kinematics::from_description(&desc);
            let mut controller = file.controller(&policy, &kin, cfg.control_dt_s)?;
            let mode = wait;
            quadsim_ipc::quiet_logging();
            let robot = shared_types::kinematics::controller_fingerprint(&kin, &cfg);
            let report = run(
                &instance,
                &mut controller,
                robot,
                mode,
                deadline_us,
                connect_timeout_s,
            )?;
            report.print(json, &scheduling);
        }
        Command::Bench {
            realtime: true,
            rt,
            repeats,
            periods,
            rate_hz,
            spin_us,
            wait,
            json,
            ..
        } => realtime::bench(
            &realtime::Shape {
                rt,
                repeats,
                periods,
                rate_hz,
                spin_us,
                wait,
            },
            json,
        )?,
        Command::Bench {
            iterations,
            rounds,
            rt,
            same_core,
            json,
            ..
        } => bench(iterations, rounds, rt, same_core, json)?,
        Command::Pace { run } => realtime::pace(&run)?,
        Command::ServeSim { instance, run } => {
            quadsim_ipc::stop::install_handlers().context("installing signal handlers")?;
            quadsim_ipc::quiet_logging();
            let desc = cli.common.robot().context("loading the robot")?;
            let cfg = cli.common.sim_config().context("loading the config")?;
            realtime::serve_sim(desc, cfg, &instance, &run)?
        }
        Command::Echo {
            transport,
            instance,
            cpu,
            rt,
        } => {
            if rt {
                quadsim_ipc::rt::apply(
                    &quadsim_ipc::rt::RtRequest::full(realtime::RT_PRIORITY, cpu),
                    |line| eprintln!("policy-runtime echo: {line}"),
                );
            } else if let Some(c) = cpu {
                pin(c)?;
            }
            let t = parse_transport(&transport)?;
            ipc_bench::run_echo_peer(
                t,
                &Endpoint::for_transport(t, &instance),
                Duration::from_secs(30),
            )?;
        }
    }
    Ok(())
}

/// Latencies and periods kept exactly (1 M each, 8 MB: 2.8 h at 100 Hz); beyond that the
/// percentiles are hdrhistogram's, within 0.1 %.
const EXACT_SAMPLES: usize = 1 << 20;

/// What the real-time loop saw.
struct RunReport {
    steps: u64,
    episodes: u64,
    latency: LatencyHistogram,
    /// Inter-arrival times of observations within episodes.
    period: LatencyHistogram,
    deadline_us: u64,
    deadline_misses: u64,
    rejected: u64,
    exit: String,
    wait: WaitMode,
}

impl RunReport {
    fn print(&self, json: bool, scheduling: &quadsim_ipc::rt::Scheduling) {
        let l = &self.latency;
        let p = &self.period;
        let (lp, pp) = (l.percentiles_us(), p.percentiles_us());
        let jitter = pp.jitter_us();
        if json {
            println!(
                "{}",
                serde_json::json!({
                    "steps": self.steps,
                    "episodes": self.episodes,
                    "latency_us": {"p50": lp.p50, "p99": lp.p99, "p999": lp.p999, "max": lp.max,
                                   "mean": l.mean_us()},
                    "period_us": {"p50": pp.p50, "p99": pp.p99, "p999": pp.p999, "max": pp.max},
                    "jitter_us": jitter,
                    "jitter_p999_us": pp.jitter_p999_us(),
                    "exact_percentiles": p.is_exact() && l.is_exact(),
                    "deadline_us": self.deadline_us,
                    "deadline_misses": self.deadline_misses,
                    "rejected_samples": self.rejected,
                    "wait": self.wait.to_string(),
                    "scheduling": {
                        "policy": scheduling.policy,
                        "priority": scheduling.priority,
                        "cpus": scheduling.cpus,
                        "memory_locked": scheduling.memory_locked,
                        "timer_slack_ns": scheduling.timer_slack_ns,
                    },
                    "histograms": {"period": p.buckets_us(), "latency": l.buckets_us()},
                    "exit": self.exit,
                })
            );
        } else if l.count() == 0 {
            // No step ran: no percentile to give (0.0 µs would read as a measurement).
            eprintln!(
                "policy-runtime: {} steps in {} episodes ({})\n  no observation answered: no latency or period samples\n  deadline misses (> {} µs): {}; rejected samples: {}",
                self.steps,
                self.episodes,
                self.exit,
                self.deadline_us,
                self.deadline_misses,
                self.rejected
            );
        } else {
            eprintln!(
                "policy-runtime: {} steps in {} episodes ({})\n  observation → action latency: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs\n  observation period: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; jitter (p99 − p50) {:.1} µs\n  deadline misses (> {} µs): {}; rejected samples: {}\n  wait {}; {}",
                self.steps,
                self.episodes,
                self.exit,
                lp.p50,
                lp.p99,
                lp.p999,
                lp.max,
                pp.p50,
                pp.p99,
                pp.p999,
                pp.max,
                jitter,
                self.deadline_us,
                self.deadline_misses,
                self.rejected,
                self.wait,
                scheduling.describe()
            );
        }
    }
}

fn run(
    instance: &str,
    controller: &mut Controller,
    robot_fingerprint: u64,
    mode: WaitMode,
    deadline_us: u64,
    connect_timeout_s: f64,
) -> Result<RunReport> {
    let mut side = PolicySide::create(instance)?;
    // A server of another robot, control period or standing pose is refused at its first
    // observation, before any action (WaitError::RobotMismatch).
    side.expect_robot(robot_fingerprint);
    let mut r = RunReport {
        steps: 0,
        episodes: 0,
        latency: LatencyHistogram::with_exact(EXACT_SAMPLES),
        period: LatencyHistogram::with_exact(EXACT_SAMPLES),
        deadline_us,
        deadline_misses: 0,
        rejected: 0,
        exit: String::new(),
        wait: mode,
    };
    match side.wait_for_server(Duration::from_secs_f64(connect_timeout_s)) {
        // Said once the ports exist and a server serves them, so a supervisor (or a test) knows
        // from this line on that the runtime follows the server's lifetime.
        Ok(()) => eprintln!("policy-runtime: attached to sim-server instance '{instance}'"),
        Err(WaitError::Stopped { signal, .. }) => {
            r.exit = format!(
                "stopped by {} before a sim-server appeared",
                stop::signal_name(signal)
            );
            return Ok(r);
        }
        Err(e) => {
            return Err(e).with_context(|| format!("waiting for sim-server instance '{instance}'"))
        }
    }
    let deadline = Duration::from_micros(deadline_us);
    let mut last_arrival: Option<(u64, Instant)> = None;
    loop {
        let obs = match side.wait_observation(Duration::from_millis(100), mode) {
            Ok(o) => o,
            Err(WaitError::Timeout { .. }) => continue,
            Err(WaitError::Stopped { signal, .. }) => {
                r.exit = format!("stopped by {}", stop::signal_name(signal));
                break;
            }
            Err(WaitError::Refused { source, .. }) => {
                r.rejected += 1;
                eprintln!("policy-runtime: refused observation: {source}");
                continue;
            }
            Err(WaitError::PeerGone { .. }) => {
                r.exit = "the sim-server went away".into();
                break;
            }
            Err(e) => return Err(e.into()),
        };
        let arrived = Instant::now();
        if obs.done.is_terminal() {
            last_arrival = None;
            continue;
        }
        if obs.step == 0 {
            controller.reset();
            r.episodes += 1;
        }
        if let Some((ep, t)) = last_arrival {
            if ep == obs.episode {
                r.period.record(arrived - t);
            }
        }
        last_arrival = Some((obs.episode, arrived));
        let q = match controller.step(&obs.sensor) {
            Ok(q) => q,
            Err(e) => {
                r.rejected += 1;
                eprintln!(
                    "policy-runtime: episode {} step {}: {e}",
                    obs.episode, obs.step
                );
                continue;
            }
        };
        side.publish_action(|a| {
            a.episode = obs.episode;
            a.step = obs.step;
            a.q_target = q;
        })?;
        let took = arrived.elapsed();
        r.latency.record(took);
        if took > deadline {
            r.deadline_misses += 1;
        }
        r.steps += 1;
    }
    Ok(r)
}

fn parse_transport(s: &str) -> Result<Transport> {
    Ok(match s {
        "event" => Transport::IceoryxEvent,
        "spin" => Transport::IceoryxSpin,
        "futex" => Transport::IceoryxFutex(Duration::ZERO),
        "uds" => Transport::Uds,
        other => match other.strip_prefix("futex:").map(str::parse::<u64>) {
            Some(Ok(us)) => Transport::IceoryxFutex(Duration::from_micros(us)),
            _ => bail!("unknown transport '{other}' (event, spin, futex, futex:US, uds)"),
        },
    })
}

/// One transport's round trips (ns) measured against an echo process.
/// `echo_cpu`: the echo pinned there (this process pinned itself before); `rt`: the echo under
/// SCHED_FIFO too.
fn measure(
    transport: &str,
    iterations: usize,
    echo_cpu: Option<usize>,
    rt: bool,
) -> Result<Vec<u64>> {
    let t = parse_transport(transport)?;
    // `futex:50` → `futex-50`: instance names are [A-Za-z0-9_-].
    let instance = format!(
        "bench-{}-{}",
        transport.replace(":", "-"),
        std::process::id()
    );
    let exe = std::env::current_exe()?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["echo", "--transport", transport, "--instance", &instance]);
    if let Some(cpu) = echo_cpu {
        cmd.args(["--cpu", &cpu.to_string()]);
    }
    if rt {
        cmd.arg("--rt");
    }
    let mut child = cmd
        .stdin(std::process::Stdio::null())
        .spawn()
        .context("starting the echo process")?;
    let samples = ipc_bench::round_trips_with_peer(
        t,
        &Endpoint::for_transport(t, &instance),
        &BenchConfig::new(&instance, iterations),
    );
    let status = child.wait()?;
    let samples = samples?;
    if !status.success() {
        bail!("the {transport} echo process failed ({status})");
    }
    Ok(samples)
}

/// The spin-then-block futex's poll before it sleeps (µs), as `--wait futex:50`. A peer that
/// answers within it (the echo, or a runtime's action to the waiting server: ~25 µs) is caught
/// spinning instead of paying a sleeping CPU's wake-up, 60–100 µs on an idle virtual machine.
const FUTEX_SPIN_US: u64 = 50;

/// The blocking transports `bench` compares, interleaved round by round: (`--wait` name, label,
/// JSON key).
fn blocking_transports() -> [(String, String, &'static str); 4] {
    [
        (
            "event".into(),
            "iceoryx2, event-driven".into(),
            "iceoryx2_event",
        ),
        ("futex".into(), "iceoryx2, futex".into(), "iceoryx2_futex"),
        (
            format!("futex:{FUTEX_SPIN_US}"),
            format!("iceoryx2, futex, {FUTEX_SPIN_US} µs spin"),
            "iceoryx2_futex_spin",
        ),
        ("uds".into(), "unix socket (baseline)".into(), "uds"),
    ]
}

fn bench(iterations: usize, rounds: usize, rt: bool, same_core: bool, json: bool) -> Result<()> {
    anyhow::ensure!(
        rounds > 0 && iterations >= rounds,
        "--rounds {rounds}: need 1 ≤ rounds ≤ --iterations ({iterations})"
    );
    // This side on core 0 whenever anything is pinned; the blocking transports' echo on core 1
    // under --rt, on core 0 beside this side with --same-core, anywhere otherwise.
    let scheduling = if rt {
        let req = quadsim_ipc::rt::RtRequest::full(realtime::RT_PRIORITY, Some(0));
        quadsim_ipc::rt::apply(&req, |line| eprintln!("policy-runtime bench: {line}"))
    } else {
        if same_core {
            pin(0)?;
        }
        quadsim_ipc::rt::Scheduling::in_force(false)
    };
    let echo_cpu = if same_core { Some(0) } else { rt.then_some(1) };
    let blocking = blocking_transports();
    quadsim_ipc::quiet_logging();
    // Round r measures every blocking transport once, starting with the r-th, so that a drift of
    // the machine's load during the run (a neighbour's build, a training's evaluation phase)
    // falls on every transport alike; each round's percentiles are kept beside the pooled ones.
    let per_round = iterations / rounds;
    let mut pooled: Vec<Vec<u64>> = vec![Vec::with_capacity(per_round * rounds); blocking.len()];
    let mut round_p99 = vec![Vec::with_capacity(rounds); blocking.len()];
    for round in 0..rounds {
        for k in 0..blocking.len() {
            let t = (round + k) % blocking.len();
            let n = per_round
                + if round + 1 == rounds {
                    iterations % rounds
                } else {
                    0
                };
            let samples = measure(&blocking[t].0, n, echo_cpu, rt)?;
            let s = LatencySummary::from_nanos(parse_transport(&blocking[t].0)?, &samples)
                .context("no round trips recorded")?;
            round_p99[t].push(s.p99_us);
            pooled[t].extend(samples);
        }
    }
    let summaries: Vec<LatencySummary> = blocking
        .iter()
        .zip(&pooled)
        .map(|((name, _, _), v)| {
            LatencySummary::from_nanos(parse_transport(name)?, v).context("no round trips")
        })
        .collect::<Result<_>>()?;
    // Spinning last, pinned: the two processes on different cores (this one stays pinned).
    let spin = LatencySummary::from_nanos(Transport::IceoryxSpin, &{
        // Two spinning sides need a core each.
        pin(0)?;
        measure("spin", iterations, Some(1), rt)?
    })
    .context("no round trips recorded")?;
    let controller_ns = policy_runtime::bench_steps(200_000)?;
    let obj = |s: &LatencySummary| serde_json::json!({"p50_us": s.p50_us, "p99_us": s.p99_us, "p999_us": s.p999_us, "max_us": s.max_us});
    let uds = blocking.len() - 1;
    let below = |t: usize| {
        round_p99[t]
            .iter()
            .zip(&round_p99[uds])
            .filter(|(a, b)| a < b)
            .count()
    };
    if json {
        let mut v = serde_json::json!({
            "iterations": iterations,
            "rounds": rounds,
            "futex_spin_us": FUTEX_SPIN_US,
            "iceoryx2_spin": obj(&spin),
            "controller_ns_per_step": controller_ns,
            "scheduling": sim_server::serve::scheduling_json(&scheduling),
        });
        for (t, ((_, _, key), s)) in blocking.iter().zip(&summaries).enumerate() {
            let mut o = obj(s);
            o["p99_rounds_us"] = serde_json::json!(round_p99[t]);
            if t != uds {
                o["rounds_p99_below_uds"] = serde_json::json!(below(t));
            }
            v[*key] = o;
        }
        println!("{v}");
    } else {
        println!(
            "round trip, one observation out and one action back, {iterations} samples each \
             ({rounds} interleaved rounds of the blocking modes), this side {}:",
            scheduling.describe()
        );
        println!(
            "  {:<28} {:>9} {:>9} {:>9} {:>10}  p99 below the socket's",
            "", "p50 µs", "p99 µs", "p99.9 µs", "max µs"
        );
        let spin_row = ("iceoryx2, spinning, pinned", &spin, String::new());
        for (name, s, rounds_below) in blocking
            .iter()
            .zip(&summaries)
            .enumerate()
            .map(|(t, ((_, label, _), s))| {
                let b = if t == uds {
                    String::new()
                } else {
                    format!("in {} of {rounds} rounds", below(t))
                };
                (label.as_str(), s, b)
            })
            .chain(std::iter::once(spin_row))
        {
            println!(
                "  {name:<28} {:>9.2} {:>9.2} {:>9.2} {:>10.1}  {rounds_below}",
                s.p50_us, s.p99_us, s.p999_us, s.max_us
            );
        }
        let ratio = |t: usize| summaries[t].p99_us / summaries[uds].p99_us;
        println!(
            "  p99 ratio event / socket: {:.2}; futex / socket: {:.2} (p50 {:.2}); futex with spin / socket: {:.2}; spin / socket: {:.2}",
            ratio(0),
            ratio(1),
            summaries[1].p50_us / summaries[uds].p50_us,
            ratio(2),
            spin.p99_us / summaries[uds].p99_us
        );
        println!(
            "controller step (imu-force, nonzero θ): {:.2} µs",
            controller_ns / 1000.0
        );
    }
    Ok(())
}
