//! Pictures of an env's current step (`render_mode="rgb_array"`): the env's sim handed to
//! [`quadsim_render`] as the plain-data model the Rerun recordings use, built the way
//! `trainer rollout --rerun` builds its frames (collision shapes from the URDF, link poses by
//! forward kinematics of the sample's base pose and joint angles, GRFs rotated into the world).
//!
//! Drawing reads the env and changes nothing in it: the state hash is the same whether or not
//! (and how often) frames are drawn.

use crate::env::{ActionMode, EnvCore};
use nalgebra::{Point3, Vector3};
use quadsim_render::{Ground, RenderError, RenderOptions, Renderer};
use quadsim_scene::robot::{base_f_world, pose_of};
use quadsim_scene::{Pose, RobotModel, StepFrame, NUM_FEET};
use shared_types::robot::RobotDescription;

/// Ground grid spacing drawn where the terrain has no grid of its own (flat, incline) (m).
const PLAIN_GROUND_STEP_M: f64 = 0.1;

/// The plain-data scene of one env's steps: its robot model and each step's [`StepFrame`],
/// built as `trainer rollout --rerun` builds its frames. What `render_mode="rgb_array"` draws
/// and `render_mode="rerun"` logs.
pub struct EnvScene {
    robot: RobotModel,
    /// Description joint index → index into `q_joint` (`3 · leg + k`); fixed joints have none.
    q_index: Vec<Option<usize>>,
    /// The link of each foot, FL FR BL BR.
    foot_links: [usize; NUM_FEET],
    /// Link poses of the last frame, reused.
    poses: Vec<Pose>,
}

impl EnvScene {
    /// The scene of envs of robot `desc`.
    pub fn new(desc: &RobotDescription) -> EnvScene {
        let mut q_index = vec![None; desc.joints.len()];
        for (leg, lj) in desc.legs.iter().enumerate() {
            for (k, &j) in lj.revolute.iter().enumerate() {
                q_index[j] = Some(3 * leg + k);
            }
        }
        EnvScene {
            robot: quadsim_scene::robot_model(desc),
            q_index,
            foot_links: std::array::from_fn(|l| desc.joints[desc.legs[l].foot].child),
            poses: Vec::with_capacity(desc.links.len()),
        }
    }

    /// The robot: its links (description order) with their URDF collision shapes.
    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    /// The current step of `env` as a recording's frame: `step` is the recorder's index of the
    /// step that led to the current sample (0 for the first step; 0 too at reset), link poses
    /// by forward kinematics of the sample's base pose and joint angles, GRFs rotated into the
    /// world, the gait's foot targets (base frame, placed with the base where the step left
    /// it; zeros unless [`EnvCore::set_scene_targets`] is on) and the step's actions (policy
    /// mode; zeros for joint targets and at reset).
    pub fn frame(&mut self, env: &EnvCore) -> StepFrame<'_> {
        self.robot_and_frame(env).1
    }

    /// [`EnvScene::robot`] and [`EnvScene::frame`] together.
    pub fn robot_and_frame(&mut self, env: &EnvCore) -> (&RobotModel, StepFrame<'_>) {
        let sim = env.sim();
        let desc = sim.description();
        let s = env.sample();
        let base = base_f_world(s);
        let q_index = &self.q_index;
        let links = sim_server::robot::link_poses_f_world(desc, &base, |j| {
            q_index[j].map_or(0.0, |i| s.q_joint[i])
        });
        self.poses.clear();
        self.poses.extend(links.iter().map(pose_of));
        let v3 = |v: Vector3<f64>| [v.x, v.y, v.z];
        let mut actions = [0.0; quadsim_scene::NUM_ACTIONS];
        if env.action_mode() == ActionMode::Policy && s.step > 0 {
            let a = env.actions();
            actions.copy_from_slice(&a[a.len() - quadsim_scene::NUM_ACTIONS..]);
        }
        let frame = StepFrame {
            step: s.step.saturating_sub(1),
            time_s: s.time_s,
            link_poses_f_world: &self.poses,
            foot_pos_f_world: self.foot_links.map(|i| v3(links[i].translation.vector)),
            grf_f_world_n: std::array::from_fn(|l| {
                v3(base.rotation * Vector3::from(s.grf_f_base[l]))
            }),
            contact: s.contact.map(|c| c != 0),
            foot_target_f_world: env.foot_targets_f_base().map_or([[0.0; 3]; NUM_FEET], |t| {
                t.map(|p| v3((base * Point3::from(p)).coords))
            }),
            roll_rad: s.imu.roll_rad,
            pitch_rad: s.imu.pitch_rad,
            base_height_m: s.truth.base_height_m,
            distance_m: env.distance_m(),
            reward: s.reward,
            actions,
            ball_pose_f_world: None,
        };
        (&self.robot, frame)
    }
}

/// A renderer and the scene of one env.
pub struct EnvView {
    renderer: Renderer,
    scene: EnvScene,
}

impl EnvView {
    /// A view of envs of robot `desc`, drawing `opts.width × opts.height` pictures.
    pub fn new(desc: &RobotDescription, opts: RenderOptions) -> Result<EnvView, RenderError> {
        Ok(EnvView {
            renderer: Renderer::new(opts)?,
            scene: EnvScene::new(desc),
        })
    }

    /// The picture of `env`'s current step: RGB8, `height` rows of `width` pixels from the top.
    pub fn render(&mut self, env: &EnvCore) -> Result<&[u8], RenderError> {
        let (robot, frame) = self.scene.robot_and_frame(env);
        let terrain = env.sim().terrain();
        let height_at = |x: f64, y: f64| terrain.height_at(x, y);
        let ground = Ground {
            height_at: &height_at,
            step_m: terrain
                .grid
                .as_ref()
                .map_or(PLAIN_GROUND_STEP_M, |g| g.step_m),
        };
        self.renderer.render(robot, &frame, &ground)
    }

