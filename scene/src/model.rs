//! Plain-data scene of an episode: what the simulator hands a Rerun recorder or the software
//! renderer.
//!
//! # Frames and units
//!
//! Everything is SI (metres, seconds, newtons) and angles are radians. Positions and forces are
//! given in the **world frame** `f_world`: x forward (the direction the robot walks), y left,
//! z up, gravity along −z. A *pose* `X_f_world` maps coordinates in a body frame to `f_world`
//! (`p_world = R · p_body + t`). Link frames are the URDF link frames, whose poses the simulator
//! knows each step; geometry is placed in its link frame by a fixed `pose_f_link` (the URDF
//! `<origin>` of a `<visual>` or `<collision>`).
//!
//! Nothing here depends on quadsim's own types, so the crate can be tested and demonstrated
//! without the simulator; the integration converts quadsim's types into these.

/// Number of feet, in the fixed order [`FOOT_NAMES`].
pub const NUM_FEET: usize = 4;

/// Feet in the order every `[_; 4]` array of a [`StepFrame`] uses: front left, front right,
/// back left, back right (quadsim's leg order).
pub const FOOT_NAMES: [&str; NUM_FEET] = ["FL", "FR", "BL", "BR"];

/// Number of policy actions per control step (quadsim: clearance, penetration, and Δx, Δy, Δz of
/// each foot).
pub const NUM_ACTIONS: usize = 14;

/// Series names of the 14 actions, matching quadsim's action layout (`policy-runtime`'s
/// module table): 0 clearance height, 1 penetration depth, 2 + 3k + i the residual of foot k
/// (FL, FR, BL, BR) along base axis i (x, y, z). Override with
/// the viewer's `RecorderOptions::action_names`.
pub const DEFAULT_ACTION_NAMES: [&str; NUM_ACTIONS] = [
    "clearance",
    "penetration",
    "FL_dx",
    "FL_dy",
    "FL_dz",
    "FR_dx",
    "FR_dy",
    "FR_dz",
    "BL_dx",
    "BL_dy",
    "BL_dz",
    "BR_dx",
    "BR_dy",
    "BR_dz",
];

/// A rigid transform from a body frame to a parent frame (for link poses: to `f_world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Origin of the body frame in the parent frame (m).
    pub translation_m: [f64; 3],
    /// Orientation as a unit quaternion `[x, y, z, w]` (scalar last, as nalgebra's
    /// `Quaternion::coords` and Rerun store it).
    pub rotation_xyzw: [f64; 4],
}

impl Pose {
    /// The identity: body frame = parent frame.
    pub const IDENTITY: Pose = Pose {
        translation_m: [0.0; 3],
        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
    };

    /// A pose from a translation (m) and a unit quaternion `[x, y, z, w]`.
    pub const fn new(translation_m: [f64; 3], rotation_xyzw: [f64; 4]) -> Pose {
        Pose {
            translation_m,
            rotation_xyzw,
        }
    }

    /// A pure translation (m).
    pub const fn from_translation(translation_m: [f64; 3]) -> Pose {
        Pose {
            translation_m,
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        }
    }

    /// Whether every number is finite and the quaternion has unit norm (within 1e-6, far looser
    /// than any simulator's drift and far tighter than a wrong convention such as Euler angles).
    pub fn is_valid(&self) -> bool {
        let finite = self
            .translation_m
            .iter()
            .chain(&self.rotation_xyzw)
            .all(|v| v.is_finite());
        let norm2: f64 = self.rotation_xyzw.iter().map(|v| v * v).sum();
        finite && (norm2 - 1.0).abs() < 1e-6
    }
}

/// Primitive shape of a link's geometry, centred on its own frame (the URDF primitives).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinkShape {
    /// A box with the given half extents along its frame's x, y, z (m); URDF `<box size>` / 2.
    Box {
        /// Half extents along x, y, z (m).
        half_extents_m: [f64; 3],
    },
    /// A cylinder whose axis is the frame's z axis (the URDF convention).
    Cylinder {
        /// Radius (m).
        radius_m: f64,
        /// Half of the length along z (m); URDF `length` / 2.
        half_length_m: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius_m: f64,
    },
}

