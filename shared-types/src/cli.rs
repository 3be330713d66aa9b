//! The command-line arguments every quadsim binary shares (`--urdf`, `--config`), and what
//! they load. Behind the `cli` feature: only the binaries need clap.

use std::ffi::OsString;
use std::path::PathBuf;

use crate::config::{ConfigError, SimConfig};
use crate::robot::{RobotDescription, UrdfError};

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
            Some(p) => crate::config::read_limited(p, MAX_URDF_BYTES)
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
