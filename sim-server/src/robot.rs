//! The robot in rapier: bodies, colliders and joints built from the [`RobotDescription`] alone.
//!
//! # Joint types, chosen by measurement
//! The 12 revolute joints are **multibody** (reduced-coordinate) joints; each foot is a separate
//! 5 g body on an **impulse** joint to its lower leg: by default a spherical joint (three
//! locked translations) with the foot body's rotations locked, which holds the foot to the leg
//! like a fixed joint for forces but costs three constraint rows instead of six
//! ([`FootJoint`]; the v1 and v2 physics use the fixed joint).
//! - All-impulse joints fold or flip the robot at the 100 Hz control rate unless the solver runs
//!   ≥ 32 passes per step (`DESIGN.md`, probe): an articulated chain of 1.375 kg → 0.05 kg links
//!   is too ill-conditioned for an iterative solver at affordable iteration counts. Multibody
//!   joints solve the chain exactly, so 4 solver iterations suffice (see `SolverConfig`).
//! - Multibody joints report no reaction force, and the paper's GRF sensor *is* the reaction of
//!   the fixed foot joint (eq. 1–2). An impulse joint does report it: `ImpulseJoint::impulses`
//!   holds the last solver substep's impulse in joint frame 1, so the force is
//!   `impulses × num_solver_iterations / dt`. Hence the hybrid: the foot is its own body, hung on
//!   an impulse fixed joint, read as a force/torque sensor. The tests in `sim` hold this reading
//!   to the contact-impulse truth within 2 % of the weight.
//!
//! # Joint layouts ([`JointLayout`])
//! - `SingleMultibody` (the v1 default, `SimConfig::v1`): one multibody rooted at the base, 18
//!   dofs. Every substep rapier rebuilds its dense 18×18 articulated mass matrix (two 18×18
//!   quadratic forms per link, 13 links) and LU-solves it: 55 % of a v1 control step.
//! - `PerLegMultibody` (default): the base is a plain rigid body; each leg's hip link roots its own
//!   multibody (6 free + upper + lower = 8 dofs, 3 links), and the hip abduction joint
//!   (base → hip) is an impulse revolute joint with the same ForceBased servo motor and limits.
//!   Only one iterative joint sits in each chain, between the 1.375 kg base and the 0.38 kg
//!   leg (all-impulse chains reach 0.05 kg links and fail). The hip angle is read from the
//!   relative pose of base and hip ([`revolute_state`]); its motor needs a stiffness factor
//!   ([`ServoGains::impulse_kp_factor`]) and more PGS iterations than the single multibody
//!   (`SolverConfig`): rapier warm-starts no joint touching a multibody, so the hip
//!   constraint restarts from zero every substep.
//!
//! Measured (`sim-server bench --callgrind`, `stand`, `stand --incline 5`, `stand --walk`,
//! `trainer rollout`; callgrind instructions per control step, flat/rough mean, are the stable
//! figure; "creep" is the base's movement in the last second of a 3 s stand, flat / 5°; "walk"
//! the open-loop gait's 1000 steps on flat ground, forward and sideways; "GRF RMS" the walking
//! GRF check, % of the weight):
//!
//! | layout, substeps, PGS + stab. iterations, contact Hz, hip factor | instr/step | Fz − W | creep mm/s | 5° θ | walk m | GRF RMS |
//! | --- | --- | --- | --- | --- | --- | --- |
//! | single, 4, 2 + 1, 300 (v1 default) | 3.10 M | −0.20 N | 0.25 / 0.06 | 5.008° | 3.261, −0.05 | 9.3 % |
//! | per-leg, 4, 4 + 1, 300, 2 (v1 option) | 2.06 M | −0.20 N | 0.62 / 0.43 | 4.991° | 3.053, −0.10 | 9.1 % |
//! | **per-leg, 2, 8 + 3, 1000, 3.5 (default)** | **1.39 M** | −0.20 N | 0.24 / 0.09 | 4.969° | 3.241, −0.04 | 4.8 % |
//! | per-leg, 2, 8 + 4, 1000, 3.5 | 1.44 M | −0.20 N | 0.24 / 0.24 | 5.009° | 3.254, +0.01 | |
//! | per-leg, 2, 8 + 4, 1000, 2 | 1.44 M | −0.20 N | 0.21 / 0.21 | 4.964° | 3.119, −0.06 | |
//! | per-leg, 2, 8 + 4, 300, 2 | | −0.20 N | 0.20 / 0.16 | 5.020° | 2.987, −0.34 | |
//! | per-leg, 2, 8 + 2, 1000, 3.5 | | −0.20 N | 0.33 / 1.76 | 4.865° | 3.211, −0.16 | |
//! | per-leg, 2, 6 + 3, 1000, 3.5 | | −0.20 N | 0.88 / 0.18 | 4.900° | 3.291, −0.13 | |
//! | per-leg, 2, 4 + 2, 300, 2 | | −0.20 N | 2.86 / 2.90 | 4.940° | 2.810, +0.06 | |
//! | single, 2, 8 + 4, 300 | 1.98 M | −0.20 N | 0.08 / 0.20 | 5.004° | 3.028, +0.01 | |
//! | single, 2, 4 + 4, 300 | 1.86 M | −0.20 N | 0.36 / 0.60 | 5.012° | 2.956, −0.01 | |
//! | single, 2, 8 + 1, 300 | | −0.19 N | 2.34 / 6.43 | 5.805° | 3.633, +0.28 | |
//! | single, 3, 4 + 1, 300 | | −0.19 N | 1.24 / 0.29 | 5.019° | 3.257, +0.74 | |
//! | single or per-leg, 1 substep, any of 4–16 + 2–8 | | | ≥ 0.2 / ≥ 0.6 | 0.6–7.6° | falls or < 3.1 | |
//! | single, 8, 4 + 2, 300 (converged reference) | | −0.20 N | 0.14 / 0.13 | 5.021° | 3.206, −0.07 | |
//!
//! The v2 default was the bold row. The current default adds spherical feet ([`FootJoint`]),
//! ground contacts for the feet only ([`GroundContacts`]) and one more stabilization iteration
//! (same columns, one run; "rough" is the open-loop gait's mean distance over seeds 1–4, 2000
//! steps on rough:0.104; every candidate is in `docs/performance.md`):
//!
//! | foot joint, ground contacts, PGS + stab. | instr/step | Fz − W | creep mm/s | 5° θ | walk m | GRF RMS | rough m |
//! | --- | --- | --- | --- | --- | --- | --- | --- |
//! | fixed, all links, 8 + 3 (v2 default) | 1.374 M | −0.20 N | 0.24 / 0.09 | 4.969° | 3.227, −0.02 | 4.84 % | 1.27 |
//! | spherical, all links, 8 + 3 | 1.214 M | −0.19 N | 0.29 / 1.10 | 4.995° | 3.185, −0.03 | 4.59 % | 5.66 |
//! | **spherical, feet, 8 + 4 (default)** | **1.212 M** | −0.19 N | 0.31 / 0.43 | 5.068° | 3.183, −0.03 | 4.42 % | 5.88 |
//! | fixed, all links, 8 + 3, 8 substeps (converged) | 4.930 M | −0.20 N | 0.04 / 0.04 | 5.015° | 3.268, −0.01 | 19.2 % | 6.49 |
//!
//! At 2 substeps the fixed feet stall the open-loop gait on rough ground (0.6 m in 2000 steps
//! on two of four seeds) where the converged physics walks 6.2–6.5 m: six generic rows per
//! foot, restarted from zero every substep, hold the feet back on slopes. The spherical feet
//! walk 5.7–6.1 m. Their cost: the friction torque about the ball's centre (0.011 m ×
//! tangential force) goes to the locked rotation, not to the leg (5 % shorter walks at 8
//! substeps).
//!
//! The cost of a substep is rapier's: per substep it rebuilds every multibody's dense mass
//! matrix (single: 18×18, 55 % of a v1 step; per-leg: four 8×8) and every joint constraint
//! touching a multibody (the foot joints, the motors and limits; 24 % of a v1 step, each row an
//! LU solve against the mass matrix). So the default halves the substeps (5 ms each) and buys
//! back the convergence with inner iterations, which cost ≈ 40 k instructions per control step
//! each; with 5 ms substeps the contacts need 1000 Hz (300 Hz: the gait walks 7 % shorter)
//! and the impulse hip motors a stiffness factor of 3.5 (see [`ServoGains::impulse_kp_factor`]).
//! Our own per-step work (servo targets, sensor readout, contact truth) is 9 k instructions,
//! 0.7 % of a step. `warmstart_joints` changes nothing (rapier does not warm-start joints that
//! touch a multibody); the contact damping ratio (1–10) changes nothing measurable.
//!
//! Collision groups: robot colliders belong to [`ROBOT_GROUP`] and collide only with the
//! environment, never with each other (the legs overlap the base at the hips by design); those
//! that [`GroundContacts`] keeps off the ground still meet thrown objects ([`THROWN_GROUP`]).

