//! The Bezier trot gait generator of paper §IV-A, with the heading hold.
//!
//! Each foot moves, relative to its nominal stance point in the base frame, along a closed
//! curve in the x–z plane (x forward, z up, m) parametrised by its phase `s ∈ [0, 1)`:
//!
//! - stance (`s < β`, β = duty factor): a straight line from `+L/2` to `−L/2` (the foot pushes
//!   the body forward), dipping `δ · sin(π σ)` below the ground line (the penetration depth
//!   `δ`, σ the stance fraction);
//! - swing (`s ≥ β`): a 12-point Bezier curve from `−L/2` back to `+L/2`, peaking near the
//!   clearance height.
//!
//! The trot pairs FL/BR and FR/BL half a cycle apart. The step length ramps from 0 over
//! `ramp_time_s`, so the gait starts from the standing pose. Turning (the heading hold) sweeps
//! each stance foot along the tangent of its nominal point about the base's z axis, by
//! `±½ · ω_z · T_stance`: yaw rate command `ω_z = clamp(−k · yaw, ±ω_max)` (rad/s).

use crate::geometry::Vec3;
use crate::kinematics::NUM_LEGS;
use crate::real::Real;
use core::fmt;

/// Phase offsets of `[FL, FR, BL, BR]` in the trot (cycle fractions).
pub const TROT_PHASE_OFFSETS: [f64; NUM_LEGS] = [0.0, 0.5, 0.5, 0.0];

/// Number of control points of the swing Bezier curve.
pub const SWING_CONTROL_POINTS: usize = 12;

const BINOMIAL_11: [f64; SWING_CONTROL_POINTS] = [
    1.0, 11.0, 55.0, 165.0, 330.0, 462.0, 462.0, 330.0, 165.0, 55.0, 11.0, 1.0,
];

/// Swing control points' x in units of half the step length.
const SWING_X_PER_HALF_STEP: [f64; SWING_CONTROL_POINTS] = [
    -1.0, -1.4, -1.5, -1.5, -1.5, 0.0, 0.0, 0.0, 1.5, 1.5, 1.4, 1.0,
];

/// Swing control points' z in units of the clearance height.
const SWING_Z_PER_CLEARANCE: [f64; SWING_CONTROL_POINTS] =
    [0.0, 0.0, 0.9, 0.9, 0.9, 0.9, 0.9, 1.1, 1.1, 1.1, 0.0, 0.0];

/// Gait parameters (SI).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct GaitConfig {
    /// Full step length L (m).
    pub step_length_m: f64,
    /// Swing duration (s).
    pub swing_period_s: f64,
    /// Stance duration (s).
    pub stance_period_s: f64,
    /// Nominal swing clearance (m).
    pub clearance_height_m: f64,
    /// Nominal stance penetration depth δ (m).
    pub penetration_depth_m: f64,
    /// Time over which the step length ramps from 0 (s).
    pub ramp_time_s: f64,
    /// Heading hold gain k: yaw rate command per radian of yaw (1/s).
    pub heading_gain_per_s: f64,
    /// Largest yaw rate command (rad/s).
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

/// A gait parameter out of its range.
#[derive(Clone, Debug, PartialEq)]
pub struct GaitError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must be.
    pub reason: &'static str,
}

impl fmt::Display for GaitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "gait config: field '{}' = {}: {}",
            self.field, self.value, self.reason
        )
    }
}

impl core::error::Error for GaitError {}

