//! A synthetic trotting quadruped: plausible input for a recording without quadsim.
//!
//! The robot copies the shape of quadsim's bundled URDF (a 0.26 × 0.11 × 0.07 m base, legs of
//! hip, upper (0.107 m) and lower (0.145 m) links and a foot sphere). A Bezier-free trot moves
//! the feet — diagonal pairs half a period apart, stance feet fixed on the terrain — and
//! two-link inverse kinematics gives the joint angles; forward kinematics then poses every link,
//! so link frames, foot points and geometry agree as they would in the simulator. The feet
//! follow their targets with a 20 ms lag, so targets and feet visibly differ in swing.
//!
//! Shared by `examples/demo.rs` and `tests/readback.rs` (`#[path]`-included).

#![allow(dead_code)]

use quadsim_viewer::{
    GeometryRole, LinkGeometry, LinkShape, Pose, RecordingInfo, RobotLink, RobotModel, StepFrame,
    TerrainMesh, FOOT_NAMES, NUM_ACTIONS, NUM_FEET,
};
use std::f64::consts::{PI, TAU};

/// Control period (s): quadsim's 100 Hz.
pub const DT_S: f64 = 0.01;
const TROT_PERIOD_S: f64 = 0.5;
const SPEED_M_S: f64 = 0.3;
const STRIDE_M: f64 = SPEED_M_S * TROT_PERIOD_S * 0.5;
const CLEARANCE_M: f64 = 0.04;
const UPPER_M: f64 = 0.107;
const LOWER_M: f64 = 0.145;
const FOOT_RADIUS_M: f64 = 0.011;
/// Base height above the mean terrain under the feet (m).
const STAND_M: f64 = 0.175;
const TRACKING_LAG_S: f64 = 0.02;
const WEIGHT_N: f64 = 2.915 * 9.81;
/// Hip joint positions in the base frame for FL, FR, BL, BR.
const HIP_F_BASE: [[f64; 3]; NUM_FEET] = [
    [0.115, 0.0375, 0.0],
    [0.115, -0.0375, 0.0],
    [-0.115, 0.0375, 0.0],
    [-0.115, -0.0375, 0.0],
];
/// Upper joint in the hip frame: 0.055 m outwards.
const UPPER_Y_M: f64 = 0.055;
/// Trot: FL and BR together, FR and BL half a period later.
const PHASE_OFFSET: [f64; NUM_FEET] = [0.0, 0.5, 0.5, 0.0];

type V3 = [f64; 3];
type Q = [f64; 4]; // x, y, z, w

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn qmul(a: Q, b: Q) -> Q {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}
fn qconj(q: Q) -> Q {
    [-q[0], -q[1], -q[2], q[3]]
}
fn rotate(q: Q, v: V3) -> V3 {
    let p = qmul(qmul(q, [v[0], v[1], v[2], 0.0]), qconj(q));
    [p[0], p[1], p[2]]
}
fn qx(a: f64) -> Q {
    [(a / 2.0).sin(), 0.0, 0.0, (a / 2.0).cos()]
}
fn qy(a: f64) -> Q {
    [0.0, (a / 2.0).sin(), 0.0, (a / 2.0).cos()]
}
fn qz(a: f64) -> Q {
    [0.0, 0.0, (a / 2.0).sin(), (a / 2.0).cos()]
}
/// Roll-pitch-yaw (rad) to a quaternion, R = Rz(yaw) · Ry(pitch) · Rx(roll).
fn rpy(roll: f64, pitch: f64, yaw: f64) -> Q {
    qmul(qmul(qz(yaw), qy(pitch)), qx(roll))
}

/// Terrain height (m) of the synthetic heightfield: gentle waves of about ±2 cm.
pub fn height_m(x: f64, y: f64) -> f64 {
    0.012 * (TAU * x / 0.45).sin() * (TAU * y / 0.6).cos()
        + 0.008 * (TAU * (x + 0.7 * y) / 0.31).sin()
        + 0.006 * (TAU * x / 1.3).cos()
}

