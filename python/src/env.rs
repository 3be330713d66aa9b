//! The environment core: one in-process [`Sim`] and the [`Controller`]'s gait and IK, stepped
//! with actions from outside (the Gymnasium environment), with the semantics of
//! `trainer rollout --via inproc`.
//!
//! # One episode
//!
//! [`EnvCore::reset`] with seed `s` rebuilds the world exactly as `trainer rollout --seed s`
//! does (terrain and dynamics keyed by `s`; the sim is handed `s` unchanged) and returns the
//! observation o₀ of the reset sample. Each [`EnvCore::step`] takes the action for the current
//! sample, turns it into 12 joint targets, advances the sim one control step (10 ms by default)
//! and builds the next observation. This is [`Controller::step`] cut in two at the actions:
//! `observe` → (the caller's actions) → `targets_from_actions`, so feeding the linear policy's
//! raw actions `θ · normalize(o)` (computed in f64 from the f64 observation) gives the bits of
//! `trainer rollout` step for step, and its final state hash.
//!
//! The episode ends like the trainer's ([`EpisodeEnd`]): `Fallen` (Gymnasium's `terminated`)
//! as soon as the sim reports a fall, else `Horizon` (`truncated`) once `horizon_steps` steps
//! have been taken. Stepping an ended episode is refused ([`EnvError::EpisodeOver`]).
//!
//! # Actions
//!
//! - [`ActionMode::Policy`]: the paper's 14 outputs (clearance, penetration, Δx Δy Δz of FL, FR,
//!   BL, BR), unit-less, meaningful in [−1, 1]; values outside are clipped exactly as the
//!   controller clips the linear policy's (counted in [`EnvCore::action_clips`]), then scaled
//!   by the action scaling (see `policy_runtime::policy`) into metres of the Bezier gait and of
//!   each foot's base-frame residual, then IK.
//! - [`ActionMode::JointTargets`]: 12 joint position targets (rad), `[leg][hip, upper, lower]`
//!   in `[FL, FR, BL, BR]` order, straight to the servos; the sim clips them to the URDF limits
//!   ([`EnvCore::action_bounds`]). The observation still carries the gait clock's phases S(t).
//!
//! A NaN or infinite action is refused with its index, and nothing is stepped.
//!
//! # Allocation
//!
//! [`EnvCore::step`] and [`EnvCore::reset`]'s bookkeeping allocate nothing of their own (the
//! sample, the observation and the targets are stack values); rapier's world rebuild at reset
//! and its solver do allocate.

use policy_runtime::{Controller, ControllerError, Observation, PolicyFile, NUM_ACTIONS};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::sample::SensorSample;
use shared_types::scenario::{Scenario, Terrain};
use shared_types::NUM_JOINTS;
use sim_server::Sim;
use std::f64::consts::{FRAC_PI_2, PI};

/// What an action is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionMode {
    /// The paper's 14 policy outputs through the controller's gait and IK.
    Policy,
    /// 12 raw joint position targets (rad).
    JointTargets,
}

impl ActionMode {
    /// Number of action values: 14 or 12.
    pub fn dim(self) -> usize {
        match self {
            ActionMode::Policy => NUM_ACTIONS,
            ActionMode::JointTargets => NUM_JOINTS,
        }
    }

    /// The spelling the Python API takes: `policy` or `joint-targets`.
    pub fn name(self) -> &'static str {
        match self {
            ActionMode::Policy => "policy",
            ActionMode::JointTargets => "joint-targets",
        }
    }
}

impl std::str::FromStr for ActionMode {
    type Err = EnvError;

