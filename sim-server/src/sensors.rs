//! The emulated sensors of paper §II: IMU, joint angles, foot GRFs and contact bits, plus the
//! ground truth read from the narrow phase.
//!
//! GRF (eq. 1–2): the fixed foot joint's reaction `fg_j`, sign flipped so it is the force of the
//! ground on the robot, is expressed in the foot joint frame `j` (joint frame 1 in rapier, fixed
//! to the lower leg); the base-frame force is `F_l = R_T_j(q) · fg_j` with the rotation of the FK
//! chain built from the *measured* joint angles, exactly as a robot would compute it.

use crate::convert::{rot_from_rapier, vec_from_rapier};
use crate::robot::{self, RobotModel};
use nalgebra::{UnitQuaternion, Vector3};
use quadsim_controller::Vec3;
use rapier3d::prelude::*;
use shared_types::kinematics::RobotKinematics;
use shared_types::sample::Imu;
use shared_types::{NUM_JOINTS, NUM_LEGS};

/// Roll and pitch (rad) of a base orientation: the x and y angles of the z-y-x (yaw-pitch-roll)
/// Euler decomposition, as an IMU reports them.
pub fn roll_pitch(base_f_world: &UnitQuaternion<f64>) -> (f64, f64) {
    let (roll, pitch, _yaw) = base_f_world.euler_angles();
    (roll, pitch)
}

/// Heading: the yaw of the base about world z (rad, (−π, π], 0 facing +x), what an IMU with a
/// magnetometer or a gyro integrated from reset reports. The gait's heading hold reads it.
pub fn yaw(base_f_world: &UnitQuaternion<f64>) -> f64 {
    base_f_world.euler_angles().2
}

/// Builds the IMU reading from the base orientation, its world angular velocity and the
/// previous reading's base-frame angular velocity.
pub fn imu(
    base_f_world: &UnitQuaternion<f64>,
    angvel_f_world: &Vector3<f64>,
    prev_omega_f_base: &[f64; 3],
    dt_s: f64,
) -> Imu {
    let (roll_rad, pitch_rad) = roll_pitch(base_f_world);
    let omega = base_f_world.inverse_transform_vector(angvel_f_world);
    let alpha = [
        (omega.x - prev_omega_f_base[0]) / dt_s,
        (omega.y - prev_omega_f_base[1]) / dt_s,
        (omega.z - prev_omega_f_base[2]) / dt_s,
    ];
    Imu {
        roll_rad,
        pitch_rad,
        yaw_rad: yaw(base_f_world),
        omega_f_base: [omega.x, omega.y, omega.z],
        alpha_f_base: alpha,
    }
}

/// Reads the 12 revolute joint angles (rad) and velocities (rad/s), from the multibody
/// coordinates or, for impulse joints, the relative pose of their bodies
/// ([`robot::revolute_state`]).
pub fn joint_state(
    world: &PhysicsWorld,
    robot: &RobotModel,
    q_joint: &mut [f64; NUM_JOINTS],
    qd_joint: &mut [f64; NUM_JOINTS],
) {
    for (i, h) in robot.joints.iter().enumerate() {
        (q_joint[i], qd_joint[i]) = robot::revolute_state(world, *h);
    }
}

/// The force of the ground on the robot through each foot joint, in the joint frame (N):
/// the joint's last-substep impulse scaled to the whole step (paper's `fg_j`).
pub fn foot_joint_forces_f_joint(
    world: &PhysicsWorld,
    robot: &RobotModel,
    num_solver_iterations: usize,
    dt_s: f64,
) -> [Vector3<f64>; NUM_LEGS] {
    let scale = num_solver_iterations as f64 / dt_s;
    robot
        .foot_joints
        .map(|h| match world.impulse_joints.get(h) {
            Some(j) => {
                let i = j.impulses;
                // The paper reads the force the parent link applies onto the joint (i.e. onto the
                // foot) and flips its sign. rapier's `impulses` is the constraint's impulse on body 1,
                // the lower leg: already that opposite (measured: standing, it points up with
                // the robot's weight less the feet's). So the two sign flips cancel.
                Vector3::new(f64::from(i[0]), f64::from(i[1]), f64::from(i[2])) * scale
            }
            None => Vector3::zeros(),
        })
}

/// Paper eq. (2): rotates joint-frame foot forces into the base frame with the FK chain of the
/// measured joint angles.
pub fn grf_f_base(
    kin: &RobotKinematics,
    q_joint: &[f64; NUM_JOINTS],
    fg_f_joint: &[Vector3<f64>; NUM_LEGS],
) -> [[f64; 3]; NUM_LEGS] {
    let mut out = [[0.0; 3]; NUM_LEGS];
    for (leg, chain) in kin.legs.iter().enumerate() {
        let q = [q_joint[3 * leg], q_joint[3 * leg + 1], q_joint[3 * leg + 2]];
        let g = &fg_f_joint[leg];
        let rotation_f_base = chain.foot_pose_f_base(&q).rotation;
        out[leg] = rotation_f_base
            .mul_vec(&Vec3::new(g.x, g.y, g.z))
            .to_array();
    }
    out
}

