//! The step API: create from a robot and a config, reset with a scenario and a seed, step with
//! 12 joint targets, read the sample, hash the physical state.
//!
//! A reset rebuilds the whole rapier world from scratch in a fixed insertion order (ground, then
//! robot links in description order, then joints in description order), so an episode depends
//! on nothing but `(robot, config, scenario, seed)` and the targets it is fed: rapier is
//! bit-deterministic for a fixed insertion order, and `enhanced-determinism` keeps it so across
//! platforms.
//!
//! ```
//! use shared_types::{config::SimConfig, robot::RobotDescription, scenario::Scenario};
//! use sim_server::sim::Sim;
//!
//! let mut sim = Sim::new(RobotDescription::bundled(), SimConfig::default()).unwrap();
//! sim.reset(&Scenario::flat(), 7);
//! let stand = sim.stand_targets();
//! for _ in 0..50 {
//!     sim.step(&stand).unwrap();
//! }
//! assert!(!sim.sample().has_fallen());
//! let hash = sim.state_hash();
//! sim.reset(&Scenario::flat(), 7);
//! for _ in 0..50 {
//!     sim.step(&stand).unwrap();
//! }
//! assert_eq!(hash, sim.state_hash());
//! ```

use crate::convert::vec_to_rapier;
use crate::reward;
use crate::robot::{self, LinkScales, RobotModel, ENVIRONMENT_GROUP, THROWN_GROUP};
use crate::sensors;
use crate::terrain::{TerrainLayout, TerrainModel};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rapier3d::math::Vector;
use rapier3d::prelude::*;
use shared_types::config::{ConfigError, GrfMode, SimConfig};
use shared_types::episode::{EpisodeSpec, SimEndpoint};
use shared_types::hash::StateHasher;
use shared_types::kinematics::RobotKinematics;
use shared_types::robot::RobotDescription;
use shared_types::sample::SensorSample;
use shared_types::scenario::{BallLaunch, Scenario, Terrain};
use shared_types::seed::{self, Stream};
use shared_types::{NUM_JOINTS, NUM_LEGS};

/// Gap between the lowest foot and the ground when the robot is placed (m).
const DROP_GAP_M: f64 = 0.002;
/// Standard gravity along world −z (m/s²).
pub const GRAVITY_M_S2: f64 = 9.81;

/// Why a step was refused. Nothing was fed to the physics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A joint target is NaN or infinite.
    #[error("joint target {index} ({joint}) is not finite: {value}")]
    NonFiniteTarget {
        /// Joint index (0–11).
        index: usize,
        /// The joint.
        joint: String,
        /// The value found.
        value: f64,
    },
    /// A stop (SIGINT / SIGTERM) was requested before the step; nothing was stepped.
    #[error("stopped by {} before the step", quadsim_ipc::stop::signal_name(*signal))]
    Stopped {
        /// The signal.
        signal: i32,
    },
}

/// Why a sim could not be created.
#[derive(Debug, thiserror::Error)]
pub enum CreateError {
    /// The config failed validation.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// A ball in flight, once launched.
#[derive(Clone, Copy, Debug)]
struct BallState {
    launch: BallLaunch,
    body: Option<RigidBodyHandle>,
}

/// One simulated robot and its world.
pub struct Sim {
    desc: RobotDescription,
    kin: RobotKinematics,
    cfg: SimConfig,
    layout: TerrainLayout,
    world: PhysicsWorld,
    robot: RobotModel,
    terrain: TerrainModel,
    ground: Vec<ColliderHandle>,
    scales: LinkScales,
    scenario: Scenario,
    seed: u64,
    ball: Option<BallState>,
    sample: SensorSample,
    qd_joint: [f64; NUM_JOINTS],
    stand_targets: [f64; NUM_JOINTS],
    fallen: bool,
    /// World x of the base origin at reset (m): the origin of the displacement reward.
    start_x_m: f64,
}

impl Sim {
    /// A sim of `desc` under `cfg`, reset to flat ground with seed 0.
    pub fn new(desc: RobotDescription, cfg: SimConfig) -> Result<Self, CreateError> {
        let layout = cfg.terrain;
        Self::with_layout(desc, cfg, layout)
    }

