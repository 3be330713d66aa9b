//! Rerun recordings of an episode (`--rerun FILE.rrd`), built from its trace.
//!
//! Every recording is made from a [`Trace`] — a file `eval --trace` wrote, or the steps
//! `trainer rollout` just recorded — so the recording of a replayed trace shows the bits the
//! trace holds. What a trace does not store is derived from it and checked against it:
//!
//! - link poses: forward kinematics of each sample's base pose and joint angles
//!   ([`sim_server::robot::link_poses_f_world`]);
//! - the 14 actions and the gait's foot targets of step k: the trace's policy applied to the
//!   sample before step k (the episode's reset sample for step 0, from the sim's reset), each
//!   step's joint targets checked bit for bit against the trace's, so a trace whose policy
//!   does not reproduce it is refused rather than drawn with someone else's actions;
//! - the push-test ball: the only body no sample carries; the sim is driven with the trace's
//!   own joint targets and every sample checked bit for bit against the trace's while the
//!   ball's pose is read (only for scenarios with a ball);
//! - the terrain: [`TerrainModel::build`] of the scenario and seed (a pure function), as a mesh
//!   cropped to where the robot went.
//!
//! The conversion is plain data ([`quadsim_viewer::model`]) and always built; writing the
//! `.rrd` file needs the `rerun` cargo feature.

use nalgebra::Vector3;
use policy_runtime::ControllerError;
use quadsim_scene::robot::{base_f_world, pose_of};
use quadsim_scene::robot_model;
use quadsim_viewer::{Pose, RecordingInfo, RobotModel, StepFrame, TerrainMesh, NUM_FEET};
use rollouts::trace::{self, ReplayError, Trace};
use shared_types::episode::SimEndpoint;
use shared_types::robot::RobotDescription;
use shared_types::scenario::Scenario;
use sim_server::rt_trace::RealtimeTrace;
use sim_server::terrain::TerrainModel;
use sim_server::StepError;
use std::path::Path;

/// How far the terrain mesh reaches beyond the base's path on each side (m): the feet stand
/// ±0.12 m around the base, and a metre shows the ground the robot walks towards.
const TERRAIN_MARGIN_M: f64 = 1.0;

/// How to rebuild quadsim with recordings.
pub const REBUILD_HINT: &str =
    "rebuild with the `rerun` feature: `cargo build --release --features rerun` \
     (adds the Rerun SDK: ~280 more crates)";

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// This trainer was built without the `rerun` feature.
    #[error("--rerun {path}: this trainer was built without Rerun recordings; {REBUILD_HINT}")]
    NotBuilt {
        /// The recording asked for.
        path: String,
    },
    /// The trace's robot, policy or config does not load.
    #[error(transparent)]
    Inputs(#[from] ReplayError),
    /// The trace has no steps.
    #[error("{file}: the trace has no steps: nothing to record")]
    Empty {
        /// The trace.
        file: String,
    },
    /// The trace's policy refused a sample of the trace.
    #[error("{file}: step {step}: the trace's policy refuses its sample: {source}")]
    Controller {
        /// The trace.
        file: String,
        /// Index of the step in the trace.
        step: usize,
        /// Why.
        #[source]
        source: ControllerError,
    },
    /// The trace's policy gives other joint targets than the trace holds.
    #[error(
        "{file}: step {step}: the trace's policy gives joint {joint} a target of {recomputed} rad \
         where the trace holds {recorded} rad: the actions of this episode cannot be shown"
    )]
    TargetsDiffer {
        /// The trace.
        file: String,
        /// Index of the step in the trace.
        step: usize,
        /// Joint index (`3 · leg + [hip, upper, lower]`).
        joint: usize,
        /// From the policy.
        recomputed: f64,
        /// From the trace.
        recorded: f64,
    },
    /// The sim, driven with the trace's targets, failed.
    #[error("{file}: step {step}: the sim driven with the trace's targets failed: {source}")]
    Sim {
        /// The trace.
        file: String,
        /// Index of the step in the trace.
        step: usize,
        /// Why.
        #[source]
        source: StepError,
    },
    /// The sim, driven with the trace's targets, gives another sample than the trace holds.
    #[error(
        "{file}: step {step}: the sim driven with the trace's joint targets gives another \
         sample than the trace holds: the ball of this episode cannot be shown"
    )]
    SimDiverges {
        /// The trace.
        file: String,
        /// Index of the step in the trace.
        step: usize,
    },
    /// Writing the recording failed.
    #[cfg(feature = "rerun")]
    #[error(transparent)]
    Write(#[from] quadsim_viewer::RecordError),
}

