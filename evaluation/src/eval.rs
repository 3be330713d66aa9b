//! The paper's evaluations (§V) as reproducible, shardable batches of independent episodes.
//!
//! | experiment | paper | episode |
//! | --- | --- | --- |
//! | `survival` | Table III, Fig. 5 | 0.104 m heightfield, a new terrain per episode; ends at 100 m (alive), at `max_steps` (alive) or at a fall (dead) |
//! | `adapt` | Fig. 6 | the same on 0.128 m |
//! | `flat` | Fig. 7 | flat ground; roll and pitch every step |
//! | `push` | Figs. 8–9 | flat ground, a 0.5 kg ball at 3.5 m/s along +y at the base; roll/pitch around the impact |
//! | `slope` | Table IV | the slope course; ends at 3 m (alive), `max_steps` (alive) or a fall (dead); dynamics randomized per episode so episodes differ |
//! | `sweep` | ours | episode `i` on the rough terrain of height `SWEEP_HEIGHTS_M[i % 6]` (0 … 0.128 m); survival and distance per height |
//!
//! Episode `i` of a run has seed `derive(base, [i])` and is recorded by its inputs (policy hash,
//! scenario, seed, config hash) in `episodes.jsonl`. Episodes are independent, so `--shard k/n`
//! runs those with `i ≡ k (mod n)` and [`merge`] joins shards into exactly the report an
//! unsharded run gives.

use crate::table::{SurvivalBin, SurvivalTable, TableError};
use policy_runtime::PolicyFile;
use rand::RngExt;
use rollouts::pool::{PoolError, Record, RolloutBackend, RolloutTask};
use rollouts::rollout::{EpisodeResult, EpisodeSpec};
use rollouts::trace::{self, Trace, TraceHeader};
use serde::{Deserialize, Serialize};
use shared_types::config::SimConfig;
use shared_types::fs::{FileError, FileOp};
use shared_types::scenario::{BallLaunch, DynamicsRandomization, Scenario, Terrain};
use shared_types::seed::{self, Stream};
use std::path::Path;
use std::sync::Arc;

/// The experiments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Experiment {
    /// Table III / Fig. 5.
    Survival,
    /// Fig. 6.
    Adapt,
    /// Fig. 7.
    Flat,
    /// Figs. 8–9.
    Push,
    /// Table IV.
    Slope,
    /// Beyond the paper: survival and distance against terrain height ([`SWEEP_HEIGHTS_M`]).
    Sweep,
}

/// Terrain heights of the sweep (m): flat to the adaptability test's 0.128 m, with the
/// training height 0.104 m among them. Episode `i` runs on `SWEEP_HEIGHTS_M[i % 6]`.
pub const SWEEP_HEIGHTS_M: [f64; 6] = [0.0, 0.032, 0.064, 0.08, 0.104, 0.128];

