//! The robot of a [`RobotDescription`] as a scene's [`RobotModel`]: its links with their
//! collision shapes as scene primitives.

use crate::model::{GeometryRole, LinkGeometry, LinkShape, Pose, RobotLink, RobotModel};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use shared_types::robot::{RobotDescription, Shape};
use shared_types::sample::SensorSample;

/// The robot as the viewer draws it: its links in description order with their collision
/// shapes (the URDF's `<visual>` elements are not parsed by quadsim), parents from the joints.
pub fn robot_model(desc: &RobotDescription) -> RobotModel {
    let links = desc
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| RobotLink {
            name: l.name.clone(),
            parent: desc
                .joints
                .iter()
                .find(|j| j.child == i)
                .map(|j| desc.links[j.parent].name.clone()),
            geometry: l
                .collisions
                .iter()
                .flat_map(|c| geometry(&c.shape, &c.origin_f_link))
                .collect(),
        })
        .collect();
    RobotModel {
        name: desc.name.clone(),
        links,
    }
}

/// One collision shape as viewer primitives; a capsule is its cylinder and two end spheres.
pub fn geometry(shape: &Shape, origin_f_link: &Isometry3<f64>) -> Vec<LinkGeometry> {
    let prim = |shape: LinkShape, pose: &Isometry3<f64>| LinkGeometry {
        role: GeometryRole::Collision,
        shape,
        pose_f_link: pose_of(pose),
        color_rgba: None,
    };
    match *shape {
        Shape::Cuboid { half_extents: h } => vec![prim(
            LinkShape::Box {
                half_extents_m: [h.x, h.y, h.z],
            },
            origin_f_link,
        )],
        Shape::Sphere { radius } => {
            vec![prim(LinkShape::Sphere { radius_m: radius }, origin_f_link)]
        }
        // URDF cylinders and capsules run along local z, as the viewer's cylinders do.
        Shape::Cylinder { radius, length } => vec![prim(
            LinkShape::Cylinder {
                radius_m: radius,
                half_length_m: length / 2.0,
            },
            origin_f_link,
        )],
        Shape::Capsule { radius, length } => {
            let end = |sign: f64| origin_f_link * Translation3::new(0.0, 0.0, sign * length / 2.0);
            vec![
                prim(
                    LinkShape::Cylinder {
                        radius_m: radius,
                        half_length_m: length / 2.0,
                    },
                    origin_f_link,
                ),
                prim(LinkShape::Sphere { radius_m: radius }, &end(1.0)),
                prim(LinkShape::Sphere { radius_m: radius }, &end(-1.0)),
            ]
        }
    }
}

/// A quadsim isometry as a scene pose (translation in m, quaternion x, y, z, w), bit for bit.
pub fn pose_of(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.coords;
    Pose::new([t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
}

/// The base pose of a sample, base → world.
pub fn base_f_world(s: &SensorSample) -> Isometry3<f64> {
    let p = s.truth.base_pos_f_world;
    let [x, y, z, w] = s.truth.base_quat_f_world;
    // Unchecked: the sim's quaternion is unit to its precision, and normalising it again would
    // change the bits a recording promises to show.
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capsule_is_a_cylinder_and_two_end_spheres() {
        let capsule = geometry(
            &Shape::Capsule {
                radius: 0.01,
                length: 0.1,
            },
            &Isometry3::identity(),
        );
        assert_eq!(capsule.len(), 3);
        assert_eq!(capsule[1].pose_f_link.translation_m, [0.0, 0.0, 0.05]);
        assert_eq!(capsule[2].pose_f_link.translation_m, [0.0, 0.0, -0.05]);
    }
}
