//! The [`Recorder`]: turns [`StepFrame`]s into a Rerun `.rrd` file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::rerun;

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, Grid, Horizontal, Spatial3DView, StateTimelineView,
    TextDocumentView, TimePanel, TimeSeriesView,
};
use rerun::external::arrow::array::{ArrayRef, UInt64Array};
use rerun::{
    AnyValues, Arrows3D, AsComponents, Boxes3D, Color, Cylinders3D, Ellipsoids3D, EntityPath,
    EntityPathPart, FillMode, Mesh3D, Points3D, Quaternion, RecordingStream,
    RecordingStreamBuilder, Scalars, SeriesLines, StateChange, StateConfiguration, TextDocument,
    TextLog, Transform3D, TransformAxes3D, ViewCoordinates,
};

use crate::error::RecordError;
use crate::layout::{paths, APPLICATION_ID, TIMELINE_SIM_TIME, TIMELINE_STEP};
use crate::model::{
    BallSpec, GeometryRole, LinkShape, Pose, RecordingInfo, RobotModel, ServoTargets, StepFrame,
    TerrainMesh, DEFAULT_ACTION_NAMES, FOOT_NAMES, NUM_ACTIONS, NUM_FEET,
};

/// How a recording is drawn. `Default` suits quadsim's ~3 kg robot.
#[derive(Clone, Debug, PartialEq)]
pub struct RecorderOptions {
    /// Length of a GRF arrow per newton (m/N). Default 0.01: a 14 N stance force of a trotting
    /// 2.9 kg robot draws 14 cm, about half the leg length, readable next to the body.
    pub grf_arrow_m_per_n: f64,
    /// The ball, if the scenario has one; then each [`StepFrame::ball_pose_f_world`] poses it.
    pub ball: Option<BallSpec>,
    /// Series names of the 14 actions (default [`DEFAULT_ACTION_NAMES`]).
    pub action_names: [String; NUM_ACTIONS],
    /// Whether to store a default layout (3D view + plots). Without it the viewer guesses one.
    pub blueprint: bool,
    /// A realtime trace's recording: each step's servo-target source
    /// ([`Recorder::log_servo_targets`]) on a `servo targets` lane, with the deadline misses as
    /// a series and a text log, in place of the policy's actions and foot targets, which such
    /// a trace does not hold (the policy ran in another process).
    pub realtime: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            grf_arrow_m_per_n: 0.01,
            ball: None,
            action_names: DEFAULT_ACTION_NAMES.map(String::from),
            blueprint: true,
            realtime: false,
        }
    }
}

// Colours: sRGB + alpha.
const VISUAL_RGBA: [u8; 4] = [150, 160, 178, 255];
const COLLISION_RGBA: [u8; 4] = [255, 150, 30, 255];
const STANCE_RGBA: [u8; 4] = [40, 200, 90, 255];
const SWING_RGBA: [u8; 4] = [210, 210, 210, 255];
const GRF_RGBA: [u8; 4] = [230, 50, 50, 255];
const TARGET_RGBA: [u8; 4] = [240, 200, 0, 255];
const FOOT_MARKER_RADIUS_M: f32 = 0.014;
const TARGET_MARKER_RADIUS_M: f32 = 0.007;
const GRF_ARROW_RADIUS_M: f32 = 0.004;
const LINK_AXES_LENGTH_M: f32 = 0.03;
const STANCE: &str = "stance";
const SWING: &str = "swing";
const OWN_RGBA: [u8; 4] = [40, 200, 90, 255];
const HELD_RGBA: [u8; 4] = [240, 160, 0, 255];
const STAND_RGBA: [u8; 4] = [220, 40, 40, 255];

/// The `servo targets` lane's value of `t`.
fn servo_targets_state(t: ServoTargets) -> &'static str {
    match t {
        ServoTargets::Own => "own action",
        ServoTargets::Held { .. } => "held action",
        ServoTargets::Stand => "standing pose",
    }
}

/// Entity paths resolved once at creation, so a step only clones `Arc`s.
struct StepPaths {
    links: Vec<EntityPath>,
    feet: [EntityPath; NUM_FEET],
    grf: [EntityPath; NUM_FEET],
    target: [EntityPath; NUM_FEET],
    contact_state: [EntityPath; NUM_FEET],
    ball: EntityPath,
    attitude: EntityPath,
    base_height: EntityPath,
    distance: EntityPath,
    reward: EntityPath,
    grf_norm: EntityPath,
    contact: EntityPath,
    actions: EntityPath,
    servo_targets: EntityPath,
    deadline_miss: EntityPath,
    deadline_log: EntityPath,
}

