//! The simulation configuration.
//!
//! Read from JSON with unknown fields refused, so a typo in a config file is an error that names
//! the field, never a silently ignored setting. Every field has the default documented on it;
//! `SimConfig::default()` is the configuration every test and benchmark figure refers to.

use crate::json::json_error_with_field;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The bounded file readers, under the path they had when they lived here.
pub use crate::fs::{read_limited, read_limited_bytes};

/// How the GRF observation is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GrfMode {
    /// The paper's method: reaction at the fixed foot joint, sign flipped, rotated into the base
    /// frame by the FK chain of the measured joint angles (eq. 1–2).
    #[default]
    FootJoint,
    /// The sum of the foot's contact impulses from the narrow phase, rotated into the base frame.
    /// Same physics, no reading of the joint solver; offered for cross-checks.
    Contacts,
}

/// How the robot's 12 revolute joints are put into rapier (see `sim_server::robot`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum JointLayout {
    /// One multibody rooted at the base, 18 dofs (6 free + 12 revolute). Exact chains; the
    /// dense 18×18 mass matrix is most of the step's cost. The default of the v1 physics; with
    /// [`SolverConfig::v1`] it is the old default physics (`configs/v1-single-multibody.json`).
    SingleMultibody,
    /// The base is a plain rigid body; each leg is its own multibody rooted at the hip link
    /// (6 free + upper + lower = 8 dofs) hung on the base by an impulse revolute joint (the hip
    /// abduction servo, a ForceBased position motor with limits). About 5× less mass-matrix work.
    #[default]
    PerLegMultibody,
}

/// How each foot body hangs on its lower leg (see `sim_server::robot`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FootJoint {
    /// A fixed joint: six locked axes, six constraint rows spanning the leg's multibody. The
    /// v1 and v2 physics.
    Fixed,
    /// A spherical joint (three locked translations, three rows) with the foot body's
    /// rotations locked, so the ball foot cannot roll and friction still reaches the leg. The
    /// GRF sensor reads the same three force components; the friction torque about the ball's
    /// centre (radius × tangential force) goes to the locked rotation instead of the leg.
    /// The default: the measured table in `sim_server::robot` holds every fidelity figure.
    #[default]
    Spherical,
}

/// Which robot colliders are tested against the ground (the environment group).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GroundContacts {
    /// Every robot collider: base, upper and lower legs, feet. The v1 and v2 physics.
    AllLinks,
    /// The feet, the lower legs (shins on rough terrain) and the base (a fall); the upper legs
    /// sit above the knees and never reach the ground before the base does.
    FeetShinsBase,
    /// The feet only (the default). In the open-loop gait's flat and rough episodes no other
    /// collider ever touched the ground (same bits as `all-links`); a fall ends the episode
    /// (base height below 0.07 m) before the base would reach it.
    #[default]
    Feet,
}

/// Rapier solver settings (see `DESIGN.md`, "Facts about the dependencies", and the measured
/// table in `sim_server::robot`).
///
/// The defaults: 2 solver substeps of 5 ms per 10 ms control step, 8 PGS + 4 stabilization
/// iterations each, 1000 Hz contacts, with the per-leg joint layout and spherical feet
/// (1.21 M instructions per control step; the v2 physics, 8 + 3 with fixed feet, 1.37 M;
/// [`SolverConfig::v1`] with the single multibody 3.08 M).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Solver iterations per physics step: rapier's substeps, each one rebuilding the
    /// multibody mass matrices and the joint constraints (default 2; 1 falls over whatever the
    /// inner iterations; v1: 4).
    pub num_solver_iterations: usize,
    /// Internal PGS iterations per solver iteration (default 8; `null`: the joint layout's v1
    /// value, [`SolverConfig::pgs_iterations`]). At 2 substeps, 4 lets the incline stand creep
    /// 4 mm/s; each iteration costs ≈ 40 k instructions per control step.
    pub num_internal_pgs_iterations: Option<usize>,
    /// Internal stabilization (unbiased) iterations per solver iteration (default 4; v2: 3;
    /// never 0; v1: 1). At 2 substeps, 1 lets the standing robot creep 2–6 mm/s; with the
    /// spherical feet, 3 lets it creep 1.1 mm/s on a 5° incline.
    pub num_internal_stabilization_iterations: usize,
    /// Natural frequency of the contact softness, dynamic and static (Hz, default 1000; v1: 300;
    /// rapier's 60 Hz lets 5 g feet sink 5–17 mm). At 5 ms substeps 300 Hz shortens the
    /// open-loop gait's 10 s walk by 7 %.
    pub contact_natural_frequency_hz: f64,
    /// Damping ratio of the contact softness (default 5, rapier's; 1–10 measured the same).
    pub contact_damping_ratio: f64,
    /// Factor on the servo stiffness of the impulse hip joints of
    /// [`JointLayout::PerLegMultibody`] (default 3.5; v1: 2). Calibrated so the standing hips
    /// sit as far off target as the single multibody's (see `sim_server::robot`).
    pub impulse_motor_stiffness_factor: f64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            num_solver_iterations: 2,
            num_internal_pgs_iterations: Some(8),
            num_internal_stabilization_iterations: 4,
            contact_natural_frequency_hz: 1000.0,
            contact_damping_ratio: 5.0,
            impulse_motor_stiffness_factor: 3.5,
        }
    }
}

