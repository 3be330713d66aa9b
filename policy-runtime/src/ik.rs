//! Inverse kinematics of one leg: foot centre in the base frame (m) → `[hip, upper, lower]`
//! joint angles (rad).
//!
//! The geometry is read from the leg's [`LegChain`] (the URDF), never from constants: at
//! construction the joint points and axes are evaluated at `q = 0` in the base frame, and the
//! chain must be a hip joint about ±x followed by two joints about ±y (parallel to each other).
//! Any fixed rotation in the joint origins is allowed as long as the axes end up there.
//!
//! # Solution
//!
//! Let `r` be the target relative to the hip joint point. In the hip link's frame (rotated by the
//! hip angle about x) the foot sits at `(X, w, Z)` where `w` is the constant lateral offset (sum of
//! the y components of the link vectors) and `(X, Z)` is the planar two-link chain.
//!
//! 1. Hip: rotating about x keeps `ρ² = r_y² + r_z²`, so `Z = −√(ρ² − w²)` (the foot below the hip)
//!    and `θ_hip = atan2(r_z, r_y) − atan2(Z, w)`.
//! 2. Knee: the law of cosines on the planar target `u = (r_x, Z) − (upper joint offset)` gives
//!    the knee angle; of its two branches the one inside the knee's limits is taken, the larger
//!    `q_lower` if both are (the bundled robot's knee bends backward: `q_lower > 0`).
//! 3. Upper: the angle of `u` minus the angle of the bent two-link vector.
//! 4. Two damped-least-squares steps on [`LegChain::foot_f_base`] remove the rounding of the
//!    closed form, so `|FK(IK(p)) − p| ≤ 1e-9 m` for reachable `p`.
//!
//! # Unreachable targets
//!
//! A target never gives NaN. Inside the lateral-offset cylinder (`ρ < |w|`) `Z` is taken as 0; a
//! planar target outside the shell `[|l2 − l3|, l2 + l3]` is moved radially onto it; the angles are
//! then clamped to the joint limits. Any of these marks the solution `clamped`, which the
//! controller counts. A non-finite target is an error.

use nalgebra::{Matrix3, Vector3};
use shared_types::kinematics::LegChain;
use shared_types::{LegId, RobotKinematics};
use std::f64::consts::PI;

/// Tolerance on the alignment of the joint axes with x / y at construction (unit vectors).
const AXIS_TOLERANCE: f64 = 1e-9;
/// Targets farther than this from the hip (in any coordinate, m) are pulled in to it first.
const MAX_TARGET_DISTANCE_M: f64 = 10.0;
/// Damped-least-squares refinement steps after the closed form.
const REFINE_STEPS: usize = 2;
/// Damping λ² of the refinement (m²); tiny, because the closed form starts within rounding.
const REFINE_DAMPING_M2: f64 = 1e-12;
/// Residual below which refinement stops (m).
const REFINE_TOLERANCE_M: f64 = 1e-13;
/// Slack on the joint limits before an angle counts as clamped (rad): the refinement may move a
/// limit-touching solution by rounding only.
const LIMIT_SLACK_RAD: f64 = 1e-12;

/// A leg chain the solver cannot invert, found at construction.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// A joint's axis is not the one this solver's structure needs.
    #[error("leg {leg:?}: {joint} joint axis in the base frame is {axis:?}, expected ±{expected}")]
    AxisLayout {
        /// The leg.
        leg: LegId,
        /// Which joint: "hip", "upper" or "lower".
        joint: &'static str,
        /// Its axis at q = 0 in the base frame.
        axis: [f64; 3],
        /// The axis it must be parallel to: "x" or "y".
        expected: &'static str,
    },
    /// A planar link has no length in the leg plane.
    #[error("leg {leg:?}: {link} link has length {length_m} m in the leg's x-z plane")]
    DegenerateLink {
        /// The leg.
        leg: LegId,
        /// "upper" or "lower".
        link: &'static str,
        /// Its length (m).
        length_m: f64,
    },
    /// The target has a NaN or infinite coordinate.
    #[error("leg {leg:?}: foot target {target:?} is not finite")]
    NonFiniteTarget {
        /// The leg.
        leg: LegId,
        /// The target (m, base frame).
        target: [f64; 3],
    },
}

/// One leg's IK result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution {
    /// Joint angles `[hip, upper, lower]` (rad), within the joint limits.
    pub q_joint: [f64; 3],
    /// Whether the target was out of reach or the angles hit a limit.
    pub clamped: bool,
}