/// Writes one episode to a Rerun `.rrd` file.
///
/// # Layout
///
/// | entity | what | when |
/// | --- | --- | --- |
/// | `world` | view coordinates: x forward, y left, z up | static |
/// | `world/terrain` | [`TerrainMesh`] as a mesh, coloured by height | static |
/// | `world/robot/<link>` | the link's pose in `f_world` (a [`Transform3D`]) | each step |
/// | `world/robot/<link>/{visual,collision}_<k>` | shape posed by `pose_f_link` | static |
/// | `world/feet/<foot>` | foot point, green in stance, grey in swing | each step |
/// | `world/feet/<foot>/grf` | GRF arrow at the foot, `f_world`, scaled by `grf_arrow_m_per_n` | each step |
/// | `world/feet/<foot>/target` | the gait's foot target | each step |
/// | `world/ball` | ball pose; its sphere from the first step that gives a pose | each step it is given |
/// | `plots/…` | scalars, see [`paths`] | each step |
/// | `description` | Markdown of the [`RecordingInfo`] | static |
///
/// Links are posed **flat** under `world/robot/` from their world poses rather than nested by
/// URDF parent: the simulator already has every link's world pose, so each transform is the
/// simulator's value rounded once to Rerun's f32 — nesting would need relative poses computed
/// from two rounded world poses and would stack their rounding along each leg. The URDF parent
/// is kept in the recording properties.
///
/// Timelines: `step` (sequence) and `sim_time` (duration). Rerun stores translations and
/// rotations as f32 and scalars as f64.
///
/// Dropping a `Recorder` without [`finish`](Recorder::finish) still closes the file, but
/// swallows write errors.
///
/// ```no_run
/// use quadsim_viewer::*;
/// # fn main() -> Result<(), RecordError> {
/// let robot = RobotModel {
///     name: "quad".into(),
///     links: vec![RobotLink {
///         name: "base".into(),
///         parent: None,
///         geometry: vec![LinkGeometry {
///             role: GeometryRole::Collision,
///             shape: LinkShape::Box { half_extents_m: [0.13, 0.055, 0.035] },
///             pose_f_link: Pose::IDENTITY,
///             color_rgba: None,
///         }],
///     }],
/// };
/// let terrain = TerrainMesh::incline([-1.0, 3.0], [-1.0, 1.0], 0.0);
/// let mut rec = Recorder::create("episode.rrd", &RecordingInfo::default(), &robot, &terrain)?;
/// let poses = [Pose::from_translation([0.0, 0.0, 0.19])];
/// rec.log_step(&StepFrame {
///     time_s: 0.01,
///     grf_f_world_n: [[0.0, 0.0, 7.0]; 4],
///     contact: [true; 4],
///     base_height_m: 0.19,
///     ..StepFrame::at_rest(&poses)
/// })?;
/// rec.finish()?;
/// # Ok(()) }
/// ```
pub struct Recorder {
    rec: RecordingStream,
    path: PathBuf,
    paths: StepPaths,
    grf_arrow_m_per_n: f64,
    /// The ball, until its first pose is logged (then `None`: its sphere is drawn from there on).
    ball_pending: Option<BallSpec>,
    has_ball: bool,
    last_contact: Option<[bool; NUM_FEET]>,
    realtime: bool,
    /// The last servo-target source logged (realtime recordings), to log the lane's changes only.
    last_targets: Option<ServoTargets>,
    steps_logged: u64,
}

fn part(s: &str) -> EntityPathPart {
    EntityPathPart::new(s)
}

/// `world/robot/<link>` etc. built from parts, so a link name with `/` or spaces stays one
/// path component instead of being parsed.
fn path_of(prefix: &str, names: &[&str]) -> EntityPath {
    let mut parts: Vec<EntityPathPart> = prefix.split('/').map(part).collect();
    parts.extend(names.iter().map(|n| part(n)));
    EntityPath::new(parts)
}

fn color(rgba: [u8; 4]) -> Color {
    Color::from_unmultiplied_rgba(rgba[0], rgba[1], rgba[2], rgba[3])
}

fn v3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

fn transform_of(pose: &Pose) -> Transform3D {
    Transform3D::from_translation_rotation(
        v3(pose.translation_m),
        Quaternion::from_xyzw(pose.rotation_xyzw.map(|x| x as f32)),
    )
}

