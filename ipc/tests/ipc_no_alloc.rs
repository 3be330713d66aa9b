//! The per-step paths (publish, wait, receive) allocate nothing after setup. A counting global
//! allocator counts the allocations made by this test's thread while the counter is armed.

use std::time::Duration;

#[path = "../../tests/support/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::{allocations, Counting};
use quadsim_ipc::{PolicySide, SimSide, WaitMode};

#[global_allocator]
static GLOBAL: Counting = Counting;

const T: Duration = Duration::from_secs(5);

/// Allocations of one lockstep run: `(publishes, waits)`.
fn lockstep(
    sim: &mut SimSide,
    policy: &mut PolicySide,
    steps: std::ops::Range<u64>,
    mode: WaitMode,
) -> (u64, u64) {
    let (mut publishes, mut waits) = (0, 0);
    for step in steps {
        publishes += allocations(|| {
            sim.publish_observation(|o| {
                o.episode = 1;
                o.step = step;
            })
            .expect("publish observation");
        });
        waits += allocations(|| {
            let obs = policy.wait_observation(T, mode).expect("observation");
            assert_eq!(obs.step, step);
        });
        publishes += allocations(|| {
            policy
                .publish_action(|a| {
                    a.episode = 1;
                    a.step = step;
                })
                .expect("publish action");
        });
        waits += allocations(|| {
            let action = sim.wait_action(1, step, T, mode).expect("action");
            assert_eq!(action.step, step);
        });
    }
    (publishes, waits)
}

/// Waiting and receiving never allocate. Publishing allocates at most one small block per
/// sample: iceoryx2 0.10's `Publisher::loan_uninit` boxes an `Rc` of per-loan state
/// (`ChunkMutSharedState`) on every loan, and its API has no loan without it; our code adds
/// nothing.
#[test]
fn per_step_paths_do_not_allocate_beyond_iceoryx2_loans() {
    let name = format!("noalloc-{}", std::process::id());
    {
        let mut sim = SimSide::create(&name).expect("sim side");
        let mut policy = PolicySide::create(&name).expect("policy side");
        // Warm-up: connections between the ports are established lazily on first use.
        lockstep(&mut sim, &mut policy, 0..100, WaitMode::Event);

        for (mode, steps) in [(WaitMode::Event, 100..1100), (WaitMode::Spin, 1100..2100)] {
            let (publishes, waits) = lockstep(&mut sim, &mut policy, steps, mode);
            assert_eq!(
                waits, 0,
                "{mode:?}: waits allocated {waits} times in 1000 steps"
            );
            assert!(
                publishes <= 2000,
                "{mode:?}: publishes allocated {publishes} times for 2000 samples"
            );
        }
    }
}