/// Fails unless this build can write recordings: for commands to call before they run
/// anything, so a missing feature is said at once, not after a long evaluation.
pub fn ensure_available(path: &Path) -> Result<(), RecordingError> {
    if cfg!(feature = "rerun") {
        Ok(())
    } else {
        Err(RecordingError::NotBuilt {
            path: path.display().to_string(),
        })
    }
}

/// The terrain of `scenario` under `seed` as a mesh over the rectangle `[x0, x1] × [y0, y1]`
/// (m, world), clipped to the heightfield's extent when it has one.
pub fn terrain_mesh(
    scenario: &Scenario,
    seed: u64,
    layout: &sim_server::terrain::TerrainLayout,
    x_m: [f64; 2],
    y_m: [f64; 2],
) -> TerrainMesh {
    sim_server::mesh::terrain_mesh(
        &TerrainModel::build(scenario.terrain, layout, seed),
        x_m,
        y_m,
    )
}

/// Everything a recording of a trace holds but its steps.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordingSetup {
    /// Policy hash, scenario, seed, config hash.
    pub info: RecordingInfo,
    /// The robot.
    pub robot: RobotModel,
    /// The terrain around the path.
    pub terrain: TerrainMesh,
    /// The push-test ball's radius (m), if the scenario has one.
    pub ball_radius_m: Option<f64>,
}

/// What a recording's static part is made of, from either kind of trace.
struct EpisodeView<'a> {
    robot_urdf: &'a str,
    robot_source: &'a str,
    spec: &'a shared_types::episode::EpisodeSpec,
    sim: &'a shared_types::config::SimConfig,
    samples: Vec<&'a shared_types::sample::SensorSample>,
    /// The policy's hash (hex), or what stands for it.
    policy: String,
    result: &'a shared_types::episode::EpisodeResult,
    state_hash: u64,
    quadsim_version: &'a str,
}

/// The recording-level part of a trace's recording. `file` names the trace in errors,
/// `description` is free Markdown (where the trace came from).
pub fn setup(
    trace: &Trace,
    file: &str,
    description: &str,
) -> Result<RecordingSetup, RecordingError> {
    let h = &trace.header;
    setup_of(
        &EpisodeView {
            robot_urdf: &h.robot_urdf,
            robot_source: &h.robot_source,
            spec: &h.spec,
            sim: &h.sim,
            samples: trace.steps.iter().map(|s| &s.sample).collect(),
            policy: shared_types::hash::hex(h.policy_hash),
            result: &trace.result,
            state_hash: h.state_hash,
            quadsim_version: &h.quadsim_version,
        },
        file,
        description,
    )
}

