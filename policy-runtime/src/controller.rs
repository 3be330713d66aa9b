//! The controller as it runs on the robot's embedded computer: one sensor sample in, 12 joint
//! position targets out, every control step.
//!
//! Per step:
//!
//! 1. time `t = sample.step × control_dt_s` (no clock: a replay gives the same bits);
//! 2. gait phases S(t) and the observation o_t of the policy's space;
//! 3. actions `a = θ · normalize(o_t)`, clipped and scaled ([`crate::policy`]);
//! 4. per foot, in the base frame (m): target = nominal stance point + Bezier offset (with the
//!    policy's clearance and penetration) + the heading hold's turning sweep (yaw-rate command
//!    ∝ −yaw from the IMU heading, see [`crate::gait`]) + residual Δ;
//! 5. IK per leg → `[hip, upper, lower]` (rad), clamped to the joint limits.
//!
//! The nominal stance points are computed once, at construction, by forward kinematics of a
//! standing pose (by default `SimConfig::default().stand_q_joint`, the pose the sim resets to).
//!
//! # Invalid samples
//!
//! A sample with a NaN or infinite value in any sensor field (time, IMU, joint angles, GRFs) is
//! refused with [`ControllerError::NonFiniteSample`] naming the field; the caller decides what to
//! do (the real-time binary holds the last targets and counts it). Every field is checked, not
//! only those the observation space reads, because a NaN in any sensor means the sensor chain is
//! broken. The ground truth and the reward are not checked: they do not exist on a real robot,
//! and the controller never reads them. The step never returns NaN targets.
//!
//! # Allocation
//!
//! [`Controller::step`] allocates nothing: every buffer is sized at construction. It is the
//! composition of three stages that callers may also run apart ([`Controller::observe`],
//! [`Controller::policy_actions`], [`Controller::targets_from_actions`]); none allocates.

use crate::gait::{BezierGait, GaitConfig, GaitError};
use crate::ik::{IkError, RobotIk};
use crate::observation::Observation;
use crate::policy::{Normalizer, Policy, PolicyError, NUM_ACTIONS};
use nalgebra::Vector3;
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::sample::SensorSample;
use shared_types::{RobotDescription, RobotKinematics, NUM_JOINTS, NUM_LEGS};

/// Why the controller cannot be built or cannot act on a sample.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The gait configuration is invalid.
    #[error(transparent)]
    Gait(#[from] GaitError),
    /// The legs cannot be inverted.
    #[error(transparent)]
    Ik(#[from] IkError),
    /// The policy's parts disagree.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The control period is not a positive finite number.
    #[error("control_dt_s = {0}: must be finite and > 0")]
    ControlDt(f64),
    /// The standing pose or the nominal foot points are not finite.
    #[error("nominal stance: {0}")]
    Stance(&'static str),
    /// A sensor field holds NaN or ±∞.
    #[error("sample at step {step}: {field}[{index}] is {value}")]
    NonFiniteSample {
        /// The sample's step.
        step: u64,
        /// The field (`time_s`, `imu.roll_rad`, `q_joint`, `grf_f_base`, ...).
        field: &'static str,
        /// Index in the field (0 for scalars; `3 · leg + axis` for GRFs).
        index: usize,
        /// The value.
        value: f64,
    },
    /// The policy produced a non-finite action (θ set to NaN by its owner).
    #[error("step {step}: action {index} is not finite")]
    NonFiniteAction {
        /// The sample's step.
        step: u64,
        /// Action index.
        index: usize,
    },
}

/// Where the feet stand when the gait offset and the residual are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NominalStance {
    /// FK of these `[hip, upper, lower]` angles (rad), the same for every leg.
    JointAngles([f64; 3]),
    /// Foot centres in the base frame (m), `[FL, FR, BL, BR]`.
    FeetFBase([[f64; 3]; NUM_LEGS]),
}

impl Default for NominalStance {
    fn default() -> Self {
        NominalStance::JointAngles(SimConfig::default().stand_q_joint)
    }
}

/// Counters since construction or the last [`Controller::reset`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ControllerCounters {
    /// Steps that produced targets.
    pub steps: u64,
    /// Samples refused (non-finite sensor values or actions).
    pub rejected_samples: u64,
    /// Leg solutions that were out of reach or hit a joint limit (one per leg per step).
    pub ik_clamps: u64,
    /// Raw actions outside [−1, 1] that were clipped.
    pub action_clips: u64,
}

