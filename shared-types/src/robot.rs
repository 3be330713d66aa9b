//! The robot as described by its URDF file: links with their inertia and collision shapes,
//! joints with their origins, axes and limits, and the leg structure found in them.
//!
//! The file is the only source of the robot's numbers. [`RobotDescription::from_urdf_file`]
//! parses it with `urdf-rs` and validates everything quadsim relies on, so that the physics
//! loader and the kinematics never meet a NaN, a dangling link name or a leg without its foot
//! sensor. Every error names the file and the element.
//!
//! Leg structure: the root link (the base) carries four chains of exactly three revolute joints
//! (hip about x, upper about y, lower/knee about y, in base-frame terms) followed by one fixed
//! joint to a foot link. A leg is named by the quadrant of its hip joint's origin in the base
//! frame: x > 0 is front, y > 0 is left.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, UnitVector3, Vector3};
use std::path::Path;

/// The bundled robot's URDF text (`assets/quadsim_minimal.urdf`).
pub const BUNDLED_URDF: &str = include_str!("../assets/quadsim_minimal.urdf");
/// How errors and provenance name the bundled robot.
pub const BUNDLED_URDF_NAME: &str = "<bundled quadsim_minimal.urdf>";

/// A leg, in the index order used everywhere (arrays of four are `[FL, FR, BL, BR]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LegId {
    /// Front left.
    FL = 0,
    /// Front right.
    FR = 1,
    /// Back left.
    BL = 2,
    /// Back right.
    BR = 3,
}

/// The four legs in index order.
pub const LEGS: [LegId; 4] = [LegId::FL, LegId::FR, LegId::BL, LegId::BR];

impl LegId {
    /// The two-letter name used in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            LegId::FL => "FL",
            LegId::FR => "FR",
            LegId::BL => "BL",
            LegId::BR => "BR",
        }
    }

    /// Index in `[FL, FR, BL, BR]` arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    fn from_quadrant(front: bool, left: bool) -> Self {
        match (front, left) {
            (true, true) => LegId::FL,
            (true, false) => LegId::FR,
            (false, true) => LegId::BL,
            (false, false) => LegId::BR,
        }
    }
}

/// A collision shape in its link's frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box with these half extents (m).
    Cuboid {
        /// Half side lengths along the local x, y, z axes (m).
        half_extents: Vector3<f64>,
    },
    /// A sphere (m).
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A cylinder along its local z axis, as URDF defines it (m).
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length along the local z axis (m).
        length: f64,
    },
    /// A capsule along its local z axis; `length` is that of the cylindrical part (m).
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length along the local z axis (m).
        length: f64,
    },
}

/// One `<collision>` element.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionDesc {
    /// Pose of the shape in the link frame.
    pub origin_f_link: Isometry3<f64>,
    /// The shape.
    pub shape: Shape,
}

/// One `<link>` element.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkDesc {
    /// The link's name.
    pub name: String,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Pose of the inertial frame (centre of mass, principal or not) in the link frame.
    pub inertial_f_link: Isometry3<f64>,
    /// Inertia tensor about the centre of mass, in the inertial frame (kg·m²).
    pub inertia_f_inertial: Matrix3<f64>,
    /// Collision shapes.
    pub collisions: Vec<CollisionDesc>,
}

/// What a joint allows.
#[derive(Clone, Debug, PartialEq)]
pub enum JointKind {
    /// A hinge about `axis_f_joint` with position limits (rad), effort (N·m) and speed (rad/s).
    Revolute {
        /// Rotation axis in the joint frame (unit vector).
        axis_f_joint: UnitVector3<f64>,
        /// Lower position limit (rad).
        lower_rad: f64,
        /// Upper position limit (rad).
        upper_rad: f64,
        /// Effort limit (N·m).
        effort_nm: f64,
        /// Velocity limit (rad/s).
        velocity_rad_s: f64,
    },
    /// A rigid connection (the foot sensor joint).
    Fixed,
}

/// One `<joint>` element, with link names resolved to indices into [`RobotDescription::links`].
#[derive(Clone, Debug, PartialEq)]
pub struct JointDesc {
    /// The joint's name.
    pub name: String,
    /// Revolute or fixed.
    pub kind: JointKind,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Pose of the joint frame in the parent link frame (URDF `<origin>`). At zero joint angle
    /// the child link frame is the joint frame.
    pub origin_f_parent: Isometry3<f64>,
}