impl SolverConfig {
    /// The v1 physics' solver settings: 4 substeps, layout-dependent PGS iterations, 1
    /// stabilization iteration, 300 Hz contacts, hip stiffness factor 2.
    pub fn v1() -> Self {
        Self {
            num_solver_iterations: 4,
            num_internal_pgs_iterations: None,
            num_internal_stabilization_iterations: 1,
            contact_natural_frequency_hz: 300.0,
            contact_damping_ratio: 5.0,
            impulse_motor_stiffness_factor: 2.0,
        }
    }

    /// Internal PGS iterations for `layout`: the configured number, or the layout's v1 value —
    /// 2 for [`JointLayout::SingleMultibody`] (its joints are exact, the PGS only solves
    /// contacts and the foot joints), 4 for [`JointLayout::PerLegMultibody`] (at 4 substeps
    /// its impulse hip joints converge from zero every substep, since rapier warm-starts no
    /// joint that touches a multibody: with 2 the standing robot creeps 2 mm/s on flat ground
    /// and 13 mm/s on a 5° incline, with 3 still 2.9 mm/s, with 4 0.6 mm/s).
    pub fn pgs_iterations(&self, layout: JointLayout) -> usize {
        self.num_internal_pgs_iterations.unwrap_or(match layout {
            JointLayout::SingleMultibody => 2,
            JointLayout::PerLegMultibody => 4,
        })
    }
}

/// Position servos on the 12 revolute joints: `τ = kp (q* − q) − kd q̇`, clipped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoConfig {
    /// Proportional gain (N·m/rad, default 20).
    pub kp_nm_per_rad: f64,
    /// Derivative gain (N·m·s/rad, default 0.5).
    pub kd_nm_s_per_rad: f64,
    /// Torque limit (N·m, default 3); the URDF effort limit applies too, whichever is lower.
    pub max_torque_nm: f64,
}

impl Default for ServoConfig {
    fn default() -> Self {
        Self {
            kp_nm_per_rad: 20.0,
            kd_nm_s_per_rad: 0.5,
            max_torque_nm: 3.0,
        }
    }
}

/// When an episode counts as a fall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FallConfig {
    /// The base's z axis tilted from world up by more than this (rad, default 1.0 ≈ 57°).
    pub max_tilt_rad: f64,
    /// Base origin less than this above the ground under it (m, default 0.07: the belly is down).
    pub min_base_height_m: f64,
}

impl Default for FallConfig {
    fn default() -> Self {
        Self {
            max_tilt_rad: 1.0,
            min_base_height_m: 0.07,
        }
    }
}

/// The forward term of the per-step reward.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ForwardTerm {
    /// `x_t − x_0`: the base's world-x displacement from its position at reset, every step. What
    /// the code the paper extends computes (ref. [9], `spot_bezier_env.py`: `pos[0] −
    /// prev_pos[0]` with `prev_pos` never updated from 0), and what the paper's Fig. 4 per-step
    /// rewards fit. The default: with it, walking 1 m further is worth 1 per remaining step, so
    /// the forward term outweighs the tilt term and ARS learns to walk.
    #[default]
    Displacement,
    /// `Δx = x_t − x_{t−1}`: the progress over the step, eq. (4) as printed. About 0.003 m per
    /// step at gait speed against ≈ 2 of tilt on the 0.104 m terrain: ARS learns to stand still.
    Step,
}

