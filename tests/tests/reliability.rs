//! Reliability over real processes: signals stop every binary cleanly, instances are private and
//! listed, a run folder has one writer, and bad inputs are refused with what is wrong.
//!
//! Timing bounds are generous (the machine is shared and loaded): each states what was measured
//! and allows an order of magnitude more. The assertions that matter are on exit codes, files
//! and counters.

use quadsim_tests::{
    bin, listed_instance, run, run_failing, stop_runtime_mid_episode, wait_served, wait_until,
    InstanceGuard, Proc, TempDir,
};
use std::io::{BufRead, BufReader, Read};
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

fn name(tag: &str) -> String {
    format!("rel-{tag}-{}", std::process::id())
}

/// Every file of `instance` in /dev/shm and under the private root.
fn files_of(instance: &str) -> Vec<PathBuf> {
    quadsim_ipc::instances::files_of(instance).expect("list instances")
}

#[test]
fn sigterm_stops_a_lone_server_with_exit_0_and_no_files_left() {
    let inst = name("lone");
    let _c = InstanceGuard::new(&inst);
    let mut s = Proc::spawn("sim-server", &["serve", "--instance", &inst]);
    wait_served(&inst);
    assert!(!files_of(&inst).is_empty());
    s.signal(libc::SIGTERM);
    // Measured: ~20 ms; the issue asks for 1 s; 10 s allows for a loaded machine.
    let (code, took) = s.exit_within(Duration::from_secs(10)).expect("exits");
    let err = s.stderr();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    assert!(took < Duration::from_secs(10));
    assert_eq!(files_of(&inst), Vec::<PathBuf>::new(), "files left");
}

#[test]
fn sigterm_to_a_server_with_a_runtime_attached_ends_both() {
    let inst = name("pair");
    let _c = InstanceGuard::new(&inst);
    let mut s = Proc::spawn("sim-server", &["serve", "--instance", &inst]);
    wait_served(&inst);
    let mut r = Proc::spawn("policy-runtime", &["run", "--instance", &inst]);
    // The runtime says when it is attached; before that line it may still be opening the
    // services, and a server that goes away then leaves it waiting for another (its connect
    // timeout), which is not what this test is about.
    let mut early = String::new();
    let mut lines = BufReader::new(r.0.stderr.take().expect("stderr piped"));
    while !early.contains("attached to sim-server") {
        let mut line = String::new();
        if lines.read_line(&mut line).expect("read stderr") == 0 {
            panic!("the runtime ended before attaching:\n{early}");
        }
        early.push_str(&line);
    }
    s.signal(libc::SIGTERM);
    let (code, _) = s
        .exit_within(Duration::from_secs(10))
        .expect("server exits");
    assert_eq!(code, Some(0));
    // Measured ~25 ms after the server on a quiet machine (its wait checks the server's
    // liveness every 20 ms, `LIVENESS_INTERVAL`); the issue's bound is 10 s.
    let (code, _) = r
        .exit_within(Duration::from_secs(10))
        .expect("runtime exits");
    let mut err = early;
    lines.read_to_string(&mut err).expect("read stderr");
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("the sim-server went away"), "{err}");
    assert!(err.contains("latency"), "{err}");
    assert_eq!(files_of(&inst), Vec::<PathBuf>::new(), "files left");
}

#[test]
fn a_runtime_waiting_for_its_server_stops_on_sigint() {
    let inst = name("nobody");
    let _c = InstanceGuard::new(&inst);
    let mut r = Proc::spawn("policy-runtime", &["run", "--instance", &inst]);
    // Wait for its node (it creates the services while waiting).
    wait_until("its node", Duration::from_secs(30), || {
        !files_of(&inst).is_empty()
    });
    r.signal(libc::SIGINT);
    // The connect timeout is 30 s: exiting well before it shows SIGINT was honoured.
    let (code, took) = r.exit_within(Duration::from_secs(20)).expect("exits");
    let err = r.stderr();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("stopped by SIGINT"), "{err}");
    assert!(took < Duration::from_secs(20));
}

