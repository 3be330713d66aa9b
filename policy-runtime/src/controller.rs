//! The controller as it runs in every quadsim process: the controller core
//! ([`quadsim_controller::Controller`], the code a robot runs, in f64) with what training and
//! the tools need around it — the policy's host form (θ in a `Vec`, the normalizer's running
//! statistics), the recording of observation statistics, the wire sample in.
//!
//! Per step (the core's): time `t = sample.step × control_dt_s` (no clock: a replay gives the
//! same bits); gait phases and the observation o_t; actions `a = θ · normalize(o_t)`, clipped
//! and scaled; per foot, in the base frame (m), nominal stance point + Bezier offset + the
//! heading hold's turning sweep + residual Δ; IK per leg → `[hip, upper, lower]` (rad).
//!
//! The nominal stance points are computed once, at construction, by forward kinematics of a
//! standing pose (by default `SimConfig::default().stand_q_joint`, the pose the sim resets to).
//!
//! # Invalid samples
//!
//! A sample with a NaN or infinite value in any sensor field (time, IMU, joint angles, GRFs) is
//! refused with [`CoreError::NonFiniteSample`] naming the field; the caller decides what to
//! do (the real-time binary holds the last targets and counts it). The ground truth and the
//! reward are not checked: they do not exist on a real robot, and the controller never reads
//! them. The step never returns NaN targets.
//!
//! # Allocation
//!
//! [`Controller::step`] allocates nothing. It is the composition of three stages that callers
//! may also run apart ([`Controller::observe`], [`Controller::policy_actions`],
//! [`Controller::targets_from_actions`]); none allocates.

use crate::gait::{BezierGait, GaitConfig};
use crate::observation::Observation;
use crate::policy::{validate_scaling, Normalizer, Policy, PolicyError, NUM_ACTIONS};
use quadsim_controller::Vec3;
use shared_types::config::SimConfig;
use shared_types::observation::{ObservationSpace, MAX_OBS_DIM};
use shared_types::sample::SensorSample;
use shared_types::{RobotDescription, RobotKinematics, NUM_JOINTS, NUM_LEGS};

pub use quadsim_controller::{ControllerCounters, ControllerError as CoreError, NominalStance};

/// Why the controller cannot be built or cannot act on a sample.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The controller core refused (bad gait, kinematics, control period, stance; a
    /// non-finite sample or action).
    #[error("{0}")]
    Core(CoreError),
    /// The policy's parts disagree.
    #[error(transparent)]
    Policy(#[from] PolicyError),
}

impl From<CoreError> for ControllerError {
    fn from(e: CoreError) -> Self {
        ControllerError::Core(e)
    }
}

/// The standing pose the sim resets to, as the nominal stance.
pub fn default_stance() -> NominalStance {
    NominalStance::JointAngles(SimConfig::default().stand_q_joint)
}

