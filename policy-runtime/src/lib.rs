//! The quadruped's controller (paper §IV) in the quadsim processes: the controller core
//! (`quadsim-controller`, what a robot runs) with its host forms, policy files and the
//! real-time process.
//!
//! - [`gait`]: the Bezier trot gait generator (foot offsets from the nominal stance, gait phases).
//! - [`ik`]: analytic-plus-refinement inverse kinematics of each leg, read from the URDF chain.
//! - [`observation`]: the observation vector of the paper's three spaces, built without allocating.
//! - [`policy`]: the linear policy `a = θ · normalize(o)`, the normalizer, the action scaling.
//! - [`policy_file`]: the JSON policy file (θ, normalizer, gait, scaling, provenance).
//! - [`controller`]: sensor sample → 12 joint targets, every control step, allocation-free.
//! - [`endpoint`]: the controller as the policy endpoint of the one episode loop
//!   ([`shared_types::episode::run_episode`]).
//! - [`latency`]: the real-time loop's allocation-free latency histogram.
//! - [`bench`](mod@bench): round-trip latency over iceoryx2 and the Unix-socket baseline
//!   (`policy-runtime bench`).
//!
//! Frames: base frame x forward, y left, z up. Units: SI; angles in radians.

pub mod bench;
pub mod controller;
pub mod endpoint;
pub mod gait;
pub mod ik;
pub use quadsim_ipc::latency;
pub mod observation;
pub mod policy;
pub mod policy_file;

pub use controller::{
    bench_steps, default_stance, Controller, ControllerCounters, ControllerError, CoreError,
    NominalStance,
};
pub use gait::{BezierGait, GaitConfig, GaitOutput, StepShape};
pub use ik::{IkError, IkSolution, LegIk, RobotIk};
pub use observation::Observation;
pub use policy::{ActionScaling, LinearPolicy, Normalizer, Policy, PolicyError, NUM_ACTIONS};
pub use policy_file::{PolicyFile, PolicyFileError, Provenance};
