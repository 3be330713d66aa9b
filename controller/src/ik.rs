//! Inverse kinematics of one leg: foot centre in the base frame (m) → `[hip, upper, lower]`
//! joint angles (rad).
//!
//! The geometry is read from the leg's [`LegChain`](crate::kinematics::LegChain) (the URDF), never from constants: at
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
//! 4. Two damped-least-squares steps on [`LegChain::foot_f_base`](crate::kinematics::LegChain::foot_f_base) remove the rounding of the
//!    closed form, so `|FK(IK(p)) − p| ≤ 1e-9 m` for reachable `p`.
//!
//! # Unreachable targets
//!
//! A target never gives NaN. Inside the lateral-offset cylinder (`ρ < |w|`) `Z` is taken as 0; a
//! planar target outside the shell `[|l2 − l3|, l2 + l3]` is moved radially onto it; the angles are
//! then clamped to the joint limits. Any of these marks the solution `clamped`, which the
//! controller counts. A non-finite target is an error.

use crate::geometry::{Pose, Vec3};
use crate::kinematics::{LegChain, RobotKinematics, LEG_NAMES, NUM_LEGS};
use crate::real::Real;
use core::fmt;

/// Tolerance on the axis layout: the hip axis within 1e-9 of ±x, the others of ±y.
const AXIS_TOLERANCE: f64 = 1e-9;
/// Targets farther than this from the hip (m, along any axis) are first pulled in (keeps
/// squares finite; any such target is far out of reach).
const MAX_TARGET_DISTANCE_M: f64 = 10.0;
/// Damped least-squares steps after the closed form.
const REFINE_STEPS: usize = 2;
/// Damping of the refinement (m²).
const REFINE_DAMPING_M2: f64 = 1e-12;
/// Refinement stops below this foot error (m).
const REFINE_TOLERANCE_M: f64 = 1e-13;
/// An angle within this of its limit is not counted as clamped (rad).
const LIMIT_SLACK_RAD: f64 = 1e-12;

/// The chain cannot be inverted, or a target is not a number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkError {
    /// A joint axis is not where the solution needs it.
    AxisLayout {
        /// Leg index (FL, FR, BL, BR).
        leg: usize,
        /// `hip`, `upper` or `lower`.
        joint: &'static str,
        /// The axis in the base frame at q = 0.
        axis: [f64; 3],
        /// `x` or `y`.
        expected: &'static str,
    },
    /// A link has (nearly) no length in the leg's x–z plane.
    DegenerateLink {
        /// Leg index.
        leg: usize,
        /// `upper` or `lower`.
        link: &'static str,
        /// Its length (m).
        length_m: f64,
    },
    /// A foot target holds NaN or ±∞.
    NonFiniteTarget {
        /// Leg index.
        leg: usize,
        /// The target, base frame (m).
        target: [f64; 3],
    },
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            IkError::AxisLayout {
                leg,
                joint,
                axis,
                expected,
            } => write!(
                f,
                "leg {}: {joint} joint axis in the base frame is {axis:?}, expected ±{expected}",
                LEG_NAMES[leg]
            ),
            IkError::DegenerateLink {
                leg,
                link,
                length_m,
            } => write!(
                f,
                "leg {}: {link} link has length {length_m} m in the leg's x-z plane",
                LEG_NAMES[leg]
            ),
            IkError::NonFiniteTarget { leg, target } => {
                write!(
                    f,
                    "leg {}: foot target {target:?} is not finite",
                    LEG_NAMES[leg]
                )
            }
        }
    }
}

impl core::error::Error for IkError {}

/// A leg's joint angles for a foot target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution<R> {
    /// `[hip, upper, lower]` (rad), within the joint limits.
    pub q_joint: [R; 3],
    /// Whether the target was out of reach or an angle hit its limit.
    pub clamped: bool,
}

/// The inverse kinematics of one leg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegIk<R> {
    leg: usize,
    chain: LegChain<R>,
    /// Hip joint point in the base frame (m).
    pub hip_f_base: Vec3<R>,
    upper_offset_xz: [R; 2],
    upper_link_xz: [R; 2],
    lower_link_xz: [R; 2],
    /// Constant lateral offset w of the foot from the hip axis (m).
    pub lateral_m: R,
    signs: [R; 3],
    l_upper_m: R,
    l_lower_m: R,
}

/// The angle of a planar x–z vector, `atan2(x, z)`.
fn angle_xz<R: Real>(v: [R; 2]) -> R {
    v[0].atan2(v[1])
}

/// Rotates a planar x–z vector by `theta` about y.
fn rotate_xz<R: Real>(v: [R; 2], theta: R) -> [R; 2] {
    let (s, c) = (theta.sin(), theta.cos());
    [v[0] * c + v[1] * s, -v[0] * s + v[1] * c]
}

/// `theta` wrapped into (−π, π].
fn wrap<R: Real>(theta: R) -> R {
    let two_pi = R::of(2.0) * R::PI;
    let w = (theta + R::PI).rem_euclid(two_pi) - R::PI;
    if w <= -R::PI {
        w + two_pi
    } else {
        w
    }
}