    /// As [`Sim::new`], with a terrain layout (a shorter heightfield builds faster in tests).
    pub fn with_layout(
        desc: RobotDescription,
        cfg: SimConfig,
        layout: TerrainLayout,
    ) -> Result<Self, CreateError> {
        let mut cfg = cfg;
        cfg.terrain = layout;
        cfg.validate("config")?;
        let kin = shared_types::kinematics::from_description(&desc);
        let mut stand_targets = [0.0; NUM_JOINTS];
        for (leg, chain) in kin.legs.iter().enumerate() {
            let q = chain.clamp(&cfg.stand_q_joint);
            stand_targets[3 * leg..3 * leg + 3].copy_from_slice(&q);
        }
        let scenario = Scenario::flat();
        let terrain = TerrainModel::build(scenario.terrain, &layout, 0);
        let (world, robot, ground, scales) =
            build_world(&desc, &kin, &cfg, &terrain, &scenario, 0, &stand_targets);
        let mut sim = Self {
            desc,
            kin,
            cfg,
            layout,
            world,
            robot,
            terrain,
            ground,
            scales,
            scenario,
            seed: 0,
            ball: None,
            sample: SensorSample::default(),
            qd_joint: [0.0; NUM_JOINTS],
            stand_targets,
            fallen: false,
            start_x_m: 0.0,
        };
        sim.read_sensors(0.0, &[0.0; 3]);
        Ok(sim)
    }

    /// Starts a new episode: rebuilds the world for `scenario` with randomness from `seed`,
    /// places the robot in its standing pose just above the ground, and returns the first sample.
    pub fn reset(&mut self, scenario: &Scenario, seed: u64) -> &SensorSample {
        self.scenario = *scenario;
        self.seed = seed;
        self.terrain = TerrainModel::build(scenario.terrain, &self.layout, seed);
        let (world, robot, ground, scales) = build_world(
            &self.desc,
            &self.kin,
            &self.cfg,
            &self.terrain,
            scenario,
            seed,
            &self.stand_targets,
        );
        self.world = world;
        self.robot = robot;
        self.ground = ground;
        self.scales = scales;
        self.ball = scenario.ball.map(|launch| BallState { launch, body: None });
        self.sample = SensorSample::default();
        self.qd_joint = [0.0; NUM_JOINTS];
        self.fallen = false;
        self.read_sensors(0.0, &[0.0; 3]);
        self.start_x_m = self.sample.truth.base_pos_f_world[0];
        &self.sample
    }

    /// Advances one control step with joint position targets `[leg][hip, upper, lower]` (rad).
    /// Targets outside the URDF limits are clipped (and counted in the sample); a NaN or
    /// infinite target refuses the whole step.
    pub fn step(&mut self, q_target: &[f64; NUM_JOINTS]) -> Result<&SensorSample, StepError> {
        if let Some((index, value)) = q_target
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
            .map(|(i, v)| (i, *v))
        {
            let joint = self.desc.legs[index / 3].revolute[index % 3];
            return Err(StepError::NonFiniteTarget {
                index,
                joint: self.desc.joints[joint].name.clone(),
                value,
            });
        }
        let mut clipped = 0u32;
        let gains = servo_gains(&self.cfg);
        for (i, h) in self.robot.joints.iter().enumerate() {
            let [lo, hi] = self.robot.limits_rad[i];
            let q = q_target[i].clamp(lo, hi);
            clipped += u32::from(q != q_target[i]);
            robot::set_servo_target(&mut self.world, *h, q as f32, gains);
        }

        let prev_x = self.sample.truth.base_pos_f_world[0];
        let prev_omega = self.sample.imu.omega_f_base;
        let dt = self.cfg.control_dt_s;
        let sub_dt = dt / f64::from(self.cfg.physics_substeps);
        let iters = self.world.integration_parameters.num_solver_iterations;
        let mut fg_f_joint = [Vector3::zeros(); NUM_LEGS];
        let mut contact_f_world = [Vector3::zeros(); NUM_LEGS];
        for _ in 0..self.cfg.physics_substeps {
            self.launch_ball_if_due();
            self.world.step();
            // Forces are averaged over the control step's physics steps.
            let w = 1.0 / f64::from(self.cfg.physics_substeps);
            let fj = sensors::foot_joint_forces_f_joint(&self.world, &self.robot, iters, sub_dt);
            let fc = sensors::contact_forces_f_world(
                &self.world,
                &self.robot,
                &self.ground,
                iters,
                sub_dt,
            );
            for leg in 0..NUM_LEGS {
                fg_f_joint[leg] += fj[leg] * w;
                contact_f_world[leg] += fc[leg] * w;
            }
        }
        self.sample.step += 1;
        self.sample.time_s = self.sample.step as f64 * dt;
        self.sample.clipped_targets = clipped;
        self.read_sensors_with(dt, &prev_omega, &fg_f_joint, &contact_f_world);
        self.sample.reward = reward::step_reward(
            &self.cfg.reward,
            self.sample.truth.base_pos_f_world[0],
            prev_x,
            self.start_x_m,
            &self.sample.imu,
        );
        Ok(&self.sample)
    }

