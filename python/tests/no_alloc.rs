//! The env's step path adds no allocation of its own to the physics': over the same 300
//! steps, `EnvCore::step` (with the policy's actions computed outside) allocates exactly as often
//! as `Controller::step` + `Sim::step` do (rapier's solver allocates; that is the sim's, counted
//! on both sides), and a one-thread `VectorCore` of two envs as often as two single envs.

mod common;

use common::{controller_and_sim, options, outputs, shipped_policy};
use policy_runtime::{PolicyFile, NUM_ACTIONS};
use quadsim_py::env::EnvCore;
use quadsim_py::vector::VectorCore;
use shared_types::scenario::{Scenario, Terrain};

#[path = "../../tests/support/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::{allocations, Counting};

#[global_allocator]
static GLOBAL: Counting = Counting;

const STEPS: u64 = 300;
const TERRAIN: Terrain = Terrain::Rough {
    max_height_m: 0.104,
};

fn file() -> (PolicyFile, String) {
    shipped_policy("imu-force")
}

#[test]
fn env_step_allocates_only_what_the_physics_does() {
    let (file, name) = file();
    // The trainer's loop.
    let (mut controller, mut sim) = controller_and_sim(&file, &name);
    let mut sample = *sim.reset(&Scenario::on(TERRAIN), 4);
    let physics = allocations(|| {
        for _ in 0..STEPS {
            let q = controller.step(&sample).unwrap();
            sample = *sim.step(&q).unwrap();
        }
    });
    // The env's.
    let policy = file.to_policy(&name).unwrap();
    let mut env = EnvCore::new(options(&file, &name, TERRAIN, STEPS + 1)).unwrap();
    env.reset(4).unwrap();
    let mut raw = [0.0; NUM_ACTIONS];
    let with_env = allocations(|| {
        for _ in 0..STEPS {
            policy.raw_actions(env.observation(), &mut raw);
            env.step(&raw).unwrap();
        }
    });
    assert_eq!(env.state_hash(), sim.state_hash(), "the same episode");
    assert_eq!(
        with_env, physics,
        "the env allocated {with_env} times in {STEPS} steps, the physics alone {physics}"
    );
}

#[test]
fn one_thread_vector_step_allocates_only_what_its_envs_do() {
    let (file, name) = file();
    let opts = options(&file, &name, TERRAIN, STEPS + 1);
    let mut singles: Vec<EnvCore> = (0..2)
        .map(|_| EnvCore::new(opts.clone()).unwrap())
        .collect();
    for (i, e) in singles.iter_mut().enumerate() {
        e.reset(i as u64).unwrap();
    }
    let actions = [0.1; 2 * NUM_ACTIONS];
    let alone = allocations(|| {
        for _ in 0..STEPS {
            for (i, e) in singles.iter_mut().enumerate() {
                e.step(&actions[i * NUM_ACTIONS..(i + 1) * NUM_ACTIONS])
                    .unwrap();
            }
        }
    });
    let mut v = VectorCore::new(&opts, 2, 1).unwrap();
    let mut obs = vec![0.0f32; 2 * 24];
    let (mut r, mut a, mut b) = ([0.0; 2], [false; 2], [false; 2]);
    let together = allocations(|| {
        for _ in 0..STEPS {
            v.step(&actions, outputs(&mut obs, &mut r, &mut a, &mut b))
                .unwrap();
        }
    });
    let mut hashes = Vec::new();
    v.for_each_env(|_, e| hashes.push(e.state_hash()));
    let want: Vec<u64> = singles.iter().map(|e| e.state_hash()).collect();
    assert_eq!(hashes, want, "the same episodes");
    assert_eq!(
        together, alone,
        "the vector env allocated {together} times, its envs alone {alone}"
    );
}
