//! What the quadsim processes agree on.
//!
//! - [`robot`]: the robot as read from its URDF file, validated, with the leg structure found.
//! - [`kinematics`]: each leg's joint chain (origins, axes, limits) and its forward kinematics; the
//!   sim's GRF transform (paper eq. 1) and the controller's inverse kinematics both read it.
//! - `cli` (feature `cli`): the `--urdf` / `--config` arguments every binary shares.
//! - [`config`]: the simulation configuration (serde, unknown fields refused).
//! - [`fs`]: reading the files a user names, bounded and regular files only.
//! - [`json`]: JSON error messages that name the field.
//! - [`scenario`]: what an episode's world is (terrain, disturbances, randomized dynamics).
//! - [`sample`]: one control step's sensor reading as the controller sees it.
//! - [`episode`]: what an episode is and ends as, the sim's and the policy's endpoints, and the
//!   one episode loop ([`episode::run_episode`]) every path runs.
//! - [`hash`]: the bit-exact state hash used by every determinism check.
//! - [`seed`]: how every random stream is derived from a base seed and an index path.
//! - [`observation`]: the policy's three observation spaces (paper §IV).
//! - [`wire`]: the `#[repr(C)]` samples exchanged over shared memory.
//!
//! Frames: base frame `f_base` is x forward, y left, z up; the world frame `f_world` has gravity
//! (0, 0, −9.81) m/s². Units are SI; angles are radians.

#[cfg(feature = "cli")]
pub mod cli;
pub mod config;
pub mod episode;
pub mod fs;
pub mod hash;
pub mod json;
pub mod kinematics;
pub mod observation;
pub mod robot;
pub mod sample;
pub mod scenario;
pub mod seed;
pub mod wire;

pub use kinematics::{LegChain, RobotKinematics};
pub use quadsim_controller::Sensors;
pub use robot::{LegId, RobotDescription, UrdfError, LEGS};

/// Number of legs.
pub const NUM_LEGS: usize = quadsim_controller::NUM_LEGS;
/// Number of actuated (revolute) joints: hip, upper, lower per leg.
pub const NUM_JOINTS: usize = quadsim_controller::NUM_JOINTS;