    fn launch_ball_if_due(&mut self) {
        let now = self.world_time_s();
        let Some(ball) = self.ball.as_mut() else {
            return;
        };
        if ball.body.is_some() || now + 1e-9 < ball.launch.time_s {
            return;
        }
        let base = &self.world.bodies[self.robot.base];
        let p = crate::convert::vec_from_rapier(base.translation());
        let v = crate::convert::vec_from_rapier(base.linvel());
        let l = ball.launch;
        // Aim so that the ball, falling under gravity, meets the base where it will be.
        let t = l.distance_m / l.speed_m_s.abs();
        let start = p
            + v * t
            + Vector3::new(0.0, l.from_side_y() * l.distance_m, 0.0)
            + Vector3::new(0.0, 0.0, l.aim_height_m + 0.5 * GRAVITY_M_S2 * t * t);
        let r = l.radius_m;
        let density = l.mass_kg / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
        let body = RigidBodyBuilder::dynamic()
            .translation(vec_to_rapier(&start))
            .linvel(Vector::new(0.0, l.speed_m_s as f32, 0.0))
            .ccd_enabled(true)
            .build();
        let h = self.world.bodies.insert(body);
        let collider = ColliderBuilder::ball(r as f32)
            .density(density as f32)
            .collision_groups(InteractionGroups::new(
                ENVIRONMENT_GROUP | THROWN_GROUP,
                Group::ALL,
                InteractionTestMode::And,
            ))
            .build();
        self.world
            .colliders
            .insert_with_parent(collider, h, &mut self.world.bodies);
        ball.body = Some(h);
    }

    fn world_time_s(&self) -> f64 {
        self.sample.step as f64 * self.cfg.control_dt_s
    }

    fn read_sensors(&mut self, dt: f64, prev_omega: &[f64; 3]) {
        let zero = [Vector3::zeros(); NUM_LEGS];
        self.read_sensors_with(dt, prev_omega, &zero, &zero);
    }

    fn read_sensors_with(
        &mut self,
        dt: f64,
        prev_omega: &[f64; 3],
        fg_f_joint: &[Vector3<f64>; NUM_LEGS],
        contact_f_world: &[Vector3<f64>; NUM_LEGS],
    ) {
        let (pos, rot, linvel, angvel) = sensors::base_state(&self.world.bodies[self.robot.base]);
        let s = &mut self.sample;
        s.imu = if dt > 0.0 {
            sensors::imu(&rot, &angvel, prev_omega, dt)
        } else {
            sensors::imu(&rot, &angvel, &[0.0; 3], 1.0)
        };
        if dt <= 0.0 {
            s.imu.alpha_f_base = [0.0; 3];
        }
        sensors::joint_state(&self.world, &self.robot, &mut s.q_joint, &mut self.qd_joint);
        let grf_joint = sensors::grf_f_base(&self.kin, &s.q_joint, fg_f_joint);
        let mut grf_contacts = [[0.0; 3]; NUM_LEGS];
        for leg in 0..NUM_LEGS {
            let f = rot.inverse_transform_vector(&contact_f_world[leg]);
            grf_contacts[leg] = [f.x, f.y, f.z];
        }
        s.grf_f_base = match self.cfg.grf_mode {
            GrfMode::FootJoint => grf_joint,
            GrfMode::Contacts => grf_contacts,
        };
        s.contact = sensors::contact_bits(&s.grf_f_base, self.cfg.contact_threshold_n);
        let height = pos.z - self.terrain.height_at(pos.x, pos.y);
        s.truth.grf_contacts_f_base = grf_contacts;
        s.truth.base_pos_f_world = [pos.x, pos.y, pos.z];
        s.truth.base_quat_f_world = [rot.i, rot.j, rot.k, rot.w];
        s.truth.base_linvel_f_world = [linvel.x, linvel.y, linvel.z];
        s.truth.base_angvel_f_world = [angvel.x, angvel.y, angvel.z];
        s.truth.base_height_m = height;
        let up_z = (rot * Vector3::z()).z;
        self.fallen |= reward::has_fallen(&self.cfg.fall, up_z, height);
        s.fallen = u32::from(self.fallen);
    }

