//! The controller core's inverse kinematics ([`quadsim_controller::ik`]) in f64.
//!
//! Inverse kinematics of one leg: foot centre in the base frame (m) → `[hip, upper, lower]`
//! joint angles (rad).
//!
//! The geometry is read from the leg's [`LegChain`](shared_types::LegChain) (the URDF), never from constants: at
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
//! 4. Two damped-least-squares steps on `LegChain::foot_f_base` remove the rounding of the
//!    closed form, so `|FK(IK(p)) − p| ≤ 1e-9 m` for reachable `p`.
//!
//! # Unreachable targets
//!
//! A target never gives NaN. Inside the lateral-offset cylinder (`ρ < |w|`) `Z` is taken as 0; a
//! planar target outside the shell `[|l2 − l3|, l2 + l3]` is moved radially onto it; the angles are
//! then clamped to the joint limits. Any of these marks the solution `clamped`, which the
//! controller counts. A non-finite target is an error.

pub use quadsim_controller::ik::IkError;

/// A leg's joint angles for a foot target, in f64.
pub type IkSolution = quadsim_controller::IkSolution<f64>;
/// The inverse kinematics of one leg, in f64.
pub type LegIk = quadsim_controller::LegIk<f64>;
/// The four legs' solvers, in f64.
pub type RobotIk = quadsim_controller::RobotIk<f64>;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use quadsim_controller::{Mat3, Vec3};
    use shared_types::{LegId, RobotDescription, RobotKinematics, LEGS};

    fn kinematics() -> RobotKinematics {
        shared_types::kinematics::from_description(&RobotDescription::bundled())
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
            let p = frames.foot_f_base.translation;
            let local = frames.hip_f_base.inverse_transform_point(&p);
            prop_assume!(local.z < -1e-3);
            let solver = LegIk::new(leg, &chain).unwrap();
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
            let p = chain.foot_f_base(&stand) + Vec3::new(dx, dy, dz);
            let sol = LegIk::new(leg, &chain).unwrap().solve(&p).unwrap();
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
            let sol = LegIk::new(leg, &chain).unwrap().solve(&Vec3::new(x, y, z)).unwrap();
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
            let chain = k.legs[leg.index()];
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
                hip + Vec3::new(0.0, 0.0, -1.0),
                hip + Vec3::new(0.5, 0.3, 0.2),
                hip,
                hip + Vec3::new(0.0, 0.0, 0.3),
                hip + Vec3::new(0.0, 0.01, -0.01),
                Vec3::new(1e9, -1e9, 1e9),
                Vec3::new(f64::MAX, f64::MIN, 0.0),
            ];
            for t in targets {
                let sol = solver.solve(&t).unwrap();
                assert!(sol.clamped, "{leg:?} {t:?}");
                for (i, j) in k.legs[leg.index()].joints.iter().enumerate() {
                    let q = sol.q_joint[i];
                    assert!(
                        q.is_finite() && q >= j.lower_rad && q <= j.upper_rad,
                        "{sol:?}"
                    );
                }
            }
            let far = solver.solve(&(hip + Vec3::new(0.0, 0.0, -1.0))).unwrap();
            // Straight down at full reach is limited by the knee's lower limit, not NaN.
            assert_eq!(far.q_joint[2], k.legs[leg.index()].joints[2].lower_rad);
        }
    }

    #[test]
    fn non_finite_target_is_an_error() {
        let ik = RobotIk::new(&kinematics()).unwrap();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = ik.legs[2].solve(&Vec3::new(0.0, bad, -0.2)).unwrap_err();
            assert!(matches!(e, IkError::NonFiniteTarget { leg: 2, .. }), "{e}");
        }
    }

    #[test]
    fn wrong_axis_layout_is_refused() {
        let k = kinematics();
        let mut chain = k.legs[LegId::FR.index()];
        chain.joints[1].origin_f_parent.rotation =
            Mat3::from_axis_angle(&Vec3::new(0.0, 0.0, 1.0), 0.5);
        let e = LegIk::new(1, &chain).unwrap_err();
        assert!(
            matches!(e, IkError::AxisLayout { joint: "upper", .. }),
            "{e}"
        );
        assert!(e.to_string().contains("expected ±y"), "{e}");

        let mut chain = k.legs[LegId::FL.index()];
        chain.joints[0].axis_f_joint = Vec3::new(0.0, 0.0, 1.0);
        assert!(matches!(
            LegIk::new(0, &chain),
            Err(IkError::AxisLayout { joint: "hip", .. })
        ));
    }

    #[test]
    fn flipped_axes_are_handled_by_sign() {
        let k = kinematics();
        let mut chain = k.legs[LegId::BR.index()];
        for j in &mut chain.joints {
            j.axis_f_joint = -j.axis_f_joint;
            (j.lower_rad, j.upper_rad) = (-j.upper_rad, -j.lower_rad);
        }
        let solver = LegIk::new(3, &chain).unwrap();
        let q = [0.1, 0.7, -1.3];
        let p = chain.foot_f_base(&q);
        let sol = solver.solve(&p).unwrap();
        assert!(!sol.clamped, "{sol:?}");
        assert!((chain.foot_f_base(&sol.q_joint) - p).norm() < 1e-9);
    }
}
