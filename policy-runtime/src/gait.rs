//! Bezier trot gait generator (paper §IV; the open-loop trajectory the policy modulates).
//!
//! # Timing and phase
//!
//! Every foot runs the same cycle of period `T = stance_period_s + swing_period_s`. The gait
//! phase of a foot is
//!
//! `S(t) = frac(t / T + offset_leg)` ∈ [0, 1), with offsets FL 0, FR ½, BL ½, BR 0 (a trot:
//! FL with BR, FR with BL half a cycle later).
//!
//! `S = 0` is touch-down. The foot is in **stance** for `S ∈ [0, β)` with the duty factor
//! `β = stance_period_s / T`, and in **swing** for `S ∈ [β, 1)`. Time `t` is not read from any
//! clock: the controller passes `step × control_dt` from the sensor sample, so a replay gives the
//! same bits.
//!
//! # Foot trajectory
//!
//! The output is each foot's offset from its nominal stance point, in the base frame (m):
//! x forward, y left, z up. With half step `h = step_length_m / 2`:
//!
//! - **stance** (stance fraction `σ = S / β` ∈ [0, 1)): `x = h (1 − 2σ)` moves linearly from
//!   front (+h) to back (−h), `z = −penetration · sin(π σ)` dips into the ground, which is
//!   spot_mini_mini's `−penetration · cos(π x / 2h)` written without the division by `h`;
//! - **swing** (swing fraction `s = (S − β) / (1 − β)` ∈ [0, 1)): a degree-11 (12 control points)
//!   Bezier curve from (−h, 0) behind to (+h, 0) in front, lifting to ≈ the clearance height, with
//!   the control points of spot_mini_mini's `BezierGait` (doubled end points for zero lift-off and
//!   touch-down velocity, overshoot to ±1.5 h for follow-through and retraction).
//!
//! # Turning (heading hold)
//!
//! A yaw-rate command ψ̇ (rad/s, + = counter-clockwise seen from above) adds to each foot a
//! sweep about the base's z axis: over a stance the body turns by `φ = ψ̇ · stance_period_s`,
//! so the stance foot, at nominal point p = (p_x, p_y) in the base frame, moves along the
//! tangent `t = (−p_y, p_x)` from `+φ/2 · t` to `−φ/2 · t`, and the swing brings it back. The
//! sweep follows the same profile as the step along x: `offset += (φ/2) · u(S) · t`, with
//! `u(S) = x(S)/h` the x offset in units of the half step ([`GaitOutput::stride_unit`]).
//! The controller computes the command from the IMU heading, `ψ̇ = clamp(−k_ψ · yaw)`: the
//! heading hold of ref. [9]'s ARS environment, outside the policy, so long episodes stay on
//! course. Without a command (ψ̇ = 0) y is 0: the gait walks straight ahead.
//!
//! # Start-up ramp
//!
//! The step length, clearance and penetration are scaled by `min(1, t / ramp_time_s)`, so at
//! `t = 0` every foot sits on its nominal point (the standing pose) and the first steps grow
//! smoothly instead of jerking the feet by half a step.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use shared_types::NUM_LEGS;

/// Phase offset of each leg in `[FL, FR, BL, BR]` order (fraction of a cycle): the trot pairs.
pub const TROT_PHASE_OFFSETS: [f64; NUM_LEGS] = [0.0, 0.5, 0.5, 0.0];

/// Number of Bezier control points of the swing curve.
pub const SWING_CONTROL_POINTS: usize = 12;

/// Binomial coefficients C(11, i), i = 0..=11, of the degree-11 Bernstein basis.
const BINOMIAL_11: [f64; SWING_CONTROL_POINTS] = [
    1.0, 11.0, 55.0, 165.0, 330.0, 462.0, 462.0, 330.0, 165.0, 55.0, 11.0, 1.0,
];

/// Swing control points in x, in units of the half step `h` (behind → front).
const SWING_X_PER_HALF_STEP: [f64; SWING_CONTROL_POINTS] = [
    -1.0, -1.4, -1.5, -1.5, -1.5, 0.0, 0.0, 0.0, 1.5, 1.5, 1.4, 1.0,
];

/// Swing control points in z, in units of the clearance height.
const SWING_Z_PER_CLEARANCE: [f64; SWING_CONTROL_POINTS] =
    [0.0, 0.0, 0.9, 0.9, 0.9, 0.9, 0.9, 1.1, 1.1, 1.1, 0.0, 0.0];

