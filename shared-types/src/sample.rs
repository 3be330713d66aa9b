//! One control step's reading of the robot's sensors, and the ground truth beside it.
//!
//! `#[repr(C)]` plain data (f64 arrays and u32 flags) deriving iceoryx2's `ZeroCopySend`, so the
//! sim writes it straight into shared memory and the controller reads it in place.

use bytemuck::{Pod, Zeroable};
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// The IMU of paper §IV: roll and pitch from the base orientation, angular velocity in the base
/// frame and its finite difference over one control step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[repr(C)]
pub struct Imu {
    /// Roll about the base x axis (rad).
    pub roll_rad: f64,
    /// Pitch about the base y axis (rad).
    pub pitch_rad: f64,
    /// Heading: yaw of the base about world z (rad, (−π, π], 0 facing +x), as an IMU with a
    /// magnetometer reports it. Not part of any observation space; the gait's heading hold
    /// (ref. [9]'s yaw-rate command ∝ −yaw) reads it.
    pub yaw_rad: f64,
    /// Angular velocity ω in the base frame (rad/s).
    pub omega_f_base: [f64; 3],
    /// Angular acceleration v = Δω/Δt in the base frame (rad/s²).
    pub alpha_f_base: [f64; 3],
}

/// What the simulator knows and a real robot would not; for rewards, logs and cross-checks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[repr(C)]
pub struct GroundTruth {
    /// Per-leg force of the ground on the foot from the narrow phase's contact impulses, in the
    /// base frame (N).
    pub grf_contacts_f_base: [[f64; 3]; 4],
    /// Base origin in the world frame (m).
    pub base_pos_f_world: [f64; 3],
    /// Base orientation as a unit quaternion (x, y, z, w), base → world.
    pub base_quat_f_world: [f64; 4],
    /// Base linear velocity in the world frame (m/s).
    pub base_linvel_f_world: [f64; 3],
    /// Base angular velocity in the world frame (rad/s).
    pub base_angvel_f_world: [f64; 3],
    /// Height of the base origin above the ground directly under it (m).
    pub base_height_m: f64,
}

/// One control step's sensor sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, Pod, Zeroable)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[repr(C)]
pub struct SensorSample {
    /// Control steps taken since reset (0 right after reset).
    pub step: u64,
    /// Sim time since reset (s).
    pub time_s: f64,
    /// IMU.
    pub imu: Imu,
    /// The 12 revolute joint angles, `[leg][hip, upper, lower]` flattened in `[FL, FR, BL, BR]`
    /// order (rad).
    pub q_joint: [f64; 12],
    /// Ground reaction force of each leg in the base frame (N), by the configured method.
    pub grf_f_base: [[f64; 3]; 4],
    /// Contact bits `C_l = |F_l| > F_threshold`, 1 or 0 (paper eq. 3).
    pub contact: [u32; 4],
    /// Reward of the step that led here (paper eq. 4); 0 right after reset.
    pub reward: f64,
    /// 1 once the robot has fallen (see `FallConfig`), else 0.
    pub fallen: u32,
    /// Number of joint targets clipped to URDF limits in the step that led here.
    pub clipped_targets: u32,
    /// Ground truth.
    pub truth: GroundTruth,
}

impl SensorSample {
    /// Joint angles of one leg `[hip, upper, lower]` (rad).
    pub fn leg_q(&self, leg: usize) -> [f64; 3] {
        [
            self.q_joint[3 * leg],
            self.q_joint[3 * leg + 1],
            self.q_joint[3 * leg + 2],
        ]
    }

    /// Whether the robot has fallen.
    pub fn has_fallen(&self) -> bool {
        self.fallen != 0
    }

    /// What the controller reads of this sample: the sensors, without time, reward, flags or
    /// ground truth (a real robot has none of those).
    pub fn sensors(&self) -> quadsim_controller::Sensors {
        quadsim_controller::Sensors {
            step: self.step,
            roll_rad: self.imu.roll_rad,
            pitch_rad: self.imu.pitch_rad,
            yaw_rad: self.imu.yaw_rad,
            omega_f_base: self.imu.omega_f_base,
            alpha_f_base: self.imu.alpha_f_base,
            q_joint: self.q_joint,
            grf_f_base: self.grf_f_base,
            contact: self.contact,
        }
    }
}
