//! Every run ends: a signal stops in-process runs between steps with 128 + signal, files that
//! would block (FIFOs) are refused up front, numbers have ranges that are refused with the
//! range (never a panic), and evaluation folders never mix two runs.

use quadsim_tests::{run, Proc, TempDir};
use std::path::Path;
use std::time::Duration;

/// Starts `trainer args`, lets it get going, sends `sig`, and returns its exit code, how long
/// it took after the signal, and its stderr.
fn stopped_by(sig: i32, args: &[&str]) -> (Option<i32>, Duration, String) {
    let mut p = Proc::spawn("trainer", args);
    // Past start-up (the janitor, loading the robot), into the episodes.
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        p.0.try_wait().unwrap().is_none(),
        "trainer {args:?} ended before the signal: {}",
        p.stderr()
    );
    p.signal(sig);
    let (code, took) = p
        .exit_within(Duration::from_secs(30))
        .unwrap_or_else(|| panic!("trainer {args:?} ignores signal {sig}"));
    (code, took, p.stderr())
}

#[test]
fn in_process_rollouts_and_evaluations_stop_at_the_first_signal() {
    let rollout = ["rollout", "--via", "inproc", "--steps", "1000000"];
    for (sig, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let (c, took, err) = stopped_by(sig, &rollout);
        assert_eq!(c, Some(code), "{err}");
        // Measured: ~0.1 s (one control step, then the exit); the issue asks for 1 s.
        assert!(took < Duration::from_secs(1), "took {took:?}");
        assert!(err.contains("stopped by"), "{err}");
    }
    let dir = TempDir::new("eval-sigterm");
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    let eval = [
        "eval",
        "survival",
        "--via",
        "inproc",
        "--workers",
        "1",
        "--episodes",
        "2",
        "--max-steps",
        "50000",
        "--out",
        out_s,
    ];
    let (c, took, err) = stopped_by(libc::SIGTERM, &eval);
    assert_eq!(c, Some(143), "{err}");
    assert!(took < Duration::from_secs(1), "took {took:?}");
    // Episodes the stop cut short are not counted as finished (it printed "2/2 episodes").
    assert!(!err.contains("2/2 episodes"), "{err}");
    assert!(
        !out.join("episodes.jsonl").exists() && !out.join("summary.json").exists(),
        "a stopped evaluation wrote records"
    );
}

#[test]
fn fifos_are_refused_up_front_as_not_regular_files() {
    let dir = TempDir::new("fifo");
    let fifo = dir.join("pipe");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a path in this test's folder.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let f = fifo.to_str().unwrap();
    for args in [
        vec!["rollout", "--policy", f],
        vec!["--config", f, "rollout"],
        vec!["--urdf", f, "rollout"],
        vec!["replay", f],
    ] {
        let mut p = Proc::spawn("trainer", &args);
        // Before, each blocked in open() for ever.
        let (code, _) = p
            .exit_within(Duration::from_secs(20))
            .unwrap_or_else(|| panic!("trainer {args:?} blocks on the FIFO"));
        let err = p.stderr();
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(
            err.contains("a FIFO (named pipe), not a regular file"),
            "{args:?}: {err}"
        );
        assert!(err.contains(f), "{args:?} does not name the file: {err}");
    }
}

