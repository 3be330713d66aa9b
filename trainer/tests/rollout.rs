//! The in-process rollout: the open-loop gait walks, and a rollout is a pure function.

use policy_runtime::{Controller, PolicyFile};
use rollouts::rollout::{run_episode, EpisodeResult, EpisodeSpec};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::{Scenario, Terrain};
use sim_server::terrain::TerrainLayout;
use sim_server::Sim;

fn rollout(space: ObservationSpace, terrain: Terrain, seed: u64, steps: u64) -> EpisodeResult {
    rollout_with(SimConfig::default(), space, terrain, seed, steps)
}

fn rollout_with(
    cfg: SimConfig,
    space: ObservationSpace,
    terrain: Terrain,
    seed: u64,
    steps: u64,
) -> EpisodeResult {
    let desc = RobotDescription::bundled();
    let kin = shared_types::kinematics::from_description(&desc);
    let file = PolicyFile::zero(space, Default::default());
    let mut controller =
        Controller::new(&kin, file.to_policy("zero").unwrap(), file.gait, 0.01).unwrap();
    let layout = TerrainLayout {
        x_max_m: 10.0,
        ..TerrainLayout::default()
    };
    let mut sim = Sim::with_layout(desc, cfg, layout).unwrap();
    let spec = EpisodeSpec {
        scenario: Scenario::on(terrain),
        seed,
        horizon_steps: steps,
        stop_at_distance_m: None,
    };
    run_episode(&mut sim, &mut controller, &spec, |_, _| {}).unwrap()
}

#[test]
fn open_loop_gait_walks_a_metre_in_ten_seconds() {
    let r = rollout(ObservationSpace::Imu, Terrain::Flat, 0, 1000);
    assert!(!r.fallen, "{r:?}");
    assert_eq!(r.steps, 1000);
    assert!(r.distance_m >= 1.0, "distance {} m", r.distance_m);
    assert!(r.lateral_m.abs() < 0.3, "lateral {} m", r.lateral_m);
}

#[test]
fn same_rollout_same_state_hash() {
    let t = Terrain::Rough {
        max_height_m: 0.104,
    };
    let a = rollout(ObservationSpace::ImuForce, t, 5, 600);
    let b = rollout(ObservationSpace::ImuForce, t, 5, 600);
    assert_eq!(a, b);
    let c = rollout(ObservationSpace::ImuForce, t, 6, 600);
    assert_ne!(a.state_hash, c.state_hash);
}

#[test]
fn zero_policy_is_the_same_gait_in_every_space() {
    // θ = 0 ignores the observation, so the three spaces drive the robot identically.
    let a = rollout(ObservationSpace::Imu, Terrain::Flat, 1, 300);
    let b = rollout(ObservationSpace::ImuContacts, Terrain::Flat, 1, 300);
    let c = rollout(ObservationSpace::ImuForce, Terrain::Flat, 1, 300);
    assert_eq!(a.state_hash, b.state_hash);
    assert_eq!(a.state_hash, c.state_hash);
}

#[test]
fn a_fall_ends_the_episode() {
    // The open-loop gait rarely falls on the default physics (it gets stuck instead), so the
    // fall threshold is lowered to 0.05 rad of tilt, which the 0.104 m terrain exceeds within
    // seconds: the episode must end there, fallen, before its horizon.
    let mut cfg = SimConfig::default();
    cfg.fall.max_tilt_rad = 0.05;
    let r = rollout_with(
        cfg,
        ObservationSpace::Imu,
        Terrain::Rough {
            max_height_m: 0.104,
        },
        1,
        5000,
    );
    assert!(r.fallen && r.steps < 5000, "{r:?}");
    assert_eq!(r.end, rollouts::rollout::EpisodeEnd::Fallen);
}
