//! The quadruped's controller core (paper §IV), as it runs on the robot's embedded computer and
//! in every quadsim process: `#![no_std]`, no allocation, fixed-size state.
//!
//! - [`real`]: the scalar (`f64`, or `f32` for single-precision MCUs) and its math, from `libm`;
//! - [`geometry`]: 3-vectors, rotation matrices, rigid poses;
//! - [`kinematics`]: the legs' chains from plain numbers, forward kinematics, the foot Jacobian;
//! - [`ik`]: closed-form-plus-refinement inverse kinematics of each leg;
//! - [`gait`]: the Bezier trot and the heading hold;
//! - [`observation`]: the three observation spaces, their layout, the sensor reading;
//! - [`policy`]: the linear policy with its normalization, the action scaling;
//! - [`controller`]: sensor reading → 12 joint targets;
//! - [`blob`]: the compact, versioned, checksummed policy blob a robot loads.
//!
//! The host's URDF reading, JSON policy files and wire types stay outside: the core takes plain
//! numbers. Frames: base frame x forward, y left, z up. Units: SI; angles in radians.
//!
//! ```
//! use quadsim_controller::{Controller, GaitConfig, ActionScaling, NominalStance, ObservationSpace, Sensors};
//! # use quadsim_controller::kinematics::*;
//! # use quadsim_controller::geometry::*;
//! # fn joint(x: f64, y: f64, z: f64, axis: [f64; 3]) -> Joint<f64> {
//! #     Joint { origin_f_parent: Pose { rotation: Mat3::identity(), translation: Vec3::new(x, y, z) },
//! #             axis_f_joint: Vec3::from_array(axis), lower_rad: -3.0, upper_rad: 3.0 }
//! # }
//! # let leg = |x: f64, y: f64| LegChain {
//! #     joints: [joint(x, y, 0.0, [1.0, 0.0, 0.0]), joint(0.0, y.signum() * 0.055, 0.0, [0.0, 1.0, 0.0]),
//! #              joint(0.0, 0.0, -0.107, [0.0, 1.0, 0.0])],
//! #     foot_f_lower: Pose { rotation: Mat3::identity(), translation: Vec3::new(0.0, 0.0, -0.145) },
//! #     foot_radius_m: 0.011 };
//! # let kinematics = RobotKinematics { legs: [leg(0.115, 0.0375), leg(0.115, -0.0375), leg(-0.115, 0.0375), leg(-0.115, -0.0375)] };
//! let mut controller = Controller::<f64>::new(
//!     &kinematics,
//!     ObservationSpace::ImuContacts,
//!     &GaitConfig::default(),
//!     &ActionScaling::default(),
//!     0.01,
//!     NominalStance::JointAngles([0.0, -0.8, 1.6]),
//! )
//! .unwrap();
//! let q_target = controller.step(&Sensors::default()).unwrap();
//! assert!(q_target.iter().all(|q| q.is_finite()));
//! ```

#![no_std]

pub mod blob;
pub mod controller;
pub mod gait;
pub mod geometry;
pub mod ik;
pub mod kinematics;
pub mod observation;
pub mod policy;
pub mod real;

pub use blob::{BlobError, ControllerSpec};
pub use controller::{Controller, ControllerCounters, ControllerError, NominalStance};
pub use gait::{BezierGait, GaitConfig, GaitError, GaitOutput, StepShape};
pub use geometry::{Mat3, Pose, Vec3};
pub use ik::{IkError, IkSolution, LegIk, RobotIk};
pub use kinematics::{Joint, LegChain, RobotKinematics, NUM_JOINTS, NUM_LEGS};
pub use observation::{Observation, ObservationSpace, Sensors, MAX_OBS_DIM};
pub use policy::{linear_actions, normalizer_std, ActionScaling, LinearPolicy, NUM_ACTIONS};
pub use real::Real;
