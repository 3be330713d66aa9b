//! The vector env's scaling from 1 to 2 threads without Python: a figure, never an assertion.
//!
//! `cargo test -p quadsim-python --test vector_bench -- --ignored --nocapture`
//! (`QUADSIM_VEC_ENVS`, default 2; `QUADSIM_VEC_STEPS`, default 1000). `python/bench.py` gives the
//! same from Python.

mod common;

use common::{options, outputs};
use policy_runtime::{PolicyFile, NUM_ACTIONS};
use quadsim_py::vector::VectorCore;
use shared_types::observation::ObservationSpace;
use shared_types::scenario::Terrain;

fn env_var(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Env-steps per second of `steps` vector steps of `n` envs on `threads` threads.
fn run(n: usize, threads: usize, steps: usize) -> f64 {
    let zero = PolicyFile::zero(ObservationSpace::ImuContacts, Default::default());
    let opts = options(&zero, "zero", Terrain::Flat, steps as u64 + 1);
    let mut v = VectorCore::new(&opts, n, threads).unwrap();
    let mut obs = vec![0.0f32; n * 16];
    let (mut r, mut a, mut b) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let actions = vec![0.0; n * NUM_ACTIONS];
    let t = std::time::Instant::now();
    for _ in 0..steps {
        v.step(&actions, outputs(&mut obs, &mut r, &mut a, &mut b))
            .unwrap();
    }
    (n * steps) as f64 / t.elapsed().as_secs_f64()
}

#[test]
#[ignore = "benchmark figure; run on demand"]
fn vector_scaling_prints() {
    let n = env_var("QUADSIM_VEC_ENVS", 2);
    let steps = env_var("QUADSIM_VEC_STEPS", 1000);
    let (mut one, mut two) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        one.push(run(n, 1, steps));
        two.push(run(n, 2, steps));
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (a, b) = (median(&mut one), median(&mut two));
    println!(
        "{n} envs: 1 thread {a:.0} env-steps/s, 2 threads {b:.0} env-steps/s, ratio {:.2}",
        b / a
    );
}