impl LinkShape {
    /// Whether every size is finite and > 0.
    pub fn is_valid(&self) -> bool {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        match *self {
            LinkShape::Box { half_extents_m } => half_extents_m.iter().all(|&v| pos(v)),
            LinkShape::Cylinder {
                radius_m,
                half_length_m,
            } => pos(radius_m) && pos(half_length_m),
            LinkShape::Sphere { radius_m } => pos(radius_m),
        }
    }
}

/// Which URDF element a piece of geometry comes from. Visual geometry is drawn solid, collision
/// geometry as a wireframe, so both can be shown on top of each other and told apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GeometryRole {
    /// A URDF `<visual>`.
    Visual,
    /// A URDF `<collision>`.
    Collision,
}

/// One piece of a link's geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkGeometry {
    /// Visual or collision.
    pub role: GeometryRole,
    /// The primitive.
    pub shape: LinkShape,
    /// Pose of the shape's frame in the link frame (the URDF `<origin>`), constant.
    pub pose_f_link: Pose,
    /// Colour as sRGB + alpha; `None` picks one by role.
    pub color_rgba: Option<[u8; 4]>,
}

/// One rigid body of the robot (a URDF link) and its geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotLink {
    /// The URDF link name; becomes the entity `world/robot/<name>`. Unique, not empty.
    pub name: String,
    /// Its URDF parent link (`None` for the root). Not used for the transforms — each link is
    /// posed directly in `f_world` from the simulator's poses, see the viewer's `Recorder`
    /// — but recorded so a reader of the file can rebuild the kinematic tree.
    pub parent: Option<String>,
    /// Geometry to draw; may be empty (e.g. a hip link with no URDF geometry still gets its
    /// frame drawn as axes).
    pub geometry: Vec<LinkGeometry>,
}

/// The robot to draw: its links in a fixed order. [`StepFrame::link_poses_f_world`] gives one
/// pose per link in this same order.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    /// Robot name (the URDF `<robot name>`), shown in the recording description.
    pub name: String,
    /// The links; the first should be the floating base (`base`).
    pub links: Vec<RobotLink>,
}

/// Terrain as a triangle mesh in `f_world` (heightfield, incline, slope course …).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TerrainMesh {
    /// Vertex positions in `f_world` (m).
    pub vertices_f_world: Vec<[f64; 3]>,
    /// Triangles as indices into `vertices_f_world`, counter-clockwise seen from above (so the
    /// computed normals point up, +z).
    pub triangles: Vec<[u32; 3]>,
}