/// Joint indices of one leg.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LegJoints {
    /// Which leg.
    pub leg: LegId,
    /// Indices into [`RobotDescription::joints`] of hip, upper and lower (knee) joints.
    pub revolute: [usize; 3],
    /// Index of the fixed foot joint (the force sensor).
    pub foot: usize,
}

/// A validated robot description.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotDescription {
    /// Where it was read from (a path, or [`BUNDLED_URDF_NAME`]).
    pub source: String,
    /// The `<robot name>`.
    pub name: String,
    /// Links in file order.
    pub links: Vec<LinkDesc>,
    /// Joints in file order.
    pub joints: Vec<JointDesc>,
    /// Index of the root link (the base).
    pub root: usize,
    /// The four legs in `[FL, FR, BL, BR]` order.
    pub legs: [LegJoints; 4],
}

/// What is wrong with a URDF file. Each variant names the file and the element.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read (the OS's error is the cause).
    #[error(transparent)]
    Io(#[from] crate::fs::FileError),
    /// The XML did not parse as URDF.
    #[error("{file}: not a valid URDF document: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// Two elements of one kind share a name.
    #[error("{file}: {element} '{name}' is defined twice")]
    DuplicateName {
        /// The file.
        file: String,
        /// The URDF element (link or joint name).
        element: &'static str,
        /// Its name.
        name: String,
    },
    /// A joint names a link that does not exist.
    #[error("{file}: joint '{joint}': {role} link '{link}' is not defined")]
    UnknownLink {
        /// The file.
        file: String,
        /// The joint.
        joint: String,
        /// Which link of the joint (`parent` or `child`).
        role: &'static str,
        /// The link named.
        link: String,
    },
    /// A number is NaN or infinite where a finite value is needed.
    #[error("{file}: {element}: field '{field}' is not finite ({value})")]
    NonFinite {
        /// The file.
        file: String,
        /// The URDF element (link or joint name).
        element: String,
        /// The field.
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// A value is out of the range that makes physical sense.
    #[error("{file}: {element}: field '{field}' = {value} {reason}")]
    OutOfRange {
        /// The file.
        file: String,
        /// The URDF element (link or joint name).
        element: String,
        /// The field.
        field: &'static str,
        /// The value found.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// Something the physics cannot represent (a mesh, a prismatic joint...).
    #[error("{file}: {element}: {what} is not supported by quadsim")]
    Unsupported {
        /// The file.
        file: String,
        /// The URDF element (link or joint name).
        element: String,
        /// What is missing or differs.
        what: String,
    },
    /// The link tree is not a tree with one root.
    #[error("{file}: {message}")]
    Tree {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A leg chain is not hip → upper → lower (revolute) → foot (fixed).
    #[error("{file}: leg starting at joint '{joint}': {message}")]
    Leg {
        /// The file.
        file: String,
        /// The joint.
        joint: String,
        /// What is wrong.
        message: String,
    },
}

fn finite(file: &str, element: &str, field: &'static str, v: f64) -> Result<f64, UrdfError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(UrdfError::NonFinite {
            file: file.to_string(),
            element: element.to_string(),
            field,
            value: v,
        })
    }
}

/// Largest mass accepted for one link (kg).
pub const MAX_LINK_MASS_KG: f64 = 1000.0;

fn positive(file: &str, element: &str, field: &'static str, v: f64) -> Result<f64, UrdfError> {
    let v = finite(file, element, field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(UrdfError::OutOfRange {
            file: file.to_string(),
            element: element.to_string(),
            field,
            value: v,
            reason: "must be positive",
        })
    }
}

fn pose(file: &str, element: &str, p: &urdf_rs::Pose) -> Result<Isometry3<f64>, UrdfError> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    for v in [x, y, z] {
        finite(file, element, "origin xyz", v)?;
    }
    for v in [r, pi, ya] {
        finite(file, element, "origin rpy", v)?;
    }
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z (R = Rz·Ry·Rx),
    // which is exactly nalgebra's `from_euler_angles(roll, pitch, yaw)`.
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    ))
}

impl RobotDescription {
    /// The bundled robot.
    pub fn bundled() -> Self {
        Self::from_urdf_str(BUNDLED_URDF, BUNDLED_URDF_NAME)
            .expect("the bundled URDF is validated by this crate's tests")
    }

