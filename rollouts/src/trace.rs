//! Episode traces: every step's sample and joint targets, with the inputs that reproduce them.
//!
//! A trace file is a checksummed container (see [`ars::checkpoint`]) of kind `trace`: format
//! version and payload hash in the container header, and in the payload a [`TraceHeader`] with
//! the episode's inputs (the policy file itself, its hash, scenario, seed, config, robot) and
//! the final state hash. [`replay`] re-runs the episode from the header alone and compares every
//! step and the final hash bit for bit.

use crate::container::{self, ContainerError, Kind};
use crate::rollout::{run_episode, EpisodeResult, EpisodeSpec, RolloutError};
use policy_runtime::{Controller, PolicyFile};
use serde::{Deserialize, Serialize};
use shared_types::config::SimConfig;
use shared_types::hash;
use shared_types::robot::RobotDescription;
use shared_types::sample::SensorSample;
use sim_server::Sim;
use std::path::Path;

/// Trace files.
pub const TRACE: Kind = Kind {
    magic: *b"QSIMTRCE",
    version: 2,
    name: "trace",
    // 50 000 steps of samples and targets are ~60 MB; 4 GiB leaves room for far longer ones.
    max_bytes: 4 << 30,
};

/// One control step: the sample after the step and the targets that led to it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceStep {
    /// Joint targets sent (rad).
    pub q_target: [f64; 12],
    /// The sample that came back.
    pub sample: SensorSample,
}

/// The episode's inputs and identity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceHeader {
    /// quadsim version that wrote it.
    pub quadsim_version: String,
    /// The policy file's JSON text.
    pub policy_json: String,
    /// FNV-1a of `policy_json`.
    pub policy_hash: u64,
    /// The episode.
    pub spec: EpisodeSpec,
    /// Sim config.
    pub sim: SimConfig,
    /// The robot's URDF text.
    pub robot_urdf: String,
    /// Where the robot came from.
    pub robot_source: String,
    /// Final state hash of the recorded run.
    pub state_hash: u64,
}

impl TraceHeader {
    /// The header of an episode this build just ran: its version, the policy file's text and
    /// hash, spec, config, robot, and the final state hash.
    pub fn of_episode(
        policy_json: &str,
        spec: EpisodeSpec,
        sim: &SimConfig,
        robot_urdf: &str,
        robot_source: &str,
        state_hash: u64,
    ) -> Self {
        Self {
            quadsim_version: env!("CARGO_PKG_VERSION").to_string(),
            policy_json: policy_json.to_string(),
            policy_hash: hash::of_bytes(policy_json.as_bytes()),
            spec,
            sim: sim.clone(),
            robot_urdf: robot_urdf.to_string(),
            robot_source: robot_source.to_string(),
            state_hash,
        }
    }
}

/// A whole trace.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Inputs and identity.
    pub header: TraceHeader,
    /// Every step.
    pub steps: Vec<TraceStep>,
    /// The episode's result.
    pub result: EpisodeResult,
}

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file could not be read.
    #[error(transparent)]
    File(#[from] ContainerError),
    /// The policy or robot stored in it does not load.
    #[error("{file}: stored {what} does not load: {message}")]
    Inputs {
        /// The file.
        file: String,
        /// What is missing or differs.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The re-run failed.
    #[error("{file}: re-run failed: {source}")]
    Rollout {
        /// The file.
        file: String,
        /// The underlying error.
        #[source]
        source: RolloutError,
    },
}

/// The outcome of a replay.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayReport {
    /// Final state hash in the file.
    pub recorded_hash: u64,
    /// Final state hash of the re-run.
    pub replayed_hash: u64,
    /// Steps in the file.
    pub recorded_steps: usize,
    /// First step whose sample or targets differ, if any.
    pub first_divergence: Option<usize>,
    /// The quadsim version that wrote the trace, when it is not this build's.
    pub other_version: Option<String>,
}

impl ReplayReport {
    /// The report of a re-run that compared `compared` of the file's `recorded_steps` steps
    /// (a re-run that ended early or late diverges where the shorter one ends), written by
    /// `quadsim_version`.
    pub fn new(
        recorded_hash: u64,
        replayed_hash: u64,
        recorded_steps: usize,
        compared: usize,
        first_divergence: Option<usize>,
        quadsim_version: &str,
    ) -> Self {
        let first_divergence = first_divergence
            .or_else(|| (compared != recorded_steps).then(|| compared.min(recorded_steps)));
        Self {
            recorded_hash,
            replayed_hash,
            recorded_steps,
            first_divergence,
            other_version: (quadsim_version != env!("CARGO_PKG_VERSION"))
                .then(|| quadsim_version.to_string()),
        }
    }