/// The controller.
#[derive(Clone, Debug)]
pub struct Controller {
    ik: RobotIk,
    gait: BezierGait,
    policy: Policy,
    control_dt_s: f64,
    nominal_foot_f_base: [Vector3<f64>; NUM_LEGS],
    counters: ControllerCounters,
    /// Statistics of the raw observations seen, for the trainer's normalizer update.
    observation_stats: Normalizer,
    record_observations: bool,
}

impl Controller {
    /// A controller standing on `SimConfig::default().stand_q_joint`.
    pub fn new(
        kinematics: &RobotKinematics,
        policy: Policy,
        gait: GaitConfig,
        control_dt_s: f64,
    ) -> Result<Self, ControllerError> {
        Self::with_stance(
            kinematics,
            policy,
            gait,
            control_dt_s,
            NominalStance::default(),
        )
    }

    /// A controller with an explicit nominal stance.
    pub fn with_stance(
        kinematics: &RobotKinematics,
        policy: Policy,
        gait: GaitConfig,
        control_dt_s: f64,
        stance: NominalStance,
    ) -> Result<Self, ControllerError> {
        if !(control_dt_s.is_finite() && control_dt_s > 0.0) {
            return Err(ControllerError::ControlDt(control_dt_s));
        }
        let gait = BezierGait::new(gait)?;
        let ik = RobotIk::new(kinematics)?;
        policy.normalizer.validate(policy.space())?;
        policy.scaling.validate()?;
        let nominal_foot_f_base = match stance {
            NominalStance::JointAngles(q) => {
                if !q.iter().all(|v| v.is_finite()) {
                    return Err(ControllerError::Stance("joint angles must be finite"));
                }
                kinematics.legs.map(|chain| chain.foot_f_base(&q))
            }
            NominalStance::FeetFBase(p) => {
                if !p.iter().flatten().all(|v| v.is_finite()) {
                    return Err(ControllerError::Stance("foot points must be finite"));
                }
                p.map(Vector3::from)
            }
        };
        let dim = policy.space().dim();
        Ok(Self {
            ik,
            gait,
            policy,
            control_dt_s,
            nominal_foot_f_base,
            counters: ControllerCounters::default(),
            observation_stats: Normalizer::new(dim),
            record_observations: false,
        })
    }

    /// Clears the counters and the recorded observation statistics (start of an episode). The
    /// gait restarts by itself: its time comes from the sample's step, which the sim resets.
    pub fn reset(&mut self) {
        self.counters = ControllerCounters::default();
        self.observation_stats.clear();
    }

    /// Joint targets `[leg][hip, upper, lower]` flattened `[FL, FR, BL, BR]` (rad) for one sample.
    ///
    /// The composition of the three stages below, in this order and with nothing in between:
    /// [`Controller::observe`], [`Controller::policy_actions`], [`Controller::targets_from_actions`].
    /// A caller that brings its own actions (the Python environment) runs the first and the last
    /// and gets the same bits for the same actions.
    pub fn step(&mut self, sample: &SensorSample) -> Result<[f64; NUM_JOINTS], ControllerError> {
        let obs = self.observe(sample)?;
        let raw = self.policy_actions(sample.step, &obs)?;
        self.targets_from_actions(sample, &raw)
    }

    /// Stage 1: checks the sample (see "Invalid samples") and builds the observation o_t of the
    /// policy's space at the gait time `t = sample.step × control_dt_s`; records it into
    /// [`Controller::observation_stats`] when recording is on. Allocates nothing.
    pub fn observe(&mut self, sample: &SensorSample) -> Result<Observation, ControllerError> {
        if let Err(e) = check_sample(sample) {
            self.counters.rejected_samples += 1;
            return Err(e);
        }
        let t_s = sample.step as f64 * self.control_dt_s;
        let phases = self.gait.phases(t_s);
        let obs = Observation::from_sample(self.policy.space(), sample, &phases);
        if self.record_observations {
            self.observation_stats.push(obs.as_slice());
        }
        Ok(obs)
    }

    /// Stage 2: the policy's 14 raw (unclipped, unit-less) actions `θ · normalize(o)` for the
    /// observation of the sample at `step`. A non-finite action is refused and counted.
    pub fn policy_actions(
        &mut self,
        step: u64,
        obs: &Observation,
    ) -> Result<[f64; NUM_ACTIONS], ControllerError> {
        let mut raw = [0.0; NUM_ACTIONS];
        self.policy.raw_actions(obs.as_slice(), &mut raw);
        self.check_actions(step, &raw)?;
        Ok(raw)
    }