fn setup_of(
    e: &EpisodeView<'_>,
    file: &str,
    description: &str,
) -> Result<RecordingSetup, RecordingError> {
    let desc = RobotDescription::from_urdf_str(e.robot_urdf, e.robot_source).map_err(|e| {
        ReplayError::Inputs {
            file: file.to_string(),
            what: "robot",
            message: e.to_string(),
        }
    })?;
    let (mut x, mut y) = (
        [f64::INFINITY, f64::NEG_INFINITY],
        [f64::INFINITY, f64::NEG_INFINITY],
    );
    for s in &e.samples {
        let p = s.truth.base_pos_f_world;
        x = [x[0].min(p[0]), x[1].max(p[0])];
        y = [y[0].min(p[1]), y[1].max(p[1])];
    }
    if e.samples.is_empty() {
        (x, y) = ([0.0; 2], [0.0; 2]);
    }
    let m = TERRAIN_MARGIN_M;
    let terrain = terrain_mesh(
        &e.spec.scenario,
        e.spec.seed,
        &e.sim.terrain,
        [x[0] - m, x[1] + m],
        [y[0] - m, y[1] + m],
    );
    Ok(RecordingSetup {
        info: RecordingInfo {
            policy_hash: e.policy.clone(),
            scenario: e.spec.scenario.name(),
            seed: e.spec.seed,
            config_hash: e.sim.hash_hex(),
            description: format!(
                "{description}\n\n{} steps on `{}`, seed {}; {:.3} m forward, fallen {}; \
                 state hash {}; quadsim {}.",
                e.samples.len(),
                e.spec.scenario.name(),
                e.spec.seed,
                e.result.distance_m,
                e.result.fallen,
                shared_types::hash::hex(e.state_hash),
                e.quadsim_version
            ),
        },
        robot: robot_model(&desc),
        terrain,
        ball_radius_m: e.spec.scenario.ball.map(|b| b.radius_m),
    })
}

/// The robot's kinematics as the frames need them: which `q_joint` entry drives each joint,
/// and each foot's link.
struct FrameKinematics {
    desc: RobotDescription,
    /// Description joint index → index into `q_joint` (`3 · leg + k`); fixed joints have none.
    q_index: Vec<Option<usize>>,
    foot_links: [usize; NUM_FEET],
}

impl FrameKinematics {
    fn new(desc: &RobotDescription) -> Self {
        let mut q_index = vec![None; desc.joints.len()];
        for (leg, lj) in desc.legs.iter().enumerate() {
            for (k, &j) in lj.revolute.iter().enumerate() {
                q_index[j] = Some(3 * leg + k);
            }
        }
        let foot_links = std::array::from_fn(|l| desc.joints[desc.legs[l].foot].child);
        Self {
            desc: desc.clone(),
            q_index,
            foot_links,
        }
    }

    /// The base's and every link's world pose in sample `s` (forward kinematics of its base
    /// pose and joint angles).
    fn poses(
        &self,
        s: &shared_types::sample::SensorSample,
    ) -> (nalgebra::Isometry3<f64>, Vec<nalgebra::Isometry3<f64>>) {
        let base = base_f_world(s);
        let links = sim_server::robot::link_poses_f_world(&self.desc, &base, |j| {
            self.q_index[j].map_or(0.0, |i| s.q_joint[i])
        });
        (base, links)
    }

    /// Step `k`'s frame of sample `s` with the links at `link_poses` (of `links`): what the
    /// sample holds; the policy's actions and foot targets at rest and no ball, for the caller
    /// to fill in where it knows them.
    fn frame<'a>(
        &self,
        k: usize,
        s: &shared_types::sample::SensorSample,
        base: &nalgebra::Isometry3<f64>,
        links: &[nalgebra::Isometry3<f64>],
        link_poses: &'a [Pose],
        start_x_m: f64,
    ) -> StepFrame<'a> {
        let v3 = |v: Vector3<f64>| [v.x, v.y, v.z];
        StepFrame {
            step: k as u64,
            time_s: s.time_s,
            foot_pos_f_world: self.foot_links.map(|i| v3(links[i].translation.vector)),
            grf_f_world_n: std::array::from_fn(|l| {
                v3(base.rotation * Vector3::from(s.grf_f_base[l]))
            }),
            contact: s.contact.map(|c| c != 0),
            roll_rad: s.imu.roll_rad,
            pitch_rad: s.imu.pitch_rad,
            base_height_m: s.truth.base_height_m,
            distance_m: s.truth.base_pos_f_world[0] - start_x_m,
            reward: s.reward,
            ..StepFrame::at_rest(link_poses)
        }
    }
}