impl Recorder {
    /// Creates `path` (truncating it) and writes the static part: description, robot
    /// geometry, terrain, and the default layout, with [`RecorderOptions::default`].
    pub fn create(
        path: impl AsRef<Path>,
        info: &RecordingInfo,
        robot: &RobotModel,
        terrain: &TerrainMesh,
    ) -> Result<Recorder, RecordError> {
        Recorder::create_with(path, info, robot, terrain, &RecorderOptions::default())
    }

    /// [`create`](Recorder::create) with explicit options.
    pub fn create_with(
        path: impl AsRef<Path>,
        info: &RecordingInfo,
        robot: &RobotModel,
        terrain: &TerrainMesh,
        options: &RecorderOptions,
    ) -> Result<Recorder, RecordError> {
        let path = path.as_ref().to_path_buf();
        let invalid = |reason: String| RecordError::InvalidInput {
            path: path.clone(),
            reason,
        };
        validate(robot, terrain, options).map_err(invalid)?;

        let mut builder = RecordingStreamBuilder::new(APPLICATION_ID)
            // A file was asked for: ignore `RERUN=off` in the environment.
            .enabled(true)
            // Chunks cut by size only, never by the wall clock's 200 ms tick: the same steps
            // then make the same chunks however fast they were logged.
            .batcher_config(rerun::log::ChunkBatcherConfig {
                flush_tick: std::time::Duration::MAX,
                ..rerun::log::ChunkBatcherConfig::DEFAULT
            })
            .recording_name(format!("{} seed {}", info.scenario, info.seed));
        if options.blueprint {
            // Default, not active: a user's own layout for `quadsim` in the viewer wins; "reset
            // blueprint" brings this one back.
            builder = builder.with_default_blueprint(blueprint(options.realtime));
        }
        let rec = builder.save(&path).map_err(|source| RecordError::Create {
            path: path.clone(),
            source,
        })?;
        // No wall-clock `log_time` timeline: only simulated time and steps mean anything here,
        // and leaving it out keeps the file's data a function of its input.
        rec.set_log_time_enabled(false);

        let paths = StepPaths {
            links: robot
                .links
                .iter()
                .map(|l| path_of(paths::ROBOT, &[&l.name]))
                .collect(),
            feet: FOOT_NAMES.map(|f| path_of(paths::FEET, &[f])),
            grf: FOOT_NAMES.map(|f| path_of(paths::FEET, &[f, "grf"])),
            target: FOOT_NAMES.map(|f| path_of(paths::FEET, &[f, "target"])),
            contact_state: FOOT_NAMES.map(|f| path_of(paths::CONTACT_STATE, &[f])),
            ball: path_of(paths::BALL, &[]),
            attitude: path_of(paths::ATTITUDE, &[]),
            base_height: path_of(paths::BASE_HEIGHT, &[]),
            distance: path_of(paths::DISTANCE, &[]),
            reward: path_of(paths::REWARD, &[]),
            grf_norm: path_of(paths::GRF_NORM, &[]),
            contact: path_of(paths::CONTACT, &[]),
            actions: path_of(paths::ACTIONS, &[]),
            servo_targets: path_of(paths::SERVO_TARGETS, &[]),
            deadline_miss: path_of(paths::DEADLINE_MISS, &[]),
            deadline_log: path_of(paths::DEADLINE_LOG, &[]),
        };
        let recorder = Recorder {
            rec,
            path,
            paths,
            grf_arrow_m_per_n: options.grf_arrow_m_per_n,
            ball_pending: options.ball,
            has_ball: options.ball.is_some(),
            last_contact: None,
            realtime: options.realtime,
            last_targets: None,
            steps_logged: 0,
        };
        recorder.log_static(info, robot, terrain, options)?;
        Ok(recorder)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How many steps [`log_step`](Recorder::log_step) has accepted.
    pub fn steps_logged(&self) -> u64 {
        self.steps_logged
    }

    fn log_err(&self, source: rerun::RecordingStreamError) -> RecordError {
        RecordError::Write {
            path: self.path.clone(),
            source,
        }
    }

    fn put(&self, ent: &EntityPath, what: &dyn AsComponents) -> Result<(), RecordError> {
        self.rec.log(ent.clone(), what).map_err(|e| self.log_err(e))
    }

    fn put_static(
        &self,
        ent: impl Into<EntityPath>,
        what: &dyn AsComponents,
    ) -> Result<(), RecordError> {
        self.rec.log_static(ent, what).map_err(|e| self.log_err(e))
    }

    fn log_static(
        &self,
        info: &RecordingInfo,
        robot: &RobotModel,
        terrain: &TerrainMesh,
        options: &RecorderOptions,
    ) -> Result<(), RecordError> {
        // Properties: machine-readable provenance, shown in the viewer's recording panel.
        let text = |s: &str| [rerun::components::Text::from(s)];
        let parents: Vec<String> = robot
            .links
            .iter()
            .map(|l| format!("{}:{}", l.name, l.parent.as_deref().unwrap_or("")))
            .collect();
        let seed: ArrayRef = Arc::new(UInt64Array::from(vec![info.seed]));
        let props = AnyValues::default()
            .with_component::<rerun::components::Text>("policy_hash", text(&info.policy_hash))
            .with_component::<rerun::components::Text>("scenario", text(&info.scenario))
            .with_component_from_data("seed", seed)
            .with_component::<rerun::components::Text>("config_hash", text(&info.config_hash))
            .with_component::<rerun::components::Text>("robot", text(&robot.name))
            .with_component::<rerun::components::Text>(
                "link_parents",
                parents
                    .iter()
                    .map(|s| rerun::components::Text::from(s.as_str())),
            );
        self.rec
            .send_property(paths::PROPERTY, &props)
            .map_err(|e| self.log_err(e))?;
        self.put_static(
            paths::DESCRIPTION,
            &TextDocument::from_markdown(description_markdown(info, robot)),
        )?;

        self.put_static(paths::WORLD, &ViewCoordinates::FLU())?;
        self.log_terrain(terrain)?;

        for (link, ent) in robot.links.iter().zip(&self.paths.links) {
            if link.geometry.is_empty() {
                // No shape: still show where the frame is.
                self.put_static(ent.clone(), &TransformAxes3D::new(LINK_AXES_LENGTH_M))?;
            }
            let mut counts = [0usize; 2];
            for g in &link.geometry {
                let (role, k) = match g.role {
                    GeometryRole::Visual => ("visual", &mut counts[0]),
                    GeometryRole::Collision => ("collision", &mut counts[1]),
                };
                let child = ent.join(&EntityPath::new(vec![part(&format!("{role}_{k}"))]));
                *k += 1;
                let (fill, default_rgba) = match g.role {
                    GeometryRole::Visual => (FillMode::Solid, VISUAL_RGBA),
                    GeometryRole::Collision => (FillMode::MajorWireframe, COLLISION_RGBA),
                };
                let c = color(g.color_rgba.unwrap_or(default_rgba));
                self.put_static(child.clone(), &transform_of(&g.pose_f_link))?;
                match g.shape {
                    LinkShape::Box { half_extents_m } => self.put_static(
                        child,
                        &Boxes3D::from_half_sizes([v3(half_extents_m)])
                            .with_fill_mode(fill)
                            .with_colors([c]),
                    )?,
                    LinkShape::Cylinder {
                        radius_m,
                        half_length_m,
                    } => self.put_static(
                        child,
                        // Rerun's cylinders lie along local +z, as URDF's do.
                        &Cylinders3D::from_lengths_and_radii(
                            [2.0 * half_length_m as f32],
                            [radius_m as f32],
                        )
                        .with_fill_mode(fill)
                        .with_colors([c]),
                    )?,
                    LinkShape::Sphere { radius_m } => self.put_static(
                        child,
                        &Ellipsoids3D::from_radii([radius_m as f32])
                            .with_fill_mode(fill)
                            .with_colors([c]),
                    )?,
                }
            }
        }

        // Series names and styles; static so they cost nothing per step.
        let names = |ent: &str, names: &[&str]| {
            self.put_static(ent, &SeriesLines::new().with_names(names.iter().copied()))
        };
        names(paths::ATTITUDE, &["roll (rad)", "pitch (rad)"])?;
        names(paths::BASE_HEIGHT, &["base height (m)"])?;
        names(paths::DISTANCE, &["forward distance (m)"])?;
        names(paths::REWARD, &["reward"])?;
        let grf_names = FOOT_NAMES.map(|f| format!("{f} |GRF| (N)"));
        names(paths::GRF_NORM, &grf_names.each_ref().map(String::as_str))?;
        let contact_names = FOOT_NAMES.map(|f| format!("{f} contact"));
        names(
            paths::CONTACT,
            &contact_names.each_ref().map(String::as_str),
        )?;
        if options.realtime {
            names(paths::DEADLINE_MISS, &["deadline miss"])?;
            self.put_static(
                paths::SERVO_TARGETS,
                &StateConfiguration::new()
                    .with_values([
                        servo_targets_state(ServoTargets::Own),
                        servo_targets_state(ServoTargets::Held { from: 0 }),
                        servo_targets_state(ServoTargets::Stand),
                    ])
                    .with_colors([color(OWN_RGBA), color(HELD_RGBA), color(STAND_RGBA)]),
            )?;
        } else {
            let action_names: Vec<&str> = options.action_names.iter().map(String::as_str).collect();
            names(paths::ACTIONS, &action_names)?;
        }
        for ent in &self.paths.contact_state {
            self.put_static(
                ent.clone(),
                &StateConfiguration::new()
                    .with_values([STANCE, SWING])
                    .with_colors([color(STANCE_RGBA), color(SWING_RGBA)]),
            )?;
        }
        Ok(())
    }

    fn log_terrain(&self, terrain: &TerrainMesh) -> Result<(), RecordError> {
        let positions: Vec<[f32; 3]> = terrain.vertices_f_world.iter().map(|&v| v3(v)).collect();
        // Rerun lights meshes by their vertex normals; without them a heightfield renders as a
        // flat silhouette.
        let normals: Vec<[f32; 3]> = terrain.vertex_normals().into_iter().map(v3).collect();
        let colors: Vec<Color> = terrain
            .height_colors()
            .into_iter()
            .map(|[r, g, b]| Color::from_rgb(r, g, b))
            .collect();
        self.put_static(
            paths::TERRAIN,
            &Mesh3D::new(positions)
                .with_triangle_indices(terrain.triangles.iter().copied())
                .with_vertex_normals(normals)
                .with_vertex_colors(colors),
        )
    }

    /// Logs one control step on the `step` and `sim_time` timelines.
    ///
    /// Fails if the number of link poses differs from the robot's links, or a pose is not
    /// finite with a unit quaternion; nothing of that step is written then.
    pub fn log_step(&mut self, frame: &StepFrame<'_>) -> Result<(), RecordError> {
        let n_links = self.paths.links.len();
        let invalid = |reason: String| RecordError::InvalidStep {
            path: self.path.clone(),
            step: frame.step,
            reason,
        };
        if frame.link_poses_f_world.len() != n_links {
            return Err(invalid(format!(
                "{} link poses for a robot of {n_links} links",
                frame.link_poses_f_world.len()
            )));
        }
        if let Some(i) = frame.link_poses_f_world.iter().position(|p| !p.is_valid()) {
            return Err(invalid(format!(
                "pose of link #{i} is not finite with a unit quaternion: {:?}",
                frame.link_poses_f_world[i]
            )));
        }
        // A recording with a ball may have steps without its pose: before a push test's ball
        // is launched it does not exist, and nothing is drawn until its first pose.
        if !self.has_ball && frame.ball_pose_f_world.is_some() {
            return Err(invalid(
                "the step gives a ball pose but the recording was created without a ball".into(),
            ));
        }
        if let Some(p) = frame.ball_pose_f_world.filter(|p| !p.is_valid()) {
            return Err(invalid(format!(
                "ball pose is not finite with a unit quaternion: {p:?}"
            )));
        }

        let step = i64::try_from(frame.step).map_err(|_| invalid("step exceeds i64".into()))?;
        self.rec.set_time_sequence(TIMELINE_STEP, step);
        self.rec.set_duration_secs(TIMELINE_SIM_TIME, frame.time_s);

        for (ent, pose) in self.paths.links.iter().zip(frame.link_poses_f_world) {
            self.put(ent, &transform_of(pose))?;
        }
        if let Some(pose) = &frame.ball_pose_f_world {
            if let Some(ball) = self.ball_pending.take() {
                self.put(
                    &self.paths.ball,
                    &Ellipsoids3D::from_radii([ball.radius_m as f32])
                        .with_fill_mode(FillMode::Solid)
                        .with_colors([color(ball.color_rgba)]),
                )?;
            }
            self.put(&self.paths.ball, &transform_of(pose))?;
        }

        let mut grf_norm = [0.0; NUM_FEET];
        for k in 0..NUM_FEET {
            let foot = v3(frame.foot_pos_f_world[k]);
            let rgba = if frame.contact[k] {
                STANCE_RGBA
            } else {
                SWING_RGBA
            };
            self.put(
                &self.paths.feet[k],
                &Points3D::new([foot])
                    .with_radii([FOOT_MARKER_RADIUS_M])
                    .with_colors([color(rgba)]),
            )?;
            let f = frame.grf_f_world_n[k];
            grf_norm[k] = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            self.put(
                &self.paths.grf[k],
                &Arrows3D::from_vectors([v3(f.map(|x| x * self.grf_arrow_m_per_n))])
                    .with_origins([foot])
                    .with_radii([GRF_ARROW_RADIUS_M])
                    .with_colors([color(GRF_RGBA)]),
            )?;
            if !self.realtime {
                self.put(
                    &self.paths.target[k],
                    &Points3D::new([v3(frame.foot_target_f_world[k])])
                        .with_radii([TARGET_MARKER_RADIUS_M])
                        .with_colors([color(TARGET_RGBA)]),
                )?;
            }
            // State lanes change only at touchdown and lift-off: log transitions only.
            if self.last_contact.map(|c| c[k]) != Some(frame.contact[k]) {
                let state = if frame.contact[k] { STANCE } else { SWING };
                self.put(&self.paths.contact_state[k], &StateChange::single(state))?;
            }
        }
        self.last_contact = Some(frame.contact);

        self.put(
            &self.paths.attitude,
            &Scalars::new([frame.roll_rad, frame.pitch_rad]),
        )?;
        self.put(
            &self.paths.base_height,
            &Scalars::new([frame.base_height_m]),
        )?;
        self.put(&self.paths.distance, &Scalars::new([frame.distance_m]))?;
        self.put(&self.paths.reward, &Scalars::new([frame.reward]))?;
        self.put(&self.paths.grf_norm, &Scalars::new(grf_norm))?;
        self.put(
            &self.paths.contact,
            &Scalars::new(frame.contact.map(|c| if c { 1.0 } else { 0.0 })),
        )?;
        if !self.realtime {
            self.put(&self.paths.actions, &Scalars::new(frame.actions))?;
        }
        self.steps_logged += 1;
        Ok(())
    }

    /// Logs where step `step`'s servo targets came from (a recording created with
    /// [`RecorderOptions::realtime`]; call it beside [`log_step`](Recorder::log_step) of the
    /// same step): the `servo targets` lane where the source changes, the deadline-miss series
    /// (1 on a miss), and a warning where a run of misses begins.
    pub fn log_servo_targets(&mut self, step: u64, t: ServoTargets) -> Result<(), RecordError> {
        if !self.realtime {
            return Err(RecordError::InvalidStep {
                path: self.path.clone(),
                step,
                reason: "servo targets given to a recording not created as realtime".into(),
            });
        }
        let seq = i64::try_from(step).map_err(|_| RecordError::InvalidStep {
            path: self.path.clone(),
            step,
            reason: "step exceeds i64".into(),
        })?;
        self.rec.set_time_sequence(TIMELINE_STEP, seq);
        let miss = t != ServoTargets::Own;
        self.put(
            &self.paths.deadline_miss,
            &Scalars::new([if miss { 1.0 } else { 0.0 }]),
        )?;
        let kind = |t: ServoTargets| servo_targets_state(t);
        if self.last_targets.map(kind) != Some(kind(t)) {
            self.put(
                &self.paths.servo_targets,
                &StateChange::single(servo_targets_state(t)),
            )?;
        }
        if miss && self.last_targets != Some(t) {
            let what = match t {
                ServoTargets::Held { from } => format!("held the action of step {from}"),
                _ => "the standing pose".to_string(),
            };
            self.put(
                &self.paths.deadline_log,
                &TextLog::new(format!("step {step}: deadline miss: {what}"))
                    .with_level(rerun::components::TextLogLevel::WARN),
            )?;
        }
        self.last_targets = Some(t);
        Ok(())
    }

    /// Flushes everything to disk and closes the file (Rerun writes the file's footer, its
    /// chunk index, on close). Returns the number of steps written.
    pub fn finish(self) -> Result<u64, RecordError> {
        let Recorder {
            rec,
            path,
            steps_logged,
            ..
        } = self;
        rec.flush_blocking().map_err(|source| RecordError::Flush {
            path: path.clone(),
            source,
        })?;
        // Dropping the last handle joins the writer thread, which writes the footer.
        drop(rec);
        match std::fs::metadata(&path) {
            Ok(m) if m.len() > 0 => Ok(steps_logged),
            Ok(_) => Err(RecordError::Empty { path }),
            Err(source) => Err(RecordError::Io { path, source }),
        }
    }
}

fn validate(
    robot: &RobotModel,
    terrain: &TerrainMesh,
    options: &RecorderOptions,
) -> Result<(), String> {
    let mut seen = std::collections::HashSet::new();
    for link in &robot.links {
        if link.name.is_empty() {
            return Err("a robot link has an empty name".into());
        }
        if !seen.insert(link.name.as_str()) {
            return Err(format!("robot link `{}` appears twice", link.name));
        }
        for g in &link.geometry {
            if !g.shape.is_valid() {
                return Err(format!(
                    "link `{}` has a shape with a non-positive or non-finite size: {:?}",
                    link.name, g.shape
                ));
            }
            if !g.pose_f_link.is_valid() {
                return Err(format!(
                    "link `{}` has a geometry pose that is not finite with a unit quaternion",
                    link.name
                ));
            }
        }
    }
    let n = terrain.vertices_f_world.len();
    if let Some(t) = terrain
        .triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= n))
    {
        return Err(format!(
            "terrain triangle {t:?} indexes past its {n} vertices"
        ));
    }
    if terrain
        .vertices_f_world
        .iter()
        .flatten()
        .any(|v| !v.is_finite())
    {
        return Err("terrain has a non-finite vertex".into());
    }
    if !(options.grf_arrow_m_per_n.is_finite() && options.grf_arrow_m_per_n > 0.0) {
        return Err("grf_arrow_m_per_n must be finite and > 0".into());
    }
    if let Some(b) = options.ball {
        if !(b.radius_m.is_finite() && b.radius_m > 0.0) {
            return Err("ball radius must be finite and > 0".into());
        }
    }
    Ok(())
}

