//! The setup the crate's integration tests share: the shipped policy files, env options, the
//! trainer's controller and sim for a policy, a vector step's output buffers.

// Each test binary compiles this module and uses part of it.
#![allow(dead_code)]

use policy_runtime::{Controller, PolicyFile};
use quadsim_py::env::{ActionMode, EnvOptions};
use quadsim_py::vector::Outputs;
use shared_types::config::SimConfig;
use shared_types::robot::RobotDescription;
use shared_types::scenario::Terrain;
use sim_server::Sim;
use std::path::Path;

/// `docs/reproduction/policies/{obs}.json` (trained θ and normalizer) and its path.
pub fn shipped_policy(obs: &str) -> (PolicyFile, String) {
    let path = format!(
        "{}/../docs/reproduction/policies/{obs}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    (PolicyFile::load(Path::new(&path)).unwrap(), path)
}

/// An env of the bundled robot and default config with `file`'s space, gait and scaling, and
/// the paper's 14 policy actions.
pub fn options(file: &PolicyFile, name: &str, terrain: Terrain, horizon: u64) -> EnvOptions {
    EnvOptions {
        terrain,
        horizon_steps: horizon,
        action_mode: ActionMode::Policy,
        policy: file.clone(),
        policy_name: name.to_string(),
        robot: RobotDescription::bundled(),
        config: SimConfig::default(),
    }
}

/// The trainer's side of the same episode: `file`'s controller and a sim of the bundled robot
/// with the default config.
pub fn controller_and_sim(file: &PolicyFile, name: &str) -> (Controller, Sim) {
    let desc = RobotDescription::bundled();
    let cfg = SimConfig::default();
    let kin = shared_types::kinematics::from_description(&desc);
    let controller = file.controller(name, &kin, cfg.control_dt_s).unwrap();
    (controller, Sim::new(desc, cfg).unwrap())
}

/// A vector step's output buffers.
pub fn outputs<'a, O>(
    obs: &'a mut [O],
    reward: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
) -> Outputs<'a, O> {
    Outputs {
        obs,
        reward,
        terminated,
        truncated,
    }
}