    /// Reads and validates a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<Self, UrdfError> {
        // A URDF is text of a few KB (meshes are separate files): 16 MiB is generous.
        let text = crate::fs::read_limited(path, 16 << 20)
            .map_err(crate::fs::FileError::of(crate::fs::FileOp::Read, path))?;
        Self::from_urdf_str(&text, &path.display().to_string())
    }

    /// Reads the file at `path`, or the bundled robot when `path` is `None`.
    pub fn load(path: Option<&Path>) -> Result<Self, UrdfError> {
        match path {
            Some(p) => Self::from_urdf_file(p),
            None => Ok(Self::bundled()),
        }
    }

    /// Validates URDF text; `file` names it in errors.
    pub fn from_urdf_str(text: &str, file: &str) -> Result<Self, UrdfError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let mut links = Vec::with_capacity(robot.links.len());
        for l in &robot.links {
            if links.iter().any(|k: &LinkDesc| k.name == l.name) {
                return Err(UrdfError::DuplicateName {
                    file: file.into(),
                    element: "link",
                    name: l.name.clone(),
                });
            }
            links.push(link(file, l)?);
        }
        let index_of = |name: &str| links.iter().position(|l| l.name == name);
        let mut joints: Vec<JointDesc> = Vec::with_capacity(robot.joints.len());
        for j in &robot.joints {
            if joints.iter().any(|k| k.name == j.name) {
                return Err(UrdfError::DuplicateName {
                    file: file.into(),
                    element: "joint",
                    name: j.name.clone(),
                });
            }
            let element = format!("joint '{}'", j.name);
            let resolve = |role: &'static str, name: &str| {
                index_of(name).ok_or_else(|| UrdfError::UnknownLink {
                    file: file.into(),
                    joint: j.name.clone(),
                    role,
                    link: name.to_string(),
                })
            };
            let parent = resolve("parent", &j.parent.link)?;
            let child = resolve("child", &j.child.link)?;
            let origin_f_parent = pose(file, &element, &j.origin)?;
            let kind = match j.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => {
                    let [ax, ay, az] = j.axis.xyz.0;
                    for v in [ax, ay, az] {
                        finite(file, &element, "axis xyz", v)?;
                    }
                    let axis = Vector3::new(ax, ay, az);
                    let norm = axis.norm();
                    if norm < 1e-9 {
                        return Err(UrdfError::OutOfRange {
                            file: file.into(),
                            element,
                            field: "axis xyz",
                            value: norm,
                            reason: "has zero length",
                        });
                    }
                    let lower = finite(file, &element, "limit lower", j.limit.lower)?;
                    let upper = finite(file, &element, "limit upper", j.limit.upper)?;
                    if lower >= upper {
                        return Err(UrdfError::OutOfRange {
                            file: file.into(),
                            element,
                            field: "limit lower",
                            value: lower,
                            reason: "must be below limit upper",
                        });
                    }
                    JointKind::Revolute {
                        axis_f_joint: UnitVector3::new_normalize(axis),
                        lower_rad: lower,
                        upper_rad: upper,
                        effort_nm: positive(file, &element, "limit effort", j.limit.effort)?,
                        velocity_rad_s: positive(
                            file,
                            &element,
                            "limit velocity",
                            j.limit.velocity,
                        )?,
                    }
                }
                ref other => {
                    return Err(UrdfError::Unsupported {
                        file: file.into(),
                        element,
                        what: format!("joint type {other:?}"),
                    })
                }
            };
            joints.push(JointDesc {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin_f_parent,
            });
        }
        let root = tree_root(file, &links, &joints)?;
        let legs = find_legs(file, &links, &joints, root)?;
        Ok(Self {
            source: file.to_string(),
            name: robot.name,
            links,
            joints,
            root,
            legs,
        })
    }

    /// Total mass of all links (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.links.iter().map(|l| l.mass_kg).sum()
    }

    /// The joint whose child is `link`, if any.
    pub fn parent_joint(&self, link: usize) -> Option<usize> {
        self.joints.iter().position(|j| j.child == link)
    }
}