/// The gait's configuration (serde, unknown fields refused, missing fields take the defaults).
///
/// The defaults walk forward at about `step_length_m / stance_period_s` ≈ 0.3 m/s if the feet
/// do not slip (measured on flat ground in the sim: 3.3 m in 10 s, 0.05 m sideways).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitConfig {
    /// Foot travel per step along base x (m, default 0.06): stance runs from +½ to −½ of it.
    pub step_length_m: f64,
    /// Swing duration (s, default 0.20).
    pub swing_period_s: f64,
    /// Stance duration (s, default 0.20). Equal to the swing: a pure trot, one diagonal pair
    /// on the ground at a time. (With a 0.25 s stance, four feet down at each hand-over, the
    /// open-loop walk measured here yawed 0.5 rad in 10 s; the pure trot held within 0.1 rad.)
    pub stance_period_s: f64,
    /// Nominal swing clearance height (m, default 0.04); the policy's first action shifts it.
    pub clearance_height_m: f64,
    /// Nominal stance penetration depth (m, default 0.005); the policy's second action shifts it.
    pub penetration_depth_m: f64,
    /// Start-up ramp duration (s, default 0.5); 0 starts at full amplitude.
    pub ramp_time_s: f64,
    /// Heading hold gain k_ψ: yaw-rate command per rad of heading error (1/s, default 2; 0
    /// turns the hold off). Ref. [9] uses 5; measured here, see `docs/training.md`.
    pub heading_gain_per_s: f64,
    /// Largest yaw-rate command of the heading hold (rad/s, default 0.5).
    pub max_yaw_rate_rad_s: f64,
}

impl Default for GaitConfig {
    fn default() -> Self {
        Self {
            step_length_m: 0.06,
            swing_period_s: 0.20,
            stance_period_s: 0.20,
            clearance_height_m: 0.04,
            penetration_depth_m: 0.005,
            ramp_time_s: 0.5,
            heading_gain_per_s: 2.0,
            max_yaw_rate_rad_s: 0.5,
        }
    }
}

/// A gait configuration that cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("gait config: field '{field}' = {value}: {reason}")]
pub struct GaitError {
    /// The offending field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must be.
    pub reason: &'static str,
}

impl GaitConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), GaitError> {
        let check = |field: &'static str, value: f64, ok: bool, reason: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(GaitError {
                    field,
                    value,
                    reason,
                })
            }
        };
        check(
            "step_length_m",
            self.step_length_m,
            self.step_length_m >= 0.0,
            "must be ≥ 0",
        )?;
        check(
            "swing_period_s",
            self.swing_period_s,
            self.swing_period_s > 0.0,
            "must be > 0",
        )?;
        check(
            "stance_period_s",
            self.stance_period_s,
            self.stance_period_s > 0.0,
            "must be > 0",
        )?;
        check(
            "clearance_height_m",
            self.clearance_height_m,
            self.clearance_height_m >= 0.0,
            "must be ≥ 0",
        )?;
        check(
            "penetration_depth_m",
            self.penetration_depth_m,
            self.penetration_depth_m >= 0.0,
            "must be ≥ 0",
        )?;
        check(
            "ramp_time_s",
            self.ramp_time_s,
            self.ramp_time_s >= 0.0,
            "must be ≥ 0",
        )?;
        check(
            "heading_gain_per_s",
            self.heading_gain_per_s,
            self.heading_gain_per_s >= 0.0,
            "must be ≥ 0",
        )?;
        check(
            "max_yaw_rate_rad_s",
            self.max_yaw_rate_rad_s,
            self.max_yaw_rate_rad_s >= 0.0,
            "must be ≥ 0",
        )
    }

    /// The heading hold's yaw-rate command for a heading `yaw_rad` (rad/s).
    pub fn heading_hold_yaw_rate(&self, yaw_rad: f64) -> f64 {
        (-self.heading_gain_per_s * yaw_rad)
            .clamp(-self.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s)
    }

    /// Cycle period `T = stance + swing` (s).
    pub fn cycle_period_s(&self) -> f64 {
        self.stance_period_s + self.swing_period_s
    }

    /// Duty factor `β = stance / T`: the phase at which a foot lifts off.
    pub fn duty_factor(&self) -> f64 {
        self.stance_period_s / self.cycle_period_s()
    }
}

/// The per-step modulation of the trajectory's shape (the policy's first two actions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepShape {
    /// Swing clearance height (m, ≥ 0).
    pub clearance_height_m: f64,
    /// Stance penetration depth (m, ≥ 0).
    pub penetration_depth_m: f64,
}

