//! Fixtures the unit tests share: synthetic records and reports.

use crate::eval::{EpisodeRecord, EvalPlan, EvalReport, Experiment, PushRelease};
use rollouts::fixtures::result;
use shared_types::config::SimConfig;

/// Episode `index` of `exp` (limit `max_steps`) with the given outcome.
pub fn record(
    exp: Experiment,
    index: u64,
    max_steps: u64,
    distance_m: f64,
    steps: u64,
    fallen: bool,
) -> EpisodeRecord {
    EpisodeRecord {
        index,
        spec: exp.episode(0, index, max_steps),
        result: result(distance_m, steps, fallen, 0.0, 0.0),
        attitude: None,
        attitude_series_deg: Vec::new(),
        trace_file: None,
    }
}

/// A report of `exp` (seed 7, limit `max_steps`) holding `records`.
pub fn report(exp: Experiment, max_steps: u64, records: Vec<EpisodeRecord>) -> EvalReport {
    EvalReport {
        plan: EvalPlan {
            experiment: exp,
            episodes: records.len() as u64,
            max_steps,
            seed: 7,
            policy_hash: "00ff".into(),
            config_hash: "abcd".into(),
            control_dt_s: SimConfig::default().control_dt_s,
            terrain: None,
            dynamics: None,
            push: PushRelease::Fixed,
        },
        records,
    }
}
