//! The policy file: human-readable JSON holding everything needed to run a trained policy again
//! bit for bit — observation space, θ with its shape, normalizer state, gait configuration,
//! action scaling and provenance.
//!
//! ```json
//! {
//!   "format_version": 1,
//!   "observation_space": "imu-force",
//!   "theta": { "rows": 14, "cols": 24, "values": [0.0, ...] },
//!   "normalizer": { "count": 0, "mean": [...], "m2": [...], "epsilon": 1e-8, "min_std": 0.01 },
//!   "gait": { "step_length_m": 0.06, ... },
//!   "action_scaling": { "clearance_range_m": 0.02, ... },
//!   "provenance": { "seed": 1, "iteration": 100, "quadsim_version": "0.1.0" }
//! }
//! ```
//!
//! θ is row-major (`values[row · cols + col]`, row = action, col = observation slot). Unknown
//! fields are refused at every level. Floats are written in shortest round-trip form and parsed
//! with serde_json's `float_roundtrip`, so save → load gives the same bits.

use crate::controller::Controller;
use crate::gait::GaitConfig;
use crate::policy::{ActionScaling, LinearPolicy, Normalizer, Policy, PolicyError, NUM_ACTIONS};
use serde::{Deserialize, Serialize};
use shared_types::fs::{FileError, FileOp};
use shared_types::kinematics::RobotKinematics;
use shared_types::observation::ObservationSpace;
use std::path::Path;

/// The file format version this build reads and writes.
pub const POLICY_FORMAT_VERSION: u32 = 1;

/// θ with explicit shape fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThetaMatrix {
    /// Rows: the number of actions (14).
    pub rows: usize,
    /// Columns: the observation dimension.
    pub cols: usize,
    /// `rows × cols` values, row-major.
    pub values: Vec<f64>,
}

/// Where a policy came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Base seed of the training run.
    pub seed: u64,
    /// ARS iteration that produced θ (0 for a hand-made policy).
    pub iteration: u64,
    /// quadsim version that wrote the file.
    pub quadsim_version: String,
}