/// A 2.2 m × 0.88 m heightfield at 4 cm cells: the robot's 1.5 m path and a margin, small
/// enough that the viewer's automatic camera frames the robot well.
pub fn terrain() -> TerrainMesh {
    let (x0, y0, cell) = (-0.3, -0.44, 0.04);
    let (nx, ny) = (56, 23);
    let heights: Vec<f64> = (0..ny)
        .flat_map(|iy| {
            (0..nx).map(move |ix| height_m(x0 + ix as f64 * cell, y0 + iy as f64 * cell))
        })
        .collect();
    TerrainMesh::from_height_grid([x0, y0], [cell, cell], nx, ny, &heights)
        .expect("grid dimensions match")
}

fn geom(role: GeometryRole, shape: LinkShape, pose: Pose, rgba: [u8; 4]) -> LinkGeometry {
    LinkGeometry {
        role,
        shape,
        pose_f_link: pose,
        color_rgba: Some(rgba),
    }
}

/// The robot: base, then per foot (FL, FR, BL, BR) hip, upper, lower, foot — 17 links.
pub fn robot() -> RobotModel {
    use GeometryRole::{Collision, Visual};
    let mut links = vec![RobotLink {
        name: "base".into(),
        parent: None,
        geometry: vec![
            geom(
                Visual,
                LinkShape::Box {
                    half_extents_m: [0.13, 0.055, 0.035],
                },
                Pose::IDENTITY,
                [90, 115, 150, 255],
            ),
            geom(
                Collision,
                LinkShape::Box {
                    half_extents_m: [0.13, 0.055, 0.035],
                },
                Pose::IDENTITY,
                [255, 150, 30, 255],
            ),
        ],
    }];
    for (k, foot) in FOOT_NAMES.iter().enumerate() {
        let side = HIP_F_BASE[k][1].signum();
        let leg_rgba = if side > 0.0 {
            [200, 205, 215, 255]
        } else {
            [160, 165, 178, 255]
        };
        links.push(RobotLink {
            name: format!("{foot}_hip"),
            parent: Some("base".into()),
            // A motor housing: a cylinder whose axis (local z) is turned onto the hip's y axis.
            geometry: vec![geom(
                Visual,
                LinkShape::Cylinder {
                    radius_m: 0.022,
                    half_length_m: 0.014,
                },
                Pose::new([0.0, side * 0.03, 0.0], qx(PI / 2.0)),
                [55, 58, 66, 255],
            )],
        });
        links.push(RobotLink {
            name: format!("{foot}_upper"),
            parent: Some(format!("{foot}_hip")),
            geometry: vec![geom(
                Visual,
                LinkShape::Box {
                    half_extents_m: [0.0125, 0.0125, UPPER_M / 2.0],
                },
                Pose::from_translation([0.0, 0.0, -UPPER_M / 2.0]),
                leg_rgba,
            )],
        });
        links.push(RobotLink {
            name: format!("{foot}_lower"),
            parent: Some(format!("{foot}_upper")),
            geometry: vec![geom(
                Visual,
                LinkShape::Box {
                    half_extents_m: [0.01, 0.01, LOWER_M / 2.0],
                },
                Pose::from_translation([0.0, 0.0, -LOWER_M / 2.0]),
                leg_rgba,
            )],
        });
        links.push(RobotLink {
            name: format!("{foot}_foot"),
            parent: Some(format!("{foot}_lower")),
            geometry: vec![geom(
                Visual,
                LinkShape::Sphere {
                    radius_m: FOOT_RADIUS_M,
                },
                Pose::IDENTITY,
                [35, 35, 40, 255],
            )],
        });
    }
    RobotModel {
        name: "quadsim_minimal (synthetic)".into(),
        links,
    }
}

pub fn info() -> RecordingInfo {
    RecordingInfo {
        policy_hash: "0000000000000000".into(),
        scenario: "demo:synthetic-trot".into(),
        seed: 0,
        config_hash: "synthetic".into(),
        description: "Synthetic data from `cargo run --release --example demo` — no simulator."
            .into(),
    }
}

