//! The quadruped's world: rapier3d physics, the robot from its URDF, terrain, disturbances,
//! servos and the emulated sensors of the paper (§II–III).
//!
//! - [`robot`]: the rapier bodies and joints built from the robot description (and why the
//!   joints are multibody with impulse-jointed feet).
//! - [`terrain`]: flat, incline, seeded heightfield, slope course.
//! - [`sensors`]: IMU, joint angles, GRF from the foot joints (eq. 1–2), contact bits (eq. 3),
//!   contact-impulse ground truth.
//! - [`reward`]: the per-step reward (eq. 4) and the fall detector.
//! - [`sim`]: the step API.
//! - [`stand`]: the GRF verification of Tables I–II.
//! - [`serve`]: the shared-memory service (lockstep and realtime).
//! - [`bench`](mod@bench): control steps per second, interleaved comparisons.
//! - [`callgrind`]: instructions per control step under valgrind.
//! - [`walk`]: the walking GRF check (foot-joint sensor against contact truth while walking).

pub mod bench;
pub mod callgrind;
pub mod convert;
pub mod mesh;
pub mod reward;
pub mod robot;
pub mod rt_trace;
pub mod sensors;
pub mod serve;
pub mod sim;
pub mod stand;
pub mod terrain;
pub mod walk;

pub use sim::{Sim, StepError};