use crate::convert::{pose_to_rapier, vec_to_rapier};
use nalgebra::{Isometry3, UnitQuaternion};
use rapier3d::math::Vector;
use rapier3d::prelude::*;
use shared_types::config::{FootJoint, GroundContacts, JointLayout, SimConfig};
use shared_types::robot::{JointKind, RobotDescription, Shape};
use shared_types::{NUM_JOINTS, NUM_LEGS};

/// Membership group of every robot collider.
pub const ROBOT_GROUP: Group = Group::GROUP_1;
/// Membership group of the ground and of thrown objects.
pub const ENVIRONMENT_GROUP: Group = Group::GROUP_2;
/// Membership group of thrown objects only (the push-test ball), so that robot colliders kept
/// off the ground ([`GroundContacts`]) are still hit by the ball.
pub const THROWN_GROUP: Group = Group::GROUP_3;

/// A revolute joint of the robot, whichever rapier joint set holds it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RevoluteHandle {
    /// A multibody joint: its angle is the multibody coordinate.
    Multibody(MultibodyJointHandle),
    /// An impulse joint (the hips of [`JointLayout::PerLegMultibody`]): its angle is measured
    /// from the relative pose of its two bodies.
    Impulse(ImpulseJointHandle),
}

/// Servo gains handed to rapier each control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoGains {
    /// Stiffness (N·m/rad).
    pub kp: f32,
    /// Damping (N·m·s/rad).
    pub kd: f32,
    /// Factor on `kp` for an impulse revolute joint (`SolverConfig::impulse_motor_stiffness_factor`),
    /// so that it holds like a multibody joint's motor of stiffness `kp`.
    ///
    /// rapier's multibody motor drives the coordinate error `q − q*`; its impulse-joint angular
    /// motor on a joint touching a multibody (`motor_angular_generic`) drives
    /// `sin(q/2) − sin(q*/2) ≈ (q − q*)/2`, half the error, hence at least a factor 2. The
    /// rest depends on the substep: the two motors are discretized differently. Measured on
    /// the robot standing 3 s, hip errors FL/FR/BL/BR (rad): single multibody (v1 solver)
    /// +0.0115/−0.0107/+0.0065/−0.0061; per-leg at 4 substeps with factor 2
    /// +0.019/−0.017/+0.002/−0.003; per-leg at 2 substeps (the default solver) with factor 2
    /// +0.0184/−0.0177/+0.0111/−0.0113, 3 +0.0130/−0.0123/+0.0080/−0.0082,
    /// 3.5 +0.0114/−0.0108/+0.0070/−0.0072, 4 +0.0102/−0.0096/+0.0062/−0.0064. The damping
    /// term acts on the full relative angular velocity and needs no factor.
    pub impulse_kp_factor: f32,
}