    /// The latest sample.
    pub fn sample(&self) -> &SensorSample {
        &self.sample
    }

    /// FNV-1a hash of the bits of every body's pose and velocity (insertion order), the step
    /// count and the multibody joint coordinates (impulse joints' angles follow from the body
    /// poses): equal hashes mean equal physical states.
    pub fn state_hash(&self) -> u64 {
        let mut h = StateHasher::new();
        h.u64(self.sample.step);
        for (_, b) in self.world.bodies.iter() {
            let p = b.position();
            for v in [p.translation.x, p.translation.y, p.translation.z] {
                h.f32(v);
            }
            for v in [p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w] {
                h.f32(v);
            }
            let (l, a) = (b.linvel(), b.angvel());
            for v in [l.x, l.y, l.z, a.x, a.y, a.z] {
                h.f32(v);
            }
        }
        for j in &self.robot.joints {
            let robot::RevoluteHandle::Multibody(j) = j else {
                continue;
            };
            if let Some((mb, id)) = self.world.multibody_joints.get(*j) {
                if let Some(link) = mb.link(id) {
                    h.f32(link.joint.coords()[3]);
                }
            }
        }
        h.finish()
    }

    /// Joint targets of the standing pose of the config (rad).
    pub fn stand_targets(&self) -> [f64; NUM_JOINTS] {
        self.stand_targets
    }

    /// The robot's kinematic description.
    pub fn kinematics(&self) -> &RobotKinematics {
        &self.kin
    }

    /// The robot description.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// The config.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// The current scenario and seed.
    pub fn episode(&self) -> (&Scenario, u64) {
        (&self.scenario, self.seed)
    }

    /// The terrain of the current episode.
    pub fn terrain(&self) -> &TerrainModel {
        &self.terrain
    }

    /// The push-test ball's pose in the world (translation m, unit quaternion `[x, y, z, w]`,
    /// ball → world) once it has been launched; `None` before its launch or without a ball.
    /// For recordings of an episode: the ball is the one body no sample carries.
    pub fn ball_pose_f_world(&self) -> Option<([f64; 3], [f64; 4])> {
        let body = &self.world.bodies[self.ball.as_ref()?.body?];
        let p = crate::convert::pose_from_rapier(body.position());
        let (t, q) = (p.translation.vector, p.rotation);
        Some(([t.x, t.y, t.z], [q.i, q.j, q.k, q.w]))
    }

    /// Total robot mass in this episode (kg), randomized dynamics included.
    pub fn robot_mass_kg(&self) -> f64 {
        self.desc
            .links
            .iter()
            .zip(&self.scales.mass)
            .map(|(l, s)| l.mass_kg * s)
            .sum()
    }

    /// The physics world (read-only), for diagnostics.
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }
}

/// The sim in this process as a [`SimEndpoint`]: `--via inproc`, and the sim-server's side of
/// `--via ipc` and `--via runtime`.
impl SimEndpoint for Sim {
    type Error = StepError;

    fn reset(&mut self, spec: &EpisodeSpec) -> Result<SensorSample, StepError> {
        Ok(*Sim::reset(self, &spec.scenario, spec.seed))
    }

    fn step(
        &mut self,
        _last: &SensorSample,
        q_target: &[f64; NUM_JOINTS],
    ) -> Result<SensorSample, StepError> {
        Sim::step(self, q_target).copied()
    }

