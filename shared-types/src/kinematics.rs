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

/// What a controller must agree on with the sim it steers, as one number: the legs' kinematic
/// constants (every joint origin, axis and limit, the feet), the control period and the
/// standing pose (FNV-1a over their bits; never 0, which on the wire means "not stated"). A
/// server publishes it with every observation; a policy side built from another `--urdf` or
/// `--config` refuses to act.
pub fn controller_fingerprint(k: &RobotKinematics, cfg: &crate::config::SimConfig) -> u64 {
    let mut bytes = Vec::with_capacity(8 * 300);
    let mut put = |v: f64| bytes.extend_from_slice(&v.to_bits().to_le_bytes());
    for leg in &k.legs {
        for j in &leg.joints {
            j.origin_f_parent
                .rotation
                .m
                .iter()
                .flatten()
                .for_each(|&v| put(v));
            j.origin_f_parent
                .translation
                .to_array()
                .iter()
                .for_each(|&v| put(v));
            j.axis_f_joint.to_array().iter().for_each(|&v| put(v));
            put(j.lower_rad);
            put(j.upper_rad);
        }
        leg.foot_f_lower
            .rotation
            .m
            .iter()
            .flatten()
            .for_each(|&v| put(v));
        leg.foot_f_lower
            .translation
            .to_array()
            .iter()
            .for_each(|&v| put(v));
        put(leg.foot_radius_m);
    }
    put(cfg.control_dt_s);
    cfg.stand_q_joint.iter().for_each(|&v| put(v));
    crate::hash::of_bytes(&bytes).max(1)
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
    fn the_fingerprint_tells_robots_and_configs_apart() {
        let robot = from_description(&RobotDescription::bundled());
        let cfg = crate::config::SimConfig::default();
        let base = controller_fingerprint(&robot, &cfg);
        assert_eq!(base, controller_fingerprint(&robot, &cfg));
        let slower = crate::config::SimConfig {
            control_dt_s: 0.02,
            ..cfg.clone()
        };
        assert_ne!(base, controller_fingerprint(&robot, &slower));
        let mut crouch = cfg.clone();
        crouch.stand_q_joint[1] -= 0.1;
        assert_ne!(base, controller_fingerprint(&robot, &crouch));
        let longer = from_description(
            &RobotDescription::from_urdf_str(
                &crate::robot::BUNDLED_URDF.replace("0.145", "0.160"),
                "longer",
            )
            .unwrap(),
        );
        assert_ne!(base, controller_fingerprint(&longer, &cfg));
    }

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