/// Sets the position servo of a revolute joint: target `q_rad` about the joint axis, with
/// `gains`; the motor model and torque limit were set at spawn.
pub fn set_servo_target(
    world: &mut PhysicsWorld,
    h: RevoluteHandle,
    q_rad: f32,
    gains: ServoGains,
) {
    match h {
        RevoluteHandle::Multibody(h) => {
            if let Some((mb, link_id)) = world.multibody_joints.get_mut(h) {
                if let Some(link) = mb.link_mut(link_id) {
                    link.joint
                        .data
                        .set_motor_position(JointAxis::AngX, q_rad, gains.kp, gains.kd);
                }
            }
        }
        RevoluteHandle::Impulse(h) => {
            if let Some(j) = world.impulse_joints.get_mut(h, false) {
                let kp = gains.kp * gains.impulse_kp_factor;
                j.data
                    .set_motor_position(JointAxis::AngX, q_rad, kp, gains.kd);
            }
        }
    }
}

/// Angle (rad) and rate (rad/s) of a revolute joint, both in the URDF convention: positive is a
/// right-handed turn of the child link about the joint axis, 0 at the URDF zero pose.
///
/// - Multibody joints: rapier's coordinate, `coords()[3]` (angular x of the joint frame, which
///   [`spawn`] aligns with the URDF axis), and its generalized velocity.
/// - Impulse joints: with `F1 = parent · local_frame1` and `F2 = child · local_frame2` (world
///   poses of the joint frames, x along the axis), `F1⁻¹ · F2 = Rx(q)` exactly when the child
///   sits where the URDF puts it at angle q (`child = parent · origin · R(axis, q)`); q is the
///   twist of that relative rotation about x, `2 atan2(x, w)` wrapped to (−π, π]. The rate is
///   `(ω_child − ω_parent) · axis_world`. This is the same convention as the multibody
///   coordinate (`body_to_parent = frame1 · Rx(q) · frame2⁻¹`); a test holds the two layouts
///   to the same angles at rest.
pub fn revolute_state(world: &PhysicsWorld, h: RevoluteHandle) -> (f64, f64) {
    match h {
        RevoluteHandle::Multibody(h) => {
            let Some((mb, link_id)) = world.multibody_joints.get(h) else {
                return (0.0, 0.0);
            };
            let Some(link) = mb.link(link_id) else {
                return (0.0, 0.0);
            };
            let q = f64::from(link.joint.coords()[3]);
            let qd = mb
                .joint_velocity(link)
                .get(0)
                .map_or(0.0, |v| f64::from(*v));
            (q, qd)
        }
        RevoluteHandle::Impulse(h) => {
            let Some(j) = world.impulse_joints.get(h) else {
                return (0.0, 0.0);
            };
            let (Some(b1), Some(b2)) = (world.bodies.get(j.body1()), world.bodies.get(j.body2()))
            else {
                return (0.0, 0.0);
            };
            let r1 = *b1.rotation() * j.data.local_frame1.rotation;
            let r2 = *b2.rotation() * j.data.local_frame2.rotation;
            let rel = r1.inverse() * r2;
            let mut q = 2.0 * f64::from(rel.x).atan2(f64::from(rel.w));
            if q > std::f64::consts::PI {
                q -= std::f64::consts::TAU;
            } else if q <= -std::f64::consts::PI {
                q += std::f64::consts::TAU;
            }
            let axis = r1 * rapier3d::math::Vector::X;
            let qd = f64::from((b2.angvel() - b1.angvel()).dot(axis));
            (q, qd)
        }
    }
}

