//! Training is deterministic whatever the worker count, survives a stop and resume, and learns.

use ars::search::ArsConfig;
use ars::train::{self, TrainPlan, TrainState};
use rollouts::pool::{ControllerSetup, InProcessPool};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::Terrain;

fn plan(iterations: u64) -> TrainPlan {
    TrainPlan {
        ars: ArsConfig {
            obs: ObservationSpace::ImuContacts,
            directions: 4,
            top_b: 4,
            episode_steps: 150,
            terrain: Terrain::Rough { max_height_m: 0.06 },
            eval_episodes: 2,
            seed: 21,
            ..ArsConfig::default()
        },
        iterations,
        gait: Default::default(),
        sim: SimConfig::default(),
        robot: "bundled".into(),
    }
}

fn setup() -> ControllerSetup {
    ControllerSetup {
        robot: RobotDescription::bundled(),
        sim: SimConfig::default(),
        obs: ObservationSpace::ImuContacts,
        gait: Default::default(),
        scaling: Default::default(),
    }
}

struct Dir(std::path::PathBuf);
impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
fn dir(tag: &str) -> Dir {
    let d = std::env::temp_dir().join(format!("quadsim-train-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    Dir(d)
}

fn train_with(
    workers: usize,
    iterations: u64,
    out: &Dir,
    stop_after: Option<u64>,
    resume: bool,
) -> TrainState {
    let (folder, mut state) = train::open(&out.0, plan(iterations), resume).unwrap();
    let mut pool = InProcessPool::new(&setup(), workers).unwrap();
    train::run(&mut pool, &folder, &mut state, stop_after, |_| {}).unwrap();
    state
}

#[test]
fn theta_bytes_do_not_depend_on_worker_count() {
    let d1 = dir("w1");
    let d2 = dir("w2");
    let d3 = dir("w3");
    let a = train_with(1, 2, &d1, None, false);
    let b = train_with(2, 2, &d2, None, false);
    let c = train_with(3, 2, &d3, None, false);
    assert_ne!(
        train::theta_bytes(&a.theta),
        vec![0u8; a.theta.len() * 8],
        "θ moved"
    );
    assert_eq!(train::theta_bytes(&a.theta), train::theta_bytes(&b.theta));
    assert_eq!(train::theta_bytes(&a.theta), train::theta_bytes(&c.theta));
    assert_eq!(a.normalizer, c.normalizer);
}

#[test]
fn stopped_and_resumed_run_equals_an_uninterrupted_one() {
    let whole = dir("whole");
    let parts = dir("parts");
    let a = train_with(2, 3, &whole, None, false);
    let partial = train_with(2, 3, &parts, Some(1), false);
    assert_eq!(partial.iterations_done, 1);
    // θ depends on the seed alone, so equal end results cannot tell a resume from a silent
    // restart: check where the resumed run starts and which rows it computes.
    let (folder, mut b) = train::open(&parts.0, plan(3), true).unwrap();
    assert_eq!(
        b.iterations_done, 1,
        "resumed from the checkpoint's iteration"
    );
    assert_eq!(b.curve, partial.curve, "the rows before the stop are kept");
    assert_eq!(
        train::theta_bytes(&b.theta),
        train::theta_bytes(&partial.theta)
    );
    let mut pool = InProcessPool::new(&setup(), 1).unwrap();
    let mut rows_run = Vec::new();
    train::run(&mut pool, &folder, &mut b, None, |p| {
        rows_run.push(p.row.iteration)
    })
    .unwrap();
    // Row k evaluates θ_k in the batch of update k + 1 (the last row has no update): the stop
    // after update 1 kept row 0, so the resumed run computes rows 1–3, each once.
    assert_eq!(partial.curve.len(), 1);
    assert_eq!(
        rows_run,
        [1, 2, 3],
        "each row after the stop ran once, none before it"
    );
    assert_eq!(train::theta_bytes(&a.theta), train::theta_bytes(&b.theta));
    assert_eq!(a.curve.len(), b.curve.len());
    for (x, y) in a.curve.iter().zip(&b.curve) {
        assert_eq!(
            x.eval_return_per_step.to_bits(),
            y.eval_return_per_step.to_bits()
        );
    }
}

/// The README's "row 0 is θ = 0, the open-loop gait": row 0 of the curve is the mean, over the
/// evaluation seeds, of the θ = 0 controller's episodes in the training scenario, run here
/// directly (no pool, no task list), to the bit; row 1 is the updated θ's.
#[test]
fn curve_row_0_is_the_open_loop_gait_on_the_evaluation_seeds() {
    use rollouts::rollout::{run_episode, EpisodeSpec};
    use sim_server::Sim;
    let d = dir("row0");
    let trained = train_with(1, 1, &d, None, false);
    let p = plan(1);
    let mut sim = Sim::new(RobotDescription::bundled(), SimConfig::default()).unwrap();
    let mut open_loop = setup().controller().unwrap();
    let n = p.ars.eval_episodes as u64;
    let (mut ret, mut dist, mut falls) = (0.0, 0.0, 0);
    for j in 0..n {
        let spec = EpisodeSpec {
            scenario: train::training_scenario(&p.ars),
            seed: ars::search::evaluation_episode_seed(p.ars.seed, j),
            horizon_steps: p.ars.episode_steps,
            stop_at_distance_m: None,
        };
        let r = run_episode(&mut sim, &mut open_loop, &spec, |_, _| ()).unwrap();
        ret += p.ars.fall_scoring.score(&r, p.ars.episode_steps);
        dist += r.distance_m;
        falls += u64::from(r.fallen);
    }
    let row0 = &trained.curve[0];
    assert_eq!(row0.iteration, 0);
    assert_eq!(
        row0.eval_return_per_step.to_bits(),
        (ret / n as f64).to_bits()
    );
    assert_eq!(row0.eval_distance_m.to_bits(), (dist / n as f64).to_bits());
    assert_eq!(row0.eval_falls, falls);
    assert_ne!(
        trained.curve[1].eval_return_per_step.to_bits(),
        row0.eval_return_per_step.to_bits(),
        "row 1 evaluates the updated θ"
    );
}

#[test]
fn a_fresh_run_refuses_an_existing_run_folder() {
    let d = dir("exists");
    train_with(1, 1, &d, Some(1), false);
    let e = train::open(&d.0, plan(1), false).unwrap_err().to_string();
    assert!(e.contains("--resume"), "{e}");
    let mut other = plan(1);
    other.ars.noise = 0.1;
    let e = train::open(&d.0, other, true).unwrap_err().to_string();
    assert!(e.contains("ARS settings"), "{e}");
}

#[test]
fn learning_is_real() {
    // Small but genuine: 8 directions × 2 × 500 steps on the 0.104 m heightfield, 5 updates.
    // Evaluations run on fixed terrains, so rows differ by the policy alone.
    let d = dir("learn");
    let mut p = plan(5);
    p.ars.directions = 8;
    p.ars.top_b = 8;
    p.ars.episode_steps = 500;
    p.ars.terrain = Terrain::Rough {
        max_height_m: 0.104,
    };
    p.ars.seed = 6;
    let (folder, mut state) = train::open(&d.0, p, false).unwrap();
    let mut pool = InProcessPool::new(&setup(), 2).unwrap();
    train::run(&mut pool, &folder, &mut state, None, |_| {}).unwrap();
    let first = state.curve.first().unwrap();
    let last = state.curve.last().unwrap();
    assert!(
        last.eval_return_per_step > first.eval_return_per_step,
        "eval return/step went {} -> {}",
        first.eval_return_per_step,
        last.eval_return_per_step
    );
    // Learning to walk, not to stand: the mean evaluation distance grows too, and no more
    // evaluation episodes fall than the open loop's (row 0 is θ = 0).
    let best = state.best.as_ref().unwrap();
    assert!(best.iteration > 0);
    assert!(
        best.eval_distance_m > first.eval_distance_m,
        "best iteration {} walked {} m, the open loop {} m",
        best.iteration,
        best.eval_distance_m,
        first.eval_distance_m
    );
    // By a clear margin: this run is deterministic (seed 6) and goes 1.304 m (open loop) →
    // 1.476 m (+13 %) in 5 updates. On the physics with fixed feet (seed 5) it went 0.677 →
    // 0.839 m, and a reward that pays for standing still (−w·|forward|) still raised the
    // return (tilt and spin shrink) but reached only 0.708 m (+5 %), which a bare "further
    // than the open loop" let pass. With spherical feet the open loop no longer stalls on
    // this terrain (1.3–1.4 m in 500 steps on seeds 5–8), so 5 updates add less distance.
    assert!(
        last.eval_distance_m >= 1.10 * first.eval_distance_m,
        "after {} updates the policy walks {} m, the open loop {} m: not 10 % further",
        last.iteration,
        last.eval_distance_m,
        first.eval_distance_m
    );
    assert!(last.eval_falls <= first.eval_falls);
    for f in [
        "checkpoint.bin",
        "policy.json",
        "best.json",
        "curve.csv",
        "config.json",
    ] {
        assert!(folder.file(f).exists(), "{f} missing");
    }
}