/// The controller.
#[derive(Clone, Debug)]
pub struct Controller {
    core: quadsim_controller::Controller<f64>,
    policy: Policy,
    gait_config: GaitConfig,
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
        Self::with_stance(kinematics, policy, gait, control_dt_s, default_stance())
    }

    /// A controller with an explicit nominal stance.
    pub fn with_stance(
        kinematics: &RobotKinematics,
        policy: Policy,
        gait: GaitConfig,
        control_dt_s: f64,
        stance: NominalStance,
    ) -> Result<Self, ControllerError> {
        let space = policy.space();
        let core = quadsim_controller::Controller::new(
            kinematics,
            space,
            &gait,
            &policy.scaling,
            control_dt_s,
            stance,
        )?;
        policy.normalizer.validate(space)?;
        validate_scaling(&policy.scaling)?;
        let mut c = Self {
            core,
            policy: Policy::zero(space),
            gait_config: gait,
            observation_stats: Normalizer::new(space.dim()),
            record_observations: false,
        };
        c.set_theta(policy.linear.theta())?;
        c.set_normalizer(&policy.normalizer)?;
        c.policy.scaling = policy.scaling;
        Ok(c)
    }

    /// Replaces θ without allocating (the trainer perturbs θ every rollout).
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<(), PolicyError> {
        self.policy.linear.set_theta(theta)?;
        self.core
            .set_theta(theta)
            .map_err(|_| PolicyError::Invalid {
                field: "theta",
                reason: "every value must be finite",
            })
    }

    /// Replaces the normalizer (frozen while the controller runs).
    pub fn set_normalizer(&mut self, normalizer: &Normalizer) -> Result<(), PolicyError> {
        let space = self.space();
        normalizer.validate(space)?;
        let n = space.dim();
        let mut std = [1.0; MAX_OBS_DIM];
        normalizer.stds(&mut std[..n]);
        let mut center = [0.0; MAX_OBS_DIM];
        normalizer.centers(&mut center[..n]);
        self.core
            .set_normalization(&center[..n], &std[..n])
            .map_err(|_| PolicyError::Invalid {
                field: "normalizer",
                reason: "mean and divisors must be finite, divisors > 0",
            })?;
        self.policy.normalizer.clone_from(normalizer);
        Ok(())
    }

    /// Clears the counters and the recorded observation statistics (start of an episode). The
    /// gait restarts by itself: its time comes from the sample's step, which the sim resets.
    pub fn reset(&mut self) {
        self.core.reset();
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
        if !sample.time_s.is_finite() {
            // The core never sees the wire's time (it counts steps); a broken clock is refused
            // here like any other broken sensor, and counted the same way.
            self.core.count_rejected();
            return Err(CoreError::NonFiniteSample {
                step: sample.step,
                field: "time_s",
                index: 0,
                value: sample.time_s,
            }
            .into());
        }
        let obs = self.core.observe(&sample.sensors())?;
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
        Ok(self.core.policy_actions(step, obs)?)
    }

    /// Stage 3: 14 raw actions (the policy's, or anyone's: clipped to [−1, 1] and scaled by the
    /// policy's [`crate::ActionScaling`], see [`crate::policy`]) → the Bezier gait with the
    /// heading hold at the sample's step and yaw → residuals → IK → 12 joint targets (rad).
    /// `sample` must be one [`Controller::observe`] accepted. A non-finite action is refused
    /// with [`CoreError::NonFiniteAction`] naming its index and counted.
    pub fn targets_from_actions(
        &mut self,
        sample: &SensorSample,
        raw: &[f64; NUM_ACTIONS],
    ) -> Result<[f64; NUM_JOINTS], ControllerError> {
        Ok(self.core.targets_from_actions(&sample.sensors(), raw)?)
    }

    /// The foot targets `[FL, FR, BL, BR]` in the base frame (m) that
    /// [`Controller::targets_from_actions`] hands to IK for these raw actions at the sample's
    /// step and yaw: nominal stance + gait offset + heading-hold turn + residual. For
    /// recordings of an episode (the gait's targets beside the feet); counts nothing.
    pub fn foot_targets_f_base(
        &self,
        sample: &SensorSample,
        raw: &[f64; NUM_ACTIONS],
    ) -> [Vec3<f64>; NUM_LEGS] {
        self.core.foot_targets_f_base(&sample.sensors(), raw)
    }

    /// The counters.
    pub fn counters(&self) -> ControllerCounters {
        self.core.counters()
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

    /// The policy (θ, normalizer, scaling) in its host form.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// The observation space.
    pub fn space(&self) -> ObservationSpace {
        self.core.space()
    }

    /// The gait.
    pub fn gait(&self) -> &BezierGait {
        self.core.gait()
    }

    /// The gait's configuration.
    pub fn gait_config(&self) -> &GaitConfig {
        &self.gait_config
    }

    /// The control period (s).
    pub fn control_dt_s(&self) -> f64 {
        self.core.control_dt_s()
    }

    /// The nominal foot points, base frame (m).
    pub fn nominal_foot_f_base(&self) -> &[Vec3<f64>; NUM_LEGS] {
        self.core.nominal_foot_f_base()
    }

    /// The controller core itself (what the C API and a robot run).
    pub fn core(&self) -> &quadsim_controller::Controller<f64> {
        &self.core
    }
}

/// Mean cost of [`Controller::step`] in ns, over `n` steps of the bundled robot with the
/// `imu-force` space (the largest θ) and a nonzero θ, on synthetic samples. A benchmark figure,
/// never an assertion: it reads the wall clock.
pub fn bench_steps(n: u64) -> Result<f64, ControllerError> {
    let kinematics = shared_types::kinematics::from_description(&RobotDescription::bundled());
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
        shared_types::kinematics::from_description(&RobotDescription::bundled())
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
        assert_eq!(
            e,
            ControllerError::Core(CoreError::NonFiniteAction { step: 3, index: 9 })
        );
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
                    let got = k.legs[leg.index()].foot_f_base(&qi);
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
        let foot = k.legs[LEGS[3].index()].foot_f_base(&[q[9], q[10], q[11]]);
        let want = c.nominal_foot_f_base()[3] + Vec3::new(0.0, 0.0, 0.01);
        assert!((foot - want).norm() < 1e-9, "{foot:?} {want:?}");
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
            ControllerError::Core(CoreError::NonFiniteSample {
                step: 5,
                field: "grf_f_base",
                index: 7,
                ..
            })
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
            Err(ControllerError::Core(CoreError::ControlDt(_)))
        ));
        let bad_gait = GaitConfig {
            stance_period_s: f64::NAN,
            ..g()
        };
        assert!(matches!(
            Controller::new(&k, p(), bad_gait, 0.01),
            Err(ControllerError::Core(CoreError::Gait(_)))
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
