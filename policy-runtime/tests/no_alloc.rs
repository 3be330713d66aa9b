//! `Controller::step` must not allocate: a counting global allocator watches 1000 steps of each
//! observation space with a nonzero θ, observation recording on, and varying sensor values.

use policy_runtime::{Controller, GaitConfig, Policy, NUM_ACTIONS};
use shared_types::observation::ObservationSpace;
use shared_types::sample::SensorSample;
use shared_types::{RobotDescription, RobotKinematics};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

struct CountingAllocator;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Only the measuring thread counts, so the test harness's own threads cannot interfere.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn controller_step_allocates_nothing() {
    let kinematics = RobotKinematics::from_description(&RobotDescription::bundled());
    for space in ObservationSpace::ALL {
        let mut policy = Policy::zero(space);
        let theta: Vec<f64> = (0..NUM_ACTIONS * space.dim())
            .map(|i| 0.02 * ((i % 7) as f64 - 3.0))
            .collect();
        policy.linear.set_theta(&theta).unwrap();
        let mut controller =
            Controller::new(&kinematics, policy, GaitConfig::default(), 0.01).unwrap();
        controller.set_record_observations(true);
        let mut sample = SensorSample::default();
        let mut checksum = 0.0;

        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        for k in 0..1000u64 {
            sample.step = k;
            sample.time_s = k as f64 * 0.01;
            sample.imu.roll_rad = 0.001 * (k % 13) as f64;
            sample.imu.omega_f_base[2] = 0.01 * (k % 5) as f64;
            sample.grf_f_base[(k % 4) as usize][2] = (k % 9) as f64;
            sample.contact[(k % 4) as usize] ^= 1;
            let q = controller.step(&sample).unwrap();
            checksum += q[0];
        }
        COUNTING.with(|c| c.set(false));

        let n = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(n, 0, "{space}: {n} allocations in 1000 steps");
        assert!(checksum.is_finite());
        assert_eq!(controller.counters().steps, 1000);
    }
}
