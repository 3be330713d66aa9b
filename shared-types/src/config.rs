//! The simulation configuration.
//!
//! Read from JSON with unknown fields refused, so a typo in a config file is an error that names
//! the field, never a silently ignored setting. Every field has the default documented on it;
//! `SimConfig::default()` is the configuration every test and benchmark figure refers to.

use serde::{Deserialize, Serialize};
use std::path::Path;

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
    /// dense 18×18 mass matrix is most of the step's cost. The default until issue 10; with
    /// [`SolverConfig::v1`] it is the old default physics (`configs/v1-single-multibody.json`).
    SingleMultibody,
    /// The base is a plain rigid body; each leg is its own multibody rooted at the hip link
    /// (6 free + upper + lower = 8 dofs) hung on the base by an impulse revolute joint (the hip
    /// abduction servo, a ForceBased position motor with limits). About 5× less mass-matrix work.
    #[default]
    PerLegMultibody,
}

/// Rapier solver settings (see `DESIGN.md`, "Facts about the dependencies", and the measured
/// table in `sim_server::robot`).
///
/// The defaults are the issue-10 physics: 2 solver substeps of 5 ms per 10 ms control step,
/// 8 PGS + 3 stabilization iterations each, 1000 Hz contacts, with the per-leg joint layout
/// (1.40 M instructions per control step against 3.09 M for [`SolverConfig::v1`] with the
/// single multibody, same fidelity figures).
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
    /// Internal stabilization (unbiased) iterations per solver iteration (default 3; never 0;
    /// v1: 1). At 2 substeps, 1 lets the standing robot creep 2–6 mm/s.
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
            num_internal_stabilization_iterations: 3,
            contact_natural_frequency_hz: 1000.0,
            contact_damping_ratio: 5.0,
            impulse_motor_stiffness_factor: 3.5,
        }
    }
}

impl SolverConfig {
    /// The solver settings before issue 10: 4 substeps, layout-dependent PGS iterations, 1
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

/// Weights of the per-step reward, paper eq. (4): `Δx − w_tilt(|r| + |p|) − w_ω Σ|ω|`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Weight of |roll| + |pitch| (1/rad·m, default 10).
    pub tilt_weight: f64,
    /// Weight of Σ|ω| (default 0.03).
    pub angular_velocity_weight: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            tilt_weight: 10.0,
            angular_velocity_weight: 0.03,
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
    /// with [`SolverConfig::v1`] is the physics before issue 10, see `sim_server::robot`).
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
        }
    }
}

/// A config file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read the file")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The JSON is malformed, has an unknown field or a value of the wrong type.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// A value is out of its valid range.
    #[error("{file}: field '{field}' = {value}: {reason}")]
    Invalid {
        file: String,
        field: &'static str,
        value: String,
        reason: &'static str,
    },
}

impl SimConfig {
    /// The default physics before issue 10: one multibody, [`SolverConfig::v1`]
    /// (`sim-server/configs/v1-single-multibody.json` is the same as a file).
    pub fn v1() -> Self {
        Self {
            joint_layout: JointLayout::SingleMultibody,
            solver: SolverConfig::v1(),
            ..Self::default()
        }
    }

    /// Reads a JSON config file; fields not given keep their defaults.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_json_str(&text, &file)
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
            message: e.to_string(),
        })?;
        cfg.validate(file)?;
        Ok(cfg)
    }

    /// Checks ranges that serde cannot.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(ConfigError::Invalid {
                file: file.to_string(),
                field,
                value,
                reason,
            })
        };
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
        Ok(())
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