    /// Whether the re-run is bit-identical.
    pub fn identical(&self) -> bool {
        self.recorded_hash == self.replayed_hash && self.first_divergence.is_none()
    }
}

/// Builds the sim and controller an episode's header describes.
pub fn rebuild(header: &TraceHeader, file: &str) -> Result<(Sim, Controller), ReplayError> {
    let inputs = |what, message: String| ReplayError::Inputs {
        file: file.to_string(),
        what,
        message,
    };
    let robot = RobotDescription::from_urdf_str(&header.robot_urdf, &header.robot_source)
        .map_err(|e| inputs("robot", e.to_string()))?;
    let policy = PolicyFile::from_json_str(&header.policy_json, file)
        .map_err(|e| inputs("policy", e.to_string()))?;
    let kin = shared_types::kinematics::from_description(&robot);
    let controller = policy
        .controller(file, &kin, header.sim.control_dt_s)
        .map_err(|e| inputs("policy", e.to_string()))?;
    let sim =
        Sim::new(robot, header.sim.clone()).map_err(|e| inputs("sim config", e.to_string()))?;
    Ok((sim, controller))
}

/// Re-runs a trace's episode and compares it step by step.
pub fn replay(trace: &Trace, file: &str) -> Result<ReplayReport, ReplayError> {
    let (mut sim, mut controller) = rebuild(&trace.header, file)?;
    let mut k = 0usize;
    let mut first_divergence = None;
    let mut stoppable = crate::rollout::StopOnSignal(&mut sim);
    let result = run_episode(
        &mut stoppable,
        &mut controller,
        &trace.header.spec,
        |s, q| {
            let same = trace.steps.get(k).is_some_and(|t| {
                bits_equal(&t.sample, s) && t.q_target.map(f64::to_bits) == q.map(f64::to_bits)
            });
            if !same && first_divergence.is_none() {
                first_divergence = Some(k);
            }
            k += 1;
        },
    )
    .map_err(|source| ReplayError::Rollout {
        file: file.to_string(),
        source,
    })?;
    Ok(ReplayReport::new(
        trace.header.state_hash,
        result.state_hash,
        trace.steps.len(),
        k,
        first_divergence,
        &trace.header.quadsim_version,
    ))
}

/// Whether two samples are the same bits (what a bit-identical replay compares).
pub fn bits_equal(a: &SensorSample, b: &SensorSample) -> bool {
    // Compare through the serialized bits: every f64 by its bit pattern, so -0.0 ≠ 0.0 and
    // NaN == NaN, as a bit-identical replay means.
    let enc = |s: &SensorSample| {
        bincode::serde::encode_to_vec(s, bincode::config::standard()).unwrap_or_default()
    };
    enc(a) == enc(b)
}

/// Saves a trace atomically.
pub fn save(trace: &Trace, path: &Path) -> Result<(), ContainerError> {
    container::save(TRACE, trace, path)
}

/// Loads a trace, refusing a truncated, altered or foreign file.
pub fn load(path: &Path) -> Result<Trace, ContainerError> {
    container::load(TRACE, path)
}

/// The trace as CSV: one row per step with time, IMU, joint angles, targets, GRFs, contacts,
/// reward and base position.
pub fn to_csv(trace: &Trace) -> String {
    let mut s = String::from(
        "step,time_s,roll_rad,pitch_rad,omega_x,omega_y,omega_z,alpha_x,alpha_y,alpha_z",
    );
    for i in 0..12 {
        s += &format!(",q{i}");
    }
    for i in 0..12 {
        s += &format!(",q_target{i}");
    }
    for leg in shared_types::LEGS {
        for a in ["x", "y", "z"] {
            s += &format!(",grf_{}_{a}", leg.name());
        }
    }
    for leg in shared_types::LEGS {
        s += &format!(",contact_{}", leg.name());
    }
    s += ",reward,base_x,base_y,base_z,fallen\n";
    for t in &trace.steps {
        let m = &t.sample;
        let mut row = format!(
            "{},{},{},{},{},{},{},{},{},{}",
            m.step,
            m.time_s,
            m.imu.roll_rad,
            m.imu.pitch_rad,
            m.imu.omega_f_base[0],
            m.imu.omega_f_base[1],
            m.imu.omega_f_base[2],
            m.imu.alpha_f_base[0],
            m.imu.alpha_f_base[1],
            m.imu.alpha_f_base[2]
        );
        for q in m.q_joint.iter().chain(&t.q_target) {
            row += &format!(",{q}");
        }
        for f in m.grf_f_base.iter().flatten() {
            row += &format!(",{f}");
        }
        for c in m.contact {
            row += &format!(",{c}");
        }
        let p = m.truth.base_pos_f_world;
        row += &format!(",{},{},{},{},{}\n", m.reward, p[0], p[1], p[2], m.fallen);
        s += &row;
    }
    s
}

