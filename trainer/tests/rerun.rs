//! Rerun recordings read back with rerun-sdk's dataframe API (`viewer/python/readback.py`):
//! `trainer rollout --steps 500 --rerun`, and `eval push --trace --rerun` / `replay --rerun` of
//! the trace it wrote. Each must hold the entity paths (base, the 12 joints' child links, the
//! 4 feet, terrain, plots; the ball for the push test), exactly the episode's steps, and the
//! base position of the last step equal to the episode's, rounded to f32, bit for bit.
//!
//! Needs `QUADSIM_RERUN_PYTHON`: a Python with rerun-sdk==0.36.3 and the packages of
//! `viewer/python/requirements.txt` (`.ci/run` makes one in `target/rerun-venv`). Without it
//! the test fails rather than skips: it only builds with `--features rerun`, where a recording
//! that nobody reads back would prove nothing.

use policy_runtime::PolicyFile;
use rollouts::rollout::{run_episode, EpisodeSpec};
use shared_types::config::SimConfig;
use shared_types::robot::RobotDescription;
use shared_types::scenario::Scenario;
use sim_server::Sim;
use std::path::Path;
use std::process::Command;

const READBACK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../viewer/python/readback.py");

fn trainer(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("run trainer");
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "trainer {args:?} failed:\n{out}\n{err}");
    format!("{out}{err}")
}

/// Runs readback.py on `rrd`; panics with its output unless every check passed.
fn read_back(rrd: &Path, steps: usize, base_f_world: [f64; 3], seed: u64, ball: bool) {
    let python = std::env::var_os("QUADSIM_RERUN_PYTHON").expect(
        "set QUADSIM_RERUN_PYTHON to a python with rerun-sdk==0.36.3 \
         (python3 -m venv V && V/bin/pip install -r viewer/python/requirements.txt)",
    );
    // `{:?}` prints the shortest text that parses back to the same f64.
    let xyz = format!(
        "{:?},{:?},{:?}",
        base_f_world[0], base_f_world[1], base_f_world[2]
    );
    let mut cmd = Command::new(python);
    cmd.arg(READBACK)
        .arg(rrd)
        .args(["--steps", &steps.to_string(), "--base-xyz", &xyz])
        .args(["--seed", &seed.to_string()]);
    if ball {
        cmd.arg("--ball");
    }
    let o = cmd.output().expect("run readback.py");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    println!("{}:\n{text}", rrd.display());
    assert!(
        o.status.success(),
        "read-back of {} failed:\n{text}",
        rrd.display()
    );
    assert!(!text.contains("FAIL"), "{text}");
}

#[test]
fn a_rollout_recording_reads_back_with_the_rollouts_last_base_position() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rrd = dir.path().join("a.rrd");
    let said = trainer(&[
        "rollout",
        "--steps",
        "500",
        "--rerun",
        rrd.to_str().unwrap(),
    ]);
    assert!(said.contains("wrote 500 steps to"), "{said}");
    // The same episode here, independently of the binary: the open-loop gait on flat ground,
    // seed 0, the bundled robot and the default config (the rollout's defaults).
    let desc = RobotDescription::bundled();
    let cfg = SimConfig::default();
    let file = PolicyFile::from_spec("zero", None).unwrap();
    let kin = shared_types::kinematics::from_description(&desc);
    let mut controller = file.controller("zero", &kin, cfg.control_dt_s).unwrap();
    let mut sim = Sim::new(desc, cfg).unwrap();
    let spec = EpisodeSpec {
        scenario: Scenario::flat(),
        seed: 0,
        horizon_steps: 500,
        stop_at_distance_m: None,
    };
    let mut last = None;
    let r = run_episode(&mut sim, &mut controller, &spec, |s, _| {
        last = Some(s.truth.base_pos_f_world)
    })
    .unwrap();
    assert_eq!(r.steps, 500);
    read_back(&rrd, 500, last.unwrap(), 0, false);
}

#[test]
fn eval_and_replay_recordings_of_a_push_trace_read_back_with_the_traces_bits() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("eval");
    let rrd_dir = dir.path().join("rrd");
    // 350 steps: the ball is launched at 3 s and hits about 0.1 s later.
    trainer(&[
        "eval",
        "push",
        "--episodes",
        "1",
        "--max-steps",
        "350",
        "--via",
        "inproc",
        "--workers",
        "1",
        "--no-open-loop",
        "--trace",
        "--out",
        out.to_str().unwrap(),
        "--rerun",
        rrd_dir.to_str().unwrap(),
    ]);
    let trace_file = out.join("traces").join("push-episode-00000.trace");
    let t = rollouts::trace::load(&trace_file).expect("the trace eval wrote");
    let last = t.steps.last().expect("steps").sample.truth.base_pos_f_world;
    let seed = t.header.spec.seed;
    read_back(
        &rrd_dir.join("push-episode-00000.rrd"),
        t.steps.len(),
        last,
        seed,
        true,
    );
    let replayed = dir.path().join("replay.rrd");
    let said = trainer(&[
        "replay",
        trace_file.to_str().unwrap(),
        "--rerun",
        replayed.to_str().unwrap(),
    ]);
    assert!(said.contains("bit-identical"), "{said}");
    read_back(&replayed, t.steps.len(), last, seed, true);
}
