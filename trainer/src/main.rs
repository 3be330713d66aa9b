//! `trainer`: rollouts, training and the paper's evaluations.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use policy_runtime::{Controller, PolicyFile};
use shared_types::config::SimConfig;
use shared_types::kinematics::RobotKinematics;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::{Scenario, Terrain};
use sim_server::Sim;
use std::path::PathBuf;
use trainer::rollout::{run_episode, EpisodeSpec};

#[derive(Parser)]
#[command(
    name = "trainer",
    version,
    about = "quadsim's ARS trainer, rollouts and evaluations"
)]
struct Cli {
    /// Robot URDF file (default: the bundled quadsim_minimal robot).
    #[arg(long, global = true)]
    urdf: Option<PathBuf>,
    /// Simulation config, JSON (default: built-in; unknown fields are refused).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode of a policy and print what it did.
    Rollout {
        /// `zero` (θ = 0: the open-loop Bezier gait) or a policy file.
        #[arg(long, default_value = "zero")]
        policy: String,
        /// Observation space of the zero policy (a file carries its own).
        #[arg(long)]
        obs: Option<ObservationSpace>,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Control steps (100 per second).
        #[arg(long, default_value_t = 1000)]
        steps: u64,
        /// flat, slope, rough:HEIGHT_M or incline:DEG.
        #[arg(long, default_value = "flat")]
        terrain: Terrain,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

/// Loads `zero` or a policy file, checking the requested observation space against it.
fn load_policy(spec: &str, obs: Option<ObservationSpace>) -> Result<PolicyFile> {
    if spec == "zero" {
        return Ok(PolicyFile::zero(
            obs.unwrap_or(ObservationSpace::ImuContacts),
            Default::default(),
        ));
    }
    let path = PathBuf::from(spec);
    let file = PolicyFile::load(&path)?;
    if let Some(want) = obs {
        if want != file.observation_space {
            bail!(
                "{spec}: the policy uses observation space {} but --obs {want} was asked for",
                file.observation_space
            );
        }
    }
    Ok(file)
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let desc = RobotDescription::load(cli.urdf.as_deref()).context("loading the robot")?;
    let cfg = SimConfig::load(cli.config.as_deref()).context("loading the config")?;
    match cli.command {
        Command::Rollout {
            policy,
            obs,
            seed,
            steps,
            terrain,
            json,
        } => {
            let file = load_policy(&policy, obs)?;
            let kin = RobotKinematics::from_description(&desc);
            let mut controller =
                Controller::new(&kin, file.to_policy(&policy)?, file.gait, cfg.control_dt_s)?;
            let mut sim = Sim::new(desc, cfg)?;
            let spec = EpisodeSpec {
                scenario: Scenario::on(terrain),
                seed,
                horizon_steps: steps,
                stop_at_distance_m: None,
            };
            let r = run_episode(&mut sim, &mut controller, &spec, |_, _| {})?;
            if json {
                println!("{}", r.to_json());
            } else {
                println!(
                    "{policy} ({}) on {terrain}, seed {seed}: {} steps, {:.3} m forward, {:.3} m sideways, fallen {}, return/step {:.4}, state hash {}",
                    file.observation_space,
                    r.steps,
                    r.distance_m,
                    r.lateral_m,
                    r.fallen,
                    r.return_per_step,
                    shared_types::hash::hex(r.state_hash)
                );
            }
        }
    }
    Ok(())
}