impl TerrainMesh {
    /// A regular height grid: `heights_m[iy * nx + ix]` is the terrain height (m, z in
    /// `f_world`) at `x = origin_xy_m[0] + ix · cell_m[0]`, `y = origin_xy_m[1] + iy · cell_m[1]`.
    /// Two triangles per cell. This is the form of a rapier heightfield once its rows/columns
    /// are mapped to world x/y.
    ///
    /// Returns `None` if `nx` or `ny` is below 2 or `heights_m.len() != nx · ny`.
    pub fn from_height_grid(
        origin_xy_m: [f64; 2],
        cell_m: [f64; 2],
        nx: usize,
        ny: usize,
        heights_m: &[f64],
    ) -> Option<TerrainMesh> {
        if nx < 2 || ny < 2 || heights_m.len() != nx.checked_mul(ny)? {
            return None;
        }
        let mut vertices_f_world = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                vertices_f_world.push([
                    origin_xy_m[0] + ix as f64 * cell_m[0],
                    origin_xy_m[1] + iy as f64 * cell_m[1],
                    heights_m[iy * nx + ix],
                ]);
            }
        }
        let mut triangles = Vec::with_capacity(2 * (nx - 1) * (ny - 1));
        let idx = |ix: usize, iy: usize| u32::try_from(iy * nx + ix).ok();
        for iy in 0..ny - 1 {
            for ix in 0..nx - 1 {
                let (a, b) = (idx(ix, iy)?, idx(ix + 1, iy)?);
                let (c, d) = (idx(ix + 1, iy + 1)?, idx(ix, iy + 1)?);
                // Counter-clockwise from above when x is right and y is up on the page.
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
            }
        }
        Some(TerrainMesh {
            vertices_f_world,
            triangles,
        })
    }

    /// A flat rectangle `[x0, x1] × [y0, y1]` tilted about the y axis so that its height rises
    /// by `tan(angle_rad)` per metre of x (an incline or slope going up in +x), through z = 0 at
    /// x = 0.
    pub fn incline(x_range_m: [f64; 2], y_range_m: [f64; 2], angle_rad: f64) -> TerrainMesh {
        let slope = angle_rad.tan();
        let [x0, x1] = x_range_m;
        let [y0, y1] = y_range_m;
        TerrainMesh {
            vertices_f_world: vec![
                [x0, y0, x0 * slope],
                [x1, y0, x1 * slope],
                [x1, y1, x1 * slope],
                [x0, y1, x0 * slope],
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }
}

impl TerrainMesh {
    /// Unit vertex normals, area-weighted face normals accumulated per vertex (`[0, 0, 1]` for
    /// a vertex of no triangle): how a viewer lights the mesh (the Rerun recordings' normals).
    pub fn vertex_normals(&self) -> Vec<[f64; 3]> {
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let mut normals = vec![[0.0f64; 3]; self.vertices_f_world.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.vertices_f_world[i as usize]);
            let (u, w) = (sub(b, a), sub(c, a));
            let n = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            for &i in t {
                let acc = &mut normals[i as usize];
                for k in 0..3 {
                    acc[k] += n[k];
                }
            }
        }
        normals
            .iter()
            .map(|n| {
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if len > 0.0 {
                    n.map(|x| x / len)
                } else {
                    [0.0, 0.0, 1.0]
                }
            })
            .collect()
    }

    /// A height-coded sRGB colour per vertex (dark green at the lowest vertex to sand at the
    /// highest), so bumps read even under flat lighting (the Rerun recordings' colours).
    pub fn height_colors(&self) -> Vec<[u8; 3]> {
        let (lo, hi) = self
            .vertices_f_world
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v[2]), hi.max(v[2]))
            });
        let span = if hi > lo { hi - lo } else { 1.0 };
        self.vertices_f_world
            .iter()
            .map(|v| {
                let s = ((v[2] - lo) / span).clamp(0.0, 1.0);
                let mix = |a: f64, b: f64| (a + (b - a) * s).round() as u8;
                [mix(70.0, 205.0), mix(95.0, 190.0), mix(70.0, 150.0)]
            })
            .collect()
    }
}

/// A ball (the push test's projectile), drawn as a sphere posed each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallSpec {
    /// Radius (m).
    pub radius_m: f64,
    /// Colour as sRGB + alpha.
    pub color_rgba: [u8; 4],
}

/// Who made the recording and from what: shown in the viewer and stored as recording
/// properties, so a file can be traced back to its run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordingInfo {
    /// Hash of the policy file that drove the robot (hex).
    pub policy_hash: String,
    /// Scenario name, e.g. `rough:0.104`, `incline:5`, `push`.
    pub scenario: String,
    /// Episode seed.
    pub seed: u64,
    /// Hash of the resolved simulator/controller config (hex).
    pub config_hash: String,
    /// Free text (Markdown), e.g. the command line that made the recording.
    pub description: String,
}

/// Where a realtime step's servo targets came from (a realtime trace's record of each step,
/// shown on its recording's `servo targets` lane).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServoTargets {
    /// The step's own action, in time.
    Own,
    /// A deadline miss: the action of step `from` held.
    Held {
        /// The step whose action was held.
        from: u64,
    },
    /// A deadline miss with no action to hold, or too many in a row: the standing pose.
    Stand,
}

/// What happened in one control step. Borrowed, fixed-size data so logging allocates nothing
/// of its own per step beyond what Rerun's serialisation needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepFrame<'a> {
    /// Control step index (the `step` timeline), 0 for the first step.
    pub step: u64,
    /// Simulated time at the end of the step (s; the `sim_time` timeline).
    pub time_s: f64,
    /// World pose of every link, in [`RobotModel::links`] order.
    pub link_poses_f_world: &'a [Pose],
    /// Foot contact points (centre of the foot sphere) in `f_world` (m), [`FOOT_NAMES`] order.
    pub foot_pos_f_world: [[f64; 3]; NUM_FEET],
    /// Ground reaction force on each foot in `f_world` (N), applied at the foot.
    pub grf_f_world_n: [[f64; 3]; NUM_FEET],
    /// Whether each foot touches the ground.
    pub contact: [bool; NUM_FEET],
    /// Where the gait wants each foot, in `f_world` (m).
    pub foot_target_f_world: [[f64; 3]; NUM_FEET],
    /// Base roll about its x axis (rad).
    pub roll_rad: f64,
    /// Base pitch about its y axis (rad).
    pub pitch_rad: f64,
    /// Base height above the terrain or world origin, as the simulator defines it (m).
    pub base_height_m: f64,
    /// Forward distance travelled since the episode start (m, along world x).
    pub distance_m: f64,
    /// Reward of this step (unit-less).
    pub reward: f64,
    /// The raw policy outputs of this step (unit-less, before clipping/scaling).
    pub actions: [f64; NUM_ACTIONS],
    /// World pose of the ball, if the recording has one (the viewer's `RecorderOptions::ball`).
    pub ball_pose_f_world: Option<Pose>,
}

