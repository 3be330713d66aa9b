//! Control steps per second of the sim alone (physics + sensors), with gait-like targets, and
//! the statistics that make a timing on a shared machine worth reading: ratios of interleaved
//! repeats (A B A B …), reported as a median with its spread.
//!
//! Wall-clock figures on the shared 2-core machine move by ±20 % from run to run; the
//! instruction count of [`crate::callgrind`] is the stable figure for a step's cost.

use crate::sim::Sim;
use serde::Serialize;
use shared_types::scenario::{Scenario, Terrain};
use shared_types::NUM_JOINTS;
use std::time::Instant;

/// The two terrains every benchmark runs, in order: flat ground, then the paper's 0.104 m
/// heightfield.
pub const TERRAINS: [Terrain; 2] = [
    Terrain::Flat,
    Terrain::Rough {
        max_height_m: 0.104,
    },
];

/// Seed of every benchmark episode (terrain heights).
pub const SEED: u64 = 1;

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

/// Runs `steps` control steps on `terrain` from a reset with `seed`, untimed (the body of
/// every benchmark, and what a callgrind child runs).
pub fn run_steps(sim: &mut Sim, terrain: Terrain, seed: u64, steps: u64) {
    sim.reset(&Scenario::on(terrain), seed);
    let stand = sim.stand_targets();
    let dt = sim.config().control_dt_s;
    for k in 0..steps {
        let q = gait_like_targets(&stand, k, dt);
        if sim.step(&q).is_err() {
            break;
        }
    }
}

/// Runs `steps` control steps on `terrain` from a reset with `seed`; returns steps per second
/// of wall time (the reset is not timed). The clock only measures: it feeds nothing back into
/// the sim.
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

/// Median and spread of repeated measurements of one figure.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Spread {
    /// The median.
    pub median: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
    /// Every value, in measurement order.
    pub values: Vec<f64>,
}

impl Spread {
    /// The statistics of `values` (empty: all NaN).
    pub fn of(values: Vec<f64>) -> Self {
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let median = match n {
            0 => f64::NAN,
            _ if n % 2 == 1 => sorted[n / 2],
            _ => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
        };
        Self {
            median,
            min: sorted.first().copied().unwrap_or(f64::NAN),
            max: sorted.last().copied().unwrap_or(f64::NAN),
            values,
        }
    }

    /// Half the range relative to the median (%): how far two runs may disagree.
    pub fn half_range_pct(&self) -> f64 {
        50.0 * (self.max - self.min) / self.median.abs().max(f64::MIN_POSITIVE)
    }
}

/// Timings of one sim against another on one terrain, from interleaved repeats.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Steps per second of A, per repeat.
    pub a_steps_per_s: Spread,
    /// Steps per second of B, per repeat.
    pub b_steps_per_s: Spread,
    /// Speed ratio B / A of each A-B pair (> 1: B is faster).
    pub speedup_b_over_a: Spread,
}

/// Times `a` and `b` alternately (A B A B …, `repeats` pairs of `steps` steps on `terrain`),
/// so that a change in the machine's load hits both alike; each pair gives one ratio.
pub fn interleaved(
    a: &mut Sim,
    b: &mut Sim,
    terrain: Terrain,
    steps: u64,
    repeats: usize,
) -> Comparison {
    let (mut ra, mut rb, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..repeats.max(1) {
        let ta = steps_per_second(a, terrain, SEED, steps);
        let tb = steps_per_second(b, terrain, SEED, steps);
        ra.push(ta);
        rb.push(tb);
        ratio.push(tb / ta);
    }
    Comparison {
        a_steps_per_s: Spread::of(ra),
        b_steps_per_s: Spread::of(rb),
        speedup_b_over_a: Spread::of(ratio),
    }
}

/// Steps per second of one sim on one terrain over `repeats` runs.
pub fn repeated(sim: &mut Sim, terrain: Terrain, steps: u64, repeats: usize) -> Spread {
    Spread::of(
        (0..repeats.max(1))
            .map(|_| steps_per_second(sim, terrain, SEED, steps))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_has_median_and_range() {
        let s = Spread::of(vec![3.0, 1.0, 2.0]);
        assert_eq!((s.median, s.min, s.max), (2.0, 1.0, 3.0));
        assert_eq!(s.values, vec![3.0, 1.0, 2.0]);
        assert_eq!(Spread::of(vec![1.0, 2.0, 4.0, 3.0]).median, 2.5);
        assert!((s.half_range_pct() - 50.0).abs() < 1e-12);
        assert!(Spread::of(vec![]).median.is_nan());
    }
}