/// Per-link physical parameters for one episode (randomized dynamics scale them).
#[derive(Clone, Debug, PartialEq)]
pub struct LinkScales {
    /// Mass (and inertia) factor of each link, in description order.
    pub mass: Vec<f64>,
    /// Friction coefficient of every robot collider (the ground's is combined with it by
    /// rapier's default rule, the average).
    pub friction: f64,
}

/// Handles of the robot's parts in a [`PhysicsWorld`].
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// One body per description link, in description order.
    pub link_bodies: Vec<RigidBodyHandle>,
    /// The base body (the multibody root in [`JointLayout::SingleMultibody`]).
    pub base: RigidBodyHandle,
    /// The 12 revolute joints, `[leg][hip, upper, lower]` flattened in `[FL, FR, BL, BR]` order.
    pub joints: [RevoluteHandle; NUM_JOINTS],
    /// The fixed foot joints (the force sensors), by leg.
    pub foot_joints: [ImpulseJointHandle; NUM_LEGS],
    /// The foot bodies, by leg.
    pub foot_bodies: [RigidBodyHandle; NUM_LEGS],
    /// The first collider of each foot body, by leg.
    pub foot_colliders: [ColliderHandle; NUM_LEGS],
    /// Position limits `[lower, upper]` of each revolute joint (rad), same order as `joints`.
    pub limits_rad: [[f64; 2]; NUM_JOINTS],
    /// Torque limit of each revolute joint: min(URDF effort, servo config) (N·m).
    pub max_torque_nm: [f64; NUM_JOINTS],
}