/// Calls `sink` with every step of the trace as a [`StepFrame`], in order (see the module
/// docs for where each field comes from). `file` names the trace in errors.
pub fn for_each_frame(
    trace: &Trace,
    file: &str,
    mut sink: impl FnMut(&StepFrame<'_>) -> Result<(), RecordingError>,
) -> Result<(), RecordingError> {
    if trace.steps.is_empty() {
        return Err(RecordingError::Empty {
            file: file.to_string(),
        });
    }
    let (mut sim, mut controller) = trace::rebuild(&trace.header, file)?;
    let spec = trace.header.spec;
    let sim_err = |step, source| RecordingError::Sim {
        file: file.to_string(),
        step,
        source,
    };
    let first = SimEndpoint::reset(&mut sim, &spec).map_err(|e| sim_err(0, e))?;
    let kin = FrameKinematics::new(sim.description());
    let with_ball = spec.scenario.ball.is_some();
    let start_x_m = first.truth.base_pos_f_world[0];
    let mut prev = first;
    for (k, step) in trace.steps.iter().enumerate() {
        let refused = |source| RecordingError::Controller {
            file: file.to_string(),
            step: k,
            source,
        };
        // The controller's three stages on the sample before this step, as the episode ran them.
        let obs = controller.observe(&prev).map_err(refused)?;
        let actions = controller
            .policy_actions(prev.step, &obs)
            .map_err(refused)?;
        let feet_f_base = controller.foot_targets_f_base(&prev, &actions);
        let q = controller
            .targets_from_actions(&prev, &actions)
            .map_err(refused)?;
        if let Some(joint) = (0..q.len()).find(|&j| q[j].to_bits() != step.q_target[j].to_bits()) {
            return Err(RecordingError::TargetsDiffer {
                file: file.to_string(),
                step: k,
                joint,
                recomputed: q[joint],
                recorded: step.q_target[joint],
            });
        }
        let s = &step.sample;
        let ball_pose_f_world = if with_ball {
            let driven =
                SimEndpoint::step(&mut sim, &prev, &step.q_target).map_err(|e| sim_err(k, e))?;
            if !trace::bits_equal(&driven, s) {
                return Err(RecordingError::SimDiverges {
                    file: file.to_string(),
                    step: k,
                });
            }
            sim.ball_pose_f_world().map(|(t, q)| Pose::new(t, q))
        } else {
            None
        };
        let (base, links) = kin.poses(s);
        let link_poses: Vec<Pose> = links.iter().map(pose_of).collect();
        let frame = StepFrame {
            // A base-frame point: drawn with the base where this step left it, as the feet are.
            foot_target_f_world: feet_f_base
                .map(|p| (base * nalgebra::Point3::from(p.to_array())).coords.into()),
            actions,
            ball_pose_f_world,
            ..kin.frame(k, s, &base, &links, &link_poses, start_x_m)
        };
        sink(&frame)?;
        prev = *s;
    }
    Ok(())
}

/// Writes the recording of `trace` to `out` (a `.rrd` file); returns the steps written.
/// `file` names the trace in errors, `description` says where it came from.
#[cfg(feature = "rerun")]
pub fn write(
    trace: &Trace,
    file: &str,
    description: &str,
    out: &Path,
) -> Result<u64, RecordingError> {
    use quadsim_viewer::{BallSpec, Recorder, RecorderOptions};
    let setup = setup(trace, file, description)?;
    let options = RecorderOptions {
        ball: setup.ball_radius_m.map(|radius_m| BallSpec {
            radius_m,
            color_rgba: [70, 130, 230, 255],
        }),
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create_with(out, &setup.info, &setup.robot, &setup.terrain, &options)?;
    for_each_frame(trace, file, |frame| Ok(rec.log_step(frame)?))?;
    Ok(rec.finish()?)
}

/// Writes the recording of a realtime trace to `out` (a `.rrd` file): every step from its
/// sample as in [`write`], with where the servo targets came from on the `servo targets` lane
/// and the deadline misses as a series and a text log ([`quadsim_viewer::RecorderOptions::realtime`]).
/// Such a trace holds no policy (it ran in another process), so no actions or foot targets
/// are drawn. Returns the steps written.
#[cfg(feature = "rerun")]
pub fn write_realtime(
    trace: &RealtimeTrace,
    file: &str,
    description: &str,
    out: &Path,
) -> Result<u64, RecordingError> {
    use quadsim_viewer::{Recorder, RecorderOptions, ServoTargets};
    use sim_server::rt_trace::Applied;
    if trace.steps.is_empty() {
        return Err(RecordingError::Empty {
            file: file.to_string(),
        });
    }
    let h = &trace.header;
    let setup = setup_of(
        &EpisodeView {
            robot_urdf: &h.robot_urdf,
            robot_source: &h.robot_source,
            spec: &h.spec,
            sim: &h.sim,
            samples: trace.steps.iter().map(|s| &s.sample).collect(),
            policy: format!("realtime at {} Hz, wait {}", h.rate_hz, h.wait_mode),
            result: &trace.result,
            state_hash: h.state_hash,
            quadsim_version: &h.quadsim_version,
        },
        file,
        description,
    )?;
    let options = RecorderOptions {
        realtime: true,
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create_with(out, &setup.info, &setup.robot, &setup.terrain, &options)?;
    let mut sim = rollouts::rt_replay::rebuild(trace, file)?;
    let first = SimEndpoint::reset(&mut sim, &h.spec).map_err(|source| RecordingError::Sim {
        file: file.to_string(),
        step: 0,
        source,
    })?;
    let kin = FrameKinematics::new(sim.description());
    let start_x_m = first.truth.base_pos_f_world[0];
    for (k, step) in trace.steps.iter().enumerate() {
        let (base, links) = kin.poses(&step.sample);
        let link_poses: Vec<Pose> = links.iter().map(pose_of).collect();
        rec.log_step(&kin.frame(k, &step.sample, &base, &links, &link_poses, start_x_m))?;
        rec.log_servo_targets(
            k as u64,
            match step.applied {
                Applied::Own => ServoTargets::Own,
                Applied::Held { from } => ServoTargets::Held { from },
                Applied::Stand => ServoTargets::Stand,
            },
        )?;
    }
    Ok(rec.finish()?)
}

/// Without the `rerun` feature: refuses, saying how to rebuild.
#[cfg(not(feature = "rerun"))]
pub fn write_realtime(
    _trace: &RealtimeTrace,
    _file: &str,
    _description: &str,
    out: &Path,
) -> Result<u64, RecordingError> {
    ensure_available(out).map(|()| 0)
}

/// Without the `rerun` feature: refuses, saying how to rebuild.
#[cfg(not(feature = "rerun"))]
pub fn write(
    _trace: &Trace,
    _file: &str,
    _description: &str,
    out: &Path,
) -> Result<u64, RecordingError> {
    ensure_available(out).map(|()| 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use policy_runtime::PolicyFile;
    use rollouts::rollout::run_episode;
    use rollouts::trace::{TraceHeader, TraceStep};
    use shared_types::config::SimConfig;
    use shared_types::episode::EpisodeSpec;
    use shared_types::observation::ObservationSpace;
    use shared_types::robot::BUNDLED_URDF;
    use shared_types::scenario::BallLaunch;
    use shared_types::scenario::Terrain;

    /// A short closed-loop episode (θ ≠ 0, so the actions depend on the samples) as a trace.
    fn traced(scenario: Scenario, seed: u64, steps: u64) -> Trace {
        let mut file = PolicyFile::zero(ObservationSpace::ImuForce, Default::default());
        for (i, v) in file.theta.values.iter_mut().enumerate() {
            *v = 0.01 * ((i % 7) as f64 - 3.0);
        }
        let spec = EpisodeSpec {
            scenario,
            seed,
            horizon_steps: steps,
            stop_at_distance_m: None,
        };
        let desc = RobotDescription::bundled();
        let mut header = TraceHeader::of_episode(
            &file.to_json_string().unwrap(),
            spec,
            &SimConfig::default(),
            BUNDLED_URDF,
            &desc.source,
            0,
        );
        let (mut sim, mut controller) = trace::rebuild(&header, "test").unwrap();
        let mut recorded = Vec::new();
        let result = run_episode(&mut sim, &mut controller, &spec, |s, q| {
            recorded.push(TraceStep {
                q_target: *q,
                sample: *s,
            })
        })
        .unwrap();
        header.state_hash = result.state_hash;
        Trace {
            header,
            steps: recorded,
            result,
        }
    }

    /// The owned parts of a frame that the tests look at.
    struct Seen {
        step: u64,
        base: Pose,
        links: usize,
        feet: [[f64; 3]; 4],
        grf: [[f64; 3]; 4],
        contact: [bool; 4],
        targets: [[f64; 3]; 4],
        distance_m: f64,
        ball: Option<Pose>,
    }

    fn frames(t: &Trace) -> Result<Vec<Seen>, RecordingError> {
        let mut seen = Vec::new();
        for_each_frame(t, "test", |f| {
            seen.push(Seen {
                step: f.step,
                base: f.link_poses_f_world[RobotDescription::bundled().root],
                links: f.link_poses_f_world.len(),
                feet: f.foot_pos_f_world,
                grf: f.grf_f_world_n,
                contact: f.contact,
                targets: f.foot_target_f_world,
                distance_m: f.distance_m,
                ball: f.ball_pose_f_world,
            });
            Ok(())
        })?;
        Ok(seen)
    }

    fn rough() -> Scenario {
        Scenario::on(Terrain::Rough {
            max_height_m: 0.104,
        })
    }

    #[test]
    fn every_frame_is_its_trace_step() {
        let t = traced(rough(), 3, 80);
        let seen = frames(&t).unwrap();
        assert_eq!(seen.len(), 80);
        let desc = RobotDescription::bundled();
        for (k, (f, s)) in seen.iter().zip(&t.steps).enumerate() {
            let s = &s.sample;
            assert_eq!(f.step, k as u64);
            assert_eq!(f.links, desc.links.len());
            assert_eq!(f.base.translation_m, s.truth.base_pos_f_world, "step {k}");
            assert_eq!(f.base.rotation_xyzw, s.truth.base_quat_f_world, "step {k}");
            assert_eq!(f.contact, s.contact.map(|c| c != 0));
            for l in 0..4 {
                // The world-frame GRF is the base-frame reading rotated: same length, and
                // rotated back it is the reading.
                let w = Vector3::from(f.grf[l]);
                let b = Vector3::from(s.grf_f_base[l]);
                assert!((w.norm() - b.norm()).abs() < 1e-9, "step {k} foot {l}");
                let back = base_f_world(s).rotation.inverse() * w;
                assert!((back - b).norm() < 1e-9, "step {k} foot {l}");
                // Feet sit about 0.2 m below and ±0.12 m around the base; so do their targets.
                let base = Vector3::from(s.truth.base_pos_f_world);
                for p in [f.feet[l], f.targets[l]] {
                    let d = Vector3::from(p) - base;
                    assert!(d.norm() < 0.35 && d.z < -0.05, "step {k} foot {l}: {d:?}");
                }
            }
            assert!(f.ball.is_none());
        }
        // Distance is measured from the reset sample, as the episode's result is.
        assert_eq!(
            seen.last().unwrap().distance_m.to_bits(),
            t.result.distance_m.to_bits()
        );
    }

    #[test]
    fn a_trace_whose_targets_its_policy_does_not_give_is_refused() {
        let mut t = traced(rough(), 3, 40);
        t.steps[17].q_target[4] += 1e-12;
        match frames(&t) {
            Err(RecordingError::TargetsDiffer { step, joint, .. }) => {
                assert_eq!((step, joint), (17, 4))
            }
            other => panic!("{:?}", other.map(|v| v.len())),
        }
        let mut t = traced(rough(), 3, 40);
        t.steps.clear();
        assert!(matches!(frames(&t), Err(RecordingError::Empty { .. })));
    }

    #[test]
    fn the_ball_shows_from_its_launch_and_a_sample_the_sim_does_not_give_is_refused() {
        let scenario = Scenario {
            terrain: Terrain::Flat,
            ball: Some(BallLaunch {
                time_s: 0.3,
                ..BallLaunch::default()
            }),
            dynamics: None,
        };
        let t = traced(scenario, 0, 60);
        let seen = frames(&t).unwrap();
        let first = seen.iter().position(|f| f.ball.is_some()).expect("a ball");
        assert!(
            (25..=35).contains(&first),
            "ball first posed at step {first}"
        );
        assert!(seen[first..].iter().all(|f| f.ball.is_some()));
        let mut t = traced(scenario, 0, 60);
        t.steps[44].sample.reward += 1.0;
        assert!(
            matches!(
                frames(&t),
                Err(RecordingError::SimDiverges { step: 44, .. })
            ),
            "an altered sample of a ball episode is found"
        );
    }

    #[test]
    fn the_robot_has_every_link_with_its_parent_and_shapes() {
        let desc = RobotDescription::bundled();
        let m = robot_model(&desc);
        assert_eq!(m.links.len(), desc.links.len());
        assert_eq!(m.links[desc.root].parent, None);
        for j in &desc.joints {
            assert_eq!(
                m.links[j.child].parent.as_deref(),
                Some(desc.links[j.parent].name.as_str())
            );
        }
        for (l, d) in m.links.iter().zip(&desc.links) {
            assert_eq!(l.name, d.name);
            assert_eq!(l.geometry.len(), d.collisions.len(), "{}", l.name);
        }
    }

    #[test]
    fn a_heightfield_mesh_is_the_grid_around_the_path() {
        let layout = SimConfig::default().terrain;
        let model = TerrainModel::build(rough().terrain, &layout, 3);
        let g = model.grid.as_ref().unwrap();
        let mesh = terrain_mesh(&rough(), 3, &layout, [-1.0, 2.0], [-0.5, 0.5]);
        assert!(mesh.vertices_f_world.len() < 60 * 20, "cropped to the path");
        for v in &mesh.vertices_f_world {
            assert!(
                (-1.2..=2.2).contains(&v[0]) && (-0.7..=0.7).contains(&v[1]),
                "{v:?}"
            );
            let (ix, iy) = (
                ((v[0] - g.x0_m) / g.step_m).round() as usize,
                ((v[1] - g.y0_m) / g.step_m).round() as usize,
            );
            assert_eq!(v[2], g.heights_m[iy * g.nx + ix], "{v:?}");
        }
        assert!(
            mesh.vertices_f_world.iter().any(|v| v[2] != 0.0),
            "rough, not flat"
        );
        let incline = Scenario::on(Terrain::Incline { slope_rad: 0.1 });
        let m = terrain_mesh(&incline, 0, &layout, [0.0, 2.0], [-1.0, 1.0]);
        assert!((m.vertices_f_world[1][2] - 2.0 * 0.1f64.tan()).abs() < 1e-12);
    }

    #[cfg(not(feature = "rerun"))]
    #[test]
    fn without_the_feature_a_recording_is_refused_with_how_to_rebuild() {
        let e = ensure_available(Path::new("x.rrd"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.rrd") && e.contains("--features rerun"), "{e}");
    }
}
