//! The Bezier trot gait generator of paper §IV-A, with the heading hold: the controller core's
//! ([`quadsim_controller::gait`]), in f64, with its configuration's serde form.

pub use quadsim_controller::gait::{
    GaitConfig, GaitError, SWING_CONTROL_POINTS, TROT_PHASE_OFFSETS,
};

/// The gait generator in f64.
pub type BezierGait = quadsim_controller::BezierGait<f64>;
/// The gait at one instant, in f64.
pub type GaitOutput = quadsim_controller::GaitOutput<f64>;
/// The step shape the policy modulates, in f64.
pub type StepShape = quadsim_controller::StepShape<f64>;

#[cfg(test)]
mod tests {
    use super::*;

    use quadsim_controller::Vec3;

    fn config() -> GaitConfig {
        GaitConfig {
            ramp_time_s: 0.0,
            ..GaitConfig::default()
        }
    }

    fn gait() -> BezierGait {
        BezierGait::new(&config()).unwrap()
    }

    #[test]
    fn trot_pairs_are_in_phase_and_half_a_cycle_apart() {
        let g = gait();
        for k in 0..200 {
            let p = g.phases(k as f64 * 0.01);
            assert_eq!(p[0], p[3]);
            assert_eq!(p[1], p[2]);
            let d = (p[1] - p[0]).rem_euclid(1.0);
            assert!((d - 0.5).abs() < 1e-12, "{p:?}");
            assert!(p.iter().all(|s| (0.0..1.0).contains(s)));
        }
    }

    #[test]
    fn phase_zero_is_touch_down_and_lift_off_at_duty_factor() {
        let g = gait();
        let shape = g.nominal_shape();
        let h = 0.5 * config().step_length_m;
        let out = g.evaluate(0.0, &shape);
        assert_eq!(out.phase[0], 0.0);
        assert!(!out.in_swing[0]);
        assert!((out.offset_f_base[0] - Vec3::new(h, 0.0, 0.0)).norm() < 1e-15);
        // Just before lift-off the stance foot is at the back; just after, the swing starts there.
        let t_lift = config().stance_period_s;
        let before = g.evaluate(t_lift - 1e-9, &shape).offset_f_base[0];
        let after = g.evaluate(t_lift + 1e-9, &shape);
        assert!(after.in_swing[0]);
        assert!((before - Vec3::new(-h, 0.0, 0.0)).norm() < 1e-6);
        assert!((after.offset_f_base[0] - before).norm() < 1e-6);
        // The end of the swing meets the start of the next stance.
        let t_end = config().cycle_period_s();
        let end = g.evaluate(t_end - 1e-9, &shape).offset_f_base[0];
        assert!((end - Vec3::new(h, 0.0, 0.0)).norm() < 1e-6);
    }

    #[test]
    fn swing_lifts_to_about_the_clearance_and_stance_dips_by_the_penetration() {
        let g = gait();
        let shape = g.nominal_shape();
        let (mut max_z, mut min_z) = (f64::MIN, f64::MAX);
        for k in 0..=4500 {
            let o = g.evaluate(k as f64 * 1e-4, &shape);
            let z = o.offset_f_base[0].z;
            if o.in_swing[0] {
                max_z = max_z.max(z);
                assert!(z >= -1e-12);
            } else {
                min_z = min_z.min(z);
                assert!(z <= 1e-12);
            }
            assert_eq!(o.offset_f_base[0].y, 0.0);
        }
        let c = shape.clearance_height_m;
        assert!(max_z > 0.85 * c && max_z < 1.1 * c, "peak {max_z}");
        assert!(
            (min_z + shape.penetration_depth_m).abs() < 1e-6,
            "dip {min_z}"
        );
    }

    #[test]
    fn stance_moves_the_foot_backward_linearly() {
        let g = gait();
        let shape = g.nominal_shape();
        let dt = 0.01;
        let v = config().step_length_m / config().stance_period_s;
        let stance_steps = (config().stance_period_s / dt).round() as usize;
        for k in 0..stance_steps - 1 {
            let a = g.evaluate(k as f64 * dt, &shape).offset_f_base[0].x;
            let b = g.evaluate((k + 1) as f64 * dt, &shape).offset_f_base[0].x;
            assert!(((a - b) / dt - v).abs() < 1e-9, "step {k}");
        }
    }

    #[test]
    fn ramp_starts_from_the_standing_pose() {
        let g = BezierGait::new(&GaitConfig::default()).unwrap();
        let out = g.evaluate(0.0, &g.nominal_shape());
        for o in out.offset_f_base {
            assert_eq!(o, Vec3::zeros());
        }
        assert_eq!(g.ramp(0.25), 0.5);
        assert_eq!(g.ramp(10.0), 1.0);
    }

    #[test]
    fn bad_config_is_named() {
        let e = BezierGait::new(&GaitConfig {
            swing_period_s: 0.0,
            ..GaitConfig::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "swing_period_s");
        let e = BezierGait::new(&GaitConfig {
            step_length_m: f64::NAN,
            ..GaitConfig::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("step_length_m"), "{e}");
        let e = serde_json::from_str::<GaitConfig>(r#"{"step_len": 0.1}"#).unwrap_err();
        assert!(e.to_string().contains("step_len"), "{e}");
    }

    #[test]
    fn turning_sweeps_stance_feet_against_the_turn() {
        let g = gait();
        let shape = g.nominal_shape();
        // FL's nominal point: front left. A counter-clockwise command (+ψ̇) must move the
        // stance foot clockwise relative to the body: at touch-down it is ahead along the
        // tangent (−p_y, p_x), at lift-off behind.
        let p = Vec3::new(0.115, 0.09, -0.18);
        let yaw_rate = 0.5;
        let at = |t: f64| {
            let out = g.evaluate_turning(t, &shape, yaw_rate);
            out.turn_offset_f_base(0, &p)
        };
        let half = 0.5 * yaw_rate * config().stance_period_s;
        let tangent = Vec3::new(-p.y, p.x, 0.0);
        assert!((at(0.0) - tangent * half).norm() < 1e-12, "{:?}", at(0.0));
        let lift = config().stance_period_s - 1e-9;
        assert!((at(lift) + tangent * half).norm() < 1e-9, "{:?}", at(lift));
        // No command, no sweep; the straight gait is unchanged by a command.
        let straight = g.evaluate(0.05, &shape);
        let turning = g.evaluate_turning(0.05, &shape, yaw_rate);
        assert_eq!(straight.turn_offset_f_base(0, &p), Vec3::zeros());
        assert_eq!(straight.offset_f_base, turning.offset_f_base);
    }

    #[test]
    fn heading_hold_steers_back_and_saturates() {
        let g = gait();
        let c = config();
        assert_eq!(g.heading_hold_yaw_rate(0.0), 0.0);
        assert_eq!(g.heading_hold_yaw_rate(0.1), c.heading_hold_yaw_rate(0.1));
        assert_eq!(c.heading_hold_yaw_rate(0.1), -c.heading_gain_per_s * 0.1);
        assert_eq!(c.heading_hold_yaw_rate(-3.0), c.max_yaw_rate_rad_s);
        let off = GaitConfig {
            heading_gain_per_s: 0.0,
            ..GaitConfig::default()
        };
        assert_eq!(off.heading_hold_yaw_rate(1.0), 0.0);
    }
}
