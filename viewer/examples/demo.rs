//! A 500-step recording of a synthetic trotting quadruped over a heightfield, with a ball —
//! the whole pipeline without quadsim.
//!
//! ```sh
//! cargo run --release -p quadsim-viewer --features rerun --example demo -- [OUT.rrd] [--steps N] [--no-ball]
//! rerun OUT.rrd        # pip install rerun-sdk==0.36.3
//! ```
//!
//! Prints the last step's base position (f64 and the f32 Rerun stores) for the read-back check.

#[path = "support/synth.rs"]
mod synth;

use quadsim_viewer::{BallSpec, Recorder, RecorderOptions};
use std::process::ExitCode;
use std::time::Instant;

fn main() -> ExitCode {
    let mut out = String::from("demo.rrd");
    let mut steps: u64 = 500;
    let mut ball = true;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => match args.next().and_then(|s| s.parse().ok()) {
                Some(n) => steps = n,
                None => return usage("--steps needs a number"),
            },
            "--no-ball" => ball = false,
            "-h" | "--help" => return usage(""),
            s if s.starts_with('-') => return usage(&format!("unknown option {s}")),
            s => out = s.to_string(),
        }
    }
    match run(&out, steps, ball) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("demo: {e}");
            ExitCode::FAILURE
        }
    }
}

fn usage(err: &str) -> ExitCode {
    if !err.is_empty() {
        eprintln!("demo: {err}");
    }
    eprintln!("usage: demo [OUT.rrd] [--steps N] [--no-ball]");
    if err.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}

fn run(out: &str, steps: u64, ball: bool) -> Result<(), quadsim_viewer::RecordError> {
    let started = Instant::now();
    let robot = synth::robot();
    let options = RecorderOptions {
        ball: ball.then_some(BallSpec {
            radius_m: synth::BALL_RADIUS_M,
            color_rgba: [220, 60, 160, 255],
        }),
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create_with(out, &synth::info(), &robot, &synth::terrain(), &options)?;
    let mut sim = synth::Synth::new(ball);
    let mut last = None;
    for step in 0..steps {
        let frame = sim.frame(step);
        last = Some(frame.link_poses_f_world[0].translation_m);
        rec.log_step(&frame)?;
    }
    let written = rec.finish()?;
    let size = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    println!(
        "wrote {out}: {written} steps, {} links, {:.1} KiB in {:.2} s",
        robot.links.len(),
        size as f64 / 1024.0,
        started.elapsed().as_secs_f64()
    );
    if let Some(p) = last {
        let f = p.map(|v| v as f32);
        println!("last base position f64: {:?}", p);
        println!("last base position f32: {:?}", f);
        // Exactly what the read-back compares with (Python parses repr-exact floats).
        println!("expect: --base-xyz {:?},{:?},{:?}", p[0], p[1], p[2]);
    }
    Ok(())
}
