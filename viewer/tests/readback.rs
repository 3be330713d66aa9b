//! Writes the demo's 500-step recording and reads it back with rerun-sdk's dataframe API
//! (`python/readback.py`): entity paths, step count, the last base position to the f32 bit.
//!
//! Runs when `QUADSIM_RERUN_PYTHON` names a Python with rerun-sdk, pyarrow, numpy and
//! datafusion (see the README); otherwise it says so and passes.

#[path = "../examples/support/synth.rs"]
mod synth;

use quadsim_viewer::{BallSpec, Recorder, RecorderOptions};
use std::path::PathBuf;
use std::process::Command;

const STEPS: u64 = 500;

#[test]
fn recording_reads_back_with_rerun_sdk() {
    let Some(python) = std::env::var_os("QUADSIM_RERUN_PYTHON") else {
        eprintln!(
            "skipped: set QUADSIM_RERUN_PYTHON to a python with rerun-sdk==0.36.3, numpy, \
             pyarrow and datafusion==54.0.0 to read the recording back"
        );
        return;
    };
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("readback-demo.rrd");
    let options = RecorderOptions {
        ball: Some(BallSpec {
            radius_m: synth::BALL_RADIUS_M,
            color_rgba: [220, 60, 160, 255],
        }),
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create_with(
        &path,
        &synth::info(),
        &synth::robot(),
        &synth::terrain(),
        &options,
    )
    .expect("create");
    let mut sim = synth::Synth::new(true);
    let mut last_base = [f64::NAN; 3];
    for step in 0..STEPS {
        let frame = sim.frame(step);
        last_base = frame.link_poses_f_world[0].translation_m;
        rec.log_step(&frame).expect("log_step");
    }
    assert_eq!(rec.finish().expect("finish"), STEPS);

    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/readback.py");
    let xyz = format!("{:?},{:?},{:?}", last_base[0], last_base[1], last_base[2]);
    let out = Command::new(&python)
        .arg(&script)
        .arg(&path)
        .args([
            "--steps",
            &STEPS.to_string(),
            "--base-xyz",
            &xyz,
            "--ball",
            "--seed",
            "0",
        ])
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python:?}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "read-back failed:\n{stdout}");
    assert!(stdout.contains("\nPASS"), "no PASS line:\n{stdout}");
}
