//! `policy-runtime bench --realtime`: the real-time loop against the floor the machine sets,
//! measured in the same run.
//!
//! A virtual machine's wake-up and preemption tails vary from run to run by more than the
//! loop's own cost, so an absolute jitter says little. Each repeat runs, one after the other,
//! the bare pacing loop ([`quadsim_ipc::rt::Pacer`], no sim, no IPC: `policy-runtime pace`) and
//! the real loop (the sim-server's realtime `serve` of one self-driven episode and a
//! `policy-runtime run`), at the same rate, spin and scheduling; what the real loop adds is
//! the difference of their jitters, and the report gives its median over the repeats.
//!
//! Only this binary is started (as `pace`, `serve-sim` and `run`): the sim-server's loop is its
//! library's `serve`, the one `sim-server serve --mode realtime` runs.

use anyhow::{bail, ensure, Context, Result};
use quadsim_ipc::latency::LatencyHistogram;
use quadsim_ipc::rt::{self, Pacer, PacingOptions, RtRequest};
use quadsim_ipc::WaitMode;
use serde_json::{json, Value};
use std::process::{Command, Stdio};
use std::time::Duration;

/// The SCHED_FIFO priority `--rt` asks for.
pub(crate) const RT_PRIORITY: i32 = 80;

/// What one run of either loop is.
pub struct Shape {
    /// SCHED_FIFO, mlockall, a CPU each.
    pub rt: bool,
    /// Repeats of each loop.
    pub repeats: usize,
    /// Periods per run.
    pub periods: u64,
    /// Rate (Hz).
    pub rate_hz: f64,
    /// Final spin (µs).
    pub spin_us: u64,
    /// How the real loop's sides wait.
    pub wait: WaitMode,
}

impl Shape {
    fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }

    fn request(&self, cpu: Option<usize>) -> RtRequest {
        if self.rt {
            RtRequest::full(RT_PRIORITY, cpu)
        } else {
            RtRequest::default()
        }
    }

    fn check(&self) -> Result<()> {
        ensure!(
            self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 10_000.0,
            "--rate-hz {}: must be in (0, 10000]",
            self.rate_hz
        );
        ensure!(
            (self.spin_us as f64) < 1e6 / self.rate_hz,
            "--spin-us {}: must be shorter than the period",
            self.spin_us
        );
        ensure!(
            (10..=10_000_000).contains(&self.periods),
            "--periods {}: must be in [10, 10000000]",
            self.periods
        );
        ensure!(
            (1..=100).contains(&self.repeats),
            "--repeats {}: must be in [1, 100]",
            self.repeats
        );
        Ok(())
    }
}

/// One run of either loop as `bench --realtime` hands it to the child that runs it (the
/// hidden `pace` and `serve-sim` commands): [`ChildRun::args`] writes the flags this parses.
#[derive(clap::Args, Clone, Debug)]
pub struct ChildRun {
    /// Periods of the run.
    #[arg(long)]
    pub periods: u64,
    /// Rate (Hz).
    #[arg(long)]
    pub rate_hz: f64,
    /// Final spin before each deadline (µs).
    #[arg(long)]
    pub spin_us: u64,
    /// SCHED_FIFO and mlockall.
    #[arg(long)]
    pub rt: bool,
    /// The CPU to pin to.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// How the sides wait (the bare loop has none).
    #[arg(long, default_value = "event")]
    pub wait: WaitMode,
}

impl ChildRun {
    /// One repeat of `shape`, pinned under `--rt` to core 0 (the pacing side's core).
    fn of(shape: &Shape) -> Self {
        Self {
            periods: shape.periods,
            rate_hz: shape.rate_hz,
            spin_us: shape.spin_us,
            rt: shape.rt,
            cpu: shape.rt.then_some(0),
            wait: shape.wait,
        }
    }

    /// The run as one repeat of a shape.
    fn shape(&self) -> Shape {
        Shape {
            rt: self.rt,
            repeats: 1,
            periods: self.periods,
            rate_hz: self.rate_hz,
            spin_us: self.spin_us,
            wait: self.wait,
        }
    }

    /// The flags that parse back to this run.
    fn args(&self) -> Vec<String> {
        let mut a = vec![
            "--periods".into(),
            self.periods.to_string(),
            "--rate-hz".into(),
            self.rate_hz.to_string(),
            "--spin-us".into(),
            self.spin_us.to_string(),
            "--wait".into(),
            self.wait.to_string(),
        ];
        if self.rt {
            a.push("--rt".into());
        }
        if let Some(c) = self.cpu {
            a.extend(["--cpu".into(), c.to_string()]);
        }
        a
    }
}

