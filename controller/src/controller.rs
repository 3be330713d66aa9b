//! The controller: one sensor reading in, 12 joint position targets out, every control step.
//!
//! Per step:
//!
//! 1. gait time `t = step × control_dt_s` (no clock: a replay gives the same bits);
//! 2. gait phases S(t) and the observation o_t of the policy's space;
//! 3. actions `a = θ · normalize(o_t)`, squashed, the gait-shape pair filtered, muted at an
//!    episode's start, and scaled ([`crate::policy`]);
//! 4. per foot, in the base frame (m): target = nominal stance point + Bezier offset (with the
//!    policy's clearance and penetration) + the heading hold's turning sweep (yaw-rate command
//!    ∝ −yaw from the IMU) + residual Δ;
//! 5. IK per leg → `[hip, upper, lower]` (rad), clamped to the joint limits.
//!
//! A reading with NaN or ±∞ in any sensor field is refused with
//! [`ControllerError::NonFiniteSample`] naming the field; the step never returns NaN targets.
//! Fixed-size state, no allocation, no `std`. The only memory between steps is the action
//! filter's (two numbers), and a reading at step 0 starts it afresh: an episode's targets
//! depend on its readings alone.

use crate::gait::{BezierGait, GaitConfig, GaitError};
use crate::geometry::Vec3;
use crate::ik::{IkError, RobotIk};
use crate::kinematics::{RobotKinematics, NUM_JOINTS, NUM_LEGS};
use crate::observation::{Observation, ObservationSpace, Sensors};
use crate::policy::{ActionScaling, LinearPolicy, Scaling, NUM_ACTIONS};
use crate::real::Real;
use core::fmt;

/// Why the controller cannot be built or cannot act on a reading.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerError {
    /// The gait configuration is invalid.
    Gait(GaitError),
    /// The legs cannot be inverted.
    Ik(IkError),
    /// θ has the wrong length for the space or a value that is not finite.
    Theta {
        /// The space.
        space: ObservationSpace,
        /// Values given.
        got: usize,
    },
    /// The normalization has the wrong length, a non-finite value or a divisor ≤ 0.
    Normalization(ObservationSpace),
    /// An action range is negative or not finite, or the filter's α is outside [0, 1).
    Scaling,
    /// The control period is not a positive finite number.
    ControlDt(f64),
    /// The standing pose or the nominal foot points are not finite.
    Stance(&'static str),
    /// The kinematics hold a non-finite number, a non-unit axis or crossed limits.
    Kinematics {
        /// Leg index.
        leg: usize,
    },
    /// A sensor field holds NaN or ±∞.
    NonFiniteSample {
        /// The reading's step.
        step: u64,
        /// The field (`time_s`, `imu.roll_rad`, `q_joint`, `grf_f_base`, ...).
        field: &'static str,
        /// Index in the field (0 for scalars; `3 · leg + axis` for GRFs).
        index: usize,
        /// The value.
        value: f64,
    },
    /// An action is not finite.
    NonFiniteAction {
        /// The reading's step.
        step: u64,
        /// Action index.
        index: usize,
    },
}

impl fmt::Display for ControllerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControllerError::Gait(e) => e.fmt(f),
            ControllerError::Ik(e) => e.fmt(f),
            ControllerError::Theta { space, got } => write!(
                f,
                "theta has {got} finite values but observation space {space} needs 14×{} = {}",
                space.dim(),
                NUM_ACTIONS * space.dim()
            ),
            ControllerError::Normalization(space) => write!(
                f,
                "normalization: {} finite means and {} finite divisors > 0 needed for {space}",
                space.dim(),
                space.dim()
            ),
            ControllerError::Scaling => f.write_str(
                "action_scaling: every range must be finite and ≥ 0, shape_filter_alpha in [0, 1)",
            ),
            ControllerError::ControlDt(dt) => {
                write!(f, "control_dt_s = {dt}: must be finite and > 0")
            }
            ControllerError::Stance(what) => write!(f, "nominal stance: {what}"),
            ControllerError::Kinematics { leg } => write!(
                f,
                "kinematics of leg {}: every number finite, unit axes, lower ≤ upper limits",
                crate::kinematics::LEG_NAMES[*leg]
            ),
            ControllerError::NonFiniteSample {
                step,
                field,
                index,
                value,
            } => write!(f, "sample at step {step}: {field}[{index}] is {value}"),
            ControllerError::NonFiniteAction { step, index } => {
                write!(f, "step {step}: action {index} is not finite")
            }
        }
    }
}

impl core::error::Error for ControllerError {}

impl From<GaitError> for ControllerError {
    fn from(e: GaitError) -> Self {
        ControllerError::Gait(e)
    }
}

impl From<IkError> for ControllerError {
    fn from(e: IkError) -> Self {
        ControllerError::Ik(e)
    }
}

/// Where the feet stand when the gait offset and the residual are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NominalStance {
    /// FK of these `[hip, upper, lower]` angles (rad), the same for every leg.
    JointAngles([f64; 3]),
    /// Foot centres in the base frame (m), `[FL, FR, BL, BR]`.
    FeetFBase([[f64; 3]; NUM_LEGS]),
}

