//! The controller a robot gets is the one that trained: a committed policy exported to the
//! controller core's blob, read back and run on the sim, gives the host controller's joint
//! targets and sim state at every step, bit for bit. Also prints the `f32` core's distance
//! from it (the figures the README's "On the robot" section quotes) and holds the claim they
//! make: the `f32` core walks as far, within 10 %, and does not fall.

use policy_runtime::PolicyFile;
use quadsim_controller::blob::MAX_BLOB_LEN;
use quadsim_controller::{ControllerSpec, Real};
use shared_types::config::SimConfig;
use shared_types::robot::RobotDescription;
use shared_types::scenario::{Scenario, Terrain};
use sim_server::Sim;
use std::path::Path;

const POLICIES: [&str; 3] = ["imu", "imu-force", "imu-contacts"];

fn policy(name: &str) -> PolicyFile {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/reproduction/policies");
    PolicyFile::load(&root.join(format!("{name}.json"))).unwrap()
}

fn blob_spec(file: &PolicyFile, name: &str) -> ControllerSpec {
    let kin = shared_types::kinematics::from_description(&RobotDescription::bundled());
    let spec = file.controller_spec(name, &kin, 0.01).unwrap();
    let mut blob = vec![0u8; MAX_BLOB_LEN];
    let len = spec.encode(&mut blob).unwrap();
    ControllerSpec::decode(&blob[..len]).unwrap()
}

/// Per step: the sim's state hash and the forward distance (m) so far.
fn walk(
    mut step: impl FnMut(&shared_types::sample::SensorSample) -> [f64; 12],
    steps: u64,
) -> Vec<(u64, f64)> {
    let mut sim = Sim::new(RobotDescription::bundled(), SimConfig::default()).unwrap();
    let scenario = Scenario::on(Terrain::Rough {
        max_height_m: 0.104,
    });
    let mut sample = *sim.reset(&scenario, 0);
    let x0 = sample.truth.base_pos_f_world[0];
    let mut out = Vec::new();
    for _ in 0..steps {
        let q = step(&sample);
        sample = *sim.step(&q).unwrap();
        out.push((sim.state_hash(), sample.truth.base_pos_f_world[0] - x0));
        if sample.has_fallen() {
            break;
        }
    }
    out
}

fn core_walk<R: Real>(spec: &ControllerSpec, steps: u64) -> Vec<(u64, f64)> {
    let mut c = spec.controller::<R>().unwrap();
    walk(|s| c.step(&s.sensors()).unwrap(), steps)
}

#[test]
fn the_blob_runs_the_controller_that_trained_bit_for_bit() {
    for name in POLICIES {
        let file = policy(name);
        let kin = shared_types::kinematics::from_description(&RobotDescription::bundled());
        let mut host = file.controller(name, &kin, 0.01).unwrap();
        let want = walk(|s| host.step(s).unwrap(), 1000);
        let got = core_walk::<f64>(&blob_spec(&file, name), 1000);
        assert_eq!(want.len(), 1000, "{name} walks 1000 steps");
        let first_difference = want.iter().zip(&got).position(|(a, b)| a.0 != b.0);
        assert_eq!(
            first_difference, None,
            "{name}: the blob's controller diverged"
        );
        assert_eq!(want.len(), got.len());
    }
}

/// Ref. [9]'s action pipeline (tanh, the filtered shape pair, the muted start) goes through
/// the blob too, and changes what the policy does: the same θ walks otherwise than under ours.
#[test]
fn the_ref9_pipeline_travels_in_the_blob_and_acts() {
    let name = "imu-force";
    let ours = policy(name);
    let mut file = ours.clone();
    file.action_scaling = policy_runtime::ActionScaling::ref9();
    let kin = shared_types::kinematics::from_description(&RobotDescription::bundled());
    let mut host = file.controller(name, &kin, 0.01).unwrap();
    let want = walk(|s| host.step(s).unwrap(), 400);
    let spec = blob_spec(&file, name);
    assert_eq!(spec.scaling, policy_runtime::ActionScaling::ref9());
    let got = core_walk::<f64>(&spec, 400);
    assert_eq!(want, got, "the blob's ref9 controller diverged");
    let mut plain = ours.controller(name, &kin, 0.01).unwrap();
    let before = walk(|s| plain.step(s).unwrap(), 400);
    // The muted start: the first 21 steps are the open loop's under ref9, the policy's under
    // ours, so the states part at once.
    assert_ne!(want[0].0, before[0].0);
    let mut open = policy_runtime::PolicyFile::zero(ours.observation_space, ours.gait.clone());
    open.action_scaling = policy_runtime::ActionScaling::ref9();
    let mut open_loop = open.controller(name, &kin, 0.01).unwrap();
    let open_walk = walk(|s| open_loop.step(s).unwrap(), 400);
    assert_eq!(want[..21], open_walk[..21], "muted for 21 steps");
    assert_ne!(want[21].0, open_walk[21].0, "acting from step 21");
}

#[test]
fn f32_core_against_f64_figures() {
    for name in POLICIES {
        let spec = blob_spec(&policy(name), name);
        let wide = core_walk::<f64>(&spec, 5000);
        let narrow = core_walk::<f32>(&spec, 5000);
        let diverged = wide.iter().zip(&narrow).position(|(a, b)| a.0 != b.0);
        let (d64, d32) = (wide.last().unwrap().1, narrow.last().unwrap().1);
        println!(
            "{name}: f32 state hash diverges at step {}; after {} / {} steps: f64 {d64:.3} m, f32 {d32:.3} m",
            diverged.map_or("never".to_string(), |k| k.to_string()),
            wide.len(),
            narrow.len()
        );
        // What the README's "On the robot" table says of the `f32` core: it walks the whole
        // episode as the `f64` one does, neither falling, within 10 % of its distance.
        assert_eq!(wide.len(), 5000, "{name}: the f64 core fell");
        assert_eq!(narrow.len(), 5000, "{name}: the f32 core fell");
        assert!(
            (d32 - d64).abs() <= 0.1 * d64.abs(),
            "{name}: f32 {d32:.3} m against f64 {d64:.3} m"
        );
    }
}