    /// Stage 3: 14 raw actions (the policy's, or anyone's: clipped to [−1, 1] and scaled by the
    /// policy's [`crate::ActionScaling`], see [`crate::policy`]) → the Bezier gait with the
    /// heading hold at the sample's step and yaw → residuals → IK → 12 joint targets (rad).
    /// `sample` must be one [`Controller::observe`] accepted. A non-finite action is refused
    /// with [`ControllerError::NonFiniteAction`] naming its index and counted.
    pub fn targets_from_actions(
        &mut self,
        sample: &SensorSample,
        raw: &[f64; NUM_ACTIONS],
    ) -> Result<[f64; NUM_JOINTS], ControllerError> {
        self.check_actions(sample.step, raw)?;
        let (feet_f_base, clipped) = self.feet_from_actions(sample, raw);
        let mut targets = [0.0; NUM_JOINTS];
        let mut clamps = 0;
        for (leg, foot_f_base) in feet_f_base.iter().enumerate() {
            // Finite by construction (finite sample, actions and scaling); the error arm is
            // kept for the type's sake and reported rather than hidden.
            let sol = self.ik.legs[leg].solve(foot_f_base)?;
            clamps += u64::from(sol.clamped);
            targets[3 * leg..3 * leg + 3].copy_from_slice(&sol.q_joint);
        }
        self.counters.steps += 1;
        self.counters.ik_clamps += clamps;
        self.counters.action_clips += u64::from(clipped);
        Ok(targets)
    }

    /// The foot targets `[FL, FR, BL, BR]` in the base frame (m) that
    /// [`Controller::targets_from_actions`] hands to IK for these raw actions at the sample's
    /// step and yaw: nominal stance + gait offset + heading-hold turn + residual. For
    /// recordings of an episode (the gait's targets beside the feet); counts nothing.
    pub fn foot_targets_f_base(
        &self,
        sample: &SensorSample,
        raw: &[f64; NUM_ACTIONS],
    ) -> [Vector3<f64>; NUM_LEGS] {
        self.feet_from_actions(sample, raw).0
    }