fn description_markdown(info: &RecordingInfo, robot: &RobotModel) -> String {
    format!(
        "# quadsim recording\n\n\
         | | |\n| --- | --- |\n\
         | scenario | `{}` |\n| seed | {} |\n| policy hash | `{}` |\n| config hash | `{}` |\n\
         | robot | `{}` ({} links) |\n\n\
         World frame: x forward, y left, z up; SI units, angles in rad. \
         GRF arrows at the feet in the world frame; feet green in stance, grey in swing; \
         yellow dots are the gait's foot targets.\n\n{}\n",
        info.scenario,
        info.seed,
        info.policy_hash,
        info.config_hash,
        robot.name,
        robot.links.len(),
        info.description
    )
}

/// The default layout: the 3D world on the left, plots in a grid on the right, the `step`
/// timeline selected and following the data, so a finished file opens at its last step with
/// every plot complete (press play to replay). Contact is shown as the stance/swing lanes; its
/// 0/1 series (`plots/contact`) stays in the data for queries, as four overlapping step lines
/// would be unreadable. The blueprint tree starts collapsed to give the views room; the
/// selection panel stays, as it shows the recording's properties.
fn blueprint(realtime: bool) -> Blueprint {
    let series = |name: &str, ent: &str| TimeSeriesView::new(name).with_origin(ent).into();
    let plots = Grid::new([
        series("roll, pitch (rad)", paths::ATTITUDE),
        series("base height (m)", paths::BASE_HEIGHT),
        series("forward distance (m)", paths::DISTANCE),
        series("reward", paths::REWARD),
        series("|GRF| (N)", paths::GRF_NORM),
        StateTimelineView::new("contact")
            .with_origin(paths::CONTACT_STATE)
            .into(),
        if realtime {
            StateTimelineView::new("servo targets")
                .with_origin(paths::SERVO_TARGETS)
                .into()
        } else {
            series("actions (raw)", paths::ACTIONS)
        },
        TextDocumentView::new("recording")
            .with_origin(paths::DESCRIPTION)
            .into(),
    ])
    .with_grid_columns(2);
    let world = Spatial3DView::new("world").with_origin(paths::WORLD);
    Blueprint::new(Horizontal::new([world.into(), plots.into()]).with_column_shares([1.2, 1.0]))
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline(TIMELINE_STEP)
                .with_play_state(PlayState::Following)
                .with_state(PanelState::Collapsed),
        )
}
