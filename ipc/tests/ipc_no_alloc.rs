//! The per-step paths (publish, wait, receive) allocate nothing after setup. A counting global
//! allocator counts the allocations made by this test's thread while the counter is armed.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

use quadsim_ipc::{PolicySide, SimSide, WaitMode};

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the thread-locals may be gone while a thread exits.
    let _ = ARMED.try_with(|armed| {
        if armed.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: forwards to the system allocator; the bookkeeping touches const-initialized
// thread-locals only, which never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    COUNT.with(|c| c.get())
}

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