/// Ground truth: the force of the ground on each foot from the narrow phase's contact impulses,
/// in the world frame (N). Normal part: each point's accumulated impulse along the manifold
/// normal; friction part: the last substep's world-space tangent impulse scaled to the step
/// like the joint impulses (rapier's per-point `tangent_impulse` is not filled by its default
/// friction model).
pub fn contact_forces_f_world(
    world: &PhysicsWorld,
    robot: &RobotModel,
    ground: &[ColliderHandle],
    num_solver_iterations: usize,
    dt_s: f64,
) -> [Vector3<f64>; NUM_LEGS] {
    let mut out = [Vector3::zeros(); NUM_LEGS];
    for (leg, &foot) in robot.foot_colliders.iter().enumerate() {
        let mut f = Vector3::zeros();
        for &g in ground {
            let Some(pair) = world.narrow_phase.contact_pair(foot, g) else {
                continue;
            };
            // Impulses are those applied to collider 1; the foot may be either side.
            let sign = if pair.collider1 == foot { 1.0 } else { -1.0 };
            for m in pair.manifolds() {
                let n = vec_from_rapier(m.data.normal);
                for p in &m.points {
                    let normal = -n * f64::from(p.data.impulse) / dt_s;
                    let tangent = vec_from_rapier(p.data.warmstart_tangent_world)
                        * (num_solver_iterations as f64 / dt_s);
                    f += sign * (normal + tangent);
                }
            }
        }
        out[leg] = f;
    }
    out
}

/// Base orientation and world angular velocity of a body, in our types.
pub fn base_state(
    body: &RigidBody,
) -> (
    Vector3<f64>,
    UnitQuaternion<f64>,
    Vector3<f64>,
    Vector3<f64>,
) {
    (
        vec_from_rapier(body.translation()),
        rot_from_rapier(*body.rotation()),
        vec_from_rapier(body.linvel()),
        vec_from_rapier(body.angvel()),
    )
}

/// Contact bits of paper eq. (3): 1 where |F_l| exceeds the threshold.
pub fn contact_bits(grf_f_base: &[[f64; 3]; NUM_LEGS], threshold_n: f64) -> [u32; NUM_LEGS] {
    grf_f_base.map(|f| {
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        u32::from(norm > threshold_n)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// From cargo-mutants: no test read the IMU's yaw or its angular acceleration, and the
    /// contact threshold was only ever crossed by large margins.
    #[test]
    fn imu_reads_the_attitude_and_differentiates_the_base_rate() {
        let (roll, pitch, yaw_rad) = (0.1, -0.2, 0.3);
        let q = UnitQuaternion::from_euler_angles(roll, pitch, yaw_rad);
        let omega_f_world = Vector3::new(0.5, -1.0, 2.0);
        let prev = [0.2, 0.3, -0.4];
        let dt = 0.01;
        let m = imu(&q, &omega_f_world, &prev, dt);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(
            close(m.roll_rad, roll) && close(m.pitch_rad, pitch),
            "{m:?}"
        );
        assert!(close(m.yaw_rad, yaw_rad), "{m:?}");
        let omega_f_base = q.inverse() * omega_f_world;
        for i in 0..3 {
            assert!(close(m.omega_f_base[i], omega_f_base[i]), "{m:?}");
            let alpha = (omega_f_base[i] - prev[i]) / dt;
            assert!((m.alpha_f_base[i] - alpha).abs() < 1e-9, "axis {i}: {m:?}");
        }
    }

    #[test]
    fn a_contact_is_a_force_norm_strictly_above_the_threshold() {
        // Norms 7, 9 and 3 exactly (Pythagorean quadruples), in every octant's sign.
        let grf = [
            [2.0, 3.0, 6.0],
            [-1.0, 4.0, -8.0],
            [2.0, -2.0, 1.0],
            [0.0, 0.0, 0.0],
        ];
        for (l, norm) in [(0, 7.0), (1, 9.0), (2, 3.0)] {
            let bits = |t: f64| contact_bits(&grf, t)[l];
            assert_eq!(bits(norm - 1e-9), 1, "leg {l} just above the threshold");
            assert_eq!(bits(norm), 0, "leg {l} exactly at the threshold");
            assert_eq!(bits(norm + 1e-9), 0, "leg {l} just below the threshold");
        }
        assert_eq!(contact_bits(&grf, 0.0)[3], 0, "no force, no contact");
    }
}