/// Closed-form plus refinement IK of one leg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegIk {
    chain: LegChain,
    /// Hip joint point in the base frame (m).
    hip_f_base: Vector3<f64>,
    /// Upper joint point relative to the hip point at q = 0, x and z (m).
    upper_offset_xz: [f64; 2],
    /// Upper → lower joint vector at q = 0, x and z (m).
    upper_link_xz: [f64; 2],
    /// Lower joint → foot centre vector at q = 0, x and z (m).
    lower_link_xz: [f64; 2],
    /// Lateral offset w of the foot from the hip point along the hip link's y (m).
    lateral_m: f64,
    /// Signs mapping `q` to right-handed rotation about +x, +y, +y.
    signs: [f64; 3],
    /// Planar link lengths (m).
    l_upper_m: f64,
    l_lower_m: f64,
}

/// Angle of an x-z vector such that a rotation by θ about +y adds θ: `atan2(x, z)`.
fn angle_xz(v: [f64; 2]) -> f64 {
    v[0].atan2(v[1])
}

/// Rotation of an x-z vector by θ about +y.
fn rotate_xz(v: [f64; 2], theta: f64) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    [v[0] * c + v[1] * s, -v[0] * s + v[1] * c]
}

/// Wraps an angle to (−π, π].
fn wrap(theta: f64) -> f64 {
    let w = (theta + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

impl LegIk {
    /// Reads the geometry of `chain`; fails unless it is hip-about-x, then two y-axis joints.
    pub fn new(chain: &LegChain) -> Result<Self, IkError> {
        let leg = chain.leg;
        let frames = chain.frames(&[0.0; 3]);
        let parents = [
            nalgebra::Isometry3::identity(),
            frames.hip_f_base,
            frames.upper_f_base,
        ];
        let mut points = [Vector3::zeros(); 3];
        let mut signs = [0.0; 3];
        let names = ["hip", "upper", "lower"];
        for k in 0..3 {
            let joint_f_base = parents[k] * chain.joints[k].origin_f_parent;
            points[k] = joint_f_base.translation.vector;
            let axis = joint_f_base.rotation * chain.joints[k].axis_f_joint.into_inner();
            let (idx, expected) = if k == 0 { (0, "x") } else { (1, "y") };
            if (axis[idx].abs() - 1.0).abs() > AXIS_TOLERANCE {
                return Err(IkError::AxisLayout {
                    leg,
                    joint: names[k],
                    axis: [axis.x, axis.y, axis.z],
                    expected,
                });
            }
            signs[k] = axis[idx].signum();
        }
        let foot = frames.foot_joint_f_base.translation.vector;
        let d1 = points[1] - points[0];
        let d2 = points[2] - points[1];
        let d3 = foot - points[2];
        let upper_link_xz = [d2.x, d2.z];
        let lower_link_xz = [d3.x, d3.z];
        let l_upper_m = d2.x.hypot(d2.z);
        let l_lower_m = d3.x.hypot(d3.z);
        for (link, length_m) in [("upper", l_upper_m), ("lower", l_lower_m)] {
            if length_m.is_nan() || length_m <= 1e-6 {
                return Err(IkError::DegenerateLink {
                    leg,
                    link,
                    length_m,
                });
            }
        }
        Ok(Self {
            chain: *chain,
            hip_f_base: points[0],
            upper_offset_xz: [d1.x, d1.z],
            upper_link_xz,
            lower_link_xz,
            lateral_m: d1.y + d2.y + d3.y,
            signs,
            l_upper_m,
            l_lower_m,
        })
    }

    /// The chain this solver inverts.
    pub fn chain(&self) -> &LegChain {
        &self.chain
    }

    /// Planar reach of the two links: `(|l2 − l3|, l2 + l3)` (m).
    pub fn planar_reach_m(&self) -> (f64, f64) {
        (
            (self.l_upper_m - self.l_lower_m).abs(),
            self.l_upper_m + self.l_lower_m,
        )
    }

    /// Joint angles that put the foot centre at `target_f_base` (m, base frame), or the nearest
    /// reachable point (then `clamped`).
    pub fn solve(&self, target_f_base: &Vector3<f64>) -> Result<IkSolution, IkError> {
        if !target_f_base.iter().all(|v| v.is_finite()) {
            return Err(IkError::NonFiniteTarget {
                leg: self.chain.leg,
                target: [target_f_base.x, target_f_base.y, target_f_base.z],
            });
        }
        let (q_analytic, projected) = self.closed_form(target_f_base);
        let mut clamped = projected;
        let mut q = self.clamp_to_limits(q_analytic, &mut clamped);
        if !clamped {
            q = self.refine(q, target_f_base);
            q = self.clamp_to_limits(q, &mut clamped);
        }
        Ok(IkSolution {
            q_joint: q,
            clamped,
        })
    }

    /// Closed-form angles and whether the target had to be moved into reach.
    fn closed_form(&self, target_f_base: &Vector3<f64>) -> ([f64; 3], bool) {
        let mut r = target_f_base - self.hip_f_base;
        let mut projected = false;
        // A target metres away is as unreachable as one at infinity; pulling it in first keeps
        // the squares below overflow, so a huge finite target cannot turn into NaN.
        let far_m = MAX_TARGET_DISTANCE_M;
        let largest = r.amax();
        if largest > far_m {
            r = (r / largest) * far_m;
            projected = true;
        }
        let w = self.lateral_m;
        let rho2 = r.y * r.y + r.z * r.z;
        let z2 = rho2 - w * w;
        let z_local = if z2 > 0.0 {
            -z2.sqrt()
        } else {
            projected = true;
            0.0
        };
        let theta_hip = wrap(r.z.atan2(r.y) - z_local.atan2(w));

        let mut u = [
            r.x - self.upper_offset_xz[0],
            z_local - self.upper_offset_xz[1],
        ];
        let (reach_min, reach_max) = self.planar_reach_m();
        let norm = u[0].hypot(u[1]);
        if norm > reach_max {
            u = [u[0] * reach_max / norm, u[1] * reach_max / norm];
            projected = true;
        } else if norm < reach_min {
            // Straight down when the target sits on the upper joint: any direction is as near.
            u = if norm > 0.0 {
                [u[0] * reach_min / norm, u[1] * reach_min / norm]
            } else {
                [0.0, -reach_min]
            };
            projected = true;
        }
        let (l2, l3) = (self.l_upper_m, self.l_lower_m);
        let norm2 = u[0] * u[0] + u[1] * u[1];
        // γ is the angle from the upper link's direction to the lower link's; clamping the cosine
        // absorbs rounding at the shell's edges.
        let cos_gamma = ((norm2 - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)).clamp(-1.0, 1.0);
        let gamma = cos_gamma.acos();
        let delta = angle_xz(self.lower_link_xz) - angle_xz(self.upper_link_xz);
        let candidates = [gamma - delta, -gamma - delta].map(wrap);
        let q_knee = candidates.map(|t| self.signs[2] * t);
        let knee = &self.chain.joints[2];
        let outside = |q: f64| (knee.lower_rad - q).max(q - knee.upper_rad).max(0.0);
        let (d0, d1) = (outside(q_knee[0]), outside(q_knee[1]));
        let first = d0 < d1 || (d0 == d1 && q_knee[0] >= q_knee[1]);
        let theta_knee = if first { candidates[0] } else { candidates[1] };
        let bent = rotate_xz(self.lower_link_xz, theta_knee);
        let chain_xz = [
            self.upper_link_xz[0] + bent[0],
            self.upper_link_xz[1] + bent[1],
        ];
        let theta_upper = wrap(angle_xz(u) - angle_xz(chain_xz));
        (
            [
                self.signs[0] * theta_hip,
                self.signs[1] * theta_upper,
                self.signs[2] * theta_knee,
            ],
            projected,
        )
    }

    fn clamp_to_limits(&self, q: [f64; 3], clamped: &mut bool) -> [f64; 3] {
        let mut out = q;
        for (k, joint) in self.chain.joints.iter().enumerate() {
            let c = joint.clamp(q[k]);
            if (c - q[k]).abs() > LIMIT_SLACK_RAD {
                *clamped = true;
            }
            out[k] = c;
        }
        out
    }

    /// Damped-least-squares steps `Δq = (JᵀJ + λ²I)⁻¹ Jᵀ e` on the URDF's forward kinematics.
    fn refine(&self, q_start: [f64; 3], target_f_base: &Vector3<f64>) -> [f64; 3] {
        let mut q = q_start;
        for _ in 0..REFINE_STEPS {
            let e = target_f_base - self.chain.foot_f_base(&q);
            if e.norm() < REFINE_TOLERANCE_M {
                break;
            }
            let j = self.chain.foot_jacobian_f_base(&q);
            let jt = j.transpose();
            let Some(inv) = (jt * j + Matrix3::identity() * REFINE_DAMPING_M2).try_inverse() else {
                break;
            };
            let dq = inv * (jt * e);
            if !dq.iter().all(|v| v.is_finite()) {
                break;
            }
            q = [q[0] + dq.x, q[1] + dq.y, q[2] + dq.z];
        }
        q
    }
}

/// IK of the four legs, `[FL, FR, BL, BR]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotIk {
    /// Solvers by leg index.
    pub legs: [LegIk; 4],
}

impl RobotIk {
    /// Builds a solver for every leg of `kinematics`.
    pub fn new(kinematics: &RobotKinematics) -> Result<Self, IkError> {
        let [fl, fr, bl, br] = &kinematics.legs;
        Ok(Self {
            legs: [
                LegIk::new(fl)?,
                LegIk::new(fr)?,
                LegIk::new(bl)?,
                LegIk::new(br)?,
            ],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, UnitQuaternion};
    use proptest::prelude::*;
    use shared_types::{RobotDescription, LEGS};

    fn kinematics() -> RobotKinematics {
        RobotKinematics::from_description(&RobotDescription::bundled())
    }

    /// Joint angles of the walking workspace: inside the limits, knee bent (q_lower > 0).
    fn joint_strategy() -> impl Strategy<Value = [f64; 3]> {
        (-0.6f64..0.6, -1.8f64..1.8, 0.2f64..2.8).prop_map(|(a, b, c)| [a, b, c])
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 2000,
            // About a third of the joint box puts the foot above the hip axis; those are skipped.
            max_global_rejects: 100_000,
            ..ProptestConfig::default()
        })]

        /// Every foot point reachable with the foot below the hip axis (in the hip link frame),
        /// on each leg, is hit: FK(IK(p)) = p within 1e-9 m, unclamped.
        #[test]
        fn fk_of_ik_is_the_target(q in joint_strategy(), leg in 0usize..4) {
            let k = kinematics();
            let chain = k.legs[leg];
            let frames = chain.frames(&q);
            let p = frames.foot_joint_f_base.translation.vector;
            let local = frames.hip_f_base.inverse_transform_point(&p.into());
            prop_assume!(local.z < -1e-3);
            let solver = LegIk::new(&chain).unwrap();
            let sol = solver.solve(&p).unwrap();
            prop_assert!(!sol.clamped, "{:?} {:?}", q, sol);
            let err = (chain.foot_f_base(&sol.q_joint) - p).norm();
            prop_assert!(err < 1e-9, "error {} m at q {:?} -> {:?}", err, q, sol.q_joint);
        }

        /// Targets in a box around the standing foot point are all reachable: ±0.06 m along x
        /// (the swing's ±0.045 m overshoot plus part of the residual), ±0.03 m along y, −0.03 to
        /// +0.05 m along z. Farther corners (a foot raised 8 cm and 3 cm forward) need the
        /// upper joint past its −1.8 rad limit and are clamped.
        #[test]
        fn gait_box_is_reachable(
            dx in -0.06f64..0.06, dy in -0.03f64..0.03, dz in -0.03f64..0.05, leg in 0usize..4,
        ) {
            let k = kinematics();
            let chain = k.legs[leg];
            let stand = shared_types::config::SimConfig::default().stand_q_joint;
            let p = chain.foot_f_base(&stand) + Vector3::new(dx, dy, dz);
            let sol = LegIk::new(&chain).unwrap().solve(&p).unwrap();
            prop_assert!(!sol.clamped, "{:?}", sol);
            prop_assert!((chain.foot_f_base(&sol.q_joint) - p).norm() < 1e-6);
        }

        /// Any finite target gives finite angles within the limits.
        #[test]
        fn any_target_is_finite_within_limits(
            x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0, leg in 0usize..4,
        ) {
            let k = kinematics();
            let chain = k.legs[leg];
            let sol = LegIk::new(&chain).unwrap().solve(&Vector3::new(x, y, z)).unwrap();
            for (i, j) in chain.joints.iter().enumerate() {
                let q = sol.q_joint[i];
                prop_assert!(q.is_finite() && q >= j.lower_rad && q <= j.upper_rad);
            }
        }
    }

    #[test]
    fn stand_pose_round_trips() {
        let k = kinematics();
        let ik = RobotIk::new(&k).unwrap();
        let stand = shared_types::config::SimConfig::default().stand_q_joint;
        for leg in LEGS {
            let chain = k.leg(leg);
            let p = chain.foot_f_base(&stand);
            let sol = ik.legs[leg.index()].solve(&p).unwrap();
            assert!(!sol.clamped, "{leg:?}");
            for (q, q_stand) in sol.q_joint.iter().zip(stand) {
                assert!((q - q_stand).abs() < 1e-9, "{leg:?} {sol:?}");
            }
            assert!((chain.foot_f_base(&sol.q_joint) - p).norm() < 1e-9);
        }
    }

    #[test]
    fn lengths_come_from_the_urdf() {
        let ik = RobotIk::new(&kinematics()).unwrap();
        for leg in &ik.legs {
            let (lo, hi) = leg.planar_reach_m();
            assert!((hi - 0.252).abs() < 1e-12 && (lo - 0.038).abs() < 1e-12);
        }
        assert!((ik.legs[0].lateral_m - 0.055).abs() < 1e-12);
        assert!((ik.legs[1].lateral_m + 0.055).abs() < 1e-12);
    }

    #[test]
    fn unreachable_targets_are_clamped_and_finite() {
        let k = kinematics();
        let ik = RobotIk::new(&k).unwrap();
        for leg in LEGS {
            let solver = &ik.legs[leg.index()];
            let hip = solver.hip_f_base;
            let targets = [
                hip + Vector3::new(0.0, 0.0, -1.0),
                hip + Vector3::new(0.5, 0.3, 0.2),
                hip,
                hip + Vector3::new(0.0, 0.0, 0.3),
                hip + Vector3::new(0.0, 0.01, -0.01),
                Vector3::new(1e9, -1e9, 1e9),
                Vector3::new(f64::MAX, f64::MIN, 0.0),
            ];
            for t in targets {
                let sol = solver.solve(&t).unwrap();
                assert!(sol.clamped, "{leg:?} {t}");
                for (i, j) in k.leg(leg).joints.iter().enumerate() {
                    let q = sol.q_joint[i];
                    assert!(
                        q.is_finite() && q >= j.lower_rad && q <= j.upper_rad,
                        "{sol:?}"
                    );
                }
            }
            let far = solver.solve(&(hip + Vector3::new(0.0, 0.0, -1.0))).unwrap();
            // Straight down at full reach is limited by the knee's lower limit, not NaN.
            assert_eq!(far.q_joint[2], k.leg(leg).joints[2].lower_rad);
        }
    }

    #[test]
    fn non_finite_target_is_an_error() {
        let ik = RobotIk::new(&kinematics()).unwrap();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = ik.legs[2].solve(&Vector3::new(0.0, bad, -0.2)).unwrap_err();
            assert!(
                matches!(e, IkError::NonFiniteTarget { leg: LegId::BL, .. }),
                "{e}"
            );
        }
    }

    #[test]
    fn wrong_axis_layout_is_refused() {
        let k = kinematics();
        let mut chain = *k.leg(LegId::FR);
        chain.joints[1].origin_f_parent = Isometry3::from_parts(
            chain.joints[1].origin_f_parent.translation,
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        );
        let e = LegIk::new(&chain).unwrap_err();
        assert!(
            matches!(e, IkError::AxisLayout { joint: "upper", .. }),
            "{e}"
        );
        assert!(e.to_string().contains("expected ±y"), "{e}");

        let mut chain = *k.leg(LegId::FL);
        chain.joints[0].axis_f_joint = nalgebra::Vector3::z_axis();
        assert!(matches!(
            LegIk::new(&chain),
            Err(IkError::AxisLayout { joint: "hip", .. })
        ));
    }

    #[test]
    fn flipped_axes_are_handled_by_sign() {
        let k = kinematics();
        let mut chain = *k.leg(LegId::BR);
        for j in &mut chain.joints {
            j.axis_f_joint = -j.axis_f_joint;
            (j.lower_rad, j.upper_rad) = (-j.upper_rad, -j.lower_rad);
        }
        let solver = LegIk::new(&chain).unwrap();
        let q = [0.1, 0.7, -1.3];
        let p = chain.foot_f_base(&q);
        let sol = solver.solve(&p).unwrap();
        assert!(!sol.clamped, "{sol:?}");
        assert!((chain.foot_f_base(&sol.q_joint) - p).norm() < 1e-9);
    }
}