impl Provenance {
    /// Provenance stamped with this build's version.
    pub fn new(seed: u64, iteration: u64) -> Self {
        Self {
            seed,
            iteration,
            quadsim_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// The policy file's content.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// Format version ([`POLICY_FORMAT_VERSION`]).
    pub format_version: u32,
    /// The observation space θ reads.
    pub observation_space: ObservationSpace,
    /// θ ∈ R^{14×n}.
    pub theta: ThetaMatrix,
    /// Observation statistics.
    pub normalizer: Normalizer,
    /// The gait the policy was trained with.
    pub gait: GaitConfig,
    /// How actions become metres.
    pub action_scaling: ActionScaling,
    /// Where it came from.
    pub provenance: Provenance,
}

/// A policy file that cannot be used; every message starts with the file's name.
#[derive(Debug, thiserror::Error)]
pub enum PolicyFileError {
    /// The file could not be read or written (the OS's error is the cause).
    #[error(transparent)]
    Io(#[from] FileError),
    /// Malformed or truncated JSON, an unknown field, or a value of the wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// serde_json's message (with line and column).
        message: String,
    },
    /// Shapes that disagree with each other or with the observation space.
    #[error("{file}: {message}")]
    Shape {
        /// The file.
        file: String,
        /// What disagrees.
        message: String,
    },
    /// A value out of range.
    #[error("{file}: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The file's observation space is not the one asked for (`--obs`).
    #[error("{file}: the policy uses observation space {found} but --obs {wanted} was asked for")]
    SpaceMismatch {
        /// The file.
        file: String,
        /// Its space.
        found: ObservationSpace,
        /// The one asked for.
        wanted: ObservationSpace,
    },
}

impl PolicyFile {
    /// θ = 0 with an empty normalizer and default scaling: the open-loop gait in `space`.
    pub fn zero(space: ObservationSpace, gait: GaitConfig) -> Self {
        Self::from_policy(&Policy::zero(space), gait, Provenance::new(0, 0))
    }

    /// Whether θ is all zeros: the policy is the open-loop gait.
    pub fn is_open_loop(&self) -> bool {
        self.theta.values.iter().all(|v| *v == 0.0)
    }

    /// The open-loop twin of this policy: θ = 0, the same space, gait and action scaling (so
    /// the gait it modulates is the one the policy modulates), an empty normalizer.
    pub fn open_loop(&self) -> Self {
        let mut f = self.clone();
        f.theta.values.iter_mut().for_each(|v| *v = 0.0);
        f.normalizer = crate::policy::Normalizer::new(self.observation_space.dim());
        f.provenance = Provenance::new(0, 0);
        f
    }

    /// The file form of a runtime policy.
    pub fn from_policy(policy: &Policy, gait: GaitConfig, provenance: Provenance) -> Self {
        let space = policy.space();
        Self {
            format_version: POLICY_FORMAT_VERSION,
            observation_space: space,
            theta: ThetaMatrix {
                rows: NUM_ACTIONS,
                cols: space.dim(),
                values: policy.linear.theta().to_vec(),
            },
            normalizer: policy.normalizer.clone(),
            gait,
            action_scaling: policy.scaling.clone(),
            provenance,
        }
    }

    /// The policy a command line names: `zero` (θ = 0, the open-loop gait, in `obs` or
    /// imu-contacts) or a policy file, whose observation space must be `obs` when given.
    pub fn from_spec(spec: &str, obs: Option<ObservationSpace>) -> Result<Self, PolicyFileError> {
        if spec == "zero" {
            return Ok(Self::zero(
                obs.unwrap_or(ObservationSpace::ImuContacts),
                GaitConfig::default(),
            ));
        }
        let file = Self::load(Path::new(spec))?;
        match obs {
            Some(wanted) if wanted != file.observation_space => {
                Err(PolicyFileError::SpaceMismatch {
                    file: spec.to_string(),
                    found: file.observation_space,
                    wanted,
                })
            }
            _ => Ok(file),
        }
    }

    /// The controller core's spec of this policy for a robot of `kinematics` at `control_dt_s`
    /// (s), on the standing pose every quadsim controller stands on
    /// ([`crate::default_stance`]): the numbers `trainer export` writes into a policy blob.
    /// [`quadsim_controller::ControllerSpec::controller`] builds from it the controller that
    /// [`PolicyFile::controller`] builds, bit for bit. `file` names the policy in errors.
    pub fn controller_spec(
        &self,
        file: &str,
        kinematics: &RobotKinematics,
        control_dt_s: f64,
    ) -> Result<quadsim_controller::ControllerSpec, PolicyFileError> {
        let policy = self.to_policy(file)?;
        let n = policy.space().dim();
        let mut spec = quadsim_controller::ControllerSpec {
            space: policy.space(),
            control_dt_s,
            gait: self.gait.clone(),
            scaling: policy.scaling.clone(),
            stand_q_joint: shared_types::config::SimConfig::default().stand_q_joint,
            kinematics: *kinematics,
            mean: [0.0; quadsim_controller::MAX_OBS_DIM],
            std: [1.0; quadsim_controller::MAX_OBS_DIM],
            theta: [0.0; quadsim_controller::policy::MAX_THETA],
        };
        policy.normalizer.centers(&mut spec.mean[..n]);
        policy.normalizer.stds(&mut spec.std[..n]);
        spec.theta[..policy.linear.theta().len()].copy_from_slice(policy.linear.theta());
        Ok(spec)
    }

    /// The controller that runs this policy for a robot of `kinematics` at `control_dt_s` (s):
    /// its θ, normalizer, action scaling and gait. `file` names the policy in errors.
    pub fn controller(
        &self,
        file: &str,
        kinematics: &RobotKinematics,
        control_dt_s: f64,
    ) -> Result<Controller, PolicyFileError> {
        Controller::new(
            kinematics,
            self.to_policy(file)?,
            self.gait.clone(),
            control_dt_s,
        )
        .map_err(|e| PolicyFileError::Invalid {
            file: file.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads and validates a policy file.
    pub fn load(path: &Path) -> Result<Self, PolicyFileError> {
        // θ and the normalizer of the largest space are a few KB of JSON: 16 MiB is generous.
        let text = shared_types::fs::read_limited(path, 16 << 20)
            .map_err(FileError::of(FileOp::Read, path))?;
        Self::from_json_str(&text, &path.display().to_string())
    }

    /// Parses and validates JSON; `file` names it in errors.
    pub fn from_json_str(text: &str, file: &str) -> Result<Self, PolicyFileError> {
        let parsed: Self = serde_json::from_str(text).map_err(|e| PolicyFileError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        parsed.validate(file)?;
        Ok(parsed)
    }

    /// Pretty JSON (after validation, so a file written is a file that loads).
    pub fn to_json_string(&self) -> Result<String, PolicyFileError> {
        self.validate("<policy being written>")?;
        serde_json::to_string_pretty(self).map_err(|e| PolicyFileError::Parse {
            file: "<policy being written>".to_string(),
            message: e.to_string(),
        })
    }

    /// Writes the file.
    pub fn save(&self, path: &Path) -> Result<(), PolicyFileError> {
        let mut text = self.to_json_string()?;
        text.push('\n');
        Ok(std::fs::write(path, text).map_err(FileError::of(FileOp::Write, path))?)
    }

    /// Checks version, shapes against the observation space, and value ranges.
    pub fn validate(&self, file: &str) -> Result<(), PolicyFileError> {
        let shape = |message: String| PolicyFileError::Shape {
            file: file.to_string(),
            message,
        };
        let invalid = |message: String| PolicyFileError::Invalid {
            file: file.to_string(),
            message,
        };
        if self.format_version != POLICY_FORMAT_VERSION {
            return Err(invalid(format!(
                "format_version {} is not supported (this build reads {POLICY_FORMAT_VERSION})",
                self.format_version
            )));
        }
        let space = self.observation_space;
        let t = &self.theta;
        let declared = t.rows.checked_mul(t.cols);
        if declared != Some(t.values.len()) {
            return Err(shape(format!(
                "theta declares {}×{} but holds {} values",
                t.rows,
                t.cols,
                t.values.len()
            )));
        }
        if t.rows != NUM_ACTIONS || t.cols != space.dim() {
            return Err(shape(format!(
                "theta has {}×{} = {} values but observation space {space} needs {NUM_ACTIONS}×{}",
                t.rows,
                t.cols,
                t.values.len(),
                space.dim()
            )));
        }
        if self.normalizer.mean.len() != space.dim() || self.normalizer.m2.len() != space.dim() {
            return Err(shape(format!(
                "normalizer has {} means and {} m2 values but observation space {space} needs {}",
                self.normalizer.mean.len(),
                self.normalizer.m2.len(),
                space.dim()
            )));
        }
        // Ranges a foot can physically use: the legs reach ~0.25 m, so a scaling of 1e9 m is a
        // corrupt or mistyped file, not a policy.
        let sc = &self.action_scaling;
        for (field, value, max) in [
            ("clearance_range_m", sc.clearance_range_m, 0.1),
            ("penetration_range_m", sc.penetration_range_m, 0.05),
            ("residual_range_m[0]", sc.residual_range_m[0], 0.1),
            ("residual_range_m[1]", sc.residual_range_m[1], 0.1),
            ("residual_range_m[2]", sc.residual_range_m[2], 0.1),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return Err(invalid(format!(
                    "action_scaling.{field} = {value}: must be in [0, {max}] m"
                )));
            }
        }
        self.to_policy_unchecked()
            .map_err(|e| invalid(e.to_string()))?;
        self.gait.validate().map_err(|e| invalid(e.to_string()))?;
        Ok(())
    }

    /// The runtime policy (θ, normalizer, scaling) after validation.
    pub fn to_policy(&self, file: &str) -> Result<Policy, PolicyFileError> {
        self.validate(file)?;
        self.to_policy_unchecked()
            .map_err(|e| PolicyFileError::Invalid {
                file: file.to_string(),
                message: e.to_string(),
            })
    }

    fn to_policy_unchecked(&self) -> Result<Policy, PolicyError> {
        let linear = LinearPolicy::from_theta(self.observation_space, self.theta.values.clone())?;
        Policy::new(linear, self.normalizer.clone(), self.action_scaling.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trained_like() -> PolicyFile {
        let space = ObservationSpace::ImuContacts;
        let mut f = PolicyFile::zero(space, GaitConfig::default());
        // Values that print with many digits, to exercise the float round trip.
        for (i, v) in f.theta.values.iter_mut().enumerate() {
            *v = ((i as f64) * 0.618_033_988_749_894_9).sin() / 3.0 + 1e-17 * i as f64;
        }
        for i in 0..200 {
            let o: Vec<f64> = (0..16).map(|k| ((i * 7 + k) as f64).cos() * 0.1).collect();
            f.normalizer.push(&o);
        }
        f.provenance = Provenance::new(42, 17);
        f
    }

    #[test]
    fn round_trip_keeps_every_bit() {
        let f = trained_like();
        let text = f.to_json_string().unwrap();
        let g = PolicyFile::from_json_str(&text, "p.json").unwrap();
        assert_eq!(f, g);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&f.theta.values), bits(&g.theta.values));
        assert_eq!(bits(&f.normalizer.m2), bits(&g.normalizer.m2));
        assert!(text.contains("\"observation_space\": \"imu-contacts\""));
        assert_eq!(g.provenance.quadsim_version, env!("CARGO_PKG_VERSION"));
    }

    #[test]
    fn save_and_load_a_file() {
        let dir = std::env::temp_dir().join(format!("quadsim-policy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("policy.json");
        let f = trained_like();
        f.save(&path).unwrap();
        assert_eq!(PolicyFile::load(&path).unwrap(), f);
        let missing = dir.join("missing.json");
        let e = PolicyFile::load(&missing).unwrap_err();
        let PolicyFileError::Io(io) = &e else {
            panic!("{e}")
        };
        assert_eq!(io.source.kind(), std::io::ErrorKind::NotFound);
        let e = e.to_string();
        assert!(
            e.contains("missing.json") && e.contains("cannot read"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn wrong_space_is_named() {
        let mut f = PolicyFile::zero(ObservationSpace::Imu, GaitConfig::default());
        f.observation_space = ObservationSpace::ImuForce;
        let text = serde_json::to_string(&f).unwrap();
        let e = PolicyFile::from_json_str(&text, "policy.json").unwrap_err();
        assert_eq!(
            e.to_string(),
            "policy.json: theta has 14×12 = 168 values but observation space imu-force needs 14×24"
        );
    }

    #[test]
    fn inconsistent_shape_fields_are_named() {
        let mut f = PolicyFile::zero(ObservationSpace::Imu, GaitConfig::default());
        f.theta.values.pop();
        let text = serde_json::to_string(&f).unwrap();
        let e = PolicyFile::from_json_str(&text, "policy.json").unwrap_err();
        assert_eq!(
            e.to_string(),
            "policy.json: theta declares 14×12 but holds 167 values"
        );
        let mut f = PolicyFile::zero(ObservationSpace::ImuForce, GaitConfig::default());
        f.normalizer = Normalizer::new(12);
        let text = serde_json::to_string(&f).unwrap();
        let e = PolicyFile::from_json_str(&text, "policy.json").unwrap_err();
        assert!(e.to_string().contains("normalizer has 12 means"), "{e}");
    }

    #[test]
    fn truncated_file_names_the_file() {
        let text = trained_like().to_json_string().unwrap();
        let e =
            PolicyFile::from_json_str(&text[..text.len() / 2], "runs/a/policy.json").unwrap_err();
        let m = e.to_string();
        assert!(matches!(e, PolicyFileError::Parse { .. }));
        assert!(
            m.starts_with("runs/a/policy.json: ") && m.contains("EOF"),
            "{m}"
        );
    }

    #[test]
    fn unknown_fields_are_refused() {
        let text = trained_like().to_json_string().unwrap();
        let bad = text.replacen("\"format_version\"", "\"colour\": 1, \"format_version\"", 1);
        let e = PolicyFile::from_json_str(&bad, "p.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `colour`"), "{e}");
        let bad = text.replacen("\"rows\"", "\"depth\": 1, \"rows\"", 1);
        let e = PolicyFile::from_json_str(&bad, "p.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `depth`"), "{e}");
        let bad = text.replacen("\"step_length_m\"", "\"speed\": 1, \"step_length_m\"", 1);
        let e = PolicyFile::from_json_str(&bad, "p.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `speed`"), "{e}");
    }

    #[test]
    fn bad_values_are_refused() {
        let mut f = PolicyFile::zero(ObservationSpace::Imu, GaitConfig::default());
        f.gait.stance_period_s = -1.0;
        let e = f.validate("p.json").unwrap_err().to_string();
        assert!(
            e.starts_with("p.json: ") && e.contains("stance_period_s"),
            "{e}"
        );
        let mut f = PolicyFile::zero(ObservationSpace::Imu, GaitConfig::default());
        f.format_version = 9;
        assert!(f
            .validate("p.json")
            .unwrap_err()
            .to_string()
            .contains("format_version 9"));
        let text = serde_json::to_string(&PolicyFile::zero(
            ObservationSpace::Imu,
            GaitConfig::default(),
        ))
        .unwrap()
        .replacen("\"values\":[0.0", "\"values\":[null", 1);
        assert!(PolicyFile::from_json_str(&text, "p.json").is_err());
    }
}