    fn state_hash(&mut self) -> Result<u64, StepError> {
        Ok(Sim::state_hash(self))
    }
}

fn servo_gains(cfg: &SimConfig) -> robot::ServoGains {
    robot::ServoGains {
        kp: cfg.servo.kp_nm_per_rad as f32,
        kd: cfg.servo.kd_nm_s_per_rad as f32,
        impulse_kp_factor: cfg.solver.impulse_motor_stiffness_factor as f32,
    }
}

fn integration_parameters(cfg: &SimConfig) -> IntegrationParameters {
    let mut p = IntegrationParameters {
        dt: (cfg.control_dt_s / f64::from(cfg.physics_substeps)) as f32,
        num_solver_iterations: cfg.solver.num_solver_iterations,
        num_internal_pgs_iterations: cfg.solver.pgs_iterations(cfg.joint_layout),
        num_internal_stabilization_iterations: cfg.solver.num_internal_stabilization_iterations,
        ..IntegrationParameters::default()
    };
    let softness = SpringCoefficients::new(
        cfg.solver.contact_natural_frequency_hz as f32,
        cfg.solver.contact_damping_ratio as f32,
    );
    p.contact_softness = softness;
    p.static_contact_softness = softness;
    p
}

fn build_world(
    desc: &RobotDescription,
    kin: &RobotKinematics,
    cfg: &SimConfig,
    terrain: &TerrainModel,
    scenario: &Scenario,
    seed: u64,
    stand: &[f64; NUM_JOINTS],
) -> (PhysicsWorld, RobotModel, Vec<ColliderHandle>, LinkScales) {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -GRAVITY_M_S2 as f32);
    world.integration_parameters = integration_parameters(cfg);

    let mut scales = LinkScales {
        mass: vec![1.0; desc.links.len()],
        friction: cfg.ground_friction,
    };
    let mut ground_friction = cfg.ground_friction;
    if let Some(d) = scenario.dynamics {
        let mut rng = seed::rng(seed, Stream::Dynamics, &[]);
        for m in scales.mass.iter_mut() {
            *m = 1.0 + d.mass_scale * rng.random_range(-1.0..=1.0);
        }
        let [lo, hi] = d.friction_range;
        ground_friction = lo + (hi - lo) * rng.random_range(0.0..=1.0);
        scales.friction = ground_friction;
    }

    let env_groups =
        InteractionGroups::new(ENVIRONMENT_GROUP, Group::ALL, InteractionTestMode::And);
    let mut ground = Vec::new();
    for c in terrain.colliders() {
        let collider = c
            .friction(ground_friction as f32)
            .collision_groups(env_groups)
            .build();
        ground.push(world.colliders.insert(collider));
    }

    // Place the base so that the lowest foot clears the ground by DROP_GAP_M, with the base
    // aligned to the ground's slope at the start.
    let tilt = match scenario.terrain {
        Terrain::Incline { slope_rad } => {
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -slope_rad)
        }
        Terrain::Flat
        | Terrain::Rough { .. }
        | Terrain::Slope
        | Terrain::Blocks { .. }
        | Terrain::Ref9 { .. } => UnitQuaternion::identity(),
    };
    let lowest_foot_f_base = kin
        .legs
        .iter()
        .enumerate()
        .map(|(leg, c)| {
            let q = [stand[3 * leg], stand[3 * leg + 1], stand[3 * leg + 2]];
            c.foot_f_base(&q).z - c.foot_radius_m
        })
        .fold(f64::INFINITY, f64::min);
    let clearance = -lowest_foot_f_base + DROP_GAP_M;
    let ground_z = terrain.spawn_height();
    let root = Isometry3::from_parts(
        Translation3::from(tilt * Vector3::new(0.0, 0.0, clearance) + Vector3::z() * ground_z),
        tilt,
    );
    let model = robot::spawn(&mut world, cfg, desc, &root, stand, &scales);
    // Servos start holding the standing pose.
    let gains = servo_gains(cfg);
    for (i, h) in model.joints.iter().enumerate() {
        robot::set_servo_target(&mut world, *h, stand[i] as f32, gains);
    }
    (world, model, ground, scales)
}
