//! Instructions per control step, counted by valgrind's callgrind: the noise-free figure of a
//! step's cost on a shared machine.
//!
//! Method: run the same benchmark for two step counts under callgrind and divide
//! the difference of the instruction totals by the difference of the step counts, so that
//! process start-up, URDF parsing and world building cancel. Each terrain runs in its own child
//! (`sim-server bench --only TERRAIN --steps N`), so flat and rough are reported apart; their
//! mean is the figure of record (3.09 M for the v1 physics).

use serde::Serialize;
use shared_types::scenario::Terrain;
use std::path::Path;
use std::process::Command;

/// Why the count could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum CallgrindError {
    /// valgrind is not installed (or not on PATH).
    #[error("valgrind is not on PATH (apt-get install valgrind): {0}")]
    NoValgrind(#[source] std::io::Error),
    /// The child under valgrind failed.
    #[error("`{command}` failed: {stderr}")]
    Child {
        /// The command line that ran.
        command: String,
        /// What it wrote to stderr.
        stderr: String,
    },
    /// valgrind's summary line was missing.
    #[error("no 'Collected : N' line in callgrind's output of `{command}`")]
    NoCount {
        /// The command line that ran.
        command: String,
    },
    /// The step counts cannot be subtracted.
    #[error("--callgrind-steps {0},{1}: the second count must be larger than the first")]
    BadSteps(u64, u64),
}

/// Instructions per control step on each benchmark terrain.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InstructionsPerStep {
    /// Flat ground.
    pub flat: f64,
    /// The 0.104 m heightfield.
    pub rough: f64,
    /// Their mean, the figure of record.
    pub mean: f64,
    /// The two step counts subtracted.
    pub steps: [u64; 2],
}

/// Whether valgrind can be run.
pub fn available() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Total instructions of `exe [--config CONFIG] bench --only TERRAIN --steps STEPS` under
/// callgrind. The profile goes to a temporary file, removed afterwards.
pub fn count(
    exe: &Path,
    config: Option<&Path>,
    terrain: Terrain,
    steps: u64,
) -> Result<u64, CallgrindError> {
    let out = std::env::temp_dir().join(format!(
        "quadsim-callgrind-{}-{}-{steps}.out",
        std::process::id(),
        terrain.to_string().replace([':', '.'], "_")
    ));
    let mut cmd = Command::new("valgrind");
    cmd.arg("--tool=callgrind")
        .arg("--dump-instr=no")
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(exe);
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    cmd.args(["bench", "--only", &terrain.to_string(), "--steps"])
        .arg(steps.to_string());
    let command = format!("{cmd:?}");
    let result = cmd.output();
    remove(&out);
    let output = result.map_err(CallgrindError::NoValgrind)?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() {
        return Err(CallgrindError::Child {
            command,
            stderr: stderr.into_owned(),
        });
    }
    collected(&stderr).ok_or(CallgrindError::NoCount { command })
}

/// Instructions per step on both terrains: `(count(hi) − count(lo)) / (hi − lo)`.
pub fn per_step(
    exe: &Path,
    config: Option<&Path>,
    [lo, hi]: [u64; 2],
) -> Result<InstructionsPerStep, CallgrindError> {
    if hi <= lo {
        return Err(CallgrindError::BadSteps(lo, hi));
    }
    let mut per = [0.0; 2];
    for (slot, terrain) in per.iter_mut().zip(crate::bench::TERRAINS) {
        let a = count(exe, config, terrain, lo)?;
        let b = count(exe, config, terrain, hi)?;
        *slot = (b as f64 - a as f64) / (hi - lo) as f64;
    }
    Ok(InstructionsPerStep {
        flat: per[0],
        rough: per[1],
        mean: 0.5 * (per[0] + per[1]),
        steps: [lo, hi],
    })
}

/// The total of valgrind's `==PID== Collected : N` line.
fn collected(stderr: &str) -> Option<u64> {
    stderr.lines().find_map(|l| {
        let (_, n) = l.split_once("Collected :")?;
        n.trim().parse().ok()
    })
}

fn remove(path: &Path) {
    // callgrind may append the pid or a part number; nothing else matches this prefix.
    let _ = std::fs::remove_file(path);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_collected_line() {
        let err = "==20003== Events    : Ir\n==20003== Collected : 657701853\n==20003==\n";
        assert_eq!(collected(err), Some(657_701_853));
        assert_eq!(collected("nothing"), None);
    }
}
