//! The plain-data scene of a quadsim episode step, in SI units and radians in the world frame
//! (x forward, y left, z up, gravity −z): the robot's links and collision shapes, their poses
//! each step, feet, GRFs, contacts, gait targets, the terrain mesh and the ball ([`model`]),
//! and the robot model built from a [`shared_types::robot::RobotDescription`] ([`robot`]).
//!
//! What draws it: the Rerun recorder (`quadsim-viewer`, feature `rerun`) and the software
//! renderer (`quadsim-render`, the Python env's `render_mode="rgb_array"`). Neither needs the
//! other, and this crate needs neither.

pub mod model;
pub mod robot;

pub use model::{
    BallSpec, GeometryRole, LinkGeometry, LinkShape, Pose, RecordingInfo, RobotLink, RobotModel,
    StepFrame, TerrainMesh, DEFAULT_ACTION_NAMES, FOOT_NAMES, NUM_ACTIONS, NUM_FEET,
};
pub use robot::robot_model;
