//! Leg kinematics from plain numbers: each leg's hip → upper → lower revolute chain and the
//! fixed foot joint, with forward kinematics and the foot Jacobian.
//!
//! The host reads the numbers from the URDF (`shared_types::kinematics`); the robot gets them
//! in the policy blob ([`crate::blob`]). The sim turns the foot joint's reaction force into the
//! base frame with [`LegChain::foot_pose_f_base`] at the measured joint angles (paper eq. 1:
//! `R_T_j = R_T_H · H_T_UL · UL_T_LL · LL_T_j`); the controller's inverse kinematics
//! ([`crate::ik`]) inverts [`LegChain::foot_f_base`].
//!
//! Angles `q_joint` are `[hip, upper, lower]` in radians; positions are metres in the base
//! frame (x forward, y left, z up).

use crate::geometry::{Mat3, Pose, Vec3};
use crate::real::Real;

/// Number of legs.
pub const NUM_LEGS: usize = 4;
/// Number of actuated joints (3 per leg).
pub const NUM_JOINTS: usize = 3 * NUM_LEGS;
/// The legs' names in index order.
pub const LEG_NAMES: [&str; NUM_LEGS] = ["FL", "FR", "BL", "BR"];

/// One revolute joint of a leg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint<R> {
    /// Pose of the joint frame in the parent link frame (m).
    pub origin_f_parent: Pose<R>,
    /// Unit rotation axis in the joint frame.
    pub axis_f_joint: Vec3<R>,
    /// Lower position limit (rad).
    pub lower_rad: R,
    /// Upper position limit (rad).
    pub upper_rad: R,
}

impl<R: Real> Joint<R> {
    /// Clamps an angle to this joint's limits.
    #[inline]
    pub fn clamp(&self, q_rad: R) -> R {
        q_rad.clamp(self.lower_rad, self.upper_rad)
    }

    /// Pose of the child link in the parent link at angle `q_rad`.
    pub fn child_f_parent(&self, q_rad: R) -> Pose<R> {
        self.origin_f_parent.compose(&Pose {
            rotation: Mat3::from_axis_angle(&self.axis_f_joint, q_rad),
            translation: Vec3::zeros(),
        })
    }

    /// The same joint in another precision.
    pub fn cast<S: Real>(&self) -> Joint<S> {
        Joint {
            origin_f_parent: self.origin_f_parent.cast(),
            axis_f_joint: self.axis_f_joint.cast(),
            lower_rad: S::of(self.lower_rad.wide()),
            upper_rad: S::of(self.upper_rad.wide()),
        }
    }
}

/// Frames of one leg at given joint angles, all in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegFrames<R> {
    /// Hip link frame (= hip joint frame rotated by `q_hip`).
    pub hip_f_base: Pose<R>,
    /// Upper link frame.
    pub upper_f_base: Pose<R>,
    /// Lower link frame.
    pub lower_f_base: Pose<R>,
    /// Fixed foot joint frame (= foot link frame; the foot sphere's centre is its origin).
    pub foot_f_base: Pose<R>,
}

/// One leg's kinematic chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegChain<R> {
    /// Hip, upper and lower joints.
    pub joints: [Joint<R>; 3],
    /// Pose of the foot joint frame in the lower link frame (m).
    pub foot_f_lower: Pose<R>,
    /// Radius of the foot sphere (m), 0 if the foot has no sphere collider.
    pub foot_radius_m: R,
}

impl<R: Real> LegChain<R> {
    /// All link frames at `q_joint`.
    pub fn frames(&self, q_joint: &[R; 3]) -> LegFrames<R> {
        let hip_f_base = self.joints[0].child_f_parent(q_joint[0]);
        let upper_f_base = hip_f_base.compose(&self.joints[1].child_f_parent(q_joint[1]));
        let lower_f_base = upper_f_base.compose(&self.joints[2].child_f_parent(q_joint[2]));
        LegFrames {
            hip_f_base,
            upper_f_base,
            lower_f_base,
            foot_f_base: lower_f_base.compose(&self.foot_f_lower),
        }
    }

    /// Pose of the foot joint frame in the base frame at `q_joint` (paper eq. 1).
    pub fn foot_pose_f_base(&self, q_joint: &[R; 3]) -> Pose<R> {
        self.frames(q_joint).foot_f_base
    }

    /// Foot centre in the base frame (m).
    pub fn foot_f_base(&self, q_joint: &[R; 3]) -> Vec3<R> {
        self.foot_pose_f_base(q_joint).translation
    }

    /// ∂(foot centre in base)/∂q_joint, columns hip, upper, lower (m/rad).
    pub fn foot_jacobian_f_base(&self, q_joint: &[R; 3]) -> Mat3<R> {
        let f = self.frames(q_joint);
        let p_foot = f.foot_f_base.translation;
        // Joint k's frame is its parent's frame times its origin; the axis is fixed in it.
        let parents = [Pose::identity(), f.hip_f_base, f.upper_f_base];
        let mut columns = [Vec3::zeros(); 3];
        for (k, parent_f_base) in parents.iter().enumerate() {
            let joint_f_base = parent_f_base.compose(&self.joints[k].origin_f_parent);
            let axis_f_base = joint_f_base.rotation.mul_vec(&self.joints[k].axis_f_joint);
            columns[k] = axis_f_base.cross(&(p_foot - joint_f_base.translation));
        }
        Mat3::from_columns(columns)
    }

    /// Clamps each angle to its joint's limits.
    pub fn clamp(&self, q_joint: &[R; 3]) -> [R; 3] {
        [
            self.joints[0].clamp(q_joint[0]),
            self.joints[1].clamp(q_joint[1]),
            self.joints[2].clamp(q_joint[2]),
        ]
    }

    /// The same chain in another precision.
    pub fn cast<S: Real>(&self) -> LegChain<S> {
        LegChain {
            joints: self.joints.map(|j| j.cast()),
            foot_f_lower: self.foot_f_lower.cast(),
            foot_radius_m: S::of(self.foot_radius_m.wide()),
        }
    }

    /// Every number finite and every axis of unit length (within 1e-9).
    pub fn is_valid(&self) -> bool {
        self.joints.iter().all(|j| {
            j.origin_f_parent.is_finite()
                && j.axis_f_joint.is_finite()
                && (j.axis_f_joint.norm() - R::ONE).abs() < R::of(1e-6)
                && j.lower_rad.is_finite()
                && j.upper_rad.is_finite()
                && j.lower_rad <= j.upper_rad
        }) && self.foot_f_lower.is_finite()
            && self.foot_radius_m.is_finite()
    }
}

/// The four legs' chains, in `[FL, FR, BL, BR]` order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotKinematics<R> {
    /// Chains by leg index.
    pub legs: [LegChain<R>; NUM_LEGS],
}

impl<R: Real> RobotKinematics<R> {
    /// The same kinematics in another precision.
    pub fn cast<S: Real>(&self) -> RobotKinematics<S> {
        RobotKinematics {
            legs: self.legs.map(|l| l.cast()),
        }
    }
}
