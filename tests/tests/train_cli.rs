//! `trainer train` over real sim-server processes: worker count, kill and resume, a crashed
//! worker, refused checkpoints.

use quadsim_tests::{bin, run_failing, run_json, TempDir};
use std::time::{Duration, Instant};

const SMALL: [&str; 10] = [
    "--iterations",
    "3",
    "--directions",
    "3",
    "--top-b",
    "2",
    "--episode-steps",
    "200",
    "--seed",
    "5",
];

fn train(out: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["train", "--json", "--out", out.to_str().unwrap()];
    args.extend_from_slice(&SMALL);
    args.extend_from_slice(extra);
    run_json("trainer", &args)
}

#[test]
fn same_theta_with_one_two_and_three_workers() {
    let d = TempDir::new("workers");
    let a = train(&d.join("w1"), &["--workers", "1"]);
    let b = train(&d.join("w2"), &["--workers", "2"]);
    let c = train(&d.join("w3"), &["--workers", "3"]);
    assert_eq!(a["iterations"], 3);
    assert_eq!(a["theta_hash"], b["theta_hash"]);
    assert_eq!(a["theta_hash"], c["theta_hash"]);
    let policy_a = std::fs::read(d.join("w1").join("policy.json")).unwrap();
    let policy_c = std::fs::read(d.join("w3").join("policy.json")).unwrap();
    assert_eq!(policy_a, policy_c, "policy files identical byte for byte");
    let curve = std::fs::read_to_string(d.join("w1").join("curve.csv")).unwrap();
    assert_eq!(
        curve.lines().next(),
        Some("iteration,eval_return_per_step,eval_distance_m,eval_falls,mean_return_per_step,max_return_per_step,steps,wall_s"),
    );
    let iterations: Vec<&str> = curve
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        iterations,
        ["0", "1", "2", "3"],
        "a row per evaluation of θ_0..θ_3"
    );
    // The run folder's figures: the training curve and the distance curve, PNG and SVG.
    for stem in ["curve", "curve-distance"] {
        quadsim_tests::check_figure(&d.join("w1"), stem, 1000, "trainer train");
    }
}

#[test]
fn killed_run_resumed_ends_with_the_same_theta() {
    let d = TempDir::new("resume");
    let whole = train(&d.join("whole"), &[]);
    let out = d.join("killed");
    let mut args: Vec<String> = ["train", "--json", "--out", out.to_str().unwrap()]
        .iter()
        .map(|s| s.to_string())
        .collect();
    args.extend(SMALL.iter().map(|s| s.to_string()));
    let mut child = std::process::Command::new(bin("trainer"))
        .args(&args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it (SIGKILL) as soon as its first iteration is checkpointed.
    let curve = out.join("curve.csv");
    let start = Instant::now();
    loop {
        let rows = std::fs::read_to_string(&curve)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if rows >= 2 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint");
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let resumed = train(&out, &["--resume"]);
    assert_eq!(whole["theta_hash"], resumed["theta_hash"]);
    // It went on from the checkpoint, not from iteration 0 (θ depends only on the seed, so a
    // restart would give the same θ), and no iteration ran twice: the curve holds rows 0..=3
    // once each, equal to the uninterrupted run's in every column but the wall time.
    let from = resumed["resumed_from_iteration"].as_u64().unwrap();
    assert!((1..3).contains(&from), "resumed from iteration {from}");
    let rows = |dir: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("curve.csv"))
            .unwrap()
            .lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string())
            .collect()
    };
    let (a, b) = (rows(&d.join("whole")), rows(&out));
    assert_eq!(a.len(), 5, "header + iterations 0..=3");
    assert_eq!(a, b);
}