    fn from_str(s: &str) -> Result<Self, EnvError> {
        match s {
            "policy" => Ok(ActionMode::Policy),
            "joint-targets" => Ok(ActionMode::JointTargets),
            _ => Err(EnvError::ActionMode(s.to_string())),
        }
    }
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeEnd {
    /// The robot fell (Gymnasium: `terminated`).
    Fallen,
    /// `horizon_steps` steps were taken (Gymnasium: `truncated`).
    Horizon,
}

/// Why an environment cannot be built or cannot take a step.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// `action` names no action mode.
    #[error("action '{0}': expected 'policy' (the 14 policy outputs) or 'joint-targets' (12 joint targets, rad)")]
    ActionMode(String),
    /// The horizon is 0.
    #[error("horizon_steps = 0: an episode needs at least 1 step")]
    Horizon,
    /// The policy file giving the gait and action scaling reads another observation space.
    #[error("obs '{wanted}' but the gait's policy file {file} reads '{found}'")]
    SpaceMismatch {
        /// The file.
        file: String,
        /// Its space.
        found: ObservationSpace,
        /// The one asked for.
        wanted: ObservationSpace,
    },
    /// The controller (gait, IK, scaling) cannot be built, or refused a sample.
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    /// The policy file cannot be used.
    #[error(transparent)]
    PolicyFile(#[from] policy_runtime::PolicyFileError),
    /// The sim cannot be created.
    #[error("sim: {0}")]
    Create(#[from] sim_server::sim::CreateError),
    /// The sim refused joint targets.
    #[error("sim: {0}")]
    Step(#[from] sim_server::StepError),
    /// The action has the wrong number of values.
    #[error("action has {got} values; the '{mode}' action mode takes {want}")]
    ActionShape {
        /// Values given.
        got: usize,
        /// Values expected.
        want: usize,
        /// The mode's name.
        mode: &'static str,
    },
    /// An action value is NaN or infinite.
    #[error("action[{index}] is {value}: every action value must be finite")]
    NonFiniteAction {
        /// Its index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Actions to replay that are not whole steps.
    #[error("{values} actions to replay: not a whole number of steps of {want} values")]
    ActionLog {
        /// Values given.
        values: usize,
        /// Values per step.
        want: usize,
    },
    /// `step` after the episode ended.
    #[error("the episode ended at step {step} ({end:?}): call reset() before stepping again")]
    EpisodeOver {
        /// The last step.
        step: u64,
        /// How it ended.
        end: EpisodeEnd,
    },
}

/// Everything an environment is built from.
#[derive(Clone, Debug)]
pub struct EnvOptions {
    /// The ground of every episode.
    pub terrain: Terrain,
    /// Steps after which an episode is truncated (≥ 1).
    pub horizon_steps: u64,
    /// What an action is.
    pub action_mode: ActionMode,
    /// Where the observation space, gait and action scaling come from (θ and the normalizer
    /// are not used: the actions come from outside). `PolicyFile::zero(space, gait)` for the
    /// defaults, as `trainer rollout --policy zero --obs SPACE` uses.
    pub policy: PolicyFile,
    /// Names `policy` in errors (`zero` or the file's path).
    pub policy_name: String,
    /// The robot.
    pub robot: RobotDescription,
    /// The sim configuration (control period, physics, sensors, reward, fall detector).
    pub config: SimConfig,
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// The sim's reward of the step (eq. 4 with the configured forward term; see
    /// `sim_server::reward`).
    pub reward: f64,
    /// The robot fell.
    pub terminated: bool,
    /// The horizon was reached without a fall.
    pub truncated: bool,
}

/// One environment: a sim, a controller, the current sample and observation.
pub struct EnvCore {
    sim: Sim,
    controller: Controller,
    mode: ActionMode,
    scenario: Scenario,
    horizon_steps: u64,
    seed: u64,
    sample: SensorSample,
    obs: Observation,
    start_f_world: [f64; 3],
    reward_sum: f64,
    end: Option<EpisodeEnd>,
    action_low: [f64; NUM_ACTIONS],
    action_high: [f64; NUM_ACTIONS],
    /// The actions of this episode's steps, `steps() · mode.dim()` values: with the seed they
    /// rebuild the episode ([`EnvCore::replay`]), which is how an env is copied.
    actions: Vec<f64>,
    /// Whether each policy-mode step keeps the gait's foot targets ([`EnvCore::set_scene_targets`]).
    scene_targets: bool,
    /// The gait's foot targets of the last step (base frame, m), when `scene_targets` is on.
    foot_targets_f_base: Option<[[f64; 3]; 4]>,
}

/// Steps whose actions [`EnvCore::new`] reserves room for, so that logging them allocates
/// nothing per step (longer episodes grow the log, rarely: it doubles).
const ACTION_LOG_RESERVE_STEPS: u64 = 1 << 16;

impl EnvCore {
    /// Builds the sim and the controller and resets to seed 0.
    pub fn new(opts: EnvOptions) -> Result<Self, EnvError> {
        if opts.horizon_steps == 0 {
            return Err(EnvError::Horizon);
        }
        let kin = shared_types::kinematics::from_description(&opts.robot);
        let controller =
            opts.policy
                .controller(&opts.policy_name, &kin, opts.config.control_dt_s)?;
        let (mut action_low, mut action_high) = ([-1.0; NUM_ACTIONS], [1.0; NUM_ACTIONS]);
        if opts.action_mode == ActionMode::JointTargets {
            for (leg, chain) in kin.legs.iter().enumerate() {
                for (j, joint) in chain.joints.iter().enumerate() {
                    action_low[3 * leg + j] = joint.lower_rad;
                    action_high[3 * leg + j] = joint.upper_rad;
                }
            }
        }
        let space = controller.space();
        let sim = Sim::new(opts.robot, opts.config)?;
        let mut env = Self {
            sim,
            controller,
            mode: opts.action_mode,
            scenario: Scenario::on(opts.terrain),
            horizon_steps: opts.horizon_steps,
            seed: 0,
            sample: SensorSample::default(),
            obs: Observation::zeros(space),
            start_f_world: [0.0; 3],
            reward_sum: 0.0,
            end: None,
            action_low,
            action_high,
            actions: Vec::with_capacity(
                opts.horizon_steps.min(ACTION_LOG_RESERVE_STEPS) as usize * opts.action_mode.dim(),
            ),
            scene_targets: false,
            foot_targets_f_base: None,
        };
        env.reset(0)?;
        Ok(env)
    }

    /// Starts the episode of seed `seed` (the `trainer rollout --seed` one); the observation of
    /// the reset sample is then [`EnvCore::observation`].
    pub fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.controller.reset();
        self.seed = seed;
        self.sample = *self.sim.reset(&self.scenario, seed);
        self.start_f_world = self.sample.truth.base_pos_f_world;
        self.reward_sum = 0.0;
        self.end = None;
        self.actions.clear();
        self.foot_targets_f_base = None;
        self.obs = self.controller.observe(&self.sample)?;
        Ok(())
    }

    /// Whether each step (policy actions) keeps the gait's foot targets for
    /// [`EnvCore::foot_targets_f_base`] (off by default; a recording turns it on). The targets
    /// are read from the controller, which counts nothing: the episode's bits are the same.
    pub fn set_scene_targets(&mut self, on: bool) {
        self.scene_targets = on;
        if !on {
            self.foot_targets_f_base = None;
        }
    }

    /// The foot targets `[FL, FR, BL, BR]` (base frame, m) that the gait handed IK at the last
    /// step: `Some` after a policy-mode step with [`EnvCore::set_scene_targets`] on.
    pub fn foot_targets_f_base(&self) -> Option<[[f64; 3]; 4]> {
        self.foot_targets_f_base
    }

    /// Resets to `seed` and takes the steps of `actions` (`mode.dim()` values each, as
    /// [`EnvCore::actions`] gives them): the episode where it was, to the bit, since the sim
    /// and the controller are deterministic.
    pub fn replay(&mut self, seed: u64, actions: &[f64]) -> Result<(), EnvError> {
        let dim = self.mode.dim();
        if !actions.len().is_multiple_of(dim) {
            return Err(EnvError::ActionLog {
                values: actions.len(),
                want: dim,
            });
        }
        self.reset(seed)?;
        for a in actions.chunks_exact(dim) {
            self.step(a)?;
        }
        Ok(())
    }

    /// The actions of this episode's steps so far, in order, `mode.dim()` values per step.
    pub fn actions(&self) -> &[f64] {
        &self.actions
    }

    /// The scenario of every episode (the terrain).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The sim (for drawing it).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// One control step with `action` (see the module's "Actions"). On an error nothing was
    /// stepped and the episode can go on.
    pub fn step(&mut self, action: &[f64]) -> Result<StepOutcome, EnvError> {
        if let Some(end) = self.end {
            return Err(EnvError::EpisodeOver {
                step: self.sample.step,
                end,
            });
        }
        let want = self.mode.dim();
        if action.len() != want {
            return Err(EnvError::ActionShape {
                got: action.len(),
                want,
                mode: self.mode.name(),
            });
        }
        if let Some((index, &value)) = action.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(EnvError::NonFiniteAction { index, value });
        }
        let targets = match self.mode {
            ActionMode::Policy => {
                let mut raw = [0.0; NUM_ACTIONS];
                raw.copy_from_slice(action);
                let feet = self
                    .scene_targets
                    .then(|| self.controller.foot_targets_f_base(&self.sample, &raw));
                let q = self.controller.targets_from_actions(&self.sample, &raw)?;
                self.foot_targets_f_base = feet.map(|t| t.map(|p| p.to_array()));
                q
            }
            ActionMode::JointTargets => {
                let mut q = [0.0; NUM_JOINTS];
                q.copy_from_slice(action);
                q
            }
        };
        self.sample = *self.sim.step(&targets)?;
        self.actions.extend_from_slice(action);
        self.reward_sum += self.sample.reward;
        self.end = if self.sample.has_fallen() {
            Some(EpisodeEnd::Fallen)
        } else if self.sample.step >= self.horizon_steps {
            Some(EpisodeEnd::Horizon)
        } else {
            None
        };
        self.obs = self.controller.observe(&self.sample)?;
        Ok(StepOutcome {
            reward: self.sample.reward,
            terminated: self.end == Some(EpisodeEnd::Fallen),
            truncated: self.end == Some(EpisodeEnd::Horizon),
        })
    }

    /// The current observation o_t, unnormalized, in the slot order and units of
    /// `shared_types::observation` (rad, rad/s, rad/s², cycle fractions, N or 0/1 bits; base
    /// frame), f64 as the controller computes it.
    pub fn observation(&self) -> &[f64] {
        self.obs.as_slice()
    }

    /// The current sensor sample (with the sim's ground truth).
    pub fn sample(&self) -> &SensorSample {
        &self.sample
    }

    /// The sim's state hash now (`trainer rollout`'s `state_hash` at an episode's end).
    pub fn state_hash(&self) -> u64 {
        self.sim.state_hash()
    }

    /// Forward progress of the base along world x since reset (m).
    pub fn distance_m(&self) -> f64 {
        self.sample.truth.base_pos_f_world[0] - self.start_f_world[0]
    }

    /// Sideways drift of the base along world y since reset (m).
    pub fn lateral_m(&self) -> f64 {
        self.sample.truth.base_pos_f_world[1] - self.start_f_world[1]
    }

    /// Sum of the rewards since reset divided by the steps taken (`trainer rollout`'s
    /// `return_per_step`); 0 before the first step.
    pub fn return_per_step(&self) -> f64 {
        if self.sample.step > 0 {
            self.reward_sum / self.sample.step as f64
        } else {
            0.0
        }
    }

    /// How the episode ended, if it has.
    pub fn end(&self) -> Option<EpisodeEnd> {
        self.end
    }

    /// The seed of the current episode.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Control steps since reset.
    pub fn steps(&self) -> u64 {
        self.sample.step
    }

    /// The horizon (steps).
    pub fn horizon_steps(&self) -> u64 {
        self.horizon_steps
    }

    /// The observation space.
    pub fn space(&self) -> ObservationSpace {
        self.controller.space()
    }

    /// The action mode.
    pub fn action_mode(&self) -> ActionMode {
        self.mode
    }

    /// Policy actions outside [−1, 1] clipped since reset.
    pub fn action_clips(&self) -> u64 {
        self.controller.counters().action_clips
    }

    /// The control period (s).
    pub fn control_dt_s(&self) -> f64 {
        self.controller.control_dt_s()
    }

    /// Lower and upper bounds of each action value: [−1, 1] for the policy outputs, the URDF
    /// joint limits (rad) for joint targets. `action_mode().dim()` values each.
    pub fn action_bounds(&self) -> (&[f64], &[f64]) {
        let n = self.mode.dim();
        (&self.action_low[..n], &self.action_high[..n])
    }
}

/// Bounds of each observation slot of `space`, `(low, high)`, `space.dim()` values each: roll
/// [−π, π], pitch [−π/2, π/2] (z-y-x Euler angles, rad), ω, v and GRFs unbounded (±∞), phases
/// [0, 1], contact bits [0, 1].
pub fn observation_bounds(space: ObservationSpace) -> (Vec<f64>, Vec<f64>) {
    space
        .slot_names()
        .iter()
        .map(|name| match *name {
            "roll" => (-PI, PI),
            "pitch" => (-FRAC_PI_2, FRAC_PI_2),
            n if n.starts_with("phase_") || n.starts_with("contact_") => (0.0, 1.0),
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        })
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::observation::ObservationSpace;

    fn env(space: ObservationSpace, mode: ActionMode, horizon_steps: u64) -> EnvCore {
        EnvCore::new(EnvOptions {
            terrain: Terrain::Flat,
            horizon_steps,
            action_mode: mode,
            policy: PolicyFile::zero(space, Default::default()),
            policy_name: "zero".into(),
            robot: RobotDescription::bundled(),
            config: SimConfig::default(),
        })
        .unwrap()
    }

    #[test]
    fn bad_actions_are_refused_and_named_and_nothing_steps() {
        let mut e = env(ObservationSpace::ImuContacts, ActionMode::Policy, 10);
        let err = e.step(&[0.0; 13]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "action has 13 values; the 'policy' action mode takes 14"
        );
        let mut a = [0.0; 14];
        a[5] = f64::NAN;
        let err = e.step(&a).unwrap_err();
        assert_eq!(
            err.to_string(),
            "action[5] is NaN: every action value must be finite"
        );
        assert_eq!(e.steps(), 0);
        e.step(&[0.0; 14]).unwrap();
        assert_eq!(e.steps(), 1);
    }

    #[test]
    fn horizon_truncates_and_a_finished_episode_refuses_steps() {
        let mut e = env(ObservationSpace::Imu, ActionMode::Policy, 3);
        for k in 1..=3 {
            let out = e.step(&[0.0; 14]).unwrap();
            assert!(!out.terminated);
            assert_eq!(out.truncated, k == 3);
        }
        assert!(matches!(
            e.step(&[0.0; 14]),
            Err(EnvError::EpisodeOver {
                step: 3,
                end: EpisodeEnd::Horizon
            })
        ));
        e.reset(1).unwrap();
        assert_eq!(e.steps(), 0);
        e.step(&[0.0; 14]).unwrap();
    }

    #[test]
    fn joint_targets_take_twelve_values_within_the_urdf_limits() {
        let mut e = env(ObservationSpace::ImuForce, ActionMode::JointTargets, 50);
        let (lo, hi) = e.action_bounds();
        assert_eq!((lo.len(), hi.len()), (12, 12));
        assert!(lo.iter().zip(hi).all(|(l, h)| l < h));
        let stand = e.sim.stand_targets();
        for _ in 0..50 {
            e.step(&stand).unwrap();
        }
        assert_eq!(e.end(), Some(EpisodeEnd::Horizon));
        assert!(e.distance_m().abs() < 0.05, "{}", e.distance_m());
        assert_eq!(e.observation().len(), 24);
    }

    #[test]
    fn observation_bounds_hold_the_slots_they_name() {
        for space in ObservationSpace::ALL {
            let (lo, hi) = observation_bounds(space);
            assert_eq!(lo.len(), space.dim());
            let mut e = env(space, ActionMode::Policy, 200);
            while e.end().is_none() {
                e.step(&[0.3; 14]).unwrap();
                for (i, o) in e.observation().iter().enumerate() {
                    assert!(lo[i] <= *o && *o <= hi[i], "{space} slot {i} = {o}");
                }
            }
        }
    }

    #[test]
    fn a_replay_of_the_logged_actions_is_the_episode_to_the_bit() {
        let mut e = env(ObservationSpace::ImuContacts, ActionMode::Policy, 100);
        e.reset(4).unwrap();
        for k in 0..60 {
            let a: Vec<f64> = (0..14)
                .map(|i| 0.9 * ((k * 7 + i * 3) % 11) as f64 / 5.0 - 0.9)
                .collect();
            e.step(&a).unwrap();
        }
        assert_eq!(e.actions().len(), 60 * 14);
        let mut copy = env(ObservationSpace::ImuContacts, ActionMode::Policy, 100);
        copy.replay(e.seed(), e.actions()).unwrap();
        assert_eq!(copy.state_hash(), e.state_hash());
        assert_eq!(copy.steps(), 60);
        assert_eq!(copy.observation(), e.observation());
        assert_eq!(copy.actions(), e.actions());
        copy.reset(4).unwrap();
        assert!(copy.actions().is_empty());
        assert_ne!(copy.state_hash(), e.state_hash());
        let err = copy.replay(4, &[0.0; 15]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "15 actions to replay: not a whole number of steps of 14 values"
        );
    }

    #[test]
    fn unknown_action_mode_is_named() {
        let e = "joints".parse::<ActionMode>().unwrap_err();
        assert!(
            e.to_string().starts_with("action 'joints': expected"),
            "{e}"
        );
    }
}
