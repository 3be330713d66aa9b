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
use nalgebra::Isometry3;
use quadsim_controller::geometry::{Mat3, Pose, Vec3};

pub use quadsim_controller::kinematics::{Joint, LegFrames};

/// One leg's kinematic chain, in f64.
pub type LegChain = quadsim_controller::LegChain<f64>;
/// The four legs' chains, in `[FL, FR, BL, BR]` order, in f64.
pub type RobotKinematics = quadsim_controller::RobotKinematics<f64>;

/// A pose of the robot description as the plain numbers of the controller core.
pub fn pose_of(iso: &Isometry3<f64>) -> Pose<f64> {
    let r = iso.rotation.to_rotation_matrix();
    let m = r.matrix();
    Pose {
        rotation: Mat3 {
            m: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ],
        },
        translation: Vec3::new(iso.translation.x, iso.translation.y, iso.translation.z),
    }
}

/// Extracts the chains from a validated description.
pub fn from_description(robot: &RobotDescription) -> RobotKinematics {
    let chain = |leg: LegId| {
        let lj = robot.legs[leg.index()];
        let joints = lj.revolute.map(|ji| {
            let j = &robot.joints[ji];
            match j.kind {
                JointKind::Revolute {
                    axis_f_joint,
                    lower_rad,
                    upper_rad,
                    ..
                } => Joint {
                    origin_f_parent: pose_of(&j.origin_f_parent),
                    axis_f_joint: Vec3::new(axis_f_joint.x, axis_f_joint.y, axis_f_joint.z),
                    lower_rad,
                    upper_rad,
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
            joints,
            foot_f_lower: pose_of(&foot.origin_f_parent),
            foot_radius_m,
        }
    };
    RobotKinematics {
        legs: LEGS.map(chain),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_pose_matches_urdf_offsets() {
        let k = from_description(&RobotDescription::bundled());
        let p = k.legs[LegId::FL.index()].foot_f_base(&[0.0; 3]);
        // hip (0.115, 0.0375, 0) + lateral 0.055 + upper 0.107 + lower 0.145 straight down.
        assert!(
            (p - Vec3::new(0.115, 0.0925, -0.252)).norm() < 1e-12,
            "{p:?}"
        );
        let p = k.legs[LegId::BR.index()].foot_f_base(&[0.0; 3]);
        assert!(
            (p - Vec3::new(-0.115, -0.0925, -0.252)).norm() < 1e-12,
            "{p:?}"
        );
        assert!((k.legs[LegId::BR.index()].foot_radius_m - 0.011).abs() < 1e-12);
    }

    #[test]
    fn jacobian_matches_finite_difference() {
        let k = from_description(&RobotDescription::bundled());
        for leg in LEGS {
            let c = k.legs[leg.index()];
            let q = [0.2, -0.7, 1.4];
            let jac = c.foot_jacobian_f_base(&q);
            for i in 0..3 {
                let h = 1e-6;
                let mut qp = q;
                qp[i] += h;
                let mut qm = q;
                qm[i] -= h;
                let d = (c.foot_f_base(&qp) - c.foot_f_base(&qm)) / (2.0 * h);
                let column = Vec3::new(jac.m[0][i], jac.m[1][i], jac.m[2][i]);
                assert!((d - column).norm() < 1e-7, "{leg:?} {i}");
            }
        }
    }
}