impl GaitConfig {
    /// Checks every field: finite, periods > 0, the rest ≥ 0.
    pub fn validate(&self) -> Result<(), GaitError> {
        let fields = [
            ("step_length_m", self.step_length_m, false),
            ("swing_period_s", self.swing_period_s, true),
            ("stance_period_s", self.stance_period_s, true),
            ("clearance_height_m", self.clearance_height_m, false),
            ("penetration_depth_m", self.penetration_depth_m, false),
            ("ramp_time_s", self.ramp_time_s, false),
            ("heading_gain_per_s", self.heading_gain_per_s, false),
            ("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, false),
        ];
        for (field, value, positive) in fields {
            let ok = if positive { value > 0.0 } else { value >= 0.0 };
            if !(value.is_finite() && ok) {
                let reason = if positive {
                    "must be > 0"
                } else {
                    "must be ≥ 0"
                };
                return Err(GaitError {
                    field,
                    value,
                    reason,
                });
            }
        }
        Ok(())
    }

    /// The heading hold's yaw rate command (rad/s) for the IMU's yaw (rad).
    pub fn heading_hold_yaw_rate(&self, yaw_rad: f64) -> f64 {
        BezierGait::<f64>::params(self).heading_hold_yaw_rate(yaw_rad)
    }

    /// Stance + swing duration (s).
    pub fn cycle_period_s(&self) -> f64 {
        self.stance_period_s + self.swing_period_s
    }

    /// Fraction of the cycle in stance, β.
    pub fn duty_factor(&self) -> f64 {
        self.stance_period_s / self.cycle_period_s()
    }
}

/// The step shape the policy modulates (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepShape<R> {
    /// Swing clearance height (m).
    pub clearance_height_m: R,
    /// Stance penetration depth (m).
    pub penetration_depth_m: R,
}

/// The gait at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitOutput<R> {
    /// Phase of each foot (cycle fraction in [0, 1)).
    pub phase: [R; NUM_LEGS],
    /// Whether each foot is in swing.
    pub in_swing: [bool; NUM_LEGS],
    /// Foot offset from the nominal stance point, base frame (m).
    pub offset_f_base: [Vec3<R>; NUM_LEGS],
    /// Position along the stride in units of half the step length (+1 front, −1 back).
    pub stride_unit: [R; NUM_LEGS],
    /// Half the turning sweep angle of a stance (rad).
    pub turn_half_angle_rad: R,
}

impl<R: Real> GaitOutput<R> {
    /// The turning offset of foot `leg` with nominal point `nominal_f_base` (m, base frame):
    /// the tangent of a rotation about z by `turn_half_angle · stride_unit`.
    pub fn turn_offset_f_base(&self, leg: usize, nominal_f_base: &Vec3<R>) -> Vec3<R> {
        let k = self.turn_half_angle_rad * self.stride_unit[leg];
        Vec3::new(-k * nominal_f_base.y, k * nominal_f_base.x, R::ZERO)
    }
}

/// The gait generator, its parameters in the compute precision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BezierGait<R> {
    step_length_m: R,
    stance_period_s: R,
    cycle_period_s: R,
    duty_factor: R,
    clearance_height_m: R,
    penetration_depth_m: R,
    ramp_time_s: R,
    heading_gain_per_s: R,
    max_yaw_rate_rad_s: R,
}

impl<R: Real> BezierGait<R> {
    /// A gait from a validated configuration.
    pub fn new(config: &GaitConfig) -> Result<Self, GaitError> {
        config.validate()?;
        Ok(Self::params(config))
    }

    fn params(c: &GaitConfig) -> Self {
        Self {
            step_length_m: R::of(c.step_length_m),
            stance_period_s: R::of(c.stance_period_s),
            cycle_period_s: R::of(c.cycle_period_s()),
            duty_factor: R::of(c.duty_factor()),
            clearance_height_m: R::of(c.clearance_height_m),
            penetration_depth_m: R::of(c.penetration_depth_m),
            ramp_time_s: R::of(c.ramp_time_s),
            heading_gain_per_s: R::of(c.heading_gain_per_s),
            max_yaw_rate_rad_s: R::of(c.max_yaw_rate_rad_s),
        }
    }

    /// The configuration's clearance and penetration.
    pub fn nominal_shape(&self) -> StepShape<R> {
        StepShape {
            clearance_height_m: self.clearance_height_m,
            penetration_depth_m: self.penetration_depth_m,
        }
    }

    /// The nominal clearance height (m).
    pub fn clearance_height_m(&self) -> R {
        self.clearance_height_m
    }

    /// The nominal penetration depth (m).
    pub fn penetration_depth_m(&self) -> R {
        self.penetration_depth_m
    }

    /// The heading hold's yaw rate command (rad/s) for the IMU's yaw (rad).
    pub fn heading_hold_yaw_rate(&self, yaw_rad: R) -> R {
        (-self.heading_gain_per_s * yaw_rad)
            .clamp(-self.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s)
    }