    /// The foot targets and how many raw actions were clipped; allocates nothing.
    fn feet_from_actions(
        &self,
        sample: &SensorSample,
        raw: &[f64; NUM_ACTIONS],
    ) -> ([Vector3<f64>; NUM_LEGS], u32) {
        let t_s = sample.step as f64 * self.control_dt_s;
        let actions = self.policy.scaling.apply(raw, self.gait.config());
        let yaw_rate = self.gait.config().heading_hold_yaw_rate(sample.imu.yaw_rad);
        let gait = self.gait.evaluate_turning(t_s, &actions.shape, yaw_rate);
        let feet = std::array::from_fn(|leg| {
            let nominal = &self.nominal_foot_f_base[leg];
            nominal
                + gait.offset_f_base[leg]
                + gait.turn_offset_f_base(leg, nominal)
                + Vector3::from(actions.residual_f_base[leg])
        });
        (feet, actions.clipped)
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

    /// Turns recording of the raw observations into [`Controller::observation_stats`] on or off
    /// (off by default; the trainer turns it on for rollouts that update the normalizer).
    pub fn set_record_observations(&mut self, on: bool) {
        self.record_observations = on;
    }

    /// Statistics of the raw observations seen since the last reset (if recording).
    pub fn observation_stats(&self) -> &Normalizer {
        &self.observation_stats
    }

    /// The policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// The policy, to change θ or the normalizer between episodes without rebuilding.
    pub fn policy_mut(&mut self) -> &mut Policy {
        &mut self.policy
    }

    /// The observation space.
    pub fn space(&self) -> ObservationSpace {
        self.policy.space()
    }

    /// The gait.
    pub fn gait(&self) -> &BezierGait {
        &self.gait
    }

    /// The control period (s).
    pub fn control_dt_s(&self) -> f64 {
        self.control_dt_s
    }

    /// The nominal foot points, base frame (m).
    pub fn nominal_foot_f_base(&self) -> &[Vector3<f64>; NUM_LEGS] {
        &self.nominal_foot_f_base
    }
}

fn check_sample(s: &SensorSample) -> Result<(), ControllerError> {
    let bad = |field: &'static str, index: usize, value: f64| ControllerError::NonFiniteSample {
        step: s.step,
        field,
        index,
        value,
    };
    let scalars = [
        ("time_s", s.time_s),
        ("imu.roll_rad", s.imu.roll_rad),
        ("imu.pitch_rad", s.imu.pitch_rad),
        ("imu.yaw_rad", s.imu.yaw_rad),
    ];
    for (field, v) in scalars {
        if !v.is_finite() {
            return Err(bad(field, 0, v));
        }
    }
    let arrays: [(&'static str, &[f64]); 4] = [
        ("imu.omega_f_base", &s.imu.omega_f_base),
        ("imu.alpha_f_base", &s.imu.alpha_f_base),
        ("q_joint", &s.q_joint),
        ("grf_f_base", s.grf_f_base.as_flattened()),
    ];
    for (field, values) in arrays {
        if let Some((index, &v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(bad(field, index, v));
        }
    }
    Ok(())
}

/// Mean cost of [`Controller::step`] in ns, over `n` steps of the bundled robot with the
/// `imu-force` space (the largest θ) and a nonzero θ, on synthetic samples. A benchmark figure,
/// never an assertion: it reads the wall clock.
pub fn bench_steps(n: u64) -> Result<f64, ControllerError> {
    let kinematics = RobotKinematics::from_description(&RobotDescription::bundled());
    let space = ObservationSpace::ImuForce;
    let mut policy = Policy::zero(space);
    let theta: Vec<f64> = (0..NUM_ACTIONS * space.dim())
        .map(|i| 0.01 * ((i * 37 % 101) as f64 - 50.0) / 50.0)
        .collect();
    policy.linear.set_theta(&theta)?;
    let mut controller = Controller::new(&kinematics, policy, GaitConfig::default(), 0.01)?;
    let mut sample = SensorSample {
        grf_f_base: [[0.0, 0.0, 7.0]; NUM_LEGS],
        ..SensorSample::default()
    };
    let n = n.max(1);
    let start = std::time::Instant::now();
    for k in 0..n {
        sample.step = k;
        sample.time_s = k as f64 * 0.01;
        sample.imu.roll_rad = 0.01 * ((k % 17) as f64 - 8.0);
        let targets = controller.step(std::hint::black_box(&sample))?;
        std::hint::black_box(targets);
    }
    Ok(start.elapsed().as_nanos() as f64 / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::LEGS;

    fn kinematics() -> RobotKinematics {
        RobotKinematics::from_description(&RobotDescription::bundled())
    }

    fn open_loop(space: ObservationSpace) -> Controller {
        Controller::new(
            &kinematics(),
            Policy::zero(space),
            GaitConfig::default(),
            0.01,
        )
        .unwrap()
    }

    #[test]
    fn stages_apart_give_the_bits_of_step() {
        // A caller that runs observe → policy_actions (or its own copy of the same actions) →
        // targets_from_actions gets exactly step's targets and counters, in every space.
        for space in ObservationSpace::ALL {
            let mut policy = Policy::zero(space);
            let theta: Vec<f64> = (0..NUM_ACTIONS * space.dim())
                .map(|i| 2.0 * ((i * 37 % 101) as f64 - 50.0) / 50.0)
                .collect();
            policy.linear.set_theta(&theta).unwrap();
            let mut whole =
                Controller::new(&kinematics(), policy.clone(), GaitConfig::default(), 0.01)
                    .unwrap();
            let mut apart =
                Controller::new(&kinematics(), policy.clone(), GaitConfig::default(), 0.01)
                    .unwrap();
            let mut s = SensorSample::default();
            for step in 0..200u64 {
                s.step = step;
                s.imu.roll_rad = 0.02 * ((step % 11) as f64 - 5.0);
                s.imu.yaw_rad = 0.01 * ((step % 7) as f64 - 3.0);
                s.grf_f_base[(step % 4) as usize] = [0.3, -0.2, (step % 9) as f64];
                s.contact[(step % 4) as usize] ^= 1;
                let want = whole.step(&s).unwrap();
                let obs = apart.observe(&s).unwrap();
                let mut raw = [0.0; NUM_ACTIONS];
                policy.raw_actions(obs.as_slice(), &mut raw);
                assert_eq!(raw, apart.policy_actions(step, &obs).unwrap());
                let got = apart.targets_from_actions(&s, &raw).unwrap();
                assert_eq!(
                    want.map(f64::to_bits),
                    got.map(f64::to_bits),
                    "{space} {step}"
                );
            }
            assert_eq!(whole.counters(), apart.counters(), "{space}");
            assert!(
                whole.counters().action_clips > 0,
                "{space}: clipping exercised"
            );
        }
    }

    #[test]
    fn non_finite_external_action_is_refused_and_named() {
        let mut c = open_loop(ObservationSpace::ImuContacts);
        let s = SensorSample {
            step: 3,
            ..SensorSample::default()
        };
        c.observe(&s).unwrap();
        let mut raw = [0.0; NUM_ACTIONS];
        raw[9] = f64::NAN;
        let e = c.targets_from_actions(&s, &raw).unwrap_err();
        assert_eq!(e, ControllerError::NonFiniteAction { step: 3, index: 9 });
        assert!(e.to_string().contains("action 9"), "{e}");
        assert_eq!(c.counters().rejected_samples, 1);
        assert_eq!(c.counters().steps, 0);
    }

    #[test]
    fn step_zero_is_the_standing_pose() {
        let mut c = open_loop(ObservationSpace::Imu);
        let stand = SimConfig::default().stand_q_joint;
        let q = c.step(&SensorSample::default()).unwrap();
        for leg in 0..4 {
            for i in 0..3 {
                assert!((q[3 * leg + i] - stand[i]).abs() < 1e-9, "{q:?}");
            }
        }
        assert_eq!(c.counters().steps, 1);
        assert_eq!(c.counters().ik_clamps, 0);
    }

    #[test]
    fn zero_theta_feet_follow_the_gait_exactly() {
        let k = kinematics();
        for space in ObservationSpace::ALL {
            let mut c = open_loop(space);
            let mut s = SensorSample::default();
            // Sensor values must not matter when θ = 0.
            s.imu.roll_rad = 0.3;
            s.grf_f_base = [[1.0, -2.0, 9.0]; 4];
            s.contact = [1, 1, 0, 1];
            for step in 0..300 {
                s.step = step;
                let q = c.step(&s).unwrap();
                let t = step as f64 * 0.01;
                let g = c.gait().evaluate(t, &c.gait().nominal_shape());
                for leg in LEGS {
                    let i = leg.index();
                    let qi = [q[3 * i], q[3 * i + 1], q[3 * i + 2]];
                    let want = c.nominal_foot_f_base()[i] + g.offset_f_base[i];
                    let got = k.leg(leg).foot_f_base(&qi);
                    assert!((got - want).norm() < 1e-9, "{space} step {step} {leg:?}");
                }
            }
            assert_eq!(c.counters().ik_clamps, 0, "{space}");
            assert_eq!(c.counters().action_clips, 0);
        }
    }

    #[test]
    fn extreme_shape_actions_stay_reachable() {
        // Clearance and penetration at either end of their ranges, zero residual: the whole
        // cycle stays inside the joint limits.
        let space = ObservationSpace::Imu;
        let n = space.dim();
        for sign in [-1.0, 1.0] {
            let mut policy = Policy::zero(space);
            let mut theta = vec![0.0; NUM_ACTIONS * n];
            // Rows 0 and 1 read roll (slot 0), which the sample holds at 10 rad: |a| ≫ 1.
            theta[0] = sign;
            theta[n] = sign;
            policy.linear.set_theta(&theta).unwrap();
            let mut c =
                Controller::new(&kinematics(), policy, GaitConfig::default(), 0.01).unwrap();
            let mut s = SensorSample::default();
            s.imu.roll_rad = 10.0;
            for step in 0..200 {
                s.step = step;
                c.step(&s).unwrap();
            }
            assert_eq!(c.counters().ik_clamps, 0, "sign {sign}");
            assert_eq!(c.counters().action_clips, 400);
        }
    }

    #[test]
    fn residual_moves_the_foot_by_its_scaled_action() {
        let k = kinematics();
        let space = ObservationSpace::ImuContacts;
        let mut policy = Policy::zero(space);
        let n = space.dim();
        let mut theta = vec![0.0; NUM_ACTIONS * n];
        // Action 2 + 3·BR + z reads contact_BR (slot 15): Δz(BR) = 0.5 · 0.02 m with C = 1.
        theta[(2 + 3 * 3 + 2) * n + 15] = 0.5;
        policy.linear.set_theta(&theta).unwrap();
        let mut c = Controller::new(&k, policy, GaitConfig::default(), 0.01).unwrap();
        let mut s = SensorSample::default();
        s.contact[3] = 1;
        let q = c.step(&s).unwrap();
        let foot = k.leg(LEGS[3]).foot_f_base(&[q[9], q[10], q[11]]);
        let want = c.nominal_foot_f_base()[3] + Vector3::new(0.0, 0.0, 0.01);
        assert!((foot - want).norm() < 1e-9, "{foot} {want}");
    }

    #[test]
    fn non_finite_sample_is_refused_and_named() {
        let mut c = open_loop(ObservationSpace::Imu);
        let mut s = SensorSample {
            step: 5,
            ..SensorSample::default()
        };
        s.grf_f_base[2][1] = f64::NAN;
        let e = c.step(&s).unwrap_err();
        assert!(matches!(
            e,
            ControllerError::NonFiniteSample {
                step: 5,
                field: "grf_f_base",
                index: 7,
                ..
            }
        ));
        assert!(e.to_string().contains("grf_f_base[7] is NaN"), "{e}");
        let mut s = SensorSample::default();
        s.imu.alpha_f_base[1] = f64::INFINITY;
        assert!(c
            .step(&s)
            .unwrap_err()
            .to_string()
            .contains("imu.alpha_f_base[1]"));
        let mut s = SensorSample::default();
        s.q_joint[11] = f64::NAN;
        assert!(c.step(&s).is_err());
        // Ground truth is not a sensor: NaN there is ignored.
        let mut s = SensorSample::default();
        s.truth.base_height_m = f64::NAN;
        assert!(c.step(&s).unwrap().iter().all(|q| q.is_finite()));
        assert_eq!(c.counters().rejected_samples, 3);
        c.reset();
        assert_eq!(c.counters(), ControllerCounters::default());
    }

    #[test]
    fn unreachable_residual_is_clamped_and_counted() {
        let k = kinematics();
        let mut c = Controller::with_stance(
            &k,
            Policy::zero(ObservationSpace::Imu),
            GaitConfig::default(),
            0.01,
            NominalStance::FeetFBase([[0.115, 0.0925, -0.5]; 4]),
        )
        .unwrap();
        let q = c.step(&SensorSample::default()).unwrap();
        assert!(q.iter().all(|v| v.is_finite()));
        assert_eq!(c.counters().ik_clamps, 4);
    }

    #[test]
    fn observation_stats_are_recorded_on_request() {
        let mut c = open_loop(ObservationSpace::ImuForce);
        let mut s = SensorSample::default();
        c.step(&s).unwrap();
        assert_eq!(c.observation_stats().count, 0);
        c.set_record_observations(true);
        for step in 0..10 {
            s.step = step;
            s.grf_f_base[0][2] = step as f64;
            c.step(&s).unwrap();
        }
        assert_eq!(c.observation_stats().count, 10);
        assert!((c.observation_stats().mean[14] - 4.5).abs() < 1e-12);
        c.reset();
        assert_eq!(c.observation_stats().count, 0);
    }

    #[test]
    fn bad_construction_is_refused() {
        let k = kinematics();
        let p = || Policy::zero(ObservationSpace::Imu);
        let g = GaitConfig::default;
        assert!(matches!(
            Controller::new(&k, p(), g(), 0.0),
            Err(ControllerError::ControlDt(_))
        ));
        let bad_gait = GaitConfig {
            stance_period_s: f64::NAN,
            ..g()
        };
        assert!(matches!(
            Controller::new(&k, p(), bad_gait, 0.01),
            Err(ControllerError::Gait(_))
        ));
        let mut bad_policy = p();
        bad_policy.normalizer = Normalizer::new(3);
        assert!(matches!(
            Controller::new(&k, bad_policy, g(), 0.01),
            Err(ControllerError::Policy(_))
        ));
    }

    #[test]
    fn bench_runs() {
        assert!(bench_steps(10).unwrap() > 0.0);
    }

    /// Prints the step cost; a figure, not an assertion. Run with
    /// `cargo test --release -p quadsim-policy-runtime bench_prints -- --ignored --nocapture`.
    #[test]
    #[ignore = "benchmark figure; run on demand"]
    fn bench_prints_ns_per_step() {
        let ns = bench_steps(200_000).unwrap();
        println!("controller step: {ns:.0} ns/step (imu-force, nonzero θ)");
    }
}
