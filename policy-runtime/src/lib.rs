//! The quadruped's controller (paper §IV), as it would run on the robot's embedded computer.
//!
//! - [`gait`]: the Bezier trot gait generator (foot offsets from the nominal stance, gait phases).
//! - [`ik`]: analytic-plus-refinement inverse kinematics of each leg, read from the URDF chain.
//!
//! Frames: base frame x forward, y left, z up. Units: SI; angles in radians.

pub mod gait;
pub mod ik;

pub use gait::{BezierGait, GaitConfig, GaitOutput, StepShape};
pub use ik::{IkError, IkSolution, LegIk, RobotIk};