    /// The phase of each foot at gait time `t_s` (s), in [0, 1).
    pub fn phases(&self, t_s: R) -> [R; NUM_LEGS] {
        let cycles = t_s / self.cycle_period_s;
        TROT_PHASE_OFFSETS.map(|offset| {
            let s = (cycles + R::of(offset)).rem_euclid(R::ONE);
            // rem_euclid may round up to exactly 1 for tiny negative inputs.
            if s >= R::ONE {
                R::ZERO
            } else {
                s
            }
        })
    }

    /// The step-length ramp factor at `t_s`, in [0, 1].
    pub fn ramp(&self, t_s: R) -> R {
        if self.ramp_time_s > R::ZERO {
            (t_s / self.ramp_time_s).clamp(R::ZERO, R::ONE)
        } else {
            R::ONE
        }
    }

    /// The gait at `t_s` with the given shape, walking straight.
    pub fn evaluate(&self, t_s: R, shape: &StepShape<R>) -> GaitOutput<R> {
        self.evaluate_turning(t_s, shape, R::ZERO)
    }

    /// The gait at `t_s` with the given shape and yaw rate command (rad/s).
    pub fn evaluate_turning(
        &self,
        t_s: R,
        shape: &StepShape<R>,
        yaw_rate_rad_s: R,
    ) -> GaitOutput<R> {
        let phase = self.phases(t_s);
        let ramp = self.ramp(t_s);
        let half = R::of(0.5);
        let half_step_m = half * self.step_length_m * ramp;
        let clearance_m = shape.clearance_height_m.max(R::ZERO) * ramp;
        let penetration_m = shape.penetration_depth_m.max(R::ZERO) * ramp;
        let beta = self.duty_factor;
        let mut in_swing = [false; NUM_LEGS];
        let mut offset_f_base = [Vec3::zeros(); NUM_LEGS];
        let mut stride_unit = [R::ZERO; NUM_LEGS];
        for leg in 0..NUM_LEGS {
            let s = phase[leg];
            let (u, z) = if s < beta {
                stance_point(s / beta, penetration_m)
            } else {
                in_swing[leg] = true;
                swing_point((s - beta) / (R::ONE - beta), clearance_m)
            };
            stride_unit[leg] = u;
            offset_f_base[leg] = Vec3::new(u * half_step_m, R::ZERO, z);
        }
        GaitOutput {
            phase,
            in_swing,
            offset_f_base,
            stride_unit,
            turn_half_angle_rad: half * yaw_rate_rad_s * self.stance_period_s * ramp,
        }
    }
}

/// Stance: the stride unit runs from +1 to −1 linearly; z dips by the penetration.
fn stance_point<R: Real>(sigma: R, penetration_m: R) -> (R, R) {
    let u = R::ONE - R::of(2.0) * sigma;
    let z = -penetration_m * (R::PI * sigma).sin();
    (u, z)
}

/// Swing: the Bezier curve at parameter `s` ∈ [0, 1]; x in half steps, z in metres.
fn swing_point<R: Real>(s: R, clearance_m: R) -> (R, R) {
    let u = R::ONE - s;
    // Powers by repeated multiplication: s^i and u^(11−i), the same on every platform.
    let mut s_pow = [R::ONE; SWING_CONTROL_POINTS];
    let mut u_pow = [R::ONE; SWING_CONTROL_POINTS];
    for i in 1..SWING_CONTROL_POINTS {
        s_pow[i] = s_pow[i - 1] * s;
        u_pow[i] = u_pow[i - 1] * u;
    }
    let mut x = R::ZERO;
    let mut z = R::ZERO;
    for i in 0..SWING_CONTROL_POINTS {
        let b = R::of(BINOMIAL_11[i]) * s_pow[i] * u_pow[SWING_CONTROL_POINTS - 1 - i];
        x += b * R::of(SWING_X_PER_HALF_STEP[i]);
        z += b * R::of(SWING_Z_PER_CLEARANCE[i]);
    }
    (x, z * clearance_m)
}