/// Pose of every link in the world when the revolute joints are at `q_joint` (description
/// joint index → angle) and the root link is at `root_f_world`.
pub fn link_poses_f_world(
    desc: &RobotDescription,
    root_f_world: &Isometry3<f64>,
    q_of_joint: impl Fn(usize) -> f64,
) -> Vec<Isometry3<f64>> {
    let mut poses: Vec<Option<Isometry3<f64>>> = vec![None; desc.links.len()];
    poses[desc.root] = Some(*root_f_world);
    // Joints may be listed in any order; sweep until every link is placed (the tree has been
    // validated, so each sweep places at least one more link).
    let mut placed = 1;
    while placed < desc.links.len() {
        for (ji, j) in desc.joints.iter().enumerate() {
            if let (Some(parent), None) = (poses[j.parent], poses[j.child]) {
                let motion = match j.kind {
                    JointKind::Revolute { axis_f_joint, .. } => {
                        UnitQuaternion::from_axis_angle(&axis_f_joint, q_of_joint(ji))
                    }
                    JointKind::Fixed => UnitQuaternion::identity(),
                };
                poses[j.child] = Some(parent * j.origin_f_parent * motion);
                placed += 1;
            }
        }
    }
    poses.into_iter().map(|p| p.unwrap_or_default()).collect()
}

fn collider_for(shape: &Shape) -> ColliderBuilder {
    match *shape {
        Shape::Cuboid { half_extents: h } => {
            ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
        }
        Shape::Sphere { radius } => ColliderBuilder::ball(radius as f32),
        // URDF cylinders and capsules run along local z; parry's along local y.
        Shape::Cylinder { radius, length } => {
            ColliderBuilder::cylinder(length as f32 / 2.0, radius as f32)
        }
        Shape::Capsule { radius, length } => {
            ColliderBuilder::capsule_z(length as f32 / 2.0, radius as f32)
        }
    }
}

fn cylinder_fix(shape: &Shape) -> Isometry3<f64> {
    match shape {
        Shape::Cylinder { .. } => {
            Isometry3::rotation(nalgebra::Vector3::x() * std::f64::consts::FRAC_PI_2)
        }
        _ => Isometry3::identity(),
    }
}

