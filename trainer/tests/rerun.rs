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
/// `realtime`: the recording is a realtime trace's with this many deadline misses.
fn read_back(
    rrd: &Path,
    steps: usize,
    base_f_world: [f64; 3],
    seed: u64,
    ball: bool,
    realtime: Option<usize>,
) {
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
    if let Some(misses) = realtime {
        cmd.args(["--realtime", &misses.to_string()]);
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
    read_back(&rrd, 500, last.unwrap(), 0, false, None);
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
        None,
    );
    let replayed = dir.path().join("replay.rrd");
    let said = trainer(&[
        "replay",
        trace_file.to_str().unwrap(),
        "--rerun",
        replayed.to_str().unwrap(),
    ]);
    assert!(said.contains("bit-identical"), "{said}");
    read_back(&replayed, t.steps.len(), last, seed, true, None);
}

/// A realtime trace (written here from a lockstep episode of the open-loop gait, with steps
/// 100–109 marked as holding step 99's action and 110–114 as the standing pose: what the servos
/// got is what they got, so it replays bit for bit) recorded by `trainer replay --rerun`: the
/// misses are on the timeline as a series with 15 steps at 1, beside the servo-target lane.
#[test]
fn a_realtime_trace_recording_shows_its_deadline_misses() {
    use shared_types::episode::SimEndpoint;
    use sim_server::rt_trace::{Applied, RealtimeHeader, RealtimeStep, RealtimeTrace};
    let dir = tempfile::tempdir().expect("temp dir");
    let desc = RobotDescription::bundled();
    let cfg = SimConfig::default();
    let file = PolicyFile::from_spec("zero", None).unwrap();
    let kin = shared_types::kinematics::from_description(&desc);
    let mut controller = file.controller("zero", &kin, cfg.control_dt_s).unwrap();
    let spec = EpisodeSpec {
        scenario: Scenario::flat(),
        seed: 0,
        horizon_steps: 200,
        stop_at_distance_m: None,
    };
    // Step k's sample is the one its targets answered: the reset sample, then each step's.
    let mut before = SimEndpoint::reset(&mut Sim::new(desc.clone(), cfg.clone()).unwrap(), &spec)
        .expect("reset");
    let mut steps = Vec::new();
    let mut sim = Sim::new(desc.clone(), cfg.clone()).unwrap();
    let result = run_episode(&mut sim, &mut controller, &spec, |s, q| {
        let k = steps.len() as u64;
        let applied = match k {
            100..=109 => Applied::Held { from: 99 },
            110..=114 => Applied::Stand,
            _ => Applied::Own,
        };
        steps.push(RealtimeStep {
            sample: before,
            applied,
            q_target: *q,
        });
        before = *s;
    })
    .unwrap();
    let trace = RealtimeTrace {
        header: RealtimeHeader {
            quadsim_version: env!("CARGO_PKG_VERSION").to_string(),
            spec,
            sim: cfg,
            robot_urdf: shared_types::robot::BUNDLED_URDF.to_string(),
            robot_source: desc.source.clone(),
            rate_hz: 100.0,
            wait_mode: "futex".into(),
            scheduling: "SCHED_OTHER".into(),
            state_hash: result.state_hash,
        },
        steps,
        result,
    };
    let trace_file = dir.path().join("episode-1.trace");
    sim_server::rt_trace::save(&trace, &trace_file).expect("save");
    let rrd = dir.path().join("rt.rrd");
    let said = trainer(&[
        "replay",
        trace_file.to_str().unwrap(),
        "--verify",
        "--rerun",
        rrd.to_str().unwrap(),
    ]);
    assert!(said.contains("bit-identical"), "{said}");
    assert!(said.contains("15 deadline misses replayed"), "{said}");
    assert!(said.contains("wrote 200 steps to"), "{said}");
    // A realtime trace holds the sample sent at each step (the one its targets answered), and
    // that is what its recording draws: the last step shows the sample before the last step.
    let drawn_last = trace.steps.last().unwrap().sample.truth.base_pos_f_world;
    read_back(&rrd, 200, drawn_last, 0, false, Some(15));
}