/// Leg phase in [0, 1): stance for [0, 0.5), swing for [0.5, 1).
fn phase(t: f64, k: usize) -> f64 {
    (t / TROT_PERIOD_S + PHASE_OFFSET[k]).rem_euclid(1.0)
}

fn base_x(t: f64) -> f64 {
    0.05 + SPEED_M_S * t
}

/// Where the gait wants foot k at time t (world frame, foot-sphere centre).
fn foot_target(t: f64, k: usize) -> V3 {
    let ph = phase(t, k);
    let side = HIP_F_BASE[k][1].signum();
    let y = side * (HIP_F_BASE[k][1].abs() + UPPER_Y_M);
    let (x_rel, lift) = if ph < 0.5 {
        (STRIDE_M / 2.0 - STRIDE_M * ph / 0.5, 0.0)
    } else {
        let s = (ph - 0.5) / 0.5;
        (
            -STRIDE_M / 2.0 + STRIDE_M * (s - (TAU * s).sin() / TAU),
            CLEARANCE_M * (PI * s).sin(),
        )
    };
    let x = base_x(t) + HIP_F_BASE[k][0] + x_rel;
    [x, y, height_m(x, y) + FOOT_RADIUS_M + lift]
}

struct Base {
    pos: V3,
    rot: Q,
    roll: f64,
    pitch: f64,
}

fn base(t: f64) -> Base {
    let x = base_x(t);
    let ground: Vec<f64> = (0..NUM_FEET)
        .map(|k| {
            height_m(
                x + HIP_F_BASE[k][0],
                HIP_F_BASE[k][1].signum() * (HIP_F_BASE[k][1].abs() + UPPER_Y_M),
            )
        })
        .collect();
    let mean = ground.iter().sum::<f64>() / 4.0;
    let w = TAU * t / TROT_PERIOD_S;
    // Follow the ground's slope a little, plus the trot's sway and bob.
    let pitch =
        -0.5 * ((ground[0] + ground[1]) - (ground[2] + ground[3])) / 2.0 / 0.23 + 0.01 * w.sin();
    let roll =
        0.5 * ((ground[0] + ground[2]) - (ground[1] + ground[3])) / 2.0 / 0.185 + 0.02 * w.sin();
    let pos = [
        x,
        0.004 * (w + 0.3).sin(),
        mean + STAND_M + 0.004 * (2.0 * w).cos(),
    ];
    Base {
        pos,
        rot: rpy(roll, pitch, 0.0),
        roll,
        pitch,
    }
}

/// Two-link IK in the leg's sagittal plane: joint angles (q_upper, q_lower) about +y that put
/// the foot at `d` (upper-joint frame), knee angle q_lower > 0 as in quadsim's joint limits.
fn ik(d: V3) -> (f64, f64) {
    let (x, z) = (d[0], d[2]);
    let r2 = x * x + z * z;
    let c2 =
        ((r2 - UPPER_M * UPPER_M - LOWER_M * LOWER_M) / (2.0 * UPPER_M * LOWER_M)).clamp(-1.0, 1.0);
    let q2 = c2.acos();
    let q1 = (-x).atan2(-z) - (LOWER_M * q2.sin()).atan2(UPPER_M + LOWER_M * q2.cos());
    (q1, q2)
}

/// Generates frames; owns the per-step buffers so a step allocates nothing.
pub struct Synth {
    poses: Vec<Pose>,
    prev_x: f64,
    x0: f64,
    ball: bool,
}

/// Radius of the demo's ball (m).
pub const BALL_RADIUS_M: f64 = 0.04;

/// The ball rolls across the robot's path from its left, without touching it (a push test's
/// projectile, kinematically).
fn ball_pose(t: f64) -> Pose {
    let (x, y0, v) = (1.5, 0.42, 0.17);
    let y = y0 - v * t;
    // Rolling without slipping towards −y: rotation about +x by distance / radius.
    let angle = (y0 - y) / BALL_RADIUS_M;
    Pose::new([x, y, height_m(x, y) + BALL_RADIUS_M], qx(-angle))
}