/// Counters since construction or the last [`Controller::reset`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub struct ControllerCounters {
    /// Steps that produced targets.
    pub steps: u64,
    /// Readings refused (non-finite sensor values or actions).
    pub rejected_samples: u64,
    /// Leg solutions that were out of reach or hit a joint limit (one per leg per step).
    pub ik_clamps: u64,
    /// Raw actions outside [−1, 1] that were clipped.
    pub action_clips: u64,
}

/// The controller, computing in `R` (`f64` is what trains).
#[derive(Clone, Copy, Debug)]
pub struct Controller<R> {
    ik: RobotIk<R>,
    gait: BezierGait<R>,
    policy: LinearPolicy<R>,
    scaling: Scaling<R>,
    control_dt_s: R,
    nominal_foot_f_base: [Vec3<R>; NUM_LEGS],
    /// The filtered gait-shape unit actions of the last step ([`crate::policy::Scaling::apply`]).
    shape_unit: [R; 2],
    counters: ControllerCounters,
}

impl<R: Real> Controller<R> {
    /// An open-loop controller (θ = 0, identity normalization) for `space`; set θ and the
    /// normalization with [`Controller::set_theta`] and [`Controller::set_normalization`].
    pub fn new(
        kinematics: &RobotKinematics<R>,
        space: ObservationSpace,
        gait: &GaitConfig,
        scaling: &ActionScaling,
        control_dt_s: f64,
        stance: NominalStance,
    ) -> Result<Self, ControllerError> {
        if !(control_dt_s.is_finite() && control_dt_s > 0.0) {
            return Err(ControllerError::ControlDt(control_dt_s));
        }
        if let Some(leg) = kinematics.legs.iter().position(|c| !c.is_valid()) {
            return Err(ControllerError::Kinematics { leg });
        }
        let gait = BezierGait::new(gait)?;
        let ik = RobotIk::new(kinematics)?;
        if !scaling.is_valid() {
            return Err(ControllerError::Scaling);
        }
        let nominal_foot_f_base = match stance {
            NominalStance::JointAngles(q) => {
                if !q.iter().all(|v| v.is_finite()) {
                    return Err(ControllerError::Stance("joint angles must be finite"));
                }
                let q = q.map(R::of);
                kinematics.legs.map(|chain| chain.foot_f_base(&q))
            }
            NominalStance::FeetFBase(p) => {
                if !p.iter().flatten().all(|v| v.is_finite()) {
                    return Err(ControllerError::Stance("foot points must be finite"));
                }
                p.map(|p| Vec3::from_array(p.map(R::of)))
            }
        };
        Ok(Self {
            ik,
            gait,
            policy: LinearPolicy::zeros(space),
            scaling: Scaling::new(scaling),
            control_dt_s: R::of(control_dt_s),
            nominal_foot_f_base,
            shape_unit: [R::ZERO; 2],
            counters: ControllerCounters::default(),
        })
    }

    /// Sets θ (`14 × n` row-major values, `n = space.dim()`).
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<(), ControllerError> {
        if self.policy.set_theta(theta) {
            Ok(())
        } else {
            Err(ControllerError::Theta {
                space: self.space(),
                got: theta.len(),
            })
        }
    }

    /// Sets the normalization: per-slot means and divisors (see
    /// [`crate::policy::normalizer_std`]), `n` each.
    pub fn set_normalization(&mut self, mean: &[f64], std: &[f64]) -> Result<(), ControllerError> {
        if self.policy.set_normalization(mean, std) {
            Ok(())
        } else {
            Err(ControllerError::Normalization(self.space()))
        }
    }

    /// Clears the counters and the action filter (start of an episode). The gait restarts by
    /// itself: its time comes from the reading's step, and so does the filter (at step 0).
    pub fn reset(&mut self) {
        self.counters = ControllerCounters::default();
        self.shape_unit = [R::ZERO; 2];
    }

    /// Counts a reading the caller refused before the core saw it (a broken clock, say), as
    /// the core counts the readings it refuses.
    pub fn count_rejected(&mut self) {
        self.counters.rejected_samples += 1;
    }

    /// Joint targets `[leg][hip, upper, lower]` flattened `[FL, FR, BL, BR]` (rad) for one
    /// reading: [`Controller::observe`], [`Controller::policy_actions`],
    /// [`Controller::targets_from_actions`], in that order and with nothing in between.
    pub fn step(&mut self, sensors: &Sensors) -> Result<[f64; NUM_JOINTS], ControllerError> {
        let obs = self.observe(sensors)?;
        let raw = self.policy_actions(sensors.step, &obs)?;
        self.targets_from_actions(sensors, &raw)
    }