/// The gait's output at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitOutput {
    /// Gait phase S(t) ∈ [0, 1) of each foot, `[FL, FR, BL, BR]` (0 = touch-down).
    pub phase: [f64; NUM_LEGS],
    /// Whether each foot is in swing.
    pub in_swing: [bool; NUM_LEGS],
    /// Each foot's offset from its nominal stance point, base frame (m), without turning.
    pub offset_f_base: [Vector3<f64>; NUM_LEGS],
    /// Each foot's x offset in units of the half step, u(S) (+1 front, −1 back; the swing
    /// overshoots to ±1.5): the profile a turning sweep follows (see "Turning").
    pub stride_unit: [f64; NUM_LEGS],
    /// Half the body turn of one stance, `φ/2 = ψ̇ · stance_period_s / 2` with the start-up
    /// ramp applied (rad), for [`GaitOutput::turn_offset_f_base`].
    pub turn_half_angle_rad: f64,
}

impl GaitOutput {
    /// The turning sweep of foot `leg` at nominal point `nominal_f_base` (m, base frame):
    /// `(φ/2) · u(S) · (−p_y, p_x, 0)`.
    pub fn turn_offset_f_base(&self, leg: usize, nominal_f_base: &Vector3<f64>) -> Vector3<f64> {
        let k = self.turn_half_angle_rad * self.stride_unit[leg];
        Vector3::new(-k * nominal_f_base.y, k * nominal_f_base.x, 0.0)
    }
}

/// A validated trot gait.
#[derive(Clone, Debug, PartialEq)]
pub struct BezierGait {
    config: GaitConfig,
}

impl BezierGait {
    /// Validates the configuration.
    pub fn new(config: GaitConfig) -> Result<Self, GaitError> {
        config.validate()?;
        Ok(Self { config })
    }

    /// The configuration.
    pub fn config(&self) -> &GaitConfig {
        &self.config
    }

    /// The nominal shape (clearance and penetration of the configuration).
    pub fn nominal_shape(&self) -> StepShape {
        StepShape {
            clearance_height_m: self.config.clearance_height_m,
            penetration_depth_m: self.config.penetration_depth_m,
        }
    }

    /// Gait phase S(t) of each foot at time `t_s` (s since reset), `[FL, FR, BL, BR]`.
    pub fn phases(&self, t_s: f64) -> [f64; NUM_LEGS] {
        let cycles = t_s / self.config.cycle_period_s();
        // rem_euclid can return exactly 1.0 for a tiny negative argument; fold it back so the
        // documented range [0, 1) holds.
        TROT_PHASE_OFFSETS.map(|offset| {
            let s = (cycles + offset).rem_euclid(1.0);
            if s >= 1.0 {
                0.0
            } else {
                s
            }
        })
    }