    /// The last picture as PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>, RenderError> {
        self.renderer.png()
    }

    /// The picture size, (width, height) in pixels.
    pub fn size(&self) -> (u32, u32) {
        let o = self.renderer.options();
        (o.width, o.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::EnvOptions;
    use policy_runtime::PolicyFile;
    use shared_types::config::SimConfig;
    use shared_types::observation::ObservationSpace;
    use shared_types::scenario::Terrain;

    fn env(terrain: Terrain) -> EnvCore {
        EnvCore::new(EnvOptions {
            terrain,
            horizon_steps: 1000,
            action_mode: ActionMode::Policy,
            policy: PolicyFile::zero(ObservationSpace::ImuContacts, Default::default()),
            policy_name: "zero".into(),
            robot: RobotDescription::bundled(),
            config: SimConfig::default(),
        })
        .unwrap()
    }

    #[test]
    fn drawing_every_step_changes_no_state_hash_and_two_draws_of_a_step_are_equal() {
        let rough = Terrain::Rough {
            max_height_m: 0.104,
        };
        let (mut plain, mut drawn) = (env(rough), env(rough));
        plain.reset(3).unwrap();
        drawn.reset(3).unwrap();
        let mut view =
            EnvView::new(&RobotDescription::bundled(), RenderOptions::default()).unwrap();
        let mut first = Vec::new();
        for k in 0..150 {
            plain.step(&[0.0; 14]).unwrap();
            drawn.step(&[0.0; 14]).unwrap();
            let px = view.render(&drawn).unwrap().to_vec();
            assert_eq!(px, view.render(&drawn).unwrap(), "step {k}");
            if k == 0 {
                first = px;
            }
            assert_eq!(drawn.state_hash(), plain.state_hash(), "step {k}");
        }
        assert_ne!(first, view.render(&drawn).unwrap(), "the robot walked");
        assert_eq!(view.size(), (480, 360));
    }

    #[test]
    fn a_scene_frame_has_the_steps_actions_and_gait_targets_and_changes_no_state_hash() {
        let rough = Terrain::Rough {
            max_height_m: 0.104,
        };
        let (mut plain, mut kept) = (env(rough), env(rough));
        kept.set_scene_targets(true);
        let mut scene = EnvScene::new(&RobotDescription::bundled());
        assert_eq!(scene.frame(&kept).step, 0);
        assert!(kept.foot_targets_f_base().is_none(), "no targets at reset");
        let mut a = [0.0; 14];
        for k in 0..40 {
            for (i, v) in a.iter_mut().enumerate() {
                *v = 0.5 * (((k + 3 * i) % 7) as f64 / 3.0 - 1.0);
            }
            plain.step(&a).unwrap();
            kept.step(&a).unwrap();
            assert_eq!(kept.state_hash(), plain.state_hash(), "step {k}");
            let f = scene.frame(&kept);
            assert_eq!(f.step, k as u64);
            assert_eq!(f.actions, a);
            assert_eq!(f.link_poses_f_world.len(), scene.robot().links.len());
            let f = scene.frame(&kept);
            // The gait's targets are where IK puts the feet: within a few cm of them.
            for l in 0..NUM_FEET {
                let (t, p) = (f.foot_target_f_world[l], f.foot_pos_f_world[l]);
                let d =
                    ((t[0] - p[0]).powi(2) + (t[1] - p[1]).powi(2) + (t[2] - p[2]).powi(2)).sqrt();
                assert!(d < 0.06, "step {k} foot {l}: target {t:?} foot {p:?}");
            }
        }
        assert!(plain.foot_targets_f_base().is_none(), "off by default");
        kept.reset(3).unwrap();
        assert!(kept.foot_targets_f_base().is_none());
    }

    #[test]
    fn a_picture_of_a_trotting_robot_shows_its_body_ground_and_stance() {
        let mut e = env(Terrain::Flat);
        for _ in 0..30 {
            e.step(&[0.0; 14]).unwrap();
        }
        let mut view =
            EnvView::new(&RobotDescription::bundled(), RenderOptions::default()).unwrap();
        let px = view.render(&e).unwrap();
        let at = |x: usize, y: usize| {
            let i = (y * 480 + x) * 3;
            [px[i], px[i + 1], px[i + 2]]
        };
        // The contact panel's squares (FL FR over BL BR) are the sample's contact states.
        for (f, &c) in e.sample().contact.iter().enumerate() {
            let want = if c != 0 {
                [40, 190, 60]
            } else {
                [140, 140, 140]
            };
            assert_eq!(at(17 + 18 * (f % 2), 17 + 18 * (f / 2)), want, "foot {f}");
        }
        assert!(
            e.sample().contact.iter().any(|&c| c != 0),
            "a trot keeps feet down"
        );
        let orange = px
            .chunks_exact(3)
            .filter(|p| p[0] > 150 && p[1] < 150 && p[2] < 80)
            .count();
        assert!(orange > 1000, "the base: {orange} pixels");
        // The image's middle is the base (the camera looks at it); its bottom row is ground.
        let [r, g, b] = at(240, 180);
        assert!(r > 150 && g < 150 && b < 80, "centre {:?}", [r, g, b]);
        let [r, g, b] = at(240, 359);
        assert!(g > r && g > b, "bottom row is ground: {:?}", [r, g, b]);
    }
}