/// Inserts the robot with its base at `root_f_world` and its revolute joints at `q_init`
/// (`[leg][hip, upper, lower]`), at rest, laid out as `cfg` says (joint layout, foot joint, ground
/// contacts; the servo torque limit).
pub fn spawn(
    world: &mut PhysicsWorld,
    cfg: &SimConfig,
    desc: &RobotDescription,
    root_f_world: &Isometry3<f64>,
    q_init: &[f64; NUM_JOINTS],
    scales: &LinkScales,
) -> RobotModel {
    let layout = cfg.joint_layout;
    let servo_max_torque_nm = cfg.servo.max_torque_nm;
    let (foot_joint, ground_contacts) = (cfg.foot_joint, cfg.ground_contacts);
    let mut q_of_joint = vec![0.0; desc.joints.len()];
    for lj in &desc.legs {
        for (k, &ji) in lj.revolute.iter().enumerate() {
            q_of_joint[ji] = q_init[3 * lj.leg.index() + k];
        }
    }
    let poses = link_poses_f_world(desc, root_f_world, |ji| q_of_joint[ji]);

    let foot_links: Vec<usize> = desc
        .legs
        .iter()
        .map(|lj| desc.joints[lj.foot].child)
        .collect();
    let lower_links: Vec<usize> = desc
        .legs
        .iter()
        .map(|lj| desc.joints[lj.revolute[2]].child)
        .collect();
    let touches_ground = |li: usize| match ground_contacts {
        GroundContacts::AllLinks => true,
        GroundContacts::FeetShinsBase => {
            li == desc.root || foot_links.contains(&li) || lower_links.contains(&li)
        }
        GroundContacts::Feet => foot_links.contains(&li),
    };
    let mut link_bodies = Vec::with_capacity(desc.links.len());
    let mut first_collider = Vec::with_capacity(desc.links.len());
    for (li, link) in desc.links.iter().enumerate() {
        let scale = scales.mass[li];
        let mass = (link.mass_kg * scale) as f32;
        let inertia = link.inertia_f_inertial * scale;
        let com = vec_to_rapier(&link.inertial_f_link.translation.vector);
        let is_diagonal = inertia.m12 == 0.0 && inertia.m13 == 0.0 && inertia.m23 == 0.0;
        let mprops = if is_diagonal {
            MassProperties::with_principal_inertia_frame(
                com,
                mass,
                Vector::new(inertia.m11 as f32, inertia.m22 as f32, inertia.m33 as f32),
                pose_to_rapier(&link.inertial_f_link).rotation,
            )
        } else {
            let r = link.inertial_f_link.rotation.to_rotation_matrix();
            let i_link = r.matrix() * inertia * r.matrix().transpose();
            let m = rapier3d::math::Matrix::from_cols_array(&[
                i_link.m11 as f32,
                i_link.m21 as f32,
                i_link.m31 as f32,
                i_link.m12 as f32,
                i_link.m22 as f32,
                i_link.m32 as f32,
                i_link.m13 as f32,
                i_link.m23 as f32,
                i_link.m33 as f32,
            ]);
            MassProperties::with_inertia_matrix(com, mass, m)
        };
        let mut body = RigidBodyBuilder::dynamic()
            .pose(pose_to_rapier(&poses[li]))
            .additional_mass_properties(mprops)
            .can_sleep(false);
        // A ball foot on a ball joint would roll and pass no friction to the leg: its
        // rotations are locked instead of constrained by three more joint rows.
        if foot_joint == FootJoint::Spherical && foot_links.contains(&li) {
            body = body.lock_rotations();
        }
        let body = body.build();
        let filter = if touches_ground(li) {
            ENVIRONMENT_GROUP
        } else {
            THROWN_GROUP
        };
        let groups = InteractionGroups::new(ROBOT_GROUP, filter, InteractionTestMode::And);
        let h = world.bodies.insert(body);
        let mut first = None;
        for c in &link.collisions {
            let collider = collider_for(&c.shape)
                .position(pose_to_rapier(&(c.origin_f_link * cylinder_fix(&c.shape))))
                .density(0.0)
                .friction(scales.friction as f32)
                .collision_groups(groups)
                .build();
            let ch = world
                .colliders
                .insert_with_parent(collider, h, &mut world.bodies);
            first.get_or_insert(ch);
        }
        link_bodies.push(h);
        first_collider.push(first);
    }

    let mut revolute_handles: Vec<Option<RevoluteHandle>> = vec![None; desc.joints.len()];
    let mut fixed_handles: Vec<Option<ImpulseJointHandle>> = vec![None; desc.joints.len()];
    for (ji, j) in desc.joints.iter().enumerate() {
        let (b1, b2) = (link_bodies[j.parent], link_bodies[j.child]);
        match j.kind {
            JointKind::Revolute {
                axis_f_joint,
                lower_rad,
                upper_rad,
                effort_nm,
                ..
            } => {
                // rapier's revolute joint turns about joint-frame x: align x with the URDF axis
                // in both frames, so the relative motion is a rotation about that axis.
                let align =
                    UnitQuaternion::rotation_between(&nalgebra::Vector3::x(), &axis_f_joint)
                        .unwrap_or_else(|| {
                            UnitQuaternion::from_axis_angle(
                                &nalgebra::Vector3::z_axis(),
                                std::f64::consts::PI,
                            )
                        });
                let frame1 = j.origin_f_parent * align;
                let frame2 = Isometry3::from_parts(Default::default(), align);
                let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                    .local_frame1(pose_to_rapier(&frame1))
                    .local_frame2(pose_to_rapier(&frame2))
                    .limits(JointAxis::AngX, [lower_rad as f32, upper_rad as f32])
                    .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                    .motor_max_force(JointAxis::AngX, effort_nm.min(servo_max_torque_nm) as f32)
                    .contacts_enabled(false)
                    .build();
                // Per-leg layout: the base is no multibody, so its revolute joints (the hips)
                // go into the impulse set and each hip link roots its leg's multibody.
                revolute_handles[ji] =
                    if layout == JointLayout::PerLegMultibody && j.parent == desc.root {
                        Some(RevoluteHandle::Impulse(
                            world.impulse_joints.insert(b1, b2, joint, true),
                        ))
                    } else {
                        world
                            .multibody_joints
                            .insert(b1, b2, joint, true)
                            .map(RevoluteHandle::Multibody)
                    };
            }
            JointKind::Fixed => {
                let axes = match foot_joint {
                    FootJoint::Fixed => JointAxesMask::LOCKED_FIXED_AXES,
                    FootJoint::Spherical => JointAxesMask::LOCKED_SPHERICAL_AXES,
                };
                let joint = GenericJointBuilder::new(axes)
                    .local_frame1(pose_to_rapier(&j.origin_f_parent))
                    .local_frame2(Pose::IDENTITY)
                    .contacts_enabled(false)
                    .build();
                fixed_handles[ji] = Some(world.impulse_joints.insert(b1, b2, joint, true));
            }
        }
    }

    // Multibody coordinates start at 0, not at the posed angles: set them, then let rapier's
    // forward kinematics agree with the poses the bodies were created at.
    // Impulse joints need nothing: their bodies were created at the posed angles.
    for (ji, h) in revolute_handles.iter().enumerate() {
        if let Some(RevoluteHandle::Multibody(h)) = h {
            if let Some((mb, link)) = world.multibody_joints.get_mut(*h) {
                if let Some(l) = mb.link_mut(link) {
                    l.joint.apply_displacement(&[q_of_joint[ji] as f32]);
                }
            }
        }
    }
    // Every multibody root (the base, or each hip link) reads its pose from its body.
    for &body in &link_bodies {
        let Some(id) = world.multibody_joints.rigid_body_link(body).copied() else {
            continue;
        };
        if id.id != 0 {
            continue;
        }
        if let Some(mb) = world.multibody_joints.get_multibody_mut(id.multibody) {
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, true);
        }
    }
    let base = link_bodies[desc.root];

    let mut joints = [RevoluteHandle::Multibody(MultibodyJointHandle::invalid()); NUM_JOINTS];
    let mut limits_rad = [[0.0; 2]; NUM_JOINTS];
    let mut max_torque_nm = [0.0; NUM_JOINTS];
    let mut foot_joints = [ImpulseJointHandle::invalid(); NUM_LEGS];
    let mut foot_bodies = [RigidBodyHandle::invalid(); NUM_LEGS];
    let mut foot_colliders = [ColliderHandle::invalid(); NUM_LEGS];
    for lj in &desc.legs {
        let leg = lj.leg.index();
        for (k, &ji) in lj.revolute.iter().enumerate() {
            let slot = 3 * leg + k;
            joints[slot] = revolute_handles[ji].expect("validated chains insert");
            if let JointKind::Revolute {
                lower_rad,
                upper_rad,
                effort_nm,
                ..
            } = desc.joints[ji].kind
            {
                limits_rad[slot] = [lower_rad, upper_rad];
                max_torque_nm[slot] = effort_nm.min(servo_max_torque_nm);
            }
        }
        foot_joints[leg] = fixed_handles[lj.foot].expect("foot joints are fixed joints");
        let foot_link = desc.joints[lj.foot].child;
        foot_bodies[leg] = link_bodies[foot_link];
        foot_colliders[leg] = first_collider[foot_link].unwrap_or(ColliderHandle::invalid());
    }
    RobotModel {
        base,
        link_bodies,
        joints,
        foot_joints,
        foot_bodies,
        foot_colliders,
        limits_rad,
        max_torque_nm,
    }
}
