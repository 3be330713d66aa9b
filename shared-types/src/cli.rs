//! The command-line arguments every quadsim binary shares (`--urdf`, `--config`), and what
//! they load. Behind the `cli` feature: only the binaries need clap.

use std::ffi::OsString;
use std::path::PathBuf;

use crate::config::{ConfigError, SimConfig};
use crate::robot::{RobotDescription, UrdfError};
use crate::scenario::DynamicsRandomization;

/// Largest URDF file read (a robot description, not a mesh).
const MAX_URDF_BYTES: u64 = 16 << 20;

/// A quadsim binary's command line: the [`CommonArgs`] and one of its subcommands `C`.
#[derive(clap::Parser, Debug)]
#[command(version)]
pub struct Cli<C: clap::Subcommand> {
    /// `--urdf`, `--config`.
    #[command(flatten)]
    pub common: CommonArgs,
    /// What to do.
    #[command(subcommand)]
    pub command: C,
}

impl<C: clap::Subcommand> Cli<C> {
    /// Parses this process's arguments as the binary `name` (`about` heads its `--help`); on
    /// bad input prints clap's message and exits with status 2.
    pub fn parse_as(name: &'static str, about: &'static str) -> Self {
        use clap::{CommandFactory, FromArgMatches};
        let matches = Self::command()
            .name(name)
            .bin_name(name)
            .about(about)
            .get_matches();
        Self::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
    }
}

/// `--urdf FILE` and `--config FILE`, global to every subcommand.
#[derive(clap::Args, Clone, Debug, Default, PartialEq, Eq)]
pub struct CommonArgs {
    /// Robot URDF file (default: the bundled quadsim_minimal robot).
    #[arg(long, global = true)]
    pub urdf: Option<PathBuf>,
    /// Simulation config, JSON (default: built-in; unknown fields are refused).
    #[arg(long, global = true)]
    pub config: Option<PathBuf>,
}

impl CommonArgs {
    /// The robot: `--urdf`'s, or the bundled one.
    pub fn robot(&self) -> Result<RobotDescription, UrdfError> {
        RobotDescription::load(self.urdf.as_deref())
    }

    /// The simulation config: `--config`'s, or the built-in one.
    pub fn sim_config(&self) -> Result<SimConfig, ConfigError> {
        SimConfig::load(self.config.as_deref())
    }

    /// The robot's URDF text, as stored in traces: the file's, or the bundled robot's. An
    /// error names the file.
    pub fn robot_urdf_text(&self) -> std::io::Result<String> {
        match &self.urdf {
            Some(p) => crate::fs::read_limited(p, MAX_URDF_BYTES)
                .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", p.display()))),
            None => Ok(crate::robot::BUNDLED_URDF.to_string()),
        }
    }

    /// The same arguments for a child process (a sim-server or policy-runtime started by
    /// this one), so that every process of a run loads the same robot and config.
    pub fn child_args(&self) -> Vec<OsString> {
        let mut a = Vec::new();
        if let Some(u) = &self.urdf {
            a.push("--urdf".into());
            a.push(u.clone().into_os_string());
        }
        if let Some(c) = &self.config {
            a.push("--config".into());
            a.push(c.clone().into_os_string());
        }
        a
    }
}

/// Longest accepted timeout: one day. A wait longer than that is a hang by another name, and
/// `Duration::from_secs_f64` panics on values past `u64::MAX` seconds.
pub const MAX_TIMEOUT_S: f64 = 86_400.0;

/// Most control steps one episode may be asked for: 10⁷ (a day of simulated time at 100 Hz;
/// the paper's longest episodes are 50 000 steps).
pub const MAX_EPISODE_STEPS: u64 = 10_000_000;

/// Longest simulated time accepted in seconds: one day.
pub const MAX_SIM_SECONDS: f64 = 86_400.0;

/// A number on the command line that parsed but is out of its range.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{flag} {value}: out of range; must be {range}")]
pub struct RangeError {
    /// The flag.
    pub flag: &'static str,
    /// The value given.
    pub value: String,
    /// The accepted range, in words.
    pub range: String,
}

/// `seconds` of `flag` as a timeout: finite, above 0 and at most [`MAX_TIMEOUT_S`].
pub fn timeout(flag: &'static str, seconds: f64) -> Result<std::time::Duration, RangeError> {
    seconds_in(flag, seconds, MAX_TIMEOUT_S).map(std::time::Duration::from_secs_f64)
}

/// `seconds` of `flag`: finite, above 0 and at most `max`.
pub fn seconds_in(flag: &'static str, seconds: f64, max: f64) -> Result<f64, RangeError> {
    if seconds.is_finite() && seconds > 0.0 && seconds <= max {
        Ok(seconds)
    } else {
        Err(RangeError {
            flag,
            value: format!("{seconds:?}"),
            range: format!("> 0 and at most {max} s"),
        })
    }
}

