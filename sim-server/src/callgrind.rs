//! Instructions per control step, counted by valgrind's callgrind: the noise-free figure of a
//! step's cost on a shared machine.
//!
//! Method: run the same benchmark for two step counts under callgrind and divide
//! the difference of the instruction totals by the difference of the step counts, so that
//! process start-up, URDF parsing and world building cancel. Each terrain runs in its own child
//! (`sim-server bench --only TERRAIN --steps N`), so flat and rough are reported apart; their
//! mean is the figure of record (3.09 M for the v1 physics).

use serde::{Deserialize, Serialize};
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
    /// The reference file could not be read or written.
    #[error("reference {path}: {source}")]
    ReferenceIo {
        /// The reference file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The reference file is not a reference.
    #[error("reference {path}: {source}")]
    ReferenceParse {
        /// The reference file.
        path: String,
        /// Where and why parsing failed.
        #[source]
        source: serde_json::Error,
    },
    /// The reference holds no figure for this build's profile.
    #[error(
        "reference {path} holds no `{profile}` entry: record one with --update-reference \
         from a {profile} build"
    )]
    NoReference {
        /// The reference file.
        path: String,
        /// This build's profile.
        profile: &'static str,
    },
    /// The reference was counted with other step counts, so the two do not compare.
    #[error(
        "reference {path} was counted over {reference:?} steps, this run over {measured:?}: \
         rerun with --callgrind-steps {},{}", reference[0], reference[1]
    )]
    OtherSteps {
        /// The reference file.
        path: String,
        /// The reference's step counts.
        reference: [u64; 2],
        /// This run's step counts.
        measured: [u64; 2],
    },
    /// A step costs more than the reference allows.
    #[error(
        "instructions per control step grew: mean {:.4} M against the reference's {:.4} M \
         ({path}, {profile} build), ratio {ratio:.4} > {max_ratio:.4}",
        measured / 1e6, reference / 1e6
    )]
    Grew {
        /// The reference file.
        path: String,
        /// This build's profile.
        profile: &'static str,
        /// This run's mean (instructions per step).
        measured: f64,
        /// The reference's mean.
        reference: f64,
        /// measured / reference.
        ratio: f64,
        /// The largest ratio allowed.
        max_ratio: f64,
    },
}

/// The build profile a count belongs to: unoptimised workspace crates (`dev`, what `cargo
/// test` builds and CI checks) and `release` cost different instructions for the same step.
pub const PROFILE: &str = if cfg!(debug_assertions) {
    "dev"
} else {
    "release"
};

/// The committed instruction counts, one entry per build profile.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// The `dev` (test) build's figure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dev: Option<InstructionsPerStep>,
    /// The `release` build's figure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release: Option<InstructionsPerStep>,
}

impl Reference {
    /// Reads a reference file; a missing file reads as an empty reference.
    pub fn read(path: &Path) -> Result<Self, CallgrindError> {
        let shown = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(text) => {
                serde_json::from_str(&text).map_err(|source| CallgrindError::ReferenceParse {
                    path: shown,
                    source,
                })
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self::default()),
            Err(source) => Err(CallgrindError::ReferenceIo {
                path: shown,
                source,
            }),
        }
    }

    /// Writes the reference (pretty JSON, one trailing newline).
    pub fn write(&self, path: &Path) -> Result<(), CallgrindError> {
        let text = serde_json::to_string_pretty(self).expect("plain numbers serialize") + "\n";
        std::fs::write(path, text).map_err(|source| CallgrindError::ReferenceIo {
            path: path.display().to_string(),
            source,
        })
    }

    /// The entry of `profile`.
    pub fn entry_mut(&mut self, profile: &str) -> &mut Option<InstructionsPerStep> {
        if profile == "dev" {
            &mut self.dev
        } else {
            &mut self.release
        }
    }
}

/// A measured count beside its reference.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Checked {
    /// The reference's mean (instructions per step).
    pub reference: f64,
    /// measured / reference.
    pub ratio: f64,
}

/// Holds `measured` to the `profile` entry of the reference at `path`: at most `max_growth`
/// (a fraction: 0.03 = 3 %) more instructions per step, on the mean of flat and rough.
pub fn check(
    measured: &InstructionsPerStep,
    reference: &Reference,
    path: &Path,
    profile: &'static str,
    max_growth: f64,
) -> Result<Checked, CallgrindError> {
    let shown = path.display().to_string();
    let entry = match profile {
        "dev" => reference.dev.as_ref(),
        _ => reference.release.as_ref(),
    };
    let entry = entry.ok_or_else(|| CallgrindError::NoReference {
        path: shown.clone(),
        profile,
    })?;
    if entry.steps != measured.steps {
        return Err(CallgrindError::OtherSteps {
            path: shown,
            reference: entry.steps,
            measured: measured.steps,
        });
    }
    let ratio = measured.mean / entry.mean;
    let max_ratio = 1.0 + max_growth;
    if ratio > max_ratio {
        return Err(CallgrindError::Grew {
            path: shown,
            profile,
            measured: measured.mean,
            reference: entry.mean,
            ratio,
            max_ratio,
        });
    }
    Ok(Checked {
        reference: entry.mean,
        ratio,
    })
}

/// Instructions per control step on each benchmark terrain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

    fn counts(mean: f64) -> InstructionsPerStep {
        InstructionsPerStep {
            flat: mean,
            rough: mean,
            mean,
            steps: [100, 300],
        }
    }

    #[test]
    fn check_allows_the_growth_and_refuses_more() {
        let reference = Reference {
            dev: Some(counts(1.0e6)),
            release: None,
        };
        let path = Path::new("ref.json");
        let ok = check(&counts(1.029e6), &reference, path, "dev", 0.03).unwrap();
        assert!((ok.ratio - 1.029).abs() < 1e-12);
        assert!(check(&counts(0.5e6), &reference, path, "dev", 0.03).is_ok());
        let err = check(&counts(1.031e6), &reference, path, "dev", 0.03).unwrap_err();
        assert!(matches!(err, CallgrindError::Grew { .. }), "{err}");
        assert!(err.to_string().contains("ratio 1.0310 > 1.0300"), "{err}");
        let err = check(&counts(1.0e6), &reference, path, "release", 0.03).unwrap_err();
        assert!(matches!(
            err,
            CallgrindError::NoReference {
                profile: "release",
                ..
            }
        ));
        let mut other = counts(1.0e6);
        other.steps = [50, 150];
        let err = check(&other, &reference, path, "dev", 0.03).unwrap_err();
        assert!(
            err.to_string().contains("--callgrind-steps 100,300"),
            "{err}"
        );
    }

    #[test]
    fn reference_round_trips_and_refuses_unknown_fields() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.json");
        assert_eq!(Reference::read(&path).unwrap(), Reference::default());
        let mut r = Reference::default();
        *r.entry_mut("release") = Some(counts(1.2e6));
        r.write(&path).unwrap();
        assert_eq!(Reference::read(&path).unwrap(), r);
        std::fs::write(&path, r#"{"dev": null, "debug": {}}"#).unwrap();
        let err = Reference::read(&path).unwrap_err();
        assert!(err.to_string().contains("unknown field `debug`"), "{err}");
    }
}
