//! Replaying realtime traces (written by `sim-server serve --mode realtime --trace DIR`, format
//! in [`sim_server::rt_trace`]): the recorded targets of every step are fed to the sim through
//! the one episode loop, with no clock and no policy, and every sample and the final state
//! hash are compared bit for bit. The deadline misses are what the trace says they were.

use crate::container::{self, ContainerError, Kind};
use crate::trace::{bits_equal, ReplayError, ReplayReport};
use shared_types::episode::{run_episode, EpisodeView, PolicyEndpoint};
use shared_types::robot::RobotDescription;
use shared_types::sample::SensorSample;
use shared_types::NUM_JOINTS;
use sim_server::rt_trace::{Applied, RealtimeStep, RealtimeTrace, FORMAT_VERSION, MAGIC};
use sim_server::Sim;
use std::io::Read;
use std::path::Path;

/// Realtime trace files.
pub const RT_TRACE: Kind = Kind {
    magic: MAGIC,
    version: FORMAT_VERSION,
    name: "realtime trace",
    max_bytes: 4 << 30,
};

/// Whether `path` starts with the realtime trace magic (an unreadable file is not one: the
/// lockstep reader then names what is wrong with it).
pub fn is_realtime(path: &Path) -> bool {
    // Only a regular file is opened here: a FIFO would block the open, and the lockstep
    // loader that gets everything else refuses it with its reason.
    if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) {
        return false;
    }
    let mut magic = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|()| magic == MAGIC)
}

/// Loads a realtime trace, refusing a truncated, altered, foreign or other-version file.
pub fn load(path: &Path) -> Result<RealtimeTrace, ContainerError> {
    container::load(RT_TRACE, path)
}

/// A run of consecutive deadline misses with the same outcome.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MissRun {
    /// First step of the run.
    pub first: u64,
    /// Last step of the run.
    pub last: u64,
    /// What the servos got (held from a step, or the standing pose).
    pub applied: Applied,
}

/// The outcome of a realtime replay.
#[derive(Clone, Debug, PartialEq)]
pub struct RealtimeReplay {
    /// The comparison, as for a lockstep trace (a step's sample is compared; its targets are
    /// the trace's own).
    pub report: ReplayReport,
    /// The deadline misses replayed, as runs.
    pub misses: Vec<MissRun>,
}

impl RealtimeReplay {
    /// Whether the re-run is bit-identical.
    pub fn identical(&self) -> bool {
        self.report.identical()
    }

    /// Deadline misses replayed.
    pub fn miss_count(&self) -> u64 {
        self.misses.iter().map(|r| r.last - r.first + 1).sum()
    }
}

/// The recorded targets as a policy endpoint: step k gets step k's targets, whatever arrives.
struct Recorded<'a> {
    steps: &'a [RealtimeStep],
    k: usize,
    first_divergence: Option<usize>,
}

/// The trace ended before the episode did.
#[derive(Debug, thiserror::Error)]
#[error("the trace has {steps} steps but the re-run episode asked for step {step}")]
struct TooShort {
    steps: usize,
    step: u64,
}

impl PolicyEndpoint<Sim> for Recorded<'_> {
    type Error = TooShort;

    fn begin(&mut self, _episode: &EpisodeView<'_, Sim>) -> Result<(), TooShort> {
        Ok(())
    }

    fn act(
        &mut self,
        sample: &SensorSample,
        _episode: &EpisodeView<'_, Sim>,
    ) -> Result<[f64; NUM_JOINTS], TooShort> {
        let Some(step) = self.steps.get(self.k) else {
            return Err(TooShort {
                steps: self.steps.len(),
                step: sample.step,
            });
        };
        if !bits_equal(&step.sample, sample) && self.first_divergence.is_none() {
            self.first_divergence = Some(self.k);
        }
        self.k += 1;
        Ok(step.q_target)
    }

    fn finish(
        &mut self,
        _episode: &EpisodeView<'_, Sim>,
        _result: &shared_types::episode::EpisodeResult,
    ) -> Result<(), TooShort> {
        Ok(())
    }
}