impl Experiment {
    /// Every experiment, in the paper's order.
    pub const ALL: [Experiment; 6] = [
        Experiment::Survival,
        Experiment::Adapt,
        Experiment::Flat,
        Experiment::Push,
        Experiment::Slope,
        Experiment::Sweep,
    ];

    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Survival => "survival",
            Experiment::Adapt => "adapt",
            Experiment::Flat => "flat",
            Experiment::Push => "push",
            Experiment::Slope => "slope",
            Experiment::Sweep => "sweep",
        }
    }

    /// Default episode count (slope: the paper's 50; survival/adapt: 20 of the paper's 1000, to
    /// fit a workstation; flat and push: 1, they are deterministic on nominal dynamics).
    pub fn default_episodes(self) -> u64 {
        match self {
            Experiment::Survival | Experiment::Adapt => 20,
            Experiment::Flat | Experiment::Push => 1,
            Experiment::Slope => 50,
            Experiment::Sweep => 6 * 8,
        }
    }

    /// Default step limit (seconds at the default `control_dt_s`, 0.01 s): the paper's 50 000
    /// for survival/adapt; 6 000 (60 s) for the 3 m slope course, which an episode that has
    /// not finished by then will not finish; 1 000 (10 s) for flat and 800 (8 s, impact at
    /// 3.1 s) for push.
    pub fn default_max_steps(self) -> u64 {
        match self {
            Experiment::Survival | Experiment::Adapt => 50_000,
            Experiment::Flat => 1_000,
            Experiment::Push => 800,
            Experiment::Slope => 6_000,
            Experiment::Sweep => 3_000,
        }
    }

    /// Distance-bin edges of the experiment's table, if it has one (m).
    pub fn bin_edges(self) -> Option<&'static [f64]> {
        match self {
            Experiment::Survival | Experiment::Adapt => Some(&[5.0, 90.0]),
            Experiment::Slope => Some(&[1.0, 2.0]),
            Experiment::Flat | Experiment::Push | Experiment::Sweep => None,
        }
    }

    /// The episode with index `i` of a run with base seed `base`, on the experiment's own
    /// terrain.
    pub fn episode(self, base: u64, i: u64, max_steps: u64) -> EpisodeSpec {
        self.episode_on(base, i, max_steps, None, None)
    }

    /// Whether `terrain` may replace this experiment's own: survival takes any terrain with a
    /// height (rough, blocks, ref9), adaptability too (at [`ADAPT_HEIGHT_FACTOR`] its height);
    /// the other experiments are defined by their ground and refuse one.
    pub fn check_terrain(self, terrain: Terrain) -> Result<(), String> {
        match self {
            Experiment::Survival | Experiment::Adapt if terrain.height_scaled(1.0).is_some() => {
                Ok(())
            }
            Experiment::Survival | Experiment::Adapt => Err(format!(
                "--terrain {terrain}: {} needs a terrain with a height (rough, blocks, ref9)",
                self.name()
            )),
            Experiment::Flat | Experiment::Push | Experiment::Slope | Experiment::Sweep => {
                Err(format!(
                    "--terrain: {} has its own ground; only survival and adapt take a terrain",
                    self.name()
                ))
            }
        }
    }

    /// The episode with index `i` of a run with base seed `base`; survival on `terrain` if
    /// given (else rough:0.104), adaptability on `terrain` with its heights ×
    /// [`ADAPT_HEIGHT_FACTOR`] (else rough:0.128). On a terrain of bounded extent (ref9) the
    /// episode stops at its edge, else at 100 m. `terrain` must pass [`Self::check_terrain`].
    ///
    /// `dynamics`, if given, replaces the experiment's own (nominal for all but the slope
    /// course): masses and friction drawn from the episode seed, so still paired.
    pub fn episode_on(
        self,
        base: u64,
        i: u64,
        max_steps: u64,
        terrain: Option<Terrain>,
        dynamics: Option<DynamicsRandomization>,
    ) -> EpisodeSpec {
        let mut spec = self.own_episode(base, i, max_steps, terrain);
        if dynamics.is_some() {
            spec.scenario.dynamics = dynamics;
        }
        spec
    }

    fn own_episode(
        self,
        base: u64,
        i: u64,
        max_steps: u64,
        terrain: Option<Terrain>,
    ) -> EpisodeSpec {
        let seed = seed::derive(base, Stream::Scenario, &[i]);
        let course = |t: Terrain| (Scenario::on(t), Some(t.patch_edge_m().unwrap_or(100.0)));
        let (scenario, stop) = match self {
            Experiment::Survival => course(terrain.unwrap_or(Terrain::Rough {
                max_height_m: 0.104,
            })),
            Experiment::Adapt => course(
                terrain
                    .and_then(|t| t.height_scaled(ADAPT_HEIGHT_FACTOR))
                    .unwrap_or(Terrain::Rough {
                        max_height_m: 0.128,
                    }),
            ),
            Experiment::Flat => (Scenario::flat(), None),
            Experiment::Push => (
                Scenario {
                    terrain: Terrain::Flat,
                    ball: Some(BallLaunch {
                        time_s: PUSH_TIME_S,
                        ..BallLaunch::default()
                    }),
                    dynamics: None,
                },
                None,
            ),
            Experiment::Slope => (
                Scenario {
                    terrain: Terrain::Slope,
                    ball: None,
                    dynamics: Some(DynamicsRandomization::default()),
                },
                Some(3.0),
            ),
            Experiment::Sweep => {
                let h = SWEEP_HEIGHTS_M[(i % SWEEP_HEIGHTS_M.len() as u64) as usize];
                (
                    Scenario::on(if h > 0.0 {
                        Terrain::Rough { max_height_m: h }
                    } else {
                        Terrain::Flat
                    }),
                    None,
                )
            }
        };
        EpisodeSpec {
            scenario,
            seed,
            horizon_steps: max_steps,
            stop_at_distance_m: stop,
        }
    }
}

/// The adaptability terrain's heights over the survival terrain's (paper: 0.128 / 0.104 m).
pub const ADAPT_HEIGHT_FACTOR: f64 = 0.128 / 0.104;

/// Release time of the push experiment's ball (s); with [`PushRelease::Drawn`], the start of
/// the gait cycle the release is drawn in.
pub const PUSH_TIME_S: f64 = 3.0;

/// How a push episode's ball is released.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum PushRelease {
    /// At [`PUSH_TIME_S`], from −y (the paper's Figs. 8–9): every episode hits the gait at the
    /// same phase, from the same side.
    #[default]
    Fixed,
    /// At [`PUSH_TIME_S`] plus a time drawn uniformly in one gait cycle of `cycle_s` seconds,
    /// from −y or +y with equal odds, both drawn from the episode seed: the push meets every
    /// phase of the gait and both sides of the robot.
    Drawn {
        /// The gait's cycle period (s), [`policy_runtime::GaitConfig::cycle_period_s`].
        cycle_s: f64,
    },
    /// No ball: the twin of a push episode, on the same episode seed, that a push's added tilt
    /// is measured against.
    Withheld,
}

impl PushRelease {
    /// Whether this is the paper's fixed release (left out of the records).
    pub fn is_fixed(&self) -> bool {
        *self == PushRelease::Fixed
    }

    /// The ball of an episode with seed `episode_seed` under this release: `fixed` (the
    /// experiment's own ball) as it is, drawn from the seed, or none.
    pub fn ball(&self, fixed: BallLaunch, episode_seed: u64) -> Option<BallLaunch> {
        match *self {
            PushRelease::Fixed => Some(fixed),
            PushRelease::Drawn { cycle_s } => {
                // The episode seed's Scenario stream with an empty path: the sim draws its
                // terrain and dynamics from the same seed under other streams.
                let mut rng = seed::rng(episode_seed, Stream::Scenario, &[]);
                let phase: f64 = rng.random_range(0.0..1.0);
                let from_plus_y: bool = rng.random();
                Some(BallLaunch {
                    time_s: fixed.time_s + phase * cycle_s,
                    speed_m_s: if from_plus_y {
                        -fixed.speed_m_s.abs()
                    } else {
                        fixed.speed_m_s.abs()
                    },
                    ..fixed
                })
            }
            PushRelease::Withheld => None,
        }
    }
}