/// Which base-frame angular-velocity components the rate term sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RateAxes {
    /// `|ω_x| + |ω_y|` (roll and pitch rates), as ref. [9]'s code sums them. The default.
    #[default]
    Xy,
    /// `|ω_x| + |ω_y| + |ω_z|`, eq. (4) as printed (Σ|ω|).
    Xyz,
}

/// The per-step reward, paper eq. (4): `w_fwd · forward − w_tilt(|r| + |p|) − w_ω Σ|ω|`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// The forward term (default `displacement`, see [`ForwardTerm`]).
    pub forward_term: ForwardTerm,
    /// Weight of the forward term (1/m, default 1).
    pub forward_weight: f64,
    /// Weight of |roll| + |pitch| (1/rad, default 10).
    pub tilt_weight: f64,
    /// Weight of the summed angular rates (s/rad, default 0.03).
    pub angular_velocity_weight: f64,
    /// The rate term's axes (default `xy`, see [`RateAxes`]).
    pub rate_axes: RateAxes,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            forward_term: ForwardTerm::Displacement,
            forward_weight: 1.0,
            tilt_weight: 10.0,
            angular_velocity_weight: 0.03,
            rate_axes: RateAxes::Xy,
        }
    }
}

impl RewardConfig {
    /// Eq. (4) exactly as the paper prints it: `Δx − 10(|r| + |p|) − 0.03 Σ|ω|` over all three
    /// axes (`{"reward": {"forward_term": "step", "rate_axes": "xyz"}}` in a config file).
    pub fn as_printed() -> Self {
        Self {
            forward_term: ForwardTerm::Step,
            rate_axes: RateAxes::Xyz,
            ..Self::default()
        }
    }
}

/// Shape parameters of the generated terrains (m), world frame: the robot starts at the origin
/// facing +x, the course runs along +x.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainLayout {
    /// Grid spacing of the rough and slope heightfields (default 0.1 m: 5 triangles per rough
    /// cell; the open-loop gait's distances at 0.05 m were the same within seed spread).
    pub resolution_m: f64,
    /// Size of the random cells whose heights are drawn (default 0.5 m; heights are
    /// interpolated between cell corners, so slopes stay below max height / cell size: 12° at
    /// 0.104 m). Measured, open-loop gait, 0.104 m, 8 seeds × 3000 steps: 0.25 m cells 0.91 m
    /// mean and 5 falls (nothing to learn from: every policy is stuck), 0.5 m 3.6 m and 0 falls
    /// (stuck in some episodes, walking in others), 1.0 m 7.1 m (little left to learn).
    pub rough_cell_m: f64,
    /// Heightfield extent along x: from `x_min_m` to `x_max_m`.
    pub x_min_m: f64,
    /// See `x_min_m`.
    pub x_max_m: f64,
    /// Heightfield half width along y (default 12 m: the open-loop gait drifted ≤ 3.1 m
    /// sideways in 27 m, so a 100 m episode stays on the course).
    pub half_width_m: f64,
    /// Rough terrain is flat for |x| below this (the start pad, half length)...
    pub flat_start_x_m: f64,
    /// ... and |y| below this (half width): the robot's standing footprint (feet at
    /// x ±0.115 m, y ±0.093 m, radius 0.011 m) with a few cm to spare.
    pub flat_start_y_m: f64,
    /// Bilinear rough terrain ramps to full height over this distance beyond the pad (default
    /// 0.6 m; with 0.25 m the open-loop gait stalled at the pad's edge in 3 of 8 episodes).
    pub ramp_m: f64,
    /// Grid spacing of the block terrain (ref. [9]: 0.07 m; each 2 × 2 block of vertices
    /// shares one height, so plateaus are one spacing wide with one-spacing slopes between).
    pub blocks_spacing_m: f64,
}

impl Default for TerrainLayout {
    fn default() -> Self {
        Self {
            resolution_m: 0.1,
            rough_cell_m: 0.5,
            x_min_m: -1.0,
            x_max_m: 105.0,
            half_width_m: 12.0,
            flat_start_x_m: 0.2,
            flat_start_y_m: 0.15,
            ramp_m: 0.6,
            blocks_spacing_m: 0.07,
        }
    }
}