/// `policy-runtime pace`: the bare loop; prints its periods' percentiles as JSON.
pub fn pace(run: &ChildRun) -> Result<()> {
    let (shape, cpu, periods) = (run.shape(), run.cpu, run.periods);
    shape.check()?;
    let mut req = shape.request(cpu);
    req.cpu = cpu;
    let scheduling = rt::apply(&req, |line| eprintln!("policy-runtime pace: {line}"));
    let mut h = LatencyHistogram::with_exact(periods as usize);
    let mut pacer = Pacer::start(PacingOptions {
        period: shape.period(),
        spin: Duration::from_micros(shape.spin_us),
    });
    let mut last = pacer.wait();
    for _ in 0..periods {
        let woke = pacer.wait();
        h.record_ns(woke - last);
        last = woke;
    }
    let p = h.percentiles_us();
    println!(
        "{}",
        json!({
            "period_us": sim_server::serve::percentiles_json(&p),
            "jitter_us": p.jitter_us(),
            "jitter_p999_us": p.jitter_p999_us(),
            "scheduling": sim_server::serve::scheduling_json(&scheduling),
        })
    );
    Ok(())
}

/// `policy-runtime serve-sim`: one self-driven realtime episode of `periods` steps on flat
/// ground, served by the sim-server's library; prints its report as JSON.
pub fn serve_sim(
    desc: shared_types::robot::RobotDescription,
    cfg: shared_types::config::SimConfig,
    instance: &str,
    run: &ChildRun,
) -> Result<()> {
    let (shape, cpu) = (&run.shape(), run.cpu);
    shape.check()?;
    let mut req = shape.request(cpu);
    req.cpu = cpu;
    let scheduling = rt::apply(&req, |line| eprintln!("policy-runtime serve-sim: {line}"));
    let mut sim = sim_server::Sim::new(desc, cfg)?;
    let opts = sim_server::serve::ServeOptions {
        instance: instance.to_string(),
        pacing: sim_server::serve::Pacing::Realtime,
        rate_hz: shape.rate_hz,
        peer_timeout: Duration::from_secs(5),
        wait: shape.wait,
        spin: Duration::from_micros(shape.spin_us),
        drive: Some(sim_server::serve::DriveOptions {
            episodes: 1,
            scenario: shared_types::scenario::Scenario::flat(),
            seed: 0,
            horizon_steps: shape.periods + 1,
            attach_timeout: Duration::from_secs(30),
        }),
        trace: None,
        scheduling: scheduling.describe(),
    };
    let summary = sim_server::serve::serve(&mut sim, &opts, |_| {})
        .with_context(|| format!("serving instance '{instance}'"))?;
    let report = sim_server::serve::report_json(
        &summary,
        &sim_server::serve::RunShape {
            mode: sim_server::serve::Pacing::Realtime,
            rate_hz: shape.rate_hz,
            wait: shape.wait,
            spin_us: shape.spin_us,
        },
        &scheduling,
    );
    println!("{report}");
    Ok(())
}

/// Runs this binary with `args` and returns its stdout parsed as JSON.
fn child_json(args: &[String]) -> Result<Value> {
    let exe = std::env::current_exe().context("finding this binary")?;
    let out = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
        .with_context(|| format!("running policy-runtime {}", args.join(" ")))?;
    if !out.status.success() {
        bail!("policy-runtime {} failed ({})", args.join(" "), out.status);
    }
    serde_json::from_slice(&out.stdout)
        .with_context(|| format!("reading the report of policy-runtime {}", args.join(" ")))
}

/// One bare loop: its JSON report.
fn bare(shape: &Shape) -> Result<Value> {
    let mut args = vec!["pace".to_string()];
    args.extend(ChildRun::of(shape).args());
    child_json(&args)
}

