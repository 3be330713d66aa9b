//! The environment core gives `trainer rollout --via inproc`'s bits: stepping it with the
//! linear policy's raw actions (computed from the env's f64 observation) ends in the state hash
//! of `rollouts::rollout::run_episode` on the same seed, for the three trained policies of
//! `docs/reproduction/policies/` (non-zero θ and normalizer) and θ = 0; and the vector core
//! gives every env the single env's episode, with 1 or 2 threads.

mod common;

use common::{controller_and_sim, options, outputs, shipped_policy};
use policy_runtime::{PolicyFile, NUM_ACTIONS};
use quadsim_py::env::EnvCore;
use quadsim_py::vector::VectorCore;
use rollouts::rollout::{run_episode, EpisodeSpec};
use shared_types::observation::ObservationSpace;
use shared_types::scenario::{Scenario, Terrain};

const STEPS: u64 = 300;

/// `trainer rollout --policy FILE --seed SEED --steps STEPS --via inproc`'s result.
fn trainer_rollout(file: &PolicyFile, name: &str, terrain: Terrain, seed: u64) -> (u64, u64) {
    let (mut controller, mut sim) = controller_and_sim(file, name);
    let spec = EpisodeSpec {
        scenario: Scenario::on(terrain),
        seed,
        horizon_steps: STEPS,
        stop_at_distance_m: None,
    };
    let r = run_episode(&mut sim, &mut controller, &spec, |_, _| {}).unwrap();
    (r.state_hash, r.steps)
}

/// The env stepped with the policy's actions; (final hash, steps).
fn env_rollout(file: &PolicyFile, name: &str, terrain: Terrain, seed: u64) -> (u64, u64) {
    let p = file.to_policy(name).unwrap();
    let mut env = EnvCore::new(options(file, name, terrain, STEPS)).unwrap();
    env.reset(seed).unwrap();
    let mut raw = [0.0; NUM_ACTIONS];
    loop {
        p.raw_actions(env.observation(), &mut raw);
        let out = env.step(&raw).unwrap();
        if out.terminated || out.truncated {
            return (env.state_hash(), env.steps());
        }
    }
}

#[test]
fn trained_policies_through_the_env_give_trainer_rollouts_state_hash() {
    let terrain = Terrain::Rough {
        max_height_m: 0.104,
    };
    let open_loop = trainer_rollout(
        &PolicyFile::zero(ObservationSpace::ImuContacts, Default::default()),
        "zero",
        terrain,
        5,
    );
    for obs in ["imu", "imu-force", "imu-contacts"] {
        let (file, name) = shipped_policy(obs);
        assert!(!file.is_open_loop(), "{obs}: a trained θ");
        let want = trainer_rollout(&file, &name, terrain, 5);
        let got = env_rollout(&file, &name, terrain, 5);
        assert_ne!(
            want.0, open_loop.0,
            "{obs}: the policy must change the rollout"
        );
        assert_eq!(got, want, "{obs}: env vs trainer rollout (hash, steps)");
    }
    // θ = 0: the open-loop gait, zero actions.
    let zero = PolicyFile::zero(ObservationSpace::ImuContacts, Default::default());
    assert_eq!(env_rollout(&zero, "zero", terrain, 5), open_loop);
}

#[test]
fn every_vector_env_runs_the_single_envs_episode_with_one_or_two_threads() {
    let (file, name) = shipped_policy("imu-contacts");
    let p = file.to_policy(&name).unwrap();
    let n = 3;
    let horizon = 120;
    let opts = options(&file, &name, Terrain::Flat, horizon);
    let mut hashes = Vec::new();
    for threads in [1, 2] {
        let mut v = VectorCore::new(&opts, n, threads).unwrap();
        let dim = v.obs_dim();
        let mut obs = vec![0.0f64; n * dim];
        let (mut reward, mut term, mut trunc) = (vec![0.0; n], vec![false; n], vec![false; n]);
        v.reset(
            Some(7),
            outputs(&mut obs, &mut reward, &mut term, &mut trunc),
        )
        .unwrap();
        let mut actions = vec![0.0; n * NUM_ACTIONS];
        for _ in 0..horizon {
            for i in 0..n {
                let mut raw = [0.0; NUM_ACTIONS];
                p.raw_actions(&obs[i * dim..(i + 1) * dim], &mut raw);
                actions[i * NUM_ACTIONS..(i + 1) * NUM_ACTIONS].copy_from_slice(&raw);
            }
            v.step(
                &actions,
                outputs(&mut obs, &mut reward, &mut term, &mut trunc),
            )
            .unwrap();
        }
        assert!(
            trunc.iter().all(|t| *t),
            "{threads} threads: all at the horizon"
        );
        let mut h = Vec::new();
        let mut seeds = Vec::new();
        v.for_each_env(|_, e| {
            h.push(e.state_hash());
            seeds.push(e.seed());
        });
        assert_eq!(seeds, [7, 8, 9]);
        hashes.push(h);
        // The next step autoresets every env to its next seed (7 + 3, …) and ignores the
        // actions.
        actions.fill(f64::MAX);
        v.step(
            &actions,
            outputs(&mut obs, &mut reward, &mut term, &mut trunc),
        )
        .unwrap();
        let mut seeds = Vec::new();
        v.for_each_env(|_, e| seeds.push((e.seed(), e.steps())));
        assert_eq!(seeds, [(10, 0), (11, 0), (12, 0)]);
        assert!(reward.iter().all(|r| *r == 0.0));
    }
    assert_eq!(hashes[0], hashes[1], "1 vs 2 threads");
    let mut env = EnvCore::new(opts).unwrap();
    for (i, want) in hashes[0].iter().enumerate() {
        env.reset(7 + i as u64).unwrap();
        let mut raw = [0.0; NUM_ACTIONS];
        while env.end().is_none() {
            p.raw_actions(env.observation(), &mut raw);
            env.step(&raw).unwrap();
        }
        assert_eq!(env.state_hash(), *want, "env {i} vs a single env");
    }
}

#[test]
fn vector_actions_are_checked_before_anything_steps() {
    let file = PolicyFile::zero(ObservationSpace::Imu, Default::default());
    let opts = options(&file, "zero", Terrain::Flat, 10);
    let mut v = VectorCore::new(&opts, 2, 2).unwrap();
    let mut obs = vec![0.0f32; 2 * 12];
    let (mut r, mut a, mut b) = (vec![0.0; 2], vec![false; 2], vec![false; 2]);
    let mut actions = vec![0.0; 2 * NUM_ACTIONS];
    actions[NUM_ACTIONS + 3] = f64::NAN;
    let e = v
        .step(&actions, outputs(&mut obs, &mut r, &mut a, &mut b))
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "actions[1, 3] is NaN: every action value must be finite"
    );
    let e = v
        .step(&actions[..5], outputs(&mut obs, &mut r, &mut a, &mut b))
        .unwrap_err();
    assert!(e.to_string().starts_with("actions has 5 values"), "{e}");
    let mut steps = Vec::new();
    v.for_each_env(|_, e| steps.push(e.steps()));
    assert_eq!(steps, [0, 0]);
    assert!(VectorCore::new(&opts, 2, 3).is_err());
    assert!(VectorCore::new(&opts, 0, 1).is_err());
}