impl Synth {
    /// `ball`: whether frames carry a ball pose (record with `RecorderOptions::ball` then).
    pub fn new(ball: bool) -> Synth {
        Synth {
            poses: vec![Pose::IDENTITY; 1 + 4 * NUM_FEET],
            prev_x: base_x(0.0),
            x0: base_x(0.0),
            ball,
        }
    }

    /// World pose of the base at `step` (what `frame(step)` puts first).
    pub fn base_pose(step: u64) -> Pose {
        let b = base((step + 1) as f64 * DT_S);
        Pose::new(b.pos, b.rot)
    }

    /// The frame of control step `step` (time at the end of the step).
    pub fn frame(&mut self, step: u64) -> StepFrame<'_> {
        let t = (step + 1) as f64 * DT_S;
        let b = base(t);
        self.poses[0] = Pose::new(b.pos, b.rot);
        let mut foot_pos = [[0.0; 3]; NUM_FEET];
        let mut targets = [[0.0; 3]; NUM_FEET];
        let mut grf = [[0.0; 3]; NUM_FEET];
        let mut contact = [false; NUM_FEET];
        for k in 0..NUM_FEET {
            let side = HIP_F_BASE[k][1].signum();
            targets[k] = foot_target(t, k);
            let hip_pos = add(b.pos, rotate(b.rot, HIP_F_BASE[k]));
            // Small abduction sway so the hip joint visibly works too.
            let q_abd = 0.04 * (TAU * t / TROT_PERIOD_S + k as f64).sin();
            let hip_rot = qmul(b.rot, qx(q_abd));
            let upper_pos = add(hip_pos, rotate(hip_rot, [0.0, side * UPPER_Y_M, 0.0]));
            // The servo tracks a lagged target: IK of where the foot was wanted 20 ms ago.
            let lagged = foot_target(t - TRACKING_LAG_S, k);
            let d = rotate(qconj(hip_rot), sub(lagged, upper_pos));
            let (q1, q2) = ik(d);
            let upper_rot = qmul(hip_rot, qy(q1));
            let lower_pos = add(upper_pos, rotate(upper_rot, [0.0, 0.0, -UPPER_M]));
            let lower_rot = qmul(upper_rot, qy(q2));
            let foot = add(lower_pos, rotate(lower_rot, [0.0, 0.0, -LOWER_M]));
            self.poses[1 + 4 * k] = Pose::new(hip_pos, hip_rot);
            self.poses[2 + 4 * k] = Pose::new(upper_pos, upper_rot);
            self.poses[3 + 4 * k] = Pose::new(lower_pos, lower_rot);
            self.poses[4 + 4 * k] = Pose::new(foot, lower_rot);
            foot_pos[k] = foot;

            let ph = phase(t - TRACKING_LAG_S, k);
            contact[k] = ph < 0.5;
            if contact[k] {
                // Half the weight per stance foot, peaking mid-stance; braking then pushing.
                let s = ph / 0.5;
                let fz = WEIGHT_N / 2.0 * (0.75 + 0.5 * (PI * s).sin());
                grf[k] = [-0.12 * fz * (PI * s).cos(), -side * 0.04 * fz, fz];
            }
        }
        let mut actions = [0.0; NUM_ACTIONS];
        for (i, a) in actions.iter_mut().enumerate() {
            let i = i as f64;
            *a =
                0.5 * (TAU * t / TROT_PERIOD_S + 0.7 * i).sin() * (0.6 + 0.4 * (0.9 * t + i).sin());
        }
        let dx = b.pos[0] - self.prev_x;
        self.prev_x = b.pos[0];
        StepFrame {
            step,
            time_s: t,
            link_poses_f_world: &self.poses,
            foot_pos_f_world: foot_pos,
            grf_f_world_n: grf,
            contact,
            foot_target_f_world: targets,
            roll_rad: b.roll,
            pitch_rad: b.pitch,
            base_height_m: b.pos[2] - height_m(b.pos[0], b.pos[1]),
            distance_m: b.pos[0] - self.x0,
            reward: dx / DT_S - 0.5 * (b.roll * b.roll + b.pitch * b.pitch),
            actions,
            ball_pose_f_world: self.ball.then(|| ball_pose(t)),
        }
    }
}