/// The misses of `steps`, grouped into runs of the same outcome.
pub fn miss_runs(steps: &[RealtimeStep]) -> Vec<MissRun> {
    let mut runs: Vec<MissRun> = Vec::new();
    for s in steps {
        if s.applied == Applied::Own {
            continue;
        }
        let k = s.sample.step;
        match runs.last_mut() {
            Some(r) if r.last + 1 == k && r.applied == s.applied => r.last = k,
            _ => runs.push(MissRun {
                first: k,
                last: k,
                applied: s.applied,
            }),
        }
    }
    runs
}

/// The sim a realtime trace's header describes (its robot and config).
pub fn rebuild(trace: &RealtimeTrace, file: &str) -> Result<Sim, ReplayError> {
    let h = &trace.header;
    let inputs = |what, message: String| ReplayError::Inputs {
        file: file.to_string(),
        what,
        message,
    };
    let robot = RobotDescription::from_urdf_str(&h.robot_urdf, &h.robot_source)
        .map_err(|e| inputs("robot", e.to_string()))?;
    Sim::new(robot, h.sim.clone()).map_err(|e| inputs("sim config", e.to_string()))
}

/// Re-runs a realtime trace's episode from its recorded targets and compares it.
pub fn replay(trace: &RealtimeTrace, file: &str) -> Result<RealtimeReplay, ReplayError> {
    let h = &trace.header;
    let inputs = |what, message: String| ReplayError::Inputs {
        file: file.to_string(),
        what,
        message,
    };
    let mut sim = rebuild(trace, file)?;
    let mut recorded = Recorded {
        steps: &trace.steps,
        k: 0,
        first_divergence: None,
    };
    let result = run_episode(&mut sim, &mut recorded, &h.spec, |_, _| {})
        .map_err(|e| inputs("steps", e.to_string()))?;
    Ok(RealtimeReplay {
        report: ReplayReport::new(
            h.state_hash,
            result.state_hash,
            trace.steps.len(),
            recorded.k,
            recorded.first_divergence,
            &h.quadsim_version,
        ),
        misses: miss_runs(&trace.steps),
    })
}

/// The replay in lines: the pacing, the outcome with both hashes (as for a lockstep trace),
/// then the misses replayed.
pub fn describe(r: &RealtimeReplay, trace: &RealtimeTrace) -> String {
    let mut s = format!(
        "realtime trace at {} Hz (wait {}, {}), replayed without a clock: {}\n{} deadline misses replayed",
        trace.header.rate_hz,
        trace.header.wait_mode,
        trace.header.scheduling,
        crate::trace::describe(&r.report),
        r.miss_count(),
    );
    if !r.misses.is_empty() {
        s.push(':');
    }
    for m in &r.misses {
        let what = match m.applied {
            Applied::Held { from } => format!("held the action of step {from}"),
            Applied::Stand => "the standing pose".to_string(),
            Applied::Own => "own action".to_string(),
        };
        if m.first == m.last {
            s += &format!("\n  step {}: {what}", m.first);
        } else {
            s += &format!("\n  steps {}–{}: {what}", m.first, m.last);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(k: u64, applied: Applied) -> RealtimeStep {
        RealtimeStep {
            sample: SensorSample {
                step: k,
                ..SensorSample::default()
            },
            applied,
            q_target: [0.0; NUM_JOINTS],
        }
    }

    #[test]
    fn misses_group_into_runs_by_outcome() {
        let steps = [
            step(0, Applied::Stand),
            step(1, Applied::Own),
            step(2, Applied::Held { from: 1 }),
            step(3, Applied::Held { from: 1 }),
            step(4, Applied::Stand),
            step(5, Applied::Own),
            step(6, Applied::Held { from: 5 }),
        ];
        let runs = miss_runs(&steps);
        assert_eq!(
            runs,
            vec![
                MissRun {
                    first: 0,
                    last: 0,
                    applied: Applied::Stand
                },
                MissRun {
                    first: 2,
                    last: 3,
                    applied: Applied::Held { from: 1 }
                },
                MissRun {
                    first: 4,
                    last: 4,
                    applied: Applied::Stand
                },
                MissRun {
                    first: 6,
                    last: 6,
                    applied: Applied::Held { from: 5 }
                },
            ]
        );
    }
}