#[test]
fn a_runtime_stopped_and_continued_in_a_realtime_episode_carries_on() {
    let inst = name("stop");
    let _c = InstanceGuard::new(&inst);
    let mut s = Proc::spawn(
        "sim-server",
        &[
            "serve",
            "--instance",
            &inst,
            "--mode",
            "realtime",
            "--episodes",
            "1",
            "--steps",
            "400",
        ],
    );
    wait_served(&inst);
    let mut r = Proc::spawn("policy-runtime", &["run", "--instance", &inst, "--json"]);
    stop_runtime_mid_episode(&inst, &r, Duration::from_secs(1));
    let (code, _) = s
        .exit_within(Duration::from_secs(60))
        .expect("episode ends");
    let err = s.stderr();
    assert_eq!(code, Some(0), "{err}");
    // 1 s stopped at 100 Hz: ~100 misses; at least half must be counted.
    let misses: u64 = err
        .lines()
        .find(|l| l.contains("episode 1 (flat"))
        .and_then(|l| l.split(", ").find(|p| p.ends_with("deadline misses")))
        .and_then(|p| p.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no episode line: {err}"));
    assert!(misses >= 50, "{misses} misses: {err}");
    assert!(err.contains("400 steps, horizon"), "{err}");
    let (code, _) = r
        .exit_within(Duration::from_secs(10))
        .expect("runtime exits");
    let out = r.stdout();
    let rerr = r.stderr();
    assert_eq!(code, Some(0), "{rerr}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect(&out);
    // It answered steps after the stop: more than the 50 before it.
    assert!(v["steps"].as_u64().unwrap() > 60, "{out}");
    assert_eq!(v["exit"], "the sim-server went away", "{out}");
    assert!(!rerr.contains("InterruptSignal"), "{rerr}");
}

#[test]
fn a_second_server_is_told_who_serves_and_files_are_private() {
    let inst = name("twice");
    let _c = InstanceGuard::new(&inst);
    let mut s = Proc::spawn("sim-server", &["serve", "--instance", &inst]);
    let pid = wait_served(&inst);
    assert_eq!(pid, s.0.id());
    let err = run_failing("sim-server", &["serve", "--instance", &inst]);
    assert!(
        err.contains(&format!("already served by sim-server pid {pid}")),
        "{err}"
    );
    let files = files_of(&inst);
    assert!(files.len() >= 9, "{files:?}");
    for f in &files {
        let mode = std::fs::symlink_metadata(f).unwrap().permissions().mode();
        assert_eq!(mode & 0o077, 0, "{} has mode {:o}", f.display(), mode);
    }
    let root = quadsim_ipc::ipc_root().unwrap();
    let mode = std::fs::metadata(root).unwrap().permissions().mode();
    assert_eq!(mode & 0o777, 0o700, "{root}");
    s.signal(libc::SIGTERM);
    assert_eq!(s.exit_within(Duration::from_secs(10)).unwrap().0, Some(0));
}

#[test]
fn instances_lists_a_killed_server_as_dead_and_cleans_it() {
    let inst = name("dead");
    let _c = InstanceGuard::new(&inst);
    let mut s = Proc::spawn("sim-server", &["serve", "--instance", &inst]);
    let pid = wait_served(&inst);
    let me = listed_instance(&run("sim-server", &["instances", "--json"]), &inst);
    assert_eq!(me["server_pid"], pid);
    assert_eq!(me["alive"], true);
    assert!(me["bytes"].as_u64().unwrap() > 0);
    // A live instance is never cleaned.
    run("sim-server", &["instances", "--clean"]);
    assert!(!files_of(&inst).is_empty());
    s.0.kill().unwrap();
    s.0.wait().unwrap();
    let me = listed_instance(&run("sim-server", &["instances", "--json"]), &inst);
    assert_eq!(me["alive"], false, "{me}");
    assert!(me["files"].as_u64().unwrap() > 0);
    let out = run("sim-server", &["instances", "--clean"]);
    assert!(out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stdout).contains(&format!("removed {inst}")),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(files_of(&inst), Vec::<PathBuf>::new());
}

#[test]
fn a_run_folder_has_one_writer_and_sigterm_leaves_it_resumable() {
    let d = TempDir::new("rel-lock");
    let out = d.join("run");
    let out_s = out.to_str().unwrap();
    let args = [
        "train",
        "--via",
        "inproc",
        "--workers",
        "1",
        "--iterations",
        "200",
        "--episode-steps",
        "100",
        "--directions",
        "1",
        "--top-b",
        "1",
        "--out",
        out_s,
    ];
    let mut first = Proc::spawn("trainer", &args);
    wait_until("a checkpoint", Duration::from_secs(120), || {
        out.join("checkpoint.bin").exists()
    });
    let err = run_failing("trainer", &[&args[..], &["--seed", "5"]].concat());
    assert!(
        err.contains(&format!("in use by another trainer (pid {})", first.0.id())),
        "{err}"
    );
    let err = run_failing("trainer", &[&args[..], &["--resume"]].concat());
    assert!(err.contains("in use by another trainer"), "{err}");
    first.signal(libc::SIGTERM);
    let (code, _) = first.exit_within(Duration::from_secs(60)).expect("exits");
    let err = first.stderr();
    assert_eq!(code, Some(143), "{err}");
    assert!(err.contains("consistent checkpoint"), "{err}");
    assert!(err.contains("--resume"), "{err}");
    // No terminal: progress lines replace the bar.
    assert!(err.contains("iteration 0/200"), "{err}");
    // The folder is free again and its checkpoint loads: a resume with a smaller target that
    // is already reached only evaluates.
    let done: u64 = err
        .lines()
        .filter_map(|l| {
            l.strip_prefix("iteration ")?
                .split('/')
                .next()?
                .parse()
                .ok()
        })
        .max()
        .unwrap();
    let it = (done + 1).to_string();
    let mut resume = args.to_vec();
    resume[6] = &it;
    let r = run("trainer", &[&resume[..], &["--resume", "--json"]].concat());
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

#[test]
fn a_sim_server_that_exits_is_reported_with_its_status() {
    let out = Command::new(bin("trainer"))
        .args(["rollout", "--via", "ipc", "--steps", "10"])
        .env("QUADSIM_SIM_SERVER", "/bin/false")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("sim-server exited with status 1"), "{err}");
}

#[test]
fn bad_inputs_are_refused_with_what_is_wrong() {
    let d = TempDir::new("rel-inputs");
    let cfg = d.join("c.json");
    std::fs::write(&cfg, r#"{"servo": {"kd_nm_s_per_rad": 1e400}}"#).unwrap();
    let c = cfg.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["rollout", "--steps", "0"], "--steps 0"),
        (vec!["eval", "flat", "--episodes", "0"], "--episodes 0"),
        (vec!["eval", "flat", "--workers", "0"], "--workers 0"),
        (vec!["train", "--workers", "0"], "--workers 0"),
        (
            vec!["--config", "/dev/zero", "rollout"],
            "not a regular file",
        ),
        (vec!["--urdf", "/dev/zero", "rollout"], "not a regular file"),
        (
            vec!["rollout", "--policy", "/dev/zero"],
            "not a regular file",
        ),
        (vec!["--config", c, "rollout"], "servo.kd_nm_s_per_rad"),
    ];
    for (args, want) in cases {
        let start = Instant::now();
        let err = run_failing("trainer", &args);
        assert!(err.contains(want), "{args:?}: {err}");
        // Refusals come before any work (measured < 0.1 s).
        assert!(start.elapsed() < Duration::from_secs(20), "{args:?} slow");
    }
    let good = d.join("good.json");
    std::fs::write(&good, "{}").unwrap();
    let err = run_failing(
        "trainer",
        &["--config", good.to_str().unwrap(), "replay", "x.trace"],
    );
    assert!(err.contains("--config is not used"), "{err}");
    let bad = d.join("bad.json");
    std::fs::write(&bad, r#"{"fall": {"max_tilt_rad": -1}}"#).unwrap();
    let err = run_failing(
        "sim-server",
        &["--config", bad.to_str().unwrap(), "run", "--steps", "1"],
    );
    assert!(
        err.contains("fall.max_tilt_rad") && err.contains("-1") && err.contains("(0, π]"),
        "{err}"
    );
    let err = run_failing("sim-server", &["run", "--steps", "0"]);
    assert!(err.contains("--steps 0"), "{err}");
}

#[test]
fn an_evaluation_without_a_terminal_prints_progress_lines() {
    // stderr is a pipe here, as in CI, nohup or a Slurm log: the bar is replaced by lines.
    let out = run(
        "trainer",
        &[
            "eval",
            "survival",
            "--via",
            "inproc",
            "--episodes",
            "3",
            "--max-steps",
            "40",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    for n in 1..=3 {
        assert!(
            err.contains(&format!("survival policy: {n}/3 episodes")),
            "no line for episode {n}:\n{err}"
        );
    }
}

/// The state letter of `pid` in `/proc/PID/stat` (`T`: stopped).
fn proc_state(pid: u32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // "pid (comm) S …": the state follows the last ')' (comm may hold spaces or parens).
    stat.rsplit_once(')')?.1.trim_start().chars().next()
}

/// Stops `p` (SIGSTOP), queues SIGINT and SIGTERM while it is stopped, and continues it: on
/// SIGCONT the kernel delivers both before the process runs on, so whichever handler runs first
/// sets the stop flag and the other finds it set. Which one is first depends on which threads
/// take them, hence 130 or 143 below; no sleep decides anything.
fn two_signals_at_once(p: &Proc) {
    let pid = p.0.id();
    p.signal(libc::SIGSTOP);
    wait_until(&format!("{pid} to stop"), Duration::from_secs(30), || {
        proc_state(pid) == Some('T')
    });
    p.signal(libc::SIGINT);
    p.signal(libc::SIGTERM);
    p.signal(libc::SIGCONT);
}

/// The README's "a second SIGINT/SIGTERM exits at once (130 / 143)", for each binary: after
/// two signals the process exits 128 + the second's number at once, without the clean stop a
/// single signal gets (exit 0 for the servers, tested above; the trainer would finish its
/// iteration first). The sim-server's files are left behind, as `_exit` leaves them.
#[test]
fn a_second_signal_exits_at_once_with_128_plus_its_number() {
    // The sim-server, serving.
    let inst = name("second");
    let _c = InstanceGuard::new(&inst);
    let mut s = Proc::spawn_quiet("sim-server", &["serve", "--instance", &inst]);
    wait_served(&inst);
    two_signals_at_once(&s);
    let second = [Some(130), Some(143)];
    let (code, _) = s.exit_within(Duration::from_secs(10)).expect("exits");
    assert!(second.contains(&code), "sim-server: {code:?}");
    assert!(
        !files_of(&inst).is_empty(),
        "a clean stop would have removed its files"
    );

    // The policy-runtime, waiting for a server.
    let inst = name("second-rt");
    let _c2 = InstanceGuard::new(&inst);
    let mut r = Proc::spawn_quiet("policy-runtime", &["run", "--instance", &inst]);
    wait_until("the runtime to open", Duration::from_secs(30), || {
        !files_of(&inst).is_empty()
    });
    two_signals_at_once(&r);
    let (code, _) = r.exit_within(Duration::from_secs(10)).expect("exits");
    assert!(second.contains(&code), "policy-runtime: {code:?}");

    // The trainer, in the middle of an iteration far longer than the bound below: 40
    // rollouts of 20 000 steps (≥ 60 s of CPU time here); a single signal would wait for it.
    let dir = TempDir::new("second-signal");
    let out = dir.join("run");
    let mut t = Proc::spawn_quiet(
        "trainer",
        &[
            "train",
            "--via",
            "inproc",
            "--iterations",
            "2",
            "--episode-steps",
            "20000",
            "--directions",
            "16",
            "--terrain",
            "flat",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    wait_until("a run folder", Duration::from_secs(60), || {
        out.join("config.json").exists()
    });
    two_signals_at_once(&t);
    let (code, took) = t.exit_within(Duration::from_secs(20)).expect("exits");
    assert!(second.contains(&code), "trainer: {code:?}");
    assert!(took < Duration::from_secs(20));
    assert!(
        !out.join("checkpoint.bin").exists(),
        "no iteration finished: it was abandoned"
    );
}