/// `k/n`: run the episodes whose index ≡ k (mod n).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// k.
    pub index: u64,
    /// n.
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}': expected k/n, e.g. 0/4"))?;
        let index: u64 = i
            .parse()
            .map_err(|_| format!("shard '{s}': k is not a number"))?;
        let count: u64 = n
            .parse()
            .map_err(|_| format!("shard '{s}': n is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!("shard '{s}': need 0 ≤ k < n"));
        }
        Ok(Self { index, count })
    }
}

/// What a run of an experiment is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalPlan {
    /// Which experiment.
    pub experiment: Experiment,
    /// Episodes in the whole (unsharded) run.
    pub episodes: u64,
    /// Step limit per episode.
    pub max_steps: u64,
    /// Base seed.
    pub seed: u64,
    /// FNV-1a of the policy file's JSON text.
    pub policy_hash: String,
    /// FNV-1a of the sim config's JSON.
    pub config_hash: String,
    /// The sim config's control period (s): one attitude sample per control step.
    pub control_dt_s: f64,
    /// The terrain replacing survival's (adaptability: at [`ADAPT_HEIGHT_FACTOR`] its height),
    /// if any ([`Experiment::episode_on`]); absent from the records when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terrain: Option<Terrain>,
    /// The dynamics randomization replacing the experiment's own, if any
    /// ([`Experiment::episode_on`]); absent from the records when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamics: Option<DynamicsRandomization>,
    /// Push only: how the ball is released; absent from the records when fixed.
    #[serde(default, skip_serializing_if = "PushRelease::is_fixed")]
    pub push: PushRelease,
}

impl EvalPlan {
    /// The plan's episode `i`.
    pub fn episode(&self, i: u64) -> EpisodeSpec {
        let mut spec =
            self.experiment
                .episode_on(self.seed, i, self.max_steps, self.terrain, self.dynamics);
        if let Some(fixed) = spec.scenario.ball {
            spec.scenario.ball = self.push.ball(fixed, spec.seed);
        }
        spec
    }

    /// Whether the plan fits together: a release other than the fixed one is for push.
    pub fn check(&self) -> Result<(), String> {
        match self.push {
            PushRelease::Fixed => Ok(()),
            _ if self.experiment != Experiment::Push => Err(format!(
                "{}: a drawn or withheld ball is for push only",
                self.experiment.name()
            )),
            PushRelease::Drawn { cycle_s } if !(cycle_s.is_finite() && cycle_s >= 0.0) => Err(
                format!("push release: cycle {cycle_s} s must be finite and ≥ 0"),
            ),
            PushRelease::Drawn { .. } | PushRelease::Withheld => Ok(()),
        }
    }
}

/// Attitude figures of one episode (degrees: a report's unit).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AttitudeMetrics {
    /// RMS roll (deg).
    pub roll_rms_deg: f64,
    /// RMS pitch (deg).
    pub pitch_rms_deg: f64,
    /// Peak |roll| (deg).
    pub roll_peak_deg: f64,
    /// Peak |pitch| (deg).
    pub pitch_peak_deg: f64,
    /// Push only: seconds from the impact until roll and pitch stay within the pre-impact band
    /// (max(2 × the peak of the second before impact, 3°)) for 0.5 s; `None` if never.
    pub recovery_s: Option<f64>,
    /// Push only: the episode ended (fell, or hit `max_steps`) before the ball's impact, so
    /// the peaks and recovery describe no push. `false` for other experiments.
    #[serde(default)]
    pub ended_before_impact: bool,
}

/// One episode as recorded in `episodes.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Index in the run.
    pub index: u64,
    /// The episode's inputs.
    pub spec: EpisodeSpec,
    /// What it did.
    pub result: EpisodeResult,
    /// Attitude figures (flat, push).
    pub attitude: Option<AttitudeMetrics>,
    /// `(roll, pitch)` per step in degrees, kept for figures (flat, push).
    pub attitude_series_deg: Vec<[f64; 2]>,
    /// Trace file, if written.
    pub trace_file: Option<String>,
}

impl EpisodeRecord {
    /// Alive: did not fall (the paper's "alive" covers reaching the goal and timing out).
    pub fn alive(&self) -> bool {
        !self.result.fallen
    }
}

/// A run's (or a merge's) records and plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// The plan.
    pub plan: EvalPlan,
    /// Records, sorted by index.
    pub records: Vec<EpisodeRecord>,
}

