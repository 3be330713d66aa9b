//! Leg kinematics read from the robot description: joint origins, axes and limits of each leg's
//! hip → upper → lower chain and the fixed foot joint, with forward kinematics and the foot
//! Jacobian.
//!
//! The sim uses [`LegChain::foot_joint_f_base`] to turn the foot joint's reaction force into the
//! base frame (paper eq. 1: `R_T_j = R_T_H · H_T_UL · UL_T_LL · LL_T_j`), built from the measured
//! joint angles; the controller's inverse kinematics inverts [`LegChain::foot_f_base`].
//!
//! Angles `q_joint` are `[hip, upper, lower]` in radians; positions are metres in the base frame.

use crate::robot::{JointKind, LegId, RobotDescription, Shape, LEGS};
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, UnitVector3, Vector3};

/// One revolute joint of a leg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RevoluteKinematics {
    /// Pose of the joint frame in the parent link frame.
    pub origin_f_parent: Isometry3<f64>,
    /// Rotation axis in the joint frame.
    pub axis_f_joint: UnitVector3<f64>,
    /// Lower position limit (rad).
    pub lower_rad: f64,
    /// Upper position limit (rad).
    pub upper_rad: f64,
    /// Torque limit (N·m).
    pub effort_nm: f64,
}

impl RevoluteKinematics {
    /// Clamps an angle to this joint's limits.
    pub fn clamp(&self, q_rad: f64) -> f64 {
        q_rad.clamp(self.lower_rad, self.upper_rad)
    }

    /// Pose of the child link in the parent link at angle `q_rad`.
    pub fn child_f_parent(&self, q_rad: f64) -> Isometry3<f64> {
        self.origin_f_parent * UnitQuaternion::from_axis_angle(&self.axis_f_joint, q_rad)
    }
}

/// Frames of one leg at given joint angles, all in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegFrames {
    /// Hip link frame (= hip joint frame rotated by `q_hip`).
    pub hip_f_base: Isometry3<f64>,
    /// Upper link frame.
    pub upper_f_base: Isometry3<f64>,
    /// Lower link frame.
    pub lower_f_base: Isometry3<f64>,
    /// Fixed foot joint frame (= foot link frame; the sphere's centre is its origin).
    pub foot_joint_f_base: Isometry3<f64>,
}

/// One leg's kinematic chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegChain {
    /// Which leg.
    pub leg: LegId,
    /// Hip, upper and lower joints.
    pub joints: [RevoluteKinematics; 3],
    /// Pose of the foot joint frame in the lower link frame.
    pub foot_f_lower: Isometry3<f64>,
    /// Radius of the foot sphere (m), 0 if the foot has no sphere collider.
    pub foot_radius_m: f64,
}

impl LegChain {
    /// All link frames at `q_joint`.
    pub fn frames(&self, q_joint: &[f64; 3]) -> LegFrames {
        let hip_f_base = self.joints[0].child_f_parent(q_joint[0]);
        let upper_f_base = hip_f_base * self.joints[1].child_f_parent(q_joint[1]);
        let lower_f_base = upper_f_base * self.joints[2].child_f_parent(q_joint[2]);
        LegFrames {
            hip_f_base,
            upper_f_base,
            lower_f_base,
            foot_joint_f_base: lower_f_base * self.foot_f_lower,
        }
    }

    /// Pose of the foot joint frame in the base frame at `q_joint` (paper eq. 1).
    pub fn foot_joint_f_base(&self, q_joint: &[f64; 3]) -> Isometry3<f64> {
        self.frames(q_joint).foot_joint_f_base
    }

    /// Foot centre in the base frame (m).
    pub fn foot_f_base(&self, q_joint: &[f64; 3]) -> Vector3<f64> {
        self.foot_joint_f_base(q_joint).translation.vector
    }