fn link(file: &str, l: &urdf_rs::Link) -> Result<LinkDesc, UrdfError> {
    let element = format!("link '{}'", l.name);
    let mass_kg = positive(file, &element, "inertial mass", l.inertial.mass.value)?;
    // A small quadruped's link weighs grams to kilograms; 1e30 kg "runs" but reads nonsense
    // (9.8e30 N of weight against 14.8 N of GRF), so it is a typo, refused with the range.
    if mass_kg > MAX_LINK_MASS_KG {
        return Err(UrdfError::OutOfRange {
            file: file.to_string(),
            element,
            field: "inertial mass",
            value: mass_kg,
            reason: "must be in (0, 1000] kg",
        });
    }
    let inertial_f_link = pose(file, &element, &l.inertial.origin)?;
    let i = &l.inertial.inertia;
    for (field, v) in [
        ("inertia ixx", i.ixx),
        ("inertia ixy", i.ixy),
        ("inertia ixz", i.ixz),
        ("inertia iyy", i.iyy),
        ("inertia iyz", i.iyz),
        ("inertia izz", i.izz),
    ] {
        finite(file, &element, field, v)?;
    }
    for (field, v) in [
        ("inertia ixx", i.ixx),
        ("inertia iyy", i.iyy),
        ("inertia izz", i.izz),
    ] {
        positive(file, &element, field, v)?;
    }
    let inertia_f_inertial = Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    );
    let mut collisions = Vec::with_capacity(l.collision.len());
    for c in &l.collision {
        let element = format!("link '{}' collision", l.name);
        let origin_f_link = pose(file, &element, &c.origin)?;
        let shape = match &c.geometry {
            urdf_rs::Geometry::Box { size } => {
                let [x, y, z] = size.0;
                Shape::Cuboid {
                    half_extents: Vector3::new(
                        positive(file, &element, "box size", x)? / 2.0,
                        positive(file, &element, "box size", y)? / 2.0,
                        positive(file, &element, "box size", z)? / 2.0,
                    ),
                }
            }
            urdf_rs::Geometry::Sphere { radius } => Shape::Sphere {
                radius: positive(file, &element, "sphere radius", *radius)?,
            },
            urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                radius: positive(file, &element, "cylinder radius", *radius)?,
                length: positive(file, &element, "cylinder length", *length)?,
            },
            urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
                radius: positive(file, &element, "capsule radius", *radius)?,
                length: positive(file, &element, "capsule length", *length)?,
            },
            urdf_rs::Geometry::Mesh { filename, .. } => {
                return Err(UrdfError::Unsupported {
                    file: file.into(),
                    element,
                    what: format!("mesh geometry '{filename}'"),
                })
            }
        };
        collisions.push(CollisionDesc {
            origin_f_link,
            shape,
        });
    }
    Ok(LinkDesc {
        name: l.name.clone(),
        mass_kg,
        inertial_f_link,
        inertia_f_inertial,
        collisions,
    })
}