/// Everything the simulation needs besides the robot file and the scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Control period (s, default 0.01: 100 Hz, the paper's).
    pub control_dt_s: f64,
    /// Physics steps per control step (default 1).
    pub physics_substeps: u32,
    /// Solver settings.
    pub solver: SolverConfig,
    /// Joint layout of the robot in rapier (default `per-leg-multibody`; `single-multibody`
    /// with [`SolverConfig::v1`] is the v1 physics, see `sim_server::robot`).
    pub joint_layout: JointLayout,
    /// Servo settings.
    pub servo: ServoConfig,
    /// Ground friction coefficient (default 0.8); randomized dynamics scale it per episode.
    pub ground_friction: f64,
    /// Contact bit threshold on |F_l| (N, default 1.0), paper eq. (3).
    pub contact_threshold_n: f64,
    /// GRF observation method (default the paper's foot-joint reaction).
    pub grf_mode: GrfMode,
    /// Joint angles `[hip, upper, lower]` of the standing pose, every leg (rad). The default puts
    /// each foot 0.179 m under its upper joint: base height ≈ 0.19 m on the bundled robot.
    pub stand_q_joint: [f64; 3],
    /// Fall detection.
    pub fall: FallConfig,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Shape of the generated terrains (course extent, cell sizes, start pad).
    pub terrain: TerrainLayout,
    /// How the feet hang on the lower legs (default `fixed`).
    pub foot_joint: FootJoint,
    /// Which robot colliders touch the ground (default `all-links`).
    pub ground_contacts: GroundContacts,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            control_dt_s: 0.01,
            physics_substeps: 1,
            solver: SolverConfig::default(),
            joint_layout: JointLayout::PerLegMultibody,
            servo: ServoConfig::default(),
            ground_friction: 0.8,
            contact_threshold_n: 1.0,
            grf_mode: GrfMode::FootJoint,
            stand_q_joint: [0.0, -0.944_112_886_868_106_7, 1.584_751_017_532_221_3],
            fall: FallConfig::default(),
            reward: RewardConfig::default(),
            terrain: TerrainLayout::default(),
            foot_joint: FootJoint::Spherical,
            ground_contacts: GroundContacts::Feet,
        }
    }
}

/// A config file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read (the OS's error is the cause).
    #[error(transparent)]
    Io(#[from] crate::fs::FileError),
    /// The JSON is malformed, has an unknown field or a value of the wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A value is out of its valid range.
    #[error("{file}: field '{field}' = {value}: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The field.
        field: &'static str,
        /// The value found.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
}

impl ConfigError {
    /// `Err(Invalid)` for `field` of `file` holding `value`, with what it must be.
    fn invalid<T>(
        file: &str,
        field: &'static str,
        value: String,
        reason: &'static str,
    ) -> Result<T, ConfigError> {
        Err(ConfigError::Invalid {
            file: file.to_string(),
            field,
            value,
            reason,
        })
    }
}

impl SimConfig {
    /// FNV-1a 64 of its JSON text, as 16 hex digits: what records and traces name a config by.
    pub fn hash_hex(&self) -> String {
        crate::hash::hex(crate::hash::of_bytes(
            serde_json::to_string(self).unwrap_or_default().as_bytes(),
        ))
    }

    /// The v1 default physics: one multibody, [`SolverConfig::v1`]
    /// (`sim-server/configs/v1-single-multibody.json` is the same as a file).
    pub fn v1() -> Self {
        Self {
            joint_layout: JointLayout::SingleMultibody,
            solver: SolverConfig::v1(),
            foot_joint: FootJoint::Fixed,
            ground_contacts: GroundContacts::AllLinks,
            ..Self::default()
        }
    }

