//! Control steps per second of the sim alone (physics + sensors), with gait-like targets.

use crate::sim::Sim;
use shared_types::scenario::{Scenario, Terrain};
use shared_types::NUM_JOINTS;
use std::time::Instant;

/// Joint targets that swing like a trot around the stand pose: each leg's upper and lower
/// joints oscillate at 2.5 Hz, diagonal pairs in phase (rad).
pub fn gait_like_targets(stand: &[f64; NUM_JOINTS], step: u64, dt_s: f64) -> [f64; NUM_JOINTS] {
    let mut q = *stand;
    let w = 2.0 * std::f64::consts::PI * 2.5 * step as f64 * dt_s;
    for leg in 0..4 {
        let phase = if leg == 0 || leg == 3 {
            0.0
        } else {
            std::f64::consts::PI
        };
        q[3 * leg + 1] += 0.15 * (w + phase).sin();
        q[3 * leg + 2] += 0.2 * (w + phase).sin().max(0.0);
    }
    q
}

/// Runs `steps` control steps on `terrain` from a reset with `seed`; returns steps per second
/// of wall time. The clock only measures: it feeds nothing back into the sim.
pub fn steps_per_second(sim: &mut Sim, terrain: Terrain, seed: u64, steps: u64) -> f64 {
    sim.reset(&Scenario::on(terrain), seed);
    let stand = sim.stand_targets();
    let dt = sim.config().control_dt_s;
    let start = Instant::now();
    for k in 0..steps {
        let q = gait_like_targets(&stand, k, dt);
        if sim.step(&q).is_err() {
            break;
        }
    }
    steps as f64 / start.elapsed().as_secs_f64().max(1e-9)
}