fn tree_root(file: &str, links: &[LinkDesc], joints: &[JointDesc]) -> Result<usize, UrdfError> {
    let mut parents = vec![0usize; links.len()];
    for j in joints {
        parents[j.child] += 1;
        if parents[j.child] > 1 {
            return Err(UrdfError::Tree {
                file: file.into(),
                message: format!(
                    "joint '{}': link '{}' already has a parent joint",
                    j.name, links[j.child].name
                ),
            });
        }
    }
    let roots: Vec<usize> = (0..links.len()).filter(|&i| parents[i] == 0).collect();
    match roots.as_slice() {
        [r] => Ok(*r),
        [] => Err(UrdfError::Tree {
            file: file.into(),
            message: "no root link (every link is some joint's child)".into(),
        }),
        many => Err(UrdfError::Tree {
            file: file.into(),
            message: format!(
                "more than one root link: {}",
                many.iter()
                    .map(|&i| format!("'{}'", links[i].name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }),
    }
}

fn find_legs(
    file: &str,
    links: &[LinkDesc],
    joints: &[JointDesc],
    root: usize,
) -> Result<[LegJoints; 4], UrdfError> {
    let children = |link: usize| {
        joints
            .iter()
            .enumerate()
            .filter(move |(_, j)| j.parent == link)
    };
    let mut found: [Option<LegJoints>; 4] = [None; 4];
    for (hip, hip_joint) in children(root) {
        let leg_err = |message: String| UrdfError::Leg {
            file: file.into(),
            joint: hip_joint.name.clone(),
            message,
        };
        let mut chain = [hip; 3];
        let mut link = hip_joint.child;
        for (k, slot) in chain.iter_mut().enumerate() {
            if k > 0 {
                let next: Vec<usize> = children(link)
                    .filter(|(_, j)| matches!(j.kind, JointKind::Revolute { .. }))
                    .map(|(i, _)| i)
                    .collect();
                match next.as_slice() {
                    [n] => *slot = *n,
                    [] => {
                        return Err(leg_err(format!(
                            "link '{}' has no revolute child joint (a leg is hip, upper, lower)",
                            links[link].name
                        )))
                    }
                    _ => {
                        return Err(leg_err(format!(
                            "link '{}' has more than one revolute child joint",
                            links[link].name
                        )))
                    }
                }
                link = joints[*slot].child;
            } else if !matches!(hip_joint.kind, JointKind::Revolute { .. }) {
                return Err(leg_err("the hip joint must be revolute".into()));
            }
        }
        let feet: Vec<usize> = children(link)
            .filter(|(_, j)| matches!(j.kind, JointKind::Fixed))
            .map(|(i, _)| i)
            .collect();
        let foot = match feet.as_slice() {
            [f] => *f,
            [] => {
                return Err(leg_err(format!(
                    "no foot joint: link '{}' has no fixed child joint to a foot link",
                    links[link].name
                )))
            }
            _ => {
                return Err(leg_err(format!(
                    "link '{}' has more than one fixed child joint",
                    links[link].name
                )))
            }
        };
        if children(joints[foot].child).next().is_some() {
            return Err(leg_err(format!(
                "foot link '{}' must not have child joints",
                links[joints[foot].child].name
            )));
        }
        let t = hip_joint.origin_f_parent.translation.vector;
        if t.x == 0.0 || t.y == 0.0 {
            return Err(leg_err(format!(
                "hip origin ({}, {}) lies on a base axis: cannot tell front/back or left/right",
                t.x, t.y
            )));
        }
        let leg = LegId::from_quadrant(t.x > 0.0, t.y > 0.0);
        if found[leg.index()].is_some() {
            return Err(leg_err(format!("a second {} leg", leg.name())));
        }
        found[leg.index()] = Some(LegJoints {
            leg,
            revolute: chain,
            foot,
        });
    }
    let mut legs = [LegJoints {
        leg: LegId::FL,
        revolute: [0; 3],
        foot: 0,
    }; 4];
    for leg in LEGS {
        legs[leg.index()] = found[leg.index()].ok_or_else(|| UrdfError::Tree {
            file: file.into(),
            message: format!(
                "no {} leg on root link '{}' (expected four hip joints, one per quadrant)",
                leg.name(),
                links[root].name
            ),
        })?;
    }
    Ok(legs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_robot_matches_design() {
        let r = RobotDescription::bundled();
        assert!((r.total_mass_kg() - 2.915).abs() < 1e-9);
        assert!((r.total_mass_kg() * 9.81 - 28.6).abs() < 0.3);
        assert_eq!(r.links[r.root].name, "base");
        for leg in LEGS {
            let lj = r.legs[leg.index()];
            assert!(r.joints[lj.revolute[0]].name.starts_with(leg.name()));
            assert!(r.joints[lj.foot].name.ends_with("foot_joint"));
        }
    }

    fn expect_err(text: &str, needles: &[&str]) {
        let e = RobotDescription::from_urdf_str(text, "bad.urdf").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("bad.urdf"), "{msg}");
        for n in needles {
            assert!(msg.contains(n), "'{msg}' lacks '{n}'");
        }
    }

    #[test]
    fn missing_link_is_named() {
        let t = BUNDLED_URDF.replace("<link name=\"FR_upper\">", "<link name=\"FR_upperX\">");
        expect_err(&t, &["FR_upper_joint", "child link 'FR_upper'"]);
    }

    #[test]
    fn unknown_parent_is_named() {
        let t = BUNDLED_URDF.replace("<parent link=\"BL_hip\"/>", "<parent link=\"nowhere\"/>");
        expect_err(&t, &["BL_upper_joint", "parent link 'nowhere'"]);
    }

    #[test]
    fn missing_foot_joint_is_named() {
        let start = BUNDLED_URDF.find("<joint name=\"BR_foot_joint\"").unwrap();
        let end = start + BUNDLED_URDF[start..].find("</joint>").unwrap() + "</joint>".len();
        let mut t = BUNDLED_URDF.to_string();
        t.replace_range(start..end, "");
        // The foot link is now a second root; drop it too so the leg check is what fails.
        let ls = t.find("<link name=\"BR_foot\">").unwrap();
        let le = ls + t[ls..].find("</link>").unwrap() + "</link>".len();
        t.replace_range(ls..le, "");
        expect_err(&t, &["BR_hip_joint", "no foot joint", "BR_lower"]);
    }

    #[test]
    fn nan_origin_is_named() {
        let t = BUNDLED_URDF.replacen("xyz=\"0 0 -0.107\"", "xyz=\"0 NaN -0.107\"", 1);
        expect_err(&t, &["FL_lower_joint", "origin xyz", "NaN"]);
    }

    #[test]
    fn not_xml_is_refused() {
        expect_err("<robot name=\"x\"><link name=", &["not a valid URDF"]);
    }
}