    /// Stage 1: checks the reading and builds o_t at the gait time `step × control_dt_s`.
    pub fn observe(&mut self, sensors: &Sensors) -> Result<Observation<R>, ControllerError> {
        if let Some(bad) = sensors.first_non_finite() {
            self.counters.rejected_samples += 1;
            return Err(ControllerError::NonFiniteSample {
                step: sensors.step,
                field: bad.field,
                index: bad.index,
                value: bad.value,
            });
        }
        let phases = self.gait.phases(self.gait_time_s(sensors.step));
        Ok(Observation::from_sensors(self.space(), sensors, &phases))
    }

    /// Stage 2: the 14 raw (unclipped, unit-less) actions `θ · normalize(o)`. A non-finite
    /// action is refused and counted.
    pub fn policy_actions(
        &mut self,
        step: u64,
        obs: &Observation<R>,
    ) -> Result<[f64; NUM_ACTIONS], ControllerError> {
        let mut raw = [R::ZERO; NUM_ACTIONS];
        self.policy.raw_actions(obs.as_slice(), &mut raw);
        let raw = raw.map(Real::wide);
        self.check_actions(step, &raw)?;
        Ok(raw)
    }

    /// Stage 3: 14 raw actions (the policy's, or anyone's) → squashed, filtered, scaled → the gait with
    /// the heading hold at the reading's step and yaw → residuals → IK → 12 joint targets (rad).
    pub fn targets_from_actions(
        &mut self,
        sensors: &Sensors,
        raw: &[f64; NUM_ACTIONS],
    ) -> Result<[f64; NUM_JOINTS], ControllerError> {
        self.check_actions(sensors.step, raw)?;
        let (feet_f_base, clipped, shape_unit) = self.feet_from_actions(sensors, raw);
        let mut targets = [0.0; NUM_JOINTS];
        let mut clamps = 0;
        for (leg, foot_f_base) in feet_f_base.iter().enumerate() {
            // Finite by construction (finite reading, actions and scaling); the error arm is
            // kept for the type's sake and reported rather than hidden.
            let sol = self.ik.legs[leg].solve(foot_f_base)?;
            clamps += u64::from(sol.clamped);
            for (t, q) in targets[3 * leg..3 * leg + 3].iter_mut().zip(sol.q_joint) {
                *t = q.wide();
            }
        }
        self.shape_unit = shape_unit;
        self.counters.steps += 1;
        self.counters.ik_clamps += clamps;
        self.counters.action_clips += u64::from(clipped);
        Ok(targets)
    }

    /// The foot targets `[FL, FR, BL, BR]` in the base frame (m) that
    /// [`Controller::targets_from_actions`] hands to IK for these raw actions; counts nothing
    /// and leaves the action filter as it is.
    pub fn foot_targets_f_base(
        &self,
        sensors: &Sensors,
        raw: &[f64; NUM_ACTIONS],
    ) -> [Vec3<R>; NUM_LEGS] {
        self.feet_from_actions(sensors, raw).0
    }

    fn gait_time_s(&self, step: u64) -> R {
        R::of(step as f64) * self.control_dt_s
    }

    fn feet_from_actions(
        &self,
        sensors: &Sensors,
        raw: &[f64; NUM_ACTIONS],
    ) -> ([Vec3<R>; NUM_LEGS], u32, [R; 2]) {
        let t_s = self.gait_time_s(sensors.step);
        let actions = self.scaling.apply(
            &raw.map(R::of),
            &self.gait.nominal_shape(),
            sensors.step,
            self.shape_unit,
        );
        let yaw_rate = self.gait.heading_hold_yaw_rate(R::of(sensors.yaw_rad));
        let gait = self.gait.evaluate_turning(t_s, &actions.shape, yaw_rate);
        let feet = core::array::from_fn(|leg| {
            let nominal = self.nominal_foot_f_base[leg];
            nominal
                + gait.offset_f_base[leg]
                + gait.turn_offset_f_base(leg, &nominal)
                + Vec3::from_array(actions.residual_f_base[leg])
        });
        (feet, actions.clipped, actions.shape_unit)
    }

    fn check_actions(
        &mut self,
        step: u64,
        raw: &[f64; NUM_ACTIONS],
    ) -> Result<(), ControllerError> {
        match raw.iter().position(|a| !a.is_finite()) {
            Some(index) => {
                self.counters.rejected_samples += 1;
                Err(ControllerError::NonFiniteAction { step, index })
            }
            None => Ok(()),
        }
    }

    /// The counters.
    pub fn counters(&self) -> ControllerCounters {
        self.counters
    }

    /// The observation space.
    pub fn space(&self) -> ObservationSpace {
        self.policy.space()
    }

    /// The gait.
    pub fn gait(&self) -> &BezierGait<R> {
        &self.gait
    }

    /// The leg solvers.
    pub fn ik(&self) -> &RobotIk<R> {
        &self.ik
    }

    /// The control period (s).
    pub fn control_dt_s(&self) -> R {
        self.control_dt_s
    }

    /// The nominal foot points, base frame (m).
    pub fn nominal_foot_f_base(&self) -> &[Vec3<R>; NUM_LEGS] {
        &self.nominal_foot_f_base
    }
}
