//! The per-step paths of this crate must not allocate: a counting global allocator watches
//! 1000 steps of `Controller::step` in each observation space (nonzero θ, observation recording
//! on, varying sensor values), and 1000 round trips of the Unix-socket baseline.

use policy_runtime::bench::uds::UdsChannel;
use policy_runtime::{Controller, GaitConfig, Policy, NUM_ACTIONS};
use shared_types::observation::ObservationSpace;
use shared_types::sample::SensorSample;
use shared_types::wire::{ActionSample, Done, ObservationSample};
use shared_types::RobotDescription;

#[path = "../../tests/support/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::{allocations, Counting};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn controller_step_allocates_nothing() {
    let kinematics = shared_types::kinematics::from_description(&RobotDescription::bundled());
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

        let n = allocations(|| {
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
        });
        assert_eq!(n, 0, "{space}: {n} allocations in 1000 steps");
        assert!(checksum.is_finite());
        assert_eq!(controller.counters().steps, 1000);
    }
}

#[test]
fn controller_stages_apart_allocate_nothing() {
    // The Python environment's path: observe, then targets from actions it was handed.
    let kinematics = shared_types::kinematics::from_description(&RobotDescription::bundled());
    for space in ObservationSpace::ALL {
        let mut controller = Controller::new(
            &kinematics,
            Policy::zero(space),
            GaitConfig::default(),
            0.01,
        )
        .unwrap();
        let mut sample = SensorSample::default();
        let mut raw = [0.0; NUM_ACTIONS];
        let mut checksum = 0.0;
        let n = allocations(|| {
            for k in 0..1000u64 {
                sample.step = k;
                sample.imu.roll_rad = 0.001 * (k % 13) as f64;
                let obs = controller.observe(&sample).unwrap();
                raw[(k % 14) as usize] = obs.as_slice()[0] * 10.0 - 0.5;
                let q = controller.targets_from_actions(&sample, &raw).unwrap();
                checksum += q[0];
            }
        });
        assert_eq!(n, 0, "{space}: {n} allocations in 1000 steps");
        assert!(checksum.is_finite());
    }
}

#[test]
fn socket_baseline_round_trip_allocates_nothing() {
    let (mut a, mut b) = UdsChannel::pair().expect("socket pair");
    let n = allocations(|| {
        for step in 0..1000 {
            a.send(&ObservationSample::new(
                1,
                step,
                Done::Running,
                SensorSample::default(),
            ))
            .expect("send");
            let obs: ObservationSample = b.recv().expect("recv");
            b.send(&ActionSample::new(1, obs.step, [0.0; 12]))
                .expect("send");
            let _: ActionSample = a.recv().expect("recv");
        }
    });
    assert_eq!(
        n, 0,
        "the socket baseline allocated {n} times in 1000 steps"
    );
}

#[test]
fn latency_histogram_records_without_allocating() {
    let mut h = policy_runtime::latency::LatencyHistogram::new();
    let n = allocations(|| {
        for k in 0..10_000u64 {
            h.record(std::time::Duration::from_nanos(k * 997 % 5_000_000));
        }
    });
    assert_eq!(n, 0, "recording 10 000 latencies allocated {n} times");
    assert_eq!(h.count(), 10_000);
}
