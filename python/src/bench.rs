//! The Rust baseline of the Python benchmark (`python/bench.py`): one episode of
//! `trainer rollout --via inproc`'s loop — [`Controller::step`] then [`Sim::step`] until a fall
//! or the horizon — timed from reset to the end, as `trainer rollout` times it.
//!
//! [`Controller::step`]: policy_runtime::Controller::step
//! [`Sim::step`]: sim_server::Sim::step

use crate::env::{EnvError, EnvOptions};
use policy_runtime::PolicyFile;
use shared_types::hash;
use shared_types::scenario::Scenario;
use sim_server::Sim;

/// Steps per second, steps taken and the final state hash (hex) of one episode of `file`'s
/// policy on `opts`' robot, config and terrain, `opts.horizon_steps` steps at most, seed
/// `seed`.
pub fn rust_rollout(
    opts: &EnvOptions,
    file: &PolicyFile,
    name: &str,
    seed: u64,
) -> Result<(f64, u64, String), EnvError> {
    let kin = shared_types::kinematics::from_description(&opts.robot);
    let mut controller = file.controller(name, &kin, opts.config.control_dt_s)?;
    let mut sim = Sim::new(opts.robot.clone(), opts.config.clone())?;
    let scenario = Scenario::on(opts.terrain);
    let started = std::time::Instant::now();
    controller.reset();
    let mut sample = *sim.reset(&scenario, seed);
    while sample.step < opts.horizon_steps {
        let targets = controller.step(&sample)?;
        sample = *sim.step(&targets)?;
        if sample.has_fallen() {
            break;
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    Ok((
        sample.step as f64 / wall_s.max(1e-9),
        sample.step,
        hash::hex(sim.state_hash()),
    ))
}
