//! Conversions between our `f64` nalgebra math and rapier's `f32` glam types.
//!
//! rapier3d 0.36 computes in glam (`Vec3`, `Quat`, `Pose`); everything quadsim reasons about
//! (kinematics, sensors, rewards) is nalgebra `f64`. Conversions happen only here, at the
//! boundary, so a reader never wonders which precision a value has.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

/// nalgebra `f64` vector → rapier vector.
pub fn vec_to_rapier(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// rapier vector → nalgebra `f64` vector.
pub fn vec_from_rapier(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// nalgebra unit quaternion → rapier rotation.
pub fn rot_to_rapier(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

/// rapier rotation → nalgebra unit quaternion.
pub fn rot_from_rapier(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(
        f64::from(q.w),
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
    ))
}

/// nalgebra isometry → rapier pose.
pub fn pose_to_rapier(p: &Isometry3<f64>) -> Pose {
    Pose::from_parts(
        vec_to_rapier(&p.translation.vector),
        rot_to_rapier(&p.rotation),
    )
}

/// rapier pose → nalgebra isometry.
pub fn pose_from_rapier(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vec_from_rapier(p.translation)),
        rot_from_rapier(p.rotation),
    )
}