/// The curve rows of a run folder without their wall-time column.
fn curve_rows(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("curve.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn killed_mid_iteration_resumes_from_the_last_checkpoint() {
    // A batch is 4 evaluation + 2 × 3 exploration rollouts, so attempt 12 is the third of the
    // second batch (row 1, update 2): the trainer SIGKILLs itself 50 steps into it, after
    // update 1's checkpoint and before update 2's. The kill's moment is chosen by the test,
    // not by a race with the clock.
    let d = TempDir::new("midkill");
    let whole = train(&d.join("whole"), &[]);
    let out = d.join("killed");
    let mut args = vec!["train", "--json", "--out", out.to_str().unwrap()];
    args.extend_from_slice(&SMALL);
    args.extend([
        "--inject-crash",
        "12",
        "--inject-crash-steps",
        "50",
        "--inject-crash-trainer",
    ]);
    let killed = quadsim_tests::run("trainer", &args);
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(
        killed.status.signal(),
        Some(9),
        "died by SIGKILL: {killed:?}"
    );
    assert_eq!(
        curve_rows(&out).len(),
        2,
        "header + row 0 (update 1) checkpointed"
    );
    let resumed = train(&out, &["--resume"]);
    assert_eq!(resumed["resumed_from_iteration"], 1, "{resumed}");
    assert_eq!(whole["theta_hash"], resumed["theta_hash"]);
    assert_eq!(curve_rows(&d.join("whole")), curve_rows(&out));
}

#[test]
fn a_crashed_worker_changes_nothing() {
    let d = TempDir::new("crash");
    let clean = train(&d.join("clean"), &["--workers", "2"]);
    let crashed = train(
        &d.join("crashed"),
        &["--workers", "2", "--inject-crash", "4"],
    );
    // The injected crash costs one restart; a worker starved past its timeout on a loaded
    // machine may cost a second, which must not change θ either.
    let restarts = crashed["worker_restarts"].as_u64().unwrap();
    assert!((1..=2).contains(&restarts), "{crashed}");
    assert_eq!(clean["theta_hash"], crashed["theta_hash"]);
}

#[test]
fn truncated_or_foreign_checkpoints_are_refused() {
    let d = TempDir::new("badckpt");
    let out = d.join("run");
    train(&out, &[]);
    let ckpt = out.join("checkpoint.bin");
    let bytes = std::fs::read(&ckpt).unwrap();
    std::fs::write(&ckpt, &bytes[..bytes.len() / 2]).unwrap();
    let mut args = vec!["train", "--resume", "--out", out.to_str().unwrap()];
    args.extend_from_slice(&SMALL);
    let err = run_failing("trainer", &args);
    assert!(
        err.contains("checkpoint.bin") && err.contains("truncated"),
        "{err}"
    );
    std::fs::write(&ckpt, b"{\"not\": \"a checkpoint\"}").unwrap();
    let err = run_failing("trainer", &args);
    assert!(err.contains("not a quadsim checkpoint"), "{err}");
    // Nothing else in the folder was touched by the refused runs.
    assert!(out.join("policy.json").exists() && out.join("curve.csv").exists());
}

/// The README's `trainer train` defaults: the paper's ARS hyperparameters (§IV: 16 directions,
/// step size 0.03, noise 0.05), 20 iterations of 2000-step episodes on the 0.104 m heightfield
/// with randomized dynamics, 4 evaluation seeds, hold-last fall scoring, seed 0, and the run
/// folder `runs/imu-contacts-seed0`; read from the plan the run folder records.
#[test]
fn train_defaults_are_the_readmes() {
    let d = TempDir::new("defaults");
    // `--stop-after 0`: open the run folder with the default plan, run no iteration.
    let out = std::process::Command::new(bin("trainer"))
        .args(["train", "--stop-after", "0", "--via", "inproc"])
        .current_dir(&d.0)
        .output()
        .expect("run trainer");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let folder = d.join("runs").join("imu-contacts-seed0");
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(folder.join("config.json")).expect("config.json"))
            .expect("JSON");
    let ars = &plan["ars"];
    assert_eq!(plan["iterations"], 20);
    assert_eq!(ars["obs"], "imu-contacts");
    assert_eq!(ars["directions"], 16);
    assert_eq!(ars["top_b"], 16);
    assert_eq!(ars["step_size"], 0.03);
    assert_eq!(ars["noise"], 0.05);
    assert_eq!(ars["episode_steps"], 2000);
    assert_eq!(ars["terrain"]["rough"]["max_height_m"], 0.104);
    assert_eq!(ars["eval_episodes"], 4);
    assert_eq!(ars["randomize_dynamics"], true);
    assert_eq!(ars["fall_scoring"], "hold-last");
    assert_eq!(ars["seed"], 0);
    assert_eq!(plan["robot"], "<bundled quadsim_minimal.urdf>");
}