#[test]
fn huge_numbers_are_range_errors_that_give_the_range() {
    // (binary, its command line, what the error must say)
    let cases = [
        (
            "policy-runtime",
            "run --instance x --connect-timeout-s 1e300",
            "--connect-timeout-s 1e300: out of range; must be > 0 and at most 86400 s",
        ),
        (
            "sim-server",
            "serve --instance x --peer-timeout-s 1e300",
            "--peer-timeout-s 1e300: out of range",
        ),
        (
            "sim-server",
            "serve --instance x --episodes 1 --attach-timeout-s 1e300",
            "--attach-timeout-s 1e300: out of range",
        ),
        (
            "sim-server",
            "serve --instance x --episodes 1 --steps 0",
            "--steps 0: out of range; must be from 1 to 10000000 steps",
        ),
        (
            "trainer",
            "rollout --steps 18446744073709551615",
            "--steps 18446744073709551615: out of range",
        ),
        ("trainer", "rollout --steps 0", "--steps 0: out of range"),
        (
            "sim-server",
            "stand --seconds 1e300",
            "--seconds 1e300: out of range; must be > 0 and at most 86400 s",
        ),
    ];
    for (bin, line, want) in cases {
        let args: Vec<&str> = line.split_whitespace().collect();
        let out = run(bin, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        // 1: a bad value (2 is clap's, for a command line that does not parse); never 101.
        assert_eq!(out.status.code(), Some(1), "{bin} {args:?}: {err}");
        assert!(err.contains(want), "{bin} {args:?}: {err}");
        assert!(!err.contains("panicked"), "{bin} {args:?}: {err}");
    }
}

fn eval_into(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "eval",
        "flat",
        "--via",
        "inproc",
        "--workers",
        "1",
        "--max-steps",
        "20",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run("trainer", &args)
}

#[test]
fn an_evaluation_folder_holds_one_evaluation() {
    let dir = TempDir::new("eval-out");
    let out = dir.join("flat");
    let first = eval_into(&out, &["--trace"]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(out.join("traces").is_dir());
    // A rerun into it would leave the old traces/ beside new records: refused.
    let again = eval_into(&out, &[]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(1), "{err}");
    assert!(err.contains("holds another evaluation"), "{err}");
    assert!(err.contains("--force"), "{err}");
    let forced = eval_into(&out, &["--force"]);
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    assert!(out.join("episodes.jsonl").is_file());
    assert!(!out.join("traces").exists(), "--force left the old traces/");
    // While one evaluation holds the folder, another is refused.
    let lock = std::process::Command::new("flock")
        .args([
            "--exclusive",
            out.join(".lock").to_str().unwrap(),
            "sleep",
            "5",
        ])
        .spawn();
    if let Ok(mut holder) = lock {
        std::thread::sleep(Duration::from_millis(300));
        let busy = eval_into(&out, &["--force"]);
        let err = String::from_utf8_lossy(&busy.stderr);
        assert_eq!(busy.status.code(), Some(1), "{err}");
        assert!(err.contains("in use by another"), "{err}");
        let _ = holder.kill();
        let _ = holder.wait();
    }
    // merge A B --out A would overwrite shard A.
    let b = dir.join("other");
    std::fs::create_dir_all(&b).unwrap();
    let merged = run(
        "trainer",
        &[
            "merge",
            out.to_str().unwrap(),
            b.to_str().unwrap(),
            "--out",
            &format!("{}/.", out.display()),
        ],
    );
    let err = String::from_utf8_lossy(&merged.stderr);
    assert_eq!(merged.status.code(), Some(1), "{err}");
    assert!(err.contains("is the shard folder"), "{err}");
}

#[test]
fn a_missing_child_binary_is_named() {
    let out = std::process::Command::new(quadsim_tests::bin("trainer"))
        .args(["rollout", "--via", "runtime", "--steps", "10"])
        .env("QUADSIM_POLICY_RUNTIME", "/nonexistent/policy-runtime")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot start /nonexistent/policy-runtime"),
        "{err}"
    );
}

#[test]
fn a_runtime_stopped_before_any_step_reports_no_samples_not_zeros() {
    let inst = format!("noserver-{}-x", std::process::id());
    let mut p = Proc::spawn(
        "policy-runtime",
        &["run", "--instance", &inst, "--policy", "zero"],
    );
    std::thread::sleep(Duration::from_millis(800));
    p.signal(libc::SIGTERM);
    let (code, _) = p.exit_within(Duration::from_secs(10)).expect("exits");
    let err = p.stderr();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("no latency or period samples"), "{err}");
    assert!(!err.contains("p50 0.0"), "{err}");
}
