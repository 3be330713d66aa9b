//! Realtime traces: what the servos got at each step of a wall-clock episode, so that the
//! episode replays bit for bit with no clock.
//!
//! In a realtime episode the targets of step k depend on the clock: the step's own action if it
//! arrived in its period, else the last one held (from the step it answered), else, at the
//! start or after [`crate::serve::SAFE_STANCE_AFTER_MISSES`] misses in a row, the standing
//! pose. The trace records that choice and the targets per step, with the sample the policy
//! side was sent and the episode's inputs (spec, sim config, robot); replaying feeds the
//! recorded targets to the same episode loop and compares every sample and the final state hash.
//!
//! The file is the checksummed container of the lockstep traces (`rollouts::container`:
//! `magic | format version u32 | payload length u64 | FNV-1a 64 of payload u64 | payload`,
//! little-endian, bincode 2 standard payload) under its own magic [`MAGIC`] and
//! [`FORMAT_VERSION`], so a reader of either kind refuses the other by its magic and an old
//! version by its number.

use serde::{Deserialize, Serialize};
use shared_types::config::SimConfig;
use shared_types::episode::{EpisodeResult, EpisodeSpec};
use shared_types::sample::SensorSample;
use shared_types::NUM_JOINTS;
use std::path::{Path, PathBuf};

/// The container magic of realtime traces.
pub const MAGIC: [u8; 8] = *b"QSIMRTTR";
/// This build's realtime trace format version.
pub const FORMAT_VERSION: u32 = 1;

/// Which targets the servos got at a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Applied {
    /// The step's own action, in time.
    Own,
    /// A deadline miss: the action of step `from` held.
    Held {
        /// The step whose action was held.
        from: u64,
    },
    /// The standing pose (no action yet, or too many misses in a row).
    Stand,
}

/// One realtime step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RealtimeStep {
    /// The sample sent to the policy side for this step.
    pub sample: SensorSample,
    /// Where the targets came from.
    pub applied: Applied,
    /// The targets the servos got (rad).
    pub q_target: [f64; NUM_JOINTS],
}

/// A realtime episode's inputs and how it ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RealtimeHeader {
    /// quadsim version that wrote it.
    pub quadsim_version: String,
    /// The episode.
    pub spec: EpisodeSpec,
    /// Sim config.
    pub sim: SimConfig,
    /// The robot's URDF text.
    pub robot_urdf: String,
    /// Where the robot came from.
    pub robot_source: String,
    /// The pacing rate (Hz).
    pub rate_hz: f64,
    /// How the server waited (`event`, `futex:50`, …).
    pub wait_mode: String,
    /// The scheduling in force (one line).
    pub scheduling: String,
    /// Final state hash of the recorded run.
    pub state_hash: u64,
}

/// A whole realtime trace.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RealtimeTrace {
    /// Inputs and identity.
    pub header: RealtimeHeader,
    /// Every step, in order.
    pub steps: Vec<RealtimeStep>,
    /// The episode's result.
    pub result: EpisodeResult,
}

impl RealtimeTrace {
    /// The deadline misses in it: steps whose targets were not their own action.
    pub fn misses(&self) -> usize {
        self.steps
            .iter()
            .filter(|s| s.applied != Applied::Own)
            .count()
    }
}

/// Why a realtime trace could not be written.
#[derive(Debug, thiserror::Error)]
pub enum TraceWriteError {
    /// The payload could not be encoded.
    #[error("{file}: cannot encode the realtime trace: {source}")]
    Encode {
        /// The file.
        file: PathBuf,
        /// bincode's reason.
        source: bincode::error::EncodeError,
    },
    /// The file could not be written.
    #[error("{file}: cannot write the realtime trace: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS's error.
        source: std::io::Error,
    },
}

/// The container bytes of `trace` (see the module docs for the layout).
pub fn encode(trace: &RealtimeTrace, file: &Path) -> Result<Vec<u8>, TraceWriteError> {
    let payload =
        bincode::serde::encode_to_vec(trace, bincode::config::standard()).map_err(|source| {
            TraceWriteError::Encode {
                file: file.to_path_buf(),
                source,
            }
        })?;
    let mut out = Vec::with_capacity(28 + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&shared_types::hash::of_bytes(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Writes `trace` to `file` (through a temporary file renamed over it, so a reader never sees
/// half a trace).
pub fn save(trace: &RealtimeTrace, file: &Path) -> Result<(), TraceWriteError> {
    let bytes = encode(trace, file)?;
    let io = |source| TraceWriteError::Io {
        file: file.to_path_buf(),
        source,
    };
    let tmp = file.with_extension("trace.partial");
    std::fs::write(&tmp, &bytes).map_err(io)?;
    std::fs::rename(&tmp, file).map_err(io)
}