/// One-line description of a replay, with both hashes (and a note when another quadsim version
/// wrote the trace: a difference may then be the version's, not the episode's).
pub fn describe(r: &ReplayReport) -> String {
    let note = r.other_version.as_ref().map_or(String::new(), |v| {
        format!(
            " (note: recorded by quadsim {v:?}, replayed by {})",
            env!("CARGO_PKG_VERSION")
        )
    });
    format!(
        "recorded {} steps, state hash {}; replayed state hash {}: {}{note}",
        r.recorded_steps,
        hash::hex(r.recorded_hash),
        hash::hex(r.replayed_hash),
        match (r.identical(), r.first_divergence) {
            (true, _) => "bit-identical".to_string(),
            (false, Some(k)) => format!("DIVERGES at step {k}"),
            (false, None) => "final state differs".to_string(),
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::EpisodeEnd;
    use shared_types::scenario::Scenario;

    fn trace(steps: u64) -> Trace {
        let steps = (1..=steps)
            .map(|k| {
                let mut sample = SensorSample {
                    step: k,
                    time_s: k as f64 * 0.01,
                    reward: 0.5 * k as f64,
                    ..SensorSample::default()
                };
                sample.q_joint[3] = -0.25;
                sample.grf_f_base[2] = [1.0, -2.0, 7.5];
                sample.contact = [1, 0, 1, 1];
                sample.truth.base_pos_f_world = [k as f64, 0.0, 0.2];
                TraceStep {
                    q_target: [0.125; 12],
                    sample,
                }
            })
            .collect();
        Trace {
            header: TraceHeader {
                quadsim_version: env!("CARGO_PKG_VERSION").into(),
                policy_json: "{}".into(),
                policy_hash: 1,
                spec: EpisodeSpec {
                    scenario: Scenario::flat(),
                    seed: 3,
                    horizon_steps: 2,
                    stop_at_distance_m: None,
                },
                sim: SimConfig::default(),
                robot_urdf: String::new(),
                robot_source: "bundled".into(),
                state_hash: 9,
            },
            steps,
            result: EpisodeResult {
                distance_m: 2.0,
                lateral_m: 0.0,
                steps: 2,
                fallen: false,
                end: EpisodeEnd::Horizon,
                return_per_step: 0.75,
                last_reward: 1.0,
                state_hash: 9,
            },
        }
    }

    #[test]
    fn samples_compare_by_bits() {
        let a = SensorSample::default();
        let mut b = a;
        b.reward = -0.0;
        assert!(!bits_equal(&a, &b), "-0.0 is not 0.0 to a replay");
        let (mut x, mut y) = (a, a);
        x.reward = f64::NAN;
        y.reward = f64::NAN;
        assert!(bits_equal(&x, &y), "the same NaN bits are equal");
        assert!(bits_equal(&a, &a));
    }

    #[test]
    fn csv_has_one_row_per_step_with_as_many_cells_as_columns() {
        let csv = to_csv(&trace(2));
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 3, "header + 2 steps");
        let header: Vec<&str> = lines[0].split(',').collect();
        assert_eq!(header.len(), 10 + 12 + 12 + 12 + 4 + 5);
        let row: Vec<&str> = lines[2].split(',').collect();
        assert_eq!(row.len(), header.len());
        let cell = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(cell("step"), "2");
        assert_eq!(cell("q3"), "-0.25");
        assert_eq!(cell("q_target11"), "0.125");
        assert_eq!(cell("contact_FR"), "0");
        assert_eq!(cell("reward"), "1");
        assert_eq!(cell("base_x"), "2");
        let grf = header.iter().position(|h| h.starts_with("grf_")).unwrap();
        // Leg 2 (BL) is the third triple of GRF columns.
        assert_eq!(&row[grf + 6..grf + 9], ["1", "-2", "7.5"]);
    }

    #[test]
    fn a_replay_is_described_by_its_outcome() {
        let mut r = ReplayReport {
            recorded_hash: 0xab,
            replayed_hash: 0xab,
            recorded_steps: 2,
            first_divergence: None,
            other_version: None,
        };
        assert!(r.identical());
        assert!(describe(&r).ends_with("bit-identical"), "{}", describe(&r));
        r.replayed_hash = 0xac;
        assert!(!r.identical());
        assert!(describe(&r).ends_with("final state differs"));
        r.first_divergence = Some(1);
        assert!(describe(&r).contains("DIVERGES at step 1"));
        r.other_version = Some("0.0.1".into());
        assert!(describe(&r).contains("recorded by quadsim \"0.0.1\""));
    }

    #[test]
    fn a_saved_trace_loads_back_equal() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.trace");
        let t = trace(3);
        save(&t, &path).unwrap();
        assert_eq!(load(&path).unwrap(), t);
    }
}