    /// Amplitude factor of the start-up ramp at `t_s` ∈ [0, 1].
    pub fn ramp(&self, t_s: f64) -> f64 {
        if self.config.ramp_time_s > 0.0 {
            (t_s / self.config.ramp_time_s).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }

    /// Phases and foot offsets at `t_s` with the given shape, walking straight.
    pub fn evaluate(&self, t_s: f64, shape: &StepShape) -> GaitOutput {
        self.evaluate_turning(t_s, shape, 0.0)
    }

    /// Phases and foot offsets at `t_s` with the given shape and a yaw-rate command
    /// `yaw_rate_rad_s` (rad/s, + counter-clockwise; see "Turning").
    pub fn evaluate_turning(&self, t_s: f64, shape: &StepShape, yaw_rate_rad_s: f64) -> GaitOutput {
        let phase = self.phases(t_s);
        let ramp = self.ramp(t_s);
        let half_step_m = 0.5 * self.config.step_length_m * ramp;
        let clearance_m = shape.clearance_height_m.max(0.0) * ramp;
        let penetration_m = shape.penetration_depth_m.max(0.0) * ramp;
        let beta = self.config.duty_factor();
        let mut in_swing = [false; NUM_LEGS];
        let mut offset_f_base = [Vector3::zeros(); NUM_LEGS];
        let mut stride_unit = [0.0; NUM_LEGS];
        for leg in 0..NUM_LEGS {
            let s = phase[leg];
            let (u, z) = if s < beta {
                stance_point(s / beta, penetration_m)
            } else {
                in_swing[leg] = true;
                swing_point((s - beta) / (1.0 - beta), clearance_m)
            };
            stride_unit[leg] = u;
            offset_f_base[leg] = Vector3::new(u * half_step_m, 0.0, z);
        }
        GaitOutput {
            phase,
            in_swing,
            offset_f_base,
            stride_unit,
            turn_half_angle_rad: 0.5 * yaw_rate_rad_s * self.config.stance_period_s * ramp,
        }
    }
}

/// Stance curve at stance fraction `sigma` ∈ [0, 1]: (x in half steps, z in m).
fn stance_point(sigma: f64, penetration_m: f64) -> (f64, f64) {
    let u = 1.0 - 2.0 * sigma;
    let z = -penetration_m * (std::f64::consts::PI * sigma).sin();
    (u, z)
}

/// Swing Bezier curve at swing fraction `s` ∈ [0, 1]: (x in half steps, z in m).
fn swing_point(s: f64, clearance_m: f64) -> (f64, f64) {
    let u = 1.0 - s;
    let mut x = 0.0;
    let mut z = 0.0;
    for i in 0..SWING_CONTROL_POINTS {
        // Bernstein basis b_{i,11}(s) = C(11, i) s^i (1 − s)^(11 − i).
        let b = BINOMIAL_11[i] * s.powi(i as i32) * u.powi((SWING_CONTROL_POINTS - 1 - i) as i32);
        x += b * SWING_X_PER_HALF_STEP[i];
        z += b * SWING_Z_PER_CLEARANCE[i];
    }
    (x, z * clearance_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gait() -> BezierGait {
        BezierGait::new(GaitConfig {
            ramp_time_s: 0.0,
            ..GaitConfig::default()
        })
        .unwrap()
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
        let h = 0.5 * g.config().step_length_m;
        let out = g.evaluate(0.0, &shape);
        assert_eq!(out.phase[0], 0.0);
        assert!(!out.in_swing[0]);
        assert!((out.offset_f_base[0] - Vector3::new(h, 0.0, 0.0)).norm() < 1e-15);
        // Just before lift-off the stance foot is at the back; just after, the swing starts there.
        let t_lift = g.config().stance_period_s;
        let before = g.evaluate(t_lift - 1e-9, &shape).offset_f_base[0];
        let after = g.evaluate(t_lift + 1e-9, &shape);
        assert!(after.in_swing[0]);
        assert!((before - Vector3::new(-h, 0.0, 0.0)).norm() < 1e-6);
        assert!((after.offset_f_base[0] - before).norm() < 1e-6);
        // The end of the swing meets the start of the next stance.
        let t_end = g.config().cycle_period_s();
        let end = g.evaluate(t_end - 1e-9, &shape).offset_f_base[0];
        assert!((end - Vector3::new(h, 0.0, 0.0)).norm() < 1e-6);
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
        let v = g.config().step_length_m / g.config().stance_period_s;
        let stance_steps = (g.config().stance_period_s / dt).round() as usize;
        for k in 0..stance_steps - 1 {
            let a = g.evaluate(k as f64 * dt, &shape).offset_f_base[0].x;
            let b = g.evaluate((k + 1) as f64 * dt, &shape).offset_f_base[0].x;
            assert!(((a - b) / dt - v).abs() < 1e-9, "step {k}");
        }
    }

    #[test]
    fn ramp_starts_from_the_standing_pose() {
        let g = BezierGait::new(GaitConfig::default()).unwrap();
        let out = g.evaluate(0.0, &g.nominal_shape());
        for o in out.offset_f_base {
            assert_eq!(o, Vector3::zeros());
        }
        assert_eq!(g.ramp(0.25), 0.5);
        assert_eq!(g.ramp(10.0), 1.0);
    }

    #[test]
    fn bad_config_is_named() {
        let e = BezierGait::new(GaitConfig {
            swing_period_s: 0.0,
            ..GaitConfig::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "swing_period_s");
        let e = BezierGait::new(GaitConfig {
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
        let p = Vector3::new(0.115, 0.09, -0.18);
        let yaw_rate = 0.5;
        let at = |t: f64| {
            let out = g.evaluate_turning(t, &shape, yaw_rate);
            out.turn_offset_f_base(0, &p)
        };
        let half = 0.5 * yaw_rate * g.config().stance_period_s;
        let tangent = Vector3::new(-p.y, p.x, 0.0);
        assert!((at(0.0) - half * tangent).norm() < 1e-12, "{}", at(0.0));
        let lift = g.config().stance_period_s - 1e-9;
        assert!((at(lift) + half * tangent).norm() < 1e-9, "{}", at(lift));
        // No command, no sweep; the straight gait is unchanged by a command.
        let straight = g.evaluate(0.05, &shape);
        let turning = g.evaluate_turning(0.05, &shape, yaw_rate);
        assert_eq!(straight.turn_offset_f_base(0, &p), Vector3::zeros());
        assert_eq!(straight.offset_f_base, turning.offset_f_base);
    }

    #[test]
    fn heading_hold_steers_back_and_saturates() {
        let g = gait();
        let c = g.config();
        assert_eq!(g.config().heading_hold_yaw_rate(0.0), 0.0);
        assert_eq!(c.heading_hold_yaw_rate(0.1), -c.heading_gain_per_s * 0.1);
        assert_eq!(c.heading_hold_yaw_rate(-3.0), c.max_yaw_rate_rad_s);
        let off = GaitConfig {
            heading_gain_per_s: 0.0,
            ..GaitConfig::default()
        };
        assert_eq!(off.heading_hold_yaw_rate(1.0), 0.0);
    }
}