/// One real loop: the server's and the runtime's JSON reports.
fn real(shape: &Shape, repeat: usize) -> Result<(Value, Value)> {
    let instance = format!("rtbench-{}-{repeat}", std::process::id());
    let mut runtime = vec![
        "run".to_string(),
        "--instance".into(),
        instance.clone(),
        "--wait".into(),
        shape.wait.to_string(),
        "--json".into(),
    ];
    let mut server = vec!["serve-sim".to_string(), "--instance".into(), instance];
    server.extend(ChildRun::of(shape).args());
    if shape.rt {
        runtime.extend(["--rt".into(), "--cpu".into(), "1".into()]);
    }
    let exe = std::env::current_exe().context("finding this binary")?;
    let rt_child = Command::new(exe)
        .args(&runtime)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("starting policy-runtime run")?;
    let served = child_json(&server);
    let out = rt_child
        .wait_with_output()
        .context("waiting for policy-runtime run")?;
    let served = served?;
    let ran: Value = serde_json::from_slice(&out.stdout).context("reading the runtime's report")?;
    Ok((served, ran))
}

fn jitters(report: &Value) -> Result<(f64, f64)> {
    let p = &report["period_us"];
    let (p50, p99, p999) = (p["p50"].as_f64(), p["p99"].as_f64(), p["p999"].as_f64());
    match (p50, p99, p999) {
        (Some(a), Some(b), Some(c)) => Ok((b - a, c - a)),
        _ => bail!("a report without period percentiles: {report}"),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// `policy-runtime bench --realtime`.
pub fn bench(shape: &Shape, json_out: bool) -> Result<()> {
    shape.check()?;
    quadsim_ipc::quiet_logging();
    let mut rows = Vec::new();
    let (mut floor99, mut floor999, mut loop99, mut loop999, mut add99, mut add999) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for r in 0..shape.repeats {
        let b = bare(shape)?;
        let (served, ran) = real(shape, r)?;
        let (f99, f999) = jitters(&b)?;
        let (l99, l999) = jitters(&served)?;
        floor99.push(f99);
        floor999.push(f999);
        loop99.push(l99);
        loop999.push(l999);
        add99.push(l99 - f99);
        add999.push(l999 - f999);
        if !json_out {
            eprintln!(
                "repeat {}: bare loop jitter p99 {f99:.1} µs, p99.9 {f999:.1} µs; real loop p99 {l99:.1} µs, p99.9 {l999:.1} µs ({} misses); added {:.1} / {:.1} µs",
                r + 1,
                served["deadline_misses"],
                l99 - f99,
                l999 - f999
            );
        }
        rows.push(json!({"bare": b, "server": served, "runtime": ran}));
    }
    let obj = |a: Vec<f64>, b: Vec<f64>| json!({"p99": median(a), "p999": median(b)});
    let last = rows.last().cloned().unwrap_or(Value::Null);
    let report = json!({
        "repeats": shape.repeats,
        "periods": shape.periods,
        "rate_hz": shape.rate_hz,
        "spin_us": shape.spin_us,
        "wait": shape.wait.to_string(),
        "rt": shape.rt,
        "floor_jitter_us": obj(floor99, floor999),
        "loop_jitter_us": obj(loop99, loop999),
        "added_jitter_us": obj(add99, add999),
        "scheduling": {
            "bare": last["bare"]["scheduling"],
            "server": last["server"]["scheduling"],
            "runtime": last["runtime"]["scheduling"],
        },
        "runs": rows,
    });
    if json_out {
        println!("{report}");
    } else {
        println!(
            "real-time loop at {} Hz, {} periods, spin {} µs, wait {}, {} ({} repeats, interleaved):\n  \
             bare pacing loop jitter (median): p99 − p50 {:.1} µs, p99.9 − p50 {:.1} µs\n  \
             real loop jitter (median):        p99 − p50 {:.1} µs, p99.9 − p50 {:.1} µs\n  \
             added by the real loop (median):  p99 {:.1} µs, p99.9 {:.1} µs\n  \
             scheduling: server {}, runtime {}",
            shape.rate_hz,
            shape.periods,
            shape.spin_us,
            shape.wait,
            if shape.rt { "--rt" } else { "default scheduling" },
            shape.repeats,
            report["floor_jitter_us"]["p99"].as_f64().unwrap_or(f64::NAN),
            report["floor_jitter_us"]["p999"].as_f64().unwrap_or(f64::NAN),
            report["loop_jitter_us"]["p99"].as_f64().unwrap_or(f64::NAN),
            report["loop_jitter_us"]["p999"].as_f64().unwrap_or(f64::NAN),
            report["added_jitter_us"]["p99"].as_f64().unwrap_or(f64::NAN),
            report["added_jitter_us"]["p999"].as_f64().unwrap_or(f64::NAN),
            report["scheduling"]["server"],
            report["scheduling"]["runtime"],
        );
    }
    Ok(())
}