/// Why an evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The workers failed.
    #[error(transparent)]
    Pool(#[from] PoolError),
    /// A file or folder could not be read, written or created (the OS's error is the cause).
    #[error(transparent)]
    Io(#[from] FileError),
    /// A run-folder file could not be written atomically.
    #[error(transparent)]
    Container(#[from] rollouts::container::ContainerError),
    /// A figure could not be drawn or written.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// A file's content cannot be used.
    #[error("{file}: {message}")]
    File {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A plan that does not fit its inputs.
    #[error("evaluation plan: {0}")]
    Plan(String),
    /// Shards that do not belong together.
    #[error("{file}: {message}")]
    Merge {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

fn file_err(file: &Path, e: impl std::fmt::Display) -> EvalError {
    EvalError::File {
        file: file.display().to_string(),
        message: e.to_string(),
    }
}

/// Everything a run needs besides the backend.
pub struct EvalInputs<'a> {
    /// The plan.
    pub plan: EvalPlan,
    /// The policy.
    pub policy: &'a PolicyFile,
    /// The policy's JSON text (stored in traces).
    pub policy_json: &'a str,
    /// Sim config.
    pub sim: &'a SimConfig,
    /// The robot's URDF text and source (stored in traces).
    pub robot_urdf: &'a str,
    /// Where it came from.
    pub robot_source: &'a str,
    /// Which episodes.
    pub shard: Option<Shard>,
    /// Folder for traces, when traces are asked for.
    pub trace_dir: Option<&'a Path>,
}

/// Indices of the episodes [`run`] runs: the plan's, or those of the shard.
pub fn episode_indices(inputs: &EvalInputs<'_>) -> Vec<u64> {
    (0..inputs.plan.episodes)
        .filter(|i| inputs.shard.is_none_or(|s| i % s.count == s.index))
        .collect()
}

/// Runs the plan's episodes (those of the shard) on the backend; `finished` hears how many
/// have ended so far (see [`RolloutBackend::run_batch_observed`]).
pub fn run(
    backend: &mut dyn RolloutBackend,
    inputs: &EvalInputs<'_>,
    finished: &(dyn Fn(usize) + Sync),
) -> Result<EvalReport, EvalError> {
    let plan = &inputs.plan;
    plan.check().map_err(EvalError::Plan)?;
    if plan.control_dt_s.to_bits() != inputs.sim.control_dt_s.to_bits() {
        return Err(EvalError::Plan(format!(
            "the plan's control period {} s is not the sim config's {} s",
            plan.control_dt_s, inputs.sim.control_dt_s
        )));
    }
    let policy = inputs
        .policy
        .to_policy("policy")
        .map_err(|e| EvalError::File {
            file: "policy".into(),
            message: e.to_string(),
        })?;
    let theta = Arc::new(policy.linear.theta().to_vec());
    let normalizer = Arc::new(policy.normalizer.clone());
    let attitude = matches!(plan.experiment, Experiment::Flat | Experiment::Push);
    let record = if inputs.trace_dir.is_some() {
        Record::Trace
    } else if attitude {
        Record::Attitude
    } else {
        Record::Nothing
    };
    let indices = episode_indices(inputs);
    let tasks: Vec<RolloutTask> = indices
        .iter()
        .map(|&i| RolloutTask {
            theta: theta.clone(),
            normalizer: normalizer.clone(),
            spec: plan.episode(i),
            record_observations: false,
            record,
        })
        .collect();
    let outcomes = backend.run_batch_observed(&tasks, finished)?;
    let mut records = Vec::with_capacity(tasks.len());
    for ((&i, task), o) in indices.iter().zip(&tasks).zip(outcomes) {
        let series: Vec<[f64; 2]> = o
            .recorded
            .attitude
            .iter()
            .map(|a| [a[0].to_degrees(), a[1].to_degrees()])
            .collect();
        let mut trace_file = None;
        if let Some(dir) = inputs.trace_dir {
            let path = dir.join(format!("{}-episode-{i:05}.trace", plan.experiment.name()));
            let t = Trace {
                header: TraceHeader::of_episode(
                    inputs.policy_json,
                    task.spec,
                    inputs.sim,
                    inputs.robot_urdf,
                    inputs.robot_source,
                    o.result.state_hash,
                ),
                steps: o.recorded.steps,
                result: o.result,
            };
            trace::save(&t, &path).map_err(|e| file_err(&path, e))?;
            trace_file = Some(path.display().to_string());
        }
        records.push(EpisodeRecord {
            index: i,
            spec: task.spec,
            result: o.result,
            attitude: attitude
                .then(|| attitude_metrics(plan.experiment, &series, task.spec, plan.control_dt_s)),
            attitude_series_deg: if attitude { series } else { Vec::new() },
            trace_file,
        });
    }
    Ok(EvalReport {
        plan: plan.clone(),
        records,
    })
}

/// The stretch before a push's impact whose attitude peak sets the recovery band (s).
pub const PRE_IMPACT_WINDOW_S: f64 = 1.0;

/// How long roll and pitch must stay inside the band to count as recovered (s).
pub const RECOVERY_HOLD_S: f64 = 0.5;

/// Control steps in `duration_s` at `control_dt_s`, to the nearest step.
pub fn steps_in(duration_s: f64, control_dt_s: f64) -> usize {
    (duration_s / control_dt_s).round() as usize
}

/// RMS, peaks and (push) recovery of an attitude series (degrees), one sample per control
/// step of `control_dt_s` seconds.
pub fn attitude_metrics(
    experiment: Experiment,
    series_deg: &[[f64; 2]],
    spec: EpisodeSpec,
    control_dt_s: f64,
) -> AttitudeMetrics {
    let n = series_deg.len().max(1) as f64;
    let rms = |k: usize| (series_deg.iter().map(|a| a[k] * a[k]).sum::<f64>() / n).sqrt();
    let dt = control_dt_s;
    let mut m = AttitudeMetrics {
        roll_rms_deg: rms(0),
        pitch_rms_deg: rms(1),
        roll_peak_deg: series_deg.iter().map(|a| a[0].abs()).fold(0.0, f64::max),
        pitch_peak_deg: series_deg.iter().map(|a| a[1].abs()).fold(0.0, f64::max),
        recovery_s: None,
        ended_before_impact: false,
    };
    if experiment == Experiment::Push {
        if let Some(ball) = spec.scenario.ball {
            // Step index of the impact: release plus flight time.
            let impact = steps_in(ball.impact_time_s(), dt);
            if series_deg.len() <= impact {
                // Nothing after the impact to measure: say so rather than report 0° peaks.
                m.ended_before_impact = true;
                return m;
            }
            let before = impact.saturating_sub(steps_in(PRE_IMPACT_WINDOW_S, dt))..impact;
            let pre_peak = series_deg[before]
                .iter()
                .map(|a| a[0].abs().max(a[1].abs()))
                .fold(0.0, f64::max);
            let band = (2.0 * pre_peak).max(3.0);
            let after = &series_deg[impact..];
            m.roll_peak_deg = after.iter().map(|a| a[0].abs()).fold(0.0, f64::max);
            m.pitch_peak_deg = after.iter().map(|a| a[1].abs()).fold(0.0, f64::max);
            let hold = steps_in(RECOVERY_HOLD_S, dt);
            m.recovery_s = (0..after.len().saturating_sub(hold))
                .find(|&k| {
                    after[k..k + hold]
                        .iter()
                        .all(|a| a[0].abs() <= band && a[1].abs() <= band)
                })
                .map(|k| k as f64 * dt);
            if spec.horizon_steps as usize > series_deg.len() {
                // The episode ended by a fall: it never recovered.
                m.recovery_s = None;
            }
        }
    }
    m
}

/// Per sweep height, in [`SWEEP_HEIGHTS_M`] order: (height m, episodes, falls, mean distance
/// m). Heights with no episode are left out.
pub fn sweep_summary(report: &EvalReport) -> Vec<(f64, u64, u64, f64)> {
    SWEEP_HEIGHTS_M
        .iter()
        .enumerate()
        .filter_map(|(k, &h)| {
            let eps: Vec<&EpisodeRecord> = report
                .records
                .iter()
                .filter(|r| r.index % SWEEP_HEIGHTS_M.len() as u64 == k as u64)
                .collect();
            if eps.is_empty() {
                return None;
            }
            let n = eps.len() as u64;
            let falls = eps.iter().filter(|r| !r.alive()).count() as u64;
            let mean = eps.iter().map(|r| r.result.distance_m).sum::<f64>() / n as f64;
            Some((h, n, falls, mean))
        })
        .collect()
}

impl EvalReport {
    /// The survival table (Tables III–IV) of an experiment that has one (survival, adapt,
    /// slope); `None` for the others.
    pub fn survival_table(&self) -> Option<Result<SurvivalTable, TableError>> {
        let edges = self.plan.experiment.bin_edges()?;
        let eps: Vec<(f64, bool)> = self
            .records
            .iter()
            .map(|r| (r.result.distance_m, r.alive()))
            .collect();
        Some(SurvivalTable::survival(&eps, edges))
    }
}

/// One terrain height of a sweep's summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Episodes that fell.
    pub dead: u64,
    /// Episodes at this height.
    pub episodes: u64,
    /// The terrain's maximum height (m).
    pub height_m: f64,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
}

/// An evaluation's summary (`summary.json`, `--json`): identical for a run and the merge of its
/// shards. Fields an experiment does not have are left out. They are declared in alphabetical
/// order, which is the order the file has always had.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSummary {
    /// Episodes that did not fall.
    pub alive: usize,
    /// The survival table (survival, adapt, slope).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bins: Option<Vec<SurvivalBin>>,
    /// Why the survival table could not be made, if it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bins_error: Option<String>,
    /// Episodes that fell.
    pub dead: usize,
    /// Push episodes that ended before the ball hit (they have no push to average).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ended_before_impact: Option<usize>,
    /// Episodes.
    pub episodes: usize,
    /// The experiment's name.
    pub experiment: String,
    /// Per terrain height (sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heights: Option<Vec<SweepRow>>,
    /// Step limit per episode.
    pub max_steps: u64,
    /// Mean forward distance (m).
    pub mean_distance_m: f64,
    /// Mean time to recover after the push (s), over the episodes that recovered (push; `null`
    /// when none did).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_recovery_s: Option<Option<f64>>,
    /// Mean steps taken.
    pub mean_steps: f64,
    /// Mean of the episodes' peak |pitch| (degrees), over episodes with attitude series.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_peak_deg: Option<f64>,
    /// Mean of the episodes' pitch RMS (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_rms_deg: Option<f64>,
    /// The policy file's hash.
    pub policy_hash: String,
    /// Push episodes that recovered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recovered: Option<usize>,
    /// Mean of the episodes' peak |roll| (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_peak_deg: Option<f64>,
    /// Mean of the episodes' roll RMS (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_rms_deg: Option<f64>,
    /// The evaluation's base seed.
    pub seed: u64,
}

impl EvalSummary {
    /// The summary of `report`.
    pub fn of(report: &EvalReport) -> Self {
        let plan = &report.plan;
        let (bins, bins_error) = match report.survival_table() {
            Some(Ok(table)) => (Some(table.bins().to_vec()), None),
            Some(Err(e)) => (None, Some(e.to_string())),
            None => (None, None),
        };
        let n = report.records.len().max(1) as f64;
        let mean =
            |f: &dyn Fn(&EpisodeRecord) -> f64| report.records.iter().map(f).sum::<f64>() / n;
        let push = plan.experiment == Experiment::Push;
        // A push episode that ended before the impact has no push to average.
        let attitudes = || report.records.iter().filter_map(|r| r.attitude.as_ref());
        let with_att: Vec<&AttitudeMetrics> =
            attitudes().filter(|m| !m.ended_before_impact).collect();
        let avg = |f: &dyn Fn(&AttitudeMetrics) -> f64| {
            (!with_att.is_empty())
                .then(|| with_att.iter().map(|m| f(m)).sum::<f64>() / with_att.len() as f64)
        };
        let recoveries: Vec<f64> = with_att.iter().filter_map(|m| m.recovery_s).collect();
        let pushed = push && !with_att.is_empty();
        Self {
            alive: report.records.iter().filter(|r| r.alive()).count(),
            bins,
            bins_error,
            dead: report.records.iter().filter(|r| !r.alive()).count(),
            ended_before_impact: push
                .then(|| attitudes().filter(|m| m.ended_before_impact).count()),
            episodes: report.records.len(),
            experiment: plan.experiment.name().to_string(),
            heights: (plan.experiment == Experiment::Sweep).then(|| {
                sweep_summary(report)
                    .into_iter()
                    .map(|(height_m, episodes, dead, mean_distance_m)| SweepRow {
                        dead,
                        episodes,
                        height_m,
                        mean_distance_m,
                    })
                    .collect()
            }),
            max_steps: plan.max_steps,
            mean_distance_m: mean(&|r| r.result.distance_m),
            mean_recovery_s: pushed.then(|| {
                (!recoveries.is_empty())
                    .then(|| recoveries.iter().sum::<f64>() / recoveries.len() as f64)
            }),
            mean_steps: mean(&|r| r.result.steps as f64),
            pitch_peak_deg: avg(&|m| m.pitch_peak_deg),
            pitch_rms_deg: avg(&|m| m.pitch_rms_deg),
            policy_hash: plan.policy_hash.clone(),
            recovered: pushed.then_some(recoveries.len()),
            roll_peak_deg: avg(&|m| m.roll_peak_deg),
            roll_rms_deg: avg(&|m| m.roll_rms_deg),
            seed: plan.seed,
        }
    }
}

/// Writes `episodes.jsonl` and `summary.json` into `dir`.
pub fn write(report: &EvalReport, dir: &Path) -> Result<(), EvalError> {
    std::fs::create_dir_all(dir).map_err(FileError::of(FileOp::CreateFolder, dir))?;
    let mut lines = serde_json::to_string(&report.plan).map_err(|e| file_err(dir, e))? + "\n";
    for r in &report.records {
        lines += &(serde_json::to_string(r).map_err(|e| file_err(dir, e))? + "\n");
    }
    let p = dir.join("episodes.jsonl");
    rollouts::container::write_atomic(&p, lines.as_bytes())?;
    let s = dir.join("summary.json");
    let text =
        serde_json::to_string_pretty(&EvalSummary::of(report)).map_err(|e| file_err(&s, e))?;
    rollouts::container::write_atomic(&s, text.as_bytes())?;
    Ok(())
}

/// Largest `episodes.jsonl` read. A push or flat episode, the biggest records (each carries its
/// attitude series), takes 33–41 kB, so 1000 of them take ~41 MB; the limit leaves 25× room.
const MAX_EPISODES_BYTES: u64 = 1 << 30;

/// Reads a folder's `episodes.jsonl`.
pub fn read(dir: &Path) -> Result<EvalReport, EvalError> {
    let p = dir.join("episodes.jsonl");
    let text = shared_types::fs::read_limited(&p, MAX_EPISODES_BYTES)
        .map_err(FileError::of(FileOp::Read, &p))?;
    let mut lines = text.lines().enumerate();
    let plan: EvalPlan = match lines.next() {
        Some((_, l)) => {
            serde_json::from_str(l).map_err(|e| file_err(&p, format!("line 1: {e}")))?
        }
        None => return Err(file_err(&p, "empty file")),
    };
    let mut records = Vec::new();
    for (n, l) in lines {
        if l.trim().is_empty() {
            continue;
        }
        records.push(
            serde_json::from_str(l).map_err(|e| file_err(&p, format!("line {}: {e}", n + 1)))?,
        );
    }
    Ok(EvalReport { plan, records })
}

/// What is wrong with the episode indices of records, if anything: each of `0..episodes` must
/// appear exactly once. Names the indices (the first few of each kind), and with `merging` the
/// likely cause among merged shard folders.
pub fn coverage_problem(records: &[EpisodeRecord], episodes: u64, merging: bool) -> Option<String> {
    let hint = |h: &str| {
        if merging {
            format!(" ({h})")
        } else {
            String::new()
        }
    };
    let list = |v: &[u64]| {
        let shown: Vec<String> = v.iter().take(8).map(u64::to_string).collect();
        let more = v.len().saturating_sub(8);
        let tail = if more > 0 {
            format!(" and {more} more")
        } else {
            String::new()
        };
        format!("{}{tail}", shown.join(", "))
    };
    if let Some(r) = records.iter().find(|r| r.index >= episodes) {
        return Some(format!(
            "episode {} is beyond the evaluation's {episodes} episodes",
            r.index
        ));
    }
    let mut count = vec![0u32; episodes as usize];
    for r in records {
        count[r.index as usize] += 1;
    }
    let with = |f: fn(u32) -> bool| -> Vec<u64> {
        (0..episodes).filter(|&i| f(count[i as usize])).collect()
    };
    let (missing, twice) = (with(|c| c == 0), with(|c| c > 1));
    let mut problems = Vec::new();
    if !missing.is_empty() {
        problems.push(format!(
            "{} of {episodes} episodes missing: {}{}",
            missing.len(),
            list(&missing),
            hint("a shard folder not given, or not finished")
        ));
    }
    if !twice.is_empty() {
        problems.push(format!(
            "{} episodes duplicated: {}{}",
            twice.len(),
            list(&twice),
            hint("a shard folder given twice, or a shard run twice")
        ));
    }
    (!problems.is_empty()).then(|| problems.join("; "))
}

/// Joins shard folders into one report: same plan everywhere, every episode exactly once.
pub fn merge(dirs: &[&Path]) -> Result<EvalReport, EvalError> {
    let mut merged: Option<EvalReport> = None;
    for dir in dirs {
        let r = read(dir)?;
        let file = dir.join("episodes.jsonl").display().to_string();
        match merged.as_mut() {
            None => merged = Some(r),
            Some(m) => {
                if m.plan != r.plan {
                    return Err(EvalError::Merge {
                        file,
                        message: "belongs to another evaluation (experiment, episodes, seed, policy or config differ)".into(),
                    });
                }
                m.records.extend(r.records);
            }
        }
    }
    let mut m = merged.ok_or_else(|| EvalError::Merge {
        file: "(none)".into(),
        message: "no shard folders given".into(),
    })?;
    m.records.sort_by_key(|r| r.index);
    if let Some(message) = coverage_problem(&m.records, m.plan.episodes, true) {
        return Err(EvalError::Merge {
            file: "shards".into(),
            message,
        });
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default control period (s).
    fn dt() -> f64 {
        SimConfig::default().control_dt_s
    }

    fn push_spec(horizon_steps: u64) -> EpisodeSpec {
        Experiment::Push.episode(0, 0, horizon_steps)
    }

    #[test]
    fn merge_coverage_names_missing_and_duplicated_episodes() {
        let rec = |i| crate::test_support::record(Experiment::Survival, i, 100, 1.0, 100, false);
        let ok: Vec<EpisodeRecord> = (0..4).map(rec).collect();
        assert_eq!(coverage_problem(&ok, 4, true), None);
        let gap: Vec<EpisodeRecord> = [0, 2].into_iter().map(rec).collect();
        assert_eq!(
            coverage_problem(&gap, 4, true).unwrap(),
            "2 of 4 episodes missing: 1, 3 (a shard folder not given, or not finished)"
        );
        let twice: Vec<EpisodeRecord> = [0, 1, 1, 2, 3, 3].into_iter().map(rec).collect();
        assert!(coverage_problem(&twice, 4, true)
            .unwrap()
            .starts_with("2 episodes duplicated: 1, 3"));
        let both: Vec<EpisodeRecord> = [0, 0, 1].into_iter().map(rec).collect();
        let e = coverage_problem(&both, 3, true).unwrap();
        assert!(
            e.contains("missing: 2") && e.contains("duplicated: 0"),
            "{e}"
        );
        let beyond: Vec<EpisodeRecord> = [0, 1, 7].into_iter().map(rec).collect();
        assert!(coverage_problem(&beyond, 3, true)
            .unwrap()
            .contains("episode 7 is beyond"));
        let many: Vec<EpisodeRecord> = Vec::new();
        assert!(coverage_problem(&many, 20, true)
            .unwrap()
            .contains("7 and 12 more"));
    }

    /// The README's default sizes: survival and adapt 20 × 50 000 steps, slope 50 × 6000,
    /// flat 1 × 1000, push 1 × 800, sweep 48 (6 heights × 8) × 3000.
    #[test]
    fn default_sizes_are_the_readmes() {
        let sizes: Vec<(u64, u64)> = Experiment::ALL
            .iter()
            .map(|e| (e.default_episodes(), e.default_max_steps()))
            .collect();
        let names: Vec<&str> = Experiment::ALL.iter().map(|e| e.name()).collect();
        assert_eq!(
            names,
            ["survival", "adapt", "flat", "push", "slope", "sweep"]
        );
        assert_eq!(
            sizes,
            [
                (20, 50_000),
                (20, 50_000),
                (1, 1_000),
                (1, 800),
                (50, 6_000),
                (48, 3_000)
            ]
        );
    }

    #[test]
    fn push_that_ended_before_the_impact_is_said_so() {
        // Impact at (3.0 + 0.4 / 3.5) s = step 311; a series of 250 steps never saw it.
        let series = vec![[1.0, -1.0]; 250];
        let m = attitude_metrics(Experiment::Push, &series, push_spec(800), dt());
        assert!(m.ended_before_impact);
        assert_eq!(m.recovery_s, None);
        // A series that runs past the impact is measured from it.
        let mut series = vec![[1.0, -1.0]; 800];
        series[320] = [12.0, 0.0];
        let m = attitude_metrics(Experiment::Push, &series, push_spec(800), dt());
        assert!(!m.ended_before_impact);
        assert_eq!(m.roll_peak_deg, 12.0);
        assert!(m.recovery_s.is_some_and(|s| s > 0.0), "{m:?}");
    }

    #[test]
    fn given_dynamics_replace_every_experiments_own() {
        let d = DynamicsRandomization {
            friction_range: [0.8, 1.5],
            ..DynamicsRandomization::default()
        };
        for exp in Experiment::ALL {
            let own = exp.episode(9000, 2, 100);
            let with = exp.episode_on(9000, 2, 100, None, Some(d));
            assert_eq!(with.scenario.dynamics, Some(d), "{}", exp.name());
            assert_eq!(with.seed, own.seed, "{}: paired", exp.name());
            assert_eq!(with.scenario.terrain, own.scenario.terrain);
            assert_eq!(with.scenario.ball, own.scenario.ball);
        }
        assert_eq!(
            Experiment::Survival.episode(9000, 2, 100).scenario.dynamics,
            None
        );
    }

    #[test]
    fn survival_and_adapt_take_a_terrain_and_stop_at_its_edge() {
        let ref9 = Terrain::Ref9 { height_m: 0.12 };
        let s = Experiment::Survival.episode_on(9000, 3, 5000, Some(ref9), None);
        assert_eq!(s.scenario.terrain, ref9);
        assert!((s.stop_at_distance_m.unwrap() - 8.925).abs() < 1e-12);
        let a = Experiment::Adapt.episode_on(9000, 3, 5000, Some(ref9), None);
        let Terrain::Ref9 { height_m } = a.scenario.terrain else {
            panic!("{:?}", a.scenario.terrain)
        };
        assert!((height_m - 0.12 * 0.128 / 0.104).abs() < 1e-15);
        assert_eq!(a.seed, s.seed, "paired: the same episode seed");
        let rough = Terrain::Rough { max_height_m: 0.2 };
        let r = Experiment::Survival.episode_on(0, 0, 10, Some(rough), None);
        assert_eq!(r.stop_at_distance_m, Some(100.0));
        assert_eq!(
            Experiment::Survival.episode_on(0, 1, 10, None, None),
            Experiment::Survival.episode(0, 1, 10)
        );
        assert!(Experiment::Survival.check_terrain(ref9).is_ok());
        assert!(Experiment::Adapt.check_terrain(Terrain::Flat).is_err());
        assert!(Experiment::Flat
            .check_terrain(ref9)
            .unwrap_err()
            .contains("flat"));
    }

    #[test]
    fn a_plan_without_terrain_writes_the_records_it_always_wrote() {
        let plan = EvalPlan {
            experiment: Experiment::Survival,
            episodes: 1,
            max_steps: 1,
            seed: 0,
            policy_hash: String::new(),
            config_hash: String::new(),
            control_dt_s: 0.01,
            terrain: None,
            dynamics: None,
            push: PushRelease::Fixed,
        };
        let json = serde_json::to_string(&plan).unwrap();
        assert!(!json.contains("terrain"), "{json}");
        let with = EvalPlan {
            terrain: Some(Terrain::Ref9 { height_m: 0.1 }),
            dynamics: None,
            ..plan.clone()
        };
        let back: EvalPlan = serde_json::from_str(&serde_json::to_string(&with).unwrap()).unwrap();
        assert_eq!(back, with);
        assert_eq!(serde_json::from_str::<EvalPlan>(&json).unwrap(), plan);
    }

    #[test]
    fn a_drawn_push_meets_every_phase_from_both_sides_and_its_twin_has_no_ball() {
        let plan = |push| EvalPlan {
            experiment: Experiment::Push,
            episodes: 200,
            max_steps: 800,
            seed: 9000,
            policy_hash: String::new(),
            config_hash: String::new(),
            control_dt_s: 0.01,
            terrain: None,
            dynamics: None,
            push,
        };
        let drawn = plan(PushRelease::Drawn { cycle_s: 0.4 });
        let fixed = plan(PushRelease::Fixed).episode(3);
        let balls: Vec<BallLaunch> = (0..200)
            .map(|i| drawn.episode(i).scenario.ball.unwrap())
            .collect();
        let offsets: Vec<f64> = balls.iter().map(|b| b.time_s - PUSH_TIME_S).collect();
        assert!(
            offsets.iter().all(|t| (0.0..0.4).contains(t)),
            "{offsets:?}"
        );
        // Every tenth of the cycle is met, and both sides, about half each.
        for k in 0..10 {
            let bin = |t: &&f64| (**t / 0.04) as usize == k;
            assert!(
                offsets.iter().filter(bin).count() >= 5,
                "bin {k}: {offsets:?}"
            );
        }
        let from_plus = balls.iter().filter(|b| b.from_side_y() > 0.0).count();
        assert!(
            (70..=130).contains(&from_plus),
            "{from_plus} of 200 from +y"
        );
        // The draw depends on the episode seed alone, and keeps everything else the fixed ball's.
        assert_eq!(
            drawn.episode(3).scenario.ball,
            drawn.episode(3).scenario.ball
        );
        let b = balls[3];
        let f = fixed.scenario.ball.unwrap();
        assert_eq!((b.mass_kg, b.speed_m_s.abs()), (f.mass_kg, f.speed_m_s));
        assert_eq!(drawn.episode(3).seed, fixed.seed);
        let twin = plan(PushRelease::Withheld).episode(3);
        assert_eq!(twin.scenario.ball, None);
        assert_eq!(
            (twin.seed, twin.scenario.terrain),
            (fixed.seed, fixed.scenario.terrain)
        );
        // Only push takes another release, and the records keep the paper's as before.
        let flat = EvalPlan {
            experiment: Experiment::Flat,
            ..drawn.clone()
        };
        assert!(flat.check().unwrap_err().contains("push only"));
        let json = serde_json::to_string(&plan(PushRelease::Fixed)).unwrap();
        assert!(!json.contains("\"push\":"), "{json}");
        let back: EvalPlan = serde_json::from_str(&serde_json::to_string(&drawn).unwrap()).unwrap();
        assert_eq!(back, drawn);
    }

    #[test]
    fn sweep_cycles_through_the_heights() {
        for i in 0..12u64 {
            let spec = Experiment::Sweep.episode(0, i, 100);
            let h = SWEEP_HEIGHTS_M[(i % 6) as usize];
            let want = if h > 0.0 {
                Terrain::Rough { max_height_m: h }
            } else {
                Terrain::Flat
            };
            assert_eq!(spec.scenario.terrain, want);
        }
    }
}