    /// Reads a JSON config file; fields not given keep their defaults.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = read_limited(path, MAX_CONFIG_BYTES)
            .map_err(crate::fs::FileError::of(crate::fs::FileOp::Read, path))?;
        Self::from_json_str(&text, &path.display().to_string())
    }

    /// The file's config, or the default when `path` is `None`.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::from_file(p),
            None => Ok(Self::default()),
        }
    }

    /// Parses and validates JSON; `file` names it in errors.
    pub fn from_json_str(text: &str, file: &str) -> Result<Self, ConfigError> {
        let cfg: Self = serde_json::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_string(),
            message: json_error_with_field(text, &e),
        })?;
        cfg.validate(file)?;
        Ok(cfg)
    }

    /// Checks ranges that serde cannot.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |field, value, reason| ConfigError::invalid(file, field, value, reason);
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.control_dt_s) {
            return bad("control_dt_s", self.control_dt_s.to_string(), "must be > 0");
        }
        if self.physics_substeps == 0 {
            return bad("physics_substeps", "0".into(), "must be ≥ 1");
        }
        if self.solver.num_solver_iterations < 1 {
            return bad("solver.num_solver_iterations", "0".into(), "must be ≥ 1");
        }
        if self.solver.num_internal_pgs_iterations == Some(0) {
            return bad(
                "solver.num_internal_pgs_iterations",
                "0".into(),
                "must be ≥ 1",
            );
        }
        if self.solver.num_internal_stabilization_iterations < 1 {
            return bad(
                "solver.num_internal_stabilization_iterations",
                "0".into(),
                "must be ≥ 1 (0 lets contacts drift)",
            );
        }
        if !pos(self.solver.impulse_motor_stiffness_factor) {
            let v = self.solver.impulse_motor_stiffness_factor.to_string();
            return bad("solver.impulse_motor_stiffness_factor", v, "must be > 0");
        }
        if !pos(self.solver.contact_natural_frequency_hz) {
            let v = self.solver.contact_natural_frequency_hz.to_string();
            return bad("solver.contact_natural_frequency_hz", v, "must be > 0");
        }
        if !pos(self.servo.max_torque_nm) {
            return bad(
                "servo.max_torque_nm",
                self.servo.max_torque_nm.to_string(),
                "must be > 0",
            );
        }
        if !(self.ground_friction.is_finite() && self.ground_friction >= 0.0) {
            return bad(
                "ground_friction",
                self.ground_friction.to_string(),
                "must be ≥ 0",
            );
        }
        if !(self.contact_threshold_n.is_finite() && self.contact_threshold_n >= 0.0) {
            let v = self.contact_threshold_n.to_string();
            return bad("contact_threshold_n", v, "must be ≥ 0");
        }
        if self.stand_q_joint.iter().any(|q| !q.is_finite()) {
            return bad(
                "stand_q_joint",
                format!("{:?}", self.stand_q_joint),
                "must be finite",
            );
        }
        self.validate_ranges(file)
    }
}