impl<'a> StepFrame<'a> {
    /// A frame of step 0 at time 0 with the links at `link_poses_f_world` and nothing else
    /// happening: feet, targets and forces at zero, no contact, level base at height 0, zero
    /// reward and actions, no ball. Fill in what a caller knows with struct update syntax
    /// (`StepFrame { contact, ..StepFrame::at_rest(&poses) }`).
    pub fn at_rest(link_poses_f_world: &'a [Pose]) -> Self {
        StepFrame {
            step: 0,
            time_s: 0.0,
            link_poses_f_world,
            foot_pos_f_world: [[0.0; 3]; NUM_FEET],
            grf_f_world_n: [[0.0; 3]; NUM_FEET],
            contact: [false; NUM_FEET],
            foot_target_f_world: [[0.0; 3]; NUM_FEET],
            roll_rad: 0.0,
            pitch_rad: 0.0,
            base_height_m: 0.0,
            distance_m: 0.0,
            reward: 0.0,
            actions: [0.0; NUM_ACTIONS],
            ball_pose_f_world: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn height_grid_makes_two_upward_triangles_per_cell() {
        let heights = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5];
        let mesh = TerrainMesh::from_height_grid([1.0, 2.0], [0.5, 0.25], 3, 2, &heights).unwrap();
        assert_eq!(mesh.vertices_f_world.len(), 6);
        assert_eq!(mesh.triangles.len(), 4);
        assert_eq!(mesh.vertices_f_world[5], [2.0, 2.25, 0.5]);
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| mesh.vertices_f_world[i as usize]);
            let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
            assert!(
                u[0] * v[1] - u[1] * v[0] > 0.0,
                "triangle {t:?} is not counter-clockwise"
            );
        }
        assert!(TerrainMesh::from_height_grid([0.0; 2], [1.0; 2], 3, 2, &heights[..5]).is_none());
    }

    #[test]
    fn incline_rises_along_x() {
        let m = TerrainMesh::incline([0.0, 2.0], [-1.0, 1.0], 0.1);
        assert!((m.vertices_f_world[1][2] - 2.0 * 0.1f64.tan()).abs() < 1e-15);
        assert_eq!(m.triangles.len(), 2);
    }

    #[test]
    fn an_inclines_normals_lean_back_and_its_colours_run_low_to_high() {
        let m = TerrainMesh::incline([0.0, 2.0], [-1.0, 1.0], 0.1);
        for n in m.vertex_normals() {
            assert!(
                (n[0] + 0.1f64.sin()).abs() < 1e-12 && n[1].abs() < 1e-12,
                "{n:?}"
            );
            assert!((n[2] - 0.1f64.cos()).abs() < 1e-12, "{n:?}");
        }
        let c = m.height_colors();
        assert_eq!((c[0], c[1]), ([70, 95, 70], [205, 190, 150]));
        let lone = TerrainMesh {
            vertices_f_world: vec![[0.0; 3]],
            triangles: vec![],
        };
        assert_eq!(lone.vertex_normals(), vec![[0.0, 0.0, 1.0]]);
    }

    #[test]
    fn pose_validity() {
        assert!(Pose::IDENTITY.is_valid());
        assert!(!Pose::new([0.0; 3], [0.0, 0.0, 0.0, 0.5]).is_valid());
        assert!(!Pose::new([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]).is_valid());
        assert!(!LinkShape::Sphere { radius_m: 0.0 }.is_valid());
    }
}