impl<R: Real> LegIk<R> {
    /// Reads the geometry of leg `leg` (0..4, FL, FR, BL, BR) from its chain at q = 0.
    pub fn new(leg: usize, chain: &LegChain<R>) -> Result<Self, IkError> {
        let frames = chain.frames(&[R::ZERO; 3]);
        let parents = [Pose::identity(), frames.hip_f_base, frames.upper_f_base];
        let mut points = [Vec3::zeros(); 3];
        let mut signs = [R::ZERO; 3];
        let names = ["hip", "upper", "lower"];
        for k in 0..3 {
            let joint_f_base = parents[k].compose(&chain.joints[k].origin_f_parent);
            points[k] = joint_f_base.translation;
            let axis = joint_f_base.rotation.mul_vec(&chain.joints[k].axis_f_joint);
            let (idx, expected) = if k == 0 { (0, "x") } else { (1, "y") };
            let a = axis.get(idx);
            if a.is_nan() || (a.abs() - R::ONE).abs() > R::of(AXIS_TOLERANCE) {
                return Err(IkError::AxisLayout {
                    leg,
                    joint: names[k],
                    axis: [axis.x.wide(), axis.y.wide(), axis.z.wide()],
                    expected,
                });
            }
            signs[k] = a.signum();
        }
        let foot = frames.foot_f_base.translation;
        let d1 = points[1] - points[0];
        let d2 = points[2] - points[1];
        let d3 = foot - points[2];
        let upper_link_xz = [d2.x, d2.z];
        let lower_link_xz = [d3.x, d3.z];
        let l_upper_m = d2.x.hypot(d2.z);
        let l_lower_m = d3.x.hypot(d3.z);
        for (link, length_m) in [("upper", l_upper_m), ("lower", l_lower_m)] {
            if length_m.is_nan() || length_m <= R::of(1e-6) {
                return Err(IkError::DegenerateLink {
                    leg,
                    link,
                    length_m: length_m.wide(),
                });
            }
        }
        Ok(Self {
            leg,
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
    pub fn chain(&self) -> &LegChain<R> {
        &self.chain
    }

    /// The planar reach `(|l2 − l3|, l2 + l3)` of the two-link chain (m).
    pub fn planar_reach_m(&self) -> (R, R) {
        (
            (self.l_upper_m - self.l_lower_m).abs(),
            self.l_upper_m + self.l_lower_m,
        )
    }

    /// Joint angles that put the foot centre at `target_f_base` (m, base frame).
    pub fn solve(&self, target_f_base: &Vec3<R>) -> Result<IkSolution<R>, IkError> {
        if !target_f_base.is_finite() {
            return Err(IkError::NonFiniteTarget {
                leg: self.leg,
                target: [
                    target_f_base.x.wide(),
                    target_f_base.y.wide(),
                    target_f_base.z.wide(),
                ],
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

    fn closed_form(&self, target_f_base: &Vec3<R>) -> ([R; 3], bool) {
        let mut r = *target_f_base - self.hip_f_base;
        let mut projected = false;
        let far_m = R::of(MAX_TARGET_DISTANCE_M);
        let largest = r.amax();
        if largest > far_m {
            r = (r / largest) * far_m;
            projected = true;
        }
        let w = self.lateral_m;
        let rho2 = r.y * r.y + r.z * r.z;
        let z2 = rho2 - w * w;
        let z_local = if z2 > R::ZERO {
            -z2.sqrt()
        } else {
            projected = true;
            R::ZERO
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
            u = if norm > R::ZERO {
                [u[0] * reach_min / norm, u[1] * reach_min / norm]
            } else {
                [R::ZERO, -reach_min]
            };
            projected = true;
        }
        let (l2, l3) = (self.l_upper_m, self.l_lower_m);
        let norm2 = u[0] * u[0] + u[1] * u[1];
        let cos_gamma =
            ((norm2 - l2 * l2 - l3 * l3) / (R::of(2.0) * l2 * l3)).clamp(-R::ONE, R::ONE);
        let gamma = cos_gamma.acos();
        let delta = angle_xz(self.lower_link_xz) - angle_xz(self.upper_link_xz);
        let candidates = [gamma - delta, -gamma - delta].map(wrap);
        let q_knee = candidates.map(|t| self.signs[2] * t);
        let knee = &self.chain.joints[2];
        let outside = |q: R| (knee.lower_rad - q).max(q - knee.upper_rad).max(R::ZERO);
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

    fn clamp_to_limits(&self, q: [R; 3], clamped: &mut bool) -> [R; 3] {
        let mut out = q;
        for (k, joint) in self.chain.joints.iter().enumerate() {
            let c = joint.clamp(q[k]);
            if (c - q[k]).abs() > R::of(LIMIT_SLACK_RAD) {
                *clamped = true;
            }
            out[k] = c;
        }
        out
    }

    fn refine(&self, q_start: [R; 3], target_f_base: &Vec3<R>) -> [R; 3] {
        let mut q = q_start;
        for _ in 0..REFINE_STEPS {
            let e = *target_f_base - self.chain.foot_f_base(&q);
            if e.norm() < R::of(REFINE_TOLERANCE_M) {
                break;
            }
            let j = self.chain.foot_jacobian_f_base(&q);
            let jt = j.transpose();
            let Some(inv) = jt
                .mul_mat(&j)
                .add_diagonal(R::of(REFINE_DAMPING_M2))
                .try_inverse()
            else {
                break;
            };
            let dq = inv.mul_vec(&jt.mul_vec(&e));
            if !dq.is_finite() {
                break;
            }
            q = [q[0] + dq.x, q[1] + dq.y, q[2] + dq.z];
        }
        q
    }
}

/// The four legs' solvers, `[FL, FR, BL, BR]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotIk<R> {
    /// Solvers by leg index.
    pub legs: [LegIk<R>; NUM_LEGS],
}

impl<R: Real> RobotIk<R> {
    /// Solvers for every leg of `kinematics`.
    pub fn new(kinematics: &RobotKinematics<R>) -> Result<Self, IkError> {
        let k = &kinematics.legs;
        Ok(Self {
            legs: [
                LegIk::new(0, &k[0])?,
                LegIk::new(1, &k[1])?,
                LegIk::new(2, &k[2])?,
                LegIk::new(3, &k[3])?,
            ],
        })
    }
}