/// Largest config file read (a config is a few hundred bytes; `/dev/zero` must fail fast).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Allowed ranges of the values today's fields can hold (called by [`SimConfig::validate`]).
/// Each error names the field, its value and the allowed range.
impl SimConfig {
    fn validate_ranges(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |field, value, reason| ConfigError::invalid(file, field, value, reason);
        let within = |x: f64, lo: f64, hi: f64| x.is_finite() && x >= lo && x <= hi;
        // 10 Hz to 10 kHz: beyond, one control step is no longer a servo update (1000 s moved
        // the base 1e9 m; 1e-300 s never advances).
        if !within(self.control_dt_s, 1e-4, 0.1) {
            // `{:?}` keeps 1e-300 short (Display writes all 300 digits).
            let v = format!("{:?}", self.control_dt_s);
            return bad("control_dt_s", v, "must be in [0.0001, 0.1] s");
        }
        // Each substep is a full rapier step (≈ 0.2 ms): 4e9 of them is a hang, not a setting.
        if self.physics_substeps > 100 {
            let v = self.physics_substeps.to_string();
            return bad("physics_substeps", v, "must be in [1, 100]");
        }
        if self.solver.num_solver_iterations > 100 {
            let v = self.solver.num_solver_iterations.to_string();
            return bad("solver.num_solver_iterations", v, "must be in [1, 100]");
        }
        if self
            .solver
            .num_internal_pgs_iterations
            .is_some_and(|n| n > 100)
        {
            let v = format!("{:?}", self.solver.num_internal_pgs_iterations);
            return bad(
                "solver.num_internal_pgs_iterations",
                v,
                "must be in [1, 100]",
            );
        }
        if self.solver.num_internal_stabilization_iterations > 100 {
            let v = self
                .solver
                .num_internal_stabilization_iterations
                .to_string();
            return bad(
                "solver.num_internal_stabilization_iterations",
                v,
                "must be in [1, 100]",
            );
        }
        if !within(self.solver.contact_natural_frequency_hz, 1e-3, 1e5) {
            let v = self.solver.contact_natural_frequency_hz.to_string();
            return bad(
                "solver.contact_natural_frequency_hz",
                v,
                "must be in (0, 100000] Hz",
            );
        }
        if !within(self.solver.contact_damping_ratio, 0.0, 1e3) {
            let v = self.solver.contact_damping_ratio.to_string();
            return bad("solver.contact_damping_ratio", v, "must be in [0, 1000]");
        }
        if !within(self.servo.kp_nm_per_rad, 0.0, 1e4) {
            let v = self.servo.kp_nm_per_rad.to_string();
            return bad("servo.kp_nm_per_rad", v, "must be in [0, 10000] N·m/rad");
        }
        if !within(self.servo.kd_nm_s_per_rad, 0.0, 1e3) {
            let v = self.servo.kd_nm_s_per_rad.to_string();
            return bad("servo.kd_nm_s_per_rad", v, "must be in [0, 1000] N·m·s/rad");
        }
        if !within(self.servo.max_torque_nm, 1e-6, 1e3) {
            let v = self.servo.max_torque_nm.to_string();
            return bad("servo.max_torque_nm", v, "must be in (0, 1000] N·m");
        }
        if !within(self.ground_friction, 0.0, 100.0) {
            let v = self.ground_friction.to_string();
            return bad("ground_friction", v, "must be in [0, 100]");
        }
        if !within(self.contact_threshold_n, 0.0, 1e4) {
            let v = self.contact_threshold_n.to_string();
            return bad("contact_threshold_n", v, "must be in [0, 10000] N");
        }
        if self
            .stand_q_joint
            .iter()
            .any(|q| !within(*q, -std::f64::consts::PI, std::f64::consts::PI))
        {
            let v = format!("{:?}", self.stand_q_joint);
            return bad("stand_q_joint", v, "each angle must be in [-π, π] rad");
        }
        // ≤ 0 never falls (−1 was accepted); above π every pose is upright.
        if !(self.fall.max_tilt_rad.is_finite()
            && self.fall.max_tilt_rad > 0.0
            && self.fall.max_tilt_rad <= std::f64::consts::PI)
        {
            let v = self.fall.max_tilt_rad.to_string();
            return bad("fall.max_tilt_rad", v, "must be in (0, π] rad");
        }
        if !within(self.fall.min_base_height_m, 0.0, 10.0) {
            let v = self.fall.min_base_height_m.to_string();
            return bad("fall.min_base_height_m", v, "must be in [0, 10] m");
        }
        if !self.reward.tilt_weight.is_finite() {
            let v = self.reward.tilt_weight.to_string();
            return bad("reward.tilt_weight", v, "must be finite");
        }
        if !self.reward.angular_velocity_weight.is_finite() {
            let v = self.reward.angular_velocity_weight.to_string();
            return bad("reward.angular_velocity_weight", v, "must be finite");
        }
        if !self.reward.forward_weight.is_finite() {
            let v = self.reward.forward_weight.to_string();
            return bad("reward.forward_weight", v, "must be finite");
        }
        // Terrain shape: each spacing sets a grid size, so 0 or a tiny value is a hang or an
        // exhausted memory, not a terrain.
        let t = &self.terrain;
        for (field, v, lo, hi, reason) in [
            (
                "terrain.resolution_m",
                t.resolution_m,
                0.01,
                1.0,
                "must be in [0.01, 1] m",
            ),
            (
                "terrain.rough_cell_m",
                t.rough_cell_m,
                0.01,
                10.0,
                "must be in [0.01, 10] m",
            ),
            (
                "terrain.blocks_spacing_m",
                t.blocks_spacing_m,
                0.01,
                1.0,
                "must be in [0.01, 1] m",
            ),
            (
                "terrain.half_width_m",
                t.half_width_m,
                0.5,
                50.0,
                "must be in [0.5, 50] m",
            ),
            (
                "terrain.x_min_m",
                t.x_min_m,
                -50.0,
                -0.5,
                "must be in [-50, -0.5] m",
            ),
            (
                "terrain.x_max_m",
                t.x_max_m,
                1.0,
                500.0,
                "must be in [1, 500] m",
            ),
            (
                "terrain.flat_start_x_m",
                t.flat_start_x_m,
                0.0,
                10.0,
                "must be in [0, 10] m",
            ),
            (
                "terrain.flat_start_y_m",
                t.flat_start_y_m,
                0.0,
                10.0,
                "must be in [0, 10] m",
            ),
            (
                "terrain.ramp_m",
                t.ramp_m,
                1e-3,
                10.0,
                "must be in [0.001, 10] m",
            ),
        ] {
            if !within(v, lo, hi) {
                return bad(field, format!("{v:?}"), reason);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod validation_tests {
    use super::*;

    fn err(json: &str) -> String {
        SimConfig::from_json_str(json, "c.json")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn out_of_range_values_name_field_value_and_range() {
        // (field, its JSON value, the value as the message prints it)
        for (field, json_value, value) in [
            ("servo.kp_nm_per_rad", "-1", "-1"),
            ("servo.kd_nm_s_per_rad", "-0.5", "-0.5"),
            ("solver.contact_damping_ratio", "-2", "-2"),
            ("control_dt_s", "1000", "1000"),
            ("control_dt_s", "1e-300", "1e-300"),
            ("fall.max_tilt_rad", "-1", "-1"),
            ("fall.max_tilt_rad", "0", "0"),
            ("physics_substeps", "4000000000", "4000000000"),
            ("terrain.resolution_m", "0", "0"),
            ("terrain.half_width_m", "1e9", "1000000000"),
        ] {
            // `{"a": {"b": v}}` for the path `a.b`.
            let json = field
                .split('.')
                .rev()
                .fold(json_value.to_string(), |inner, key| {
                    format!("{{\"{key}\": {inner}}}")
                });
            let m = err(&json);
            assert!(
                m.contains("c.json")
                    && m.contains(field)
                    && m.contains(value)
                    && m.contains("must be in"),
                "{json}: {m}"
            );
        }
        assert!(SimConfig::default().validate("d").is_ok());
    }

    #[test]
    fn a_number_out_of_range_names_its_field() {
        let m = err("{\n  \"servo\": {\"kd_nm_s_per_rad\": 1e400}\n}");
        assert!(m.contains("field 'servo.kd_nm_s_per_rad'"), "{m}");
        let m = err(r#"{"stand_q_joint": [0, 1e400, 0]}"#);
        assert!(m.contains("field 'stand_q_joint[1]'"), "{m}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_field_is_named() {
        let e = SimConfig::from_json_str(r#"{"servo": {"kp": 3}}"#, "c.json").unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("c.json") && m.contains("unknown field `kp`"),
            "{m}"
        );
    }

    #[test]
    fn partial_file_keeps_defaults() {
        let c = SimConfig::from_json_str(r#"{"ground_friction": 0.5}"#, "c.json").unwrap();
        assert_eq!(c.ground_friction, 0.5);
        assert_eq!(c.servo, ServoConfig::default());
    }

    #[test]
    fn joint_layout_is_kebab_case_and_null_pgs_is_the_layouts_v1_value() {
        let d = SimConfig::default();
        assert_eq!(d.joint_layout, JointLayout::PerLegMultibody);
        assert_eq!(d.solver.pgs_iterations(d.joint_layout), 8);
        let c = SimConfig::from_json_str(
            r#"{"joint_layout": "single-multibody", "solver": {"num_internal_pgs_iterations": null}}"#,
            "c.json",
        )
        .unwrap();
        assert_eq!(c.joint_layout, JointLayout::SingleMultibody);
        assert_eq!(c.solver.pgs_iterations(c.joint_layout), 2);
        let v1 = SimConfig::v1();
        assert_eq!(v1.solver.pgs_iterations(JointLayout::PerLegMultibody), 4);
        assert!(SimConfig::from_json_str(r#"{"joint_layout": "perleg"}"#, "c.json").is_err());
    }

    #[test]
    fn shipped_v1_file_is_the_v1_config() {
        let text = include_str!("../../sim-server/configs/v1-single-multibody.json");
        let c = SimConfig::from_json_str(text, "v1-single-multibody.json").unwrap();
        assert_eq!(c, SimConfig::v1());
    }

    #[test]
    fn bad_range_is_named() {
        let e = SimConfig::from_json_str(r#"{"control_dt_s": -1}"#, "c.json").unwrap_err();
        assert!(e.to_string().contains("control_dt_s"), "{e}");
    }
}