/// `steps` of `flag` as an episode length: 1 to [`MAX_EPISODE_STEPS`]. `--steps 0` is refused
/// everywhere: an episode of no steps has nothing to report.
pub fn episode_steps(flag: &'static str, steps: u64) -> Result<u64, RangeError> {
    if (1..=MAX_EPISODE_STEPS).contains(&steps) {
        Ok(steps)
    } else {
        Err(RangeError {
            flag,
            value: steps.to_string(),
            range: format!("from 1 to {MAX_EPISODE_STEPS} steps"),
        })
    }
}

/// `--friction-range LOW,HIGH`: the range randomized ground friction is drawn from, checked
/// as [`DynamicsRandomization::validate`] checks it.
///
/// ```
/// use shared_types::cli::FrictionRange;
/// let r: FrictionRange = "0.8,1.5".parse().unwrap();
/// assert_eq!(r.dynamics().friction_range, [0.8, 1.5]);
/// assert!("1.5,0.8".parse::<FrictionRange>().unwrap_err().contains("low ≤ high"));
/// assert!("0.8".parse::<FrictionRange>().unwrap_err().contains("LOW,HIGH"));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionRange(pub [f64; 2]);

impl FrictionRange {
    /// The default randomization (masses ×[0.8, 1.2]) with this friction range.
    pub fn dynamics(self) -> DynamicsRandomization {
        DynamicsRandomization {
            friction_range: self.0,
            ..DynamicsRandomization::default()
        }
    }
}

impl std::str::FromStr for FrictionRange {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let number = |t: &str| {
            t.trim()
                .parse::<f64>()
                .map_err(|e| format!("{s:?}: {t:?} is not a number ({e})"))
        };
        let range = match s.split(',').collect::<Vec<_>>()[..] {
            [lo, hi] => FrictionRange([number(lo)?, number(hi)?]),
            _ => return Err(format!("{s:?}: two numbers LOW,HIGH are needed")),
        };
        range
            .dynamics()
            .validate()
            .map_err(|(_, value, rule)| format!("{value}: {rule}"))?;
        Ok(range)
    }
}

impl std::fmt::Display for FrictionRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{}", self.0[0], self.0[1])
    }
}

/// The end of a binary's `main`: success exits 0; an error is printed with its causes on one
/// line ([`crate::fs::error_chain`], each cause once: `Error: loading the config: c.json: cannot
/// read: No such file or directory`) and exits 1.
pub fn exit_code<E>(result: Result<(), E>) -> std::process::ExitCode
where
    E: std::ops::Deref<Target = dyn std::error::Error + Send + Sync + 'static>,
{
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {}", crate::fs::error_chain(&*e));
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod range_tests {
    use super::*;

    /// A cause named in its error's message is printed once; one not named is appended.
    #[test]
    fn an_error_chain_names_each_cause_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("no such file")]
        struct Io;
        #[derive(Debug, thiserror::Error)]
        #[error("plan.json: {source}")]
        struct Parse {
            #[source]
            source: Io,
        }
        #[derive(Debug, thiserror::Error)]
        #[error("loading the study")]
        struct Load {
            #[source]
            source: Parse,
        }
        let e = Load {
            source: Parse { source: Io },
        };
        assert_eq!(
            crate::fs::error_chain(&e),
            "loading the study: plan.json: no such file"
        );
        assert_eq!(crate::fs::error_chain(&Io), "no such file");
        // A cause's words elsewhere in the message do not hide it.
        #[derive(Debug, thiserror::Error)]
        #[error("no such file in the list: retrying")]
        struct Retry {
            #[source]
            source: Io,
        }
        assert_eq!(
            crate::fs::error_chain(&Retry { source: Io }),
            "no such file in the list: retrying: no such file"
        );
    }

    #[test]
    fn huge_timeouts_and_step_counts_are_range_errors_not_panics() {
        for bad in [
            1e300,
            f64::INFINITY,
            f64::NAN,
            0.0,
            -1.0,
            MAX_TIMEOUT_S * 2.0,
        ] {
            let e = timeout("--peer-timeout-s", bad).unwrap_err();
            assert!(e.to_string().contains("at most 86400 s"), "{e}");
        }
        assert_eq!(
            timeout("--x", 2.5).unwrap(),
            std::time::Duration::from_millis(2500)
        );
        assert!(episode_steps("--steps", 0).is_err());
        assert!(episode_steps("--steps", u64::MAX)
            .unwrap_err()
            .to_string()
            .contains("from 1 to 10000000"));
        assert_eq!(episode_steps("--steps", 1000), Ok(1000));
        assert!(seconds_in("--seconds", 1e300, MAX_SIM_SECONDS).is_err());
    }
}