    /// ∂(foot centre in base)/∂q_joint, columns hip, upper, lower (m/rad).
    pub fn foot_jacobian_f_base(&self, q_joint: &[f64; 3]) -> Matrix3<f64> {
        let f = self.frames(q_joint);
        let p_foot = f.foot_joint_f_base.translation.vector;
        // Joint k's frame is its parent's frame times its origin; the axis is fixed in it.
        let parents = [Isometry3::identity(), f.hip_f_base, f.upper_f_base];
        let mut jac = Matrix3::zeros();
        for (k, parent_f_base) in parents.iter().enumerate() {
            let joint_f_base = parent_f_base * self.joints[k].origin_f_parent;
            let axis_f_base = joint_f_base.rotation * self.joints[k].axis_f_joint.into_inner();
            let r = p_foot - joint_f_base.translation.vector;
            jac.set_column(k, &axis_f_base.cross(&r));
        }
        jac
    }

    /// Clamps each angle to its joint's limits.
    pub fn clamp(&self, q_joint: &[f64; 3]) -> [f64; 3] {
        [
            self.joints[0].clamp(q_joint[0]),
            self.joints[1].clamp(q_joint[1]),
            self.joints[2].clamp(q_joint[2]),
        ]
    }
}

/// The four legs' chains, in `[FL, FR, BL, BR]` order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotKinematics {
    /// Chains by leg index.
    pub legs: [LegChain; 4],
}

impl RobotKinematics {
    /// Extracts the chains from a validated description.
    pub fn from_description(robot: &RobotDescription) -> Self {
        let chain = |leg: LegId| {
            let lj = robot.legs[leg.index()];
            let joints = lj.revolute.map(|ji| {
                let j = &robot.joints[ji];
                match j.kind {
                    JointKind::Revolute {
                        axis_f_joint,
                        lower_rad,
                        upper_rad,
                        effort_nm,
                        ..
                    } => RevoluteKinematics {
                        origin_f_parent: j.origin_f_parent,
                        axis_f_joint,
                        lower_rad,
                        upper_rad,
                        effort_nm,
                    },
                    JointKind::Fixed => unreachable!("leg chains hold revolute joints only"),
                }
            });
            let foot = &robot.joints[lj.foot];
            let foot_radius_m = robot.links[foot.child]
                .collisions
                .iter()
                .find_map(|c| match c.shape {
                    Shape::Sphere { radius } => Some(radius),
                    _ => None,
                })
                .unwrap_or(0.0);
            LegChain {
                leg,
                joints,
                foot_f_lower: foot.origin_f_parent,
                foot_radius_m,
            }
        };
        Self {
            legs: LEGS.map(chain),
        }
    }

    /// The chain of one leg.
    pub fn leg(&self, leg: LegId) -> &LegChain {
        &self.legs[leg.index()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_pose_matches_urdf_offsets() {
        let k = RobotKinematics::from_description(&RobotDescription::bundled());
        let p = k.leg(LegId::FL).foot_f_base(&[0.0; 3]);
        // hip (0.115, 0.0375, 0) + lateral 0.055 + upper 0.107 + lower 0.145 straight down.
        assert!(
            (p - Vector3::new(0.115, 0.0925, -0.252)).norm() < 1e-12,
            "{p}"
        );
        let p = k.leg(LegId::BR).foot_f_base(&[0.0; 3]);
        assert!(
            (p - Vector3::new(-0.115, -0.0925, -0.252)).norm() < 1e-12,
            "{p}"
        );
        assert!((k.leg(LegId::BR).foot_radius_m - 0.011).abs() < 1e-12);
    }

    #[test]
    fn jacobian_matches_finite_difference() {
        let k = RobotKinematics::from_description(&RobotDescription::bundled());
        for leg in LEGS {
            let c = k.leg(leg);
            let q = [0.2, -0.7, 1.4];
            let jac = c.foot_jacobian_f_base(&q);
            for i in 0..3 {
                let h = 1e-6;
                let mut qp = q;
                qp[i] += h;
                let mut qm = q;
                qm[i] -= h;
                let d = (c.foot_f_base(&qp) - c.foot_f_base(&qm)) / (2.0 * h);
                assert!((d - jac.column(i)).norm() < 1e-7, "{leg:?} {i}");
            }
        }
    }
}
