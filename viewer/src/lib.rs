//! Rerun recordings of quadsim episodes.
//!
//! With the `rerun` feature, a [`Recorder`] writes a `.rrd` file that
//! `pip install rerun-sdk==0.36.3 && rerun FILE.rrd` opens: the robot's links with their URDF
//! primitives posed each control step, the terrain mesh, an optional ball, per-foot ground
//! reaction force arrows, contact states and gait targets, and time series of attitude, height,
//! distance, reward, |GRF|, contact and the 14 policy actions, on a `step` and a `sim_time`
//! timeline, with a default layout.
//!
//! The input is plain data ([`model`], the `quadsim-scene` crate) in SI units and radians in the world frame (x forward,
//! y left, z up, gravity −z), independent of quadsim's own types. Without the feature the
//! crate is just that data model and the [`layout`] constants — no Rerun in the build, which
//! costs about 20 CPU-minutes on a cold cache (see the README).

pub mod layout;
pub use quadsim_scene::model;

/// The `rerun` crate's SDK surface (its `sdk` feature is exactly this re-export), built from
/// `re_sdk` and `re_sdk_types` directly: the `rerun` crate would add rustls, aws-lc-sys and
/// ring to the build for a gRPC client a file recorder never uses.
#[cfg(feature = "rerun")]
mod rerun {
    pub use re_sdk::*;
    pub use re_sdk_types::archetypes::*;
    pub use re_sdk_types::components::{Color, FillMode};
    pub use re_sdk_types::datatypes::Quaternion;
    pub use re_sdk_types::{components, AnyValues};
}

#[cfg(feature = "rerun")]
pub mod error;
#[cfg(feature = "rerun")]
pub mod recorder;

pub use layout::{paths, APPLICATION_ID, TIMELINE_SIM_TIME, TIMELINE_STEP};
pub use model::{
    BallSpec, GeometryRole, LinkGeometry, LinkShape, Pose, RecordingInfo, RobotLink, RobotModel,
    ServoTargets, StepFrame, TerrainMesh, DEFAULT_ACTION_NAMES, FOOT_NAMES, NUM_ACTIONS, NUM_FEET,
};

#[cfg(feature = "rerun")]
pub use error::RecordError;
#[cfg(feature = "rerun")]
pub use recorder::{Recorder, RecorderOptions};

/// The Rerun SDK version the `rerun` feature writes with; view with `rerun-sdk` of this version.
pub const RERUN_VERSION: &str = "0.36.3";
