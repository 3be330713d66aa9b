//! An evaluation at a control period other than the default 0.01 s: the push's impact step,
//! the windows around it and the recovery time all follow `SimConfig.control_dt_s`.

use evaluation::eval::{
    self, EvalError, EvalInputs, EvalPlan, EvalReport, Experiment, PushRelease,
};
use policy_runtime::PolicyFile;
use rollouts::pool::{ControllerSetup, InProcessPool};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;

/// One open-loop push episode of `max_steps` steps at `control_dt_s`, planned with `plan_dt_s`.
fn push(control_dt_s: f64, plan_dt_s: f64, max_steps: u64) -> Result<EvalReport, EvalError> {
    let sim = SimConfig {
        control_dt_s,
        ..SimConfig::default()
    };
    sim.validate("control_period test").expect("a valid config");
    let file = PolicyFile::zero(ObservationSpace::ImuContacts, Default::default());
    let policy_json = file.to_json_string().expect("policy JSON");
    let setup = ControllerSetup {
        robot: RobotDescription::bundled(),
        sim: sim.clone(),
        obs: file.observation_space,
        gait: file.gait.clone(),
        scaling: file.action_scaling.clone(),
    };
    let mut pool = InProcessPool::new(&setup, 1).expect("pool");
    let inputs = EvalInputs {
        plan: EvalPlan {
            experiment: Experiment::Push,
            episodes: 1,
            max_steps,
            seed: 0,
            policy_hash: "zero".into(),
            config_hash: sim.hash_hex(),
            control_dt_s: plan_dt_s,
            terrain: None,
            dynamics: None,
            push: PushRelease::Fixed,
        },
        policy: &file,
        policy_json: &policy_json,
        sim: &sim,
        robot_urdf: "",
        robot_source: "bundled",
        shard: None,
        trace_dir: None,
    };
    eval::run(&mut pool, &inputs, &|_| {})
}

#[test]
fn a_push_at_twice_the_control_period_is_measured_in_its_own_steps() {
    // The ball reaches the base at 3.0 + 0.4 / 3.5 = 3.114 s: step 311 at 0.01 s, step 156 at
    // 0.02 s. 250 steps are 2.5 s at 0.01 s (before the impact) and 5 s at 0.02 s (after it).
    let fast = push(0.01, 0.01, 250).expect("evaluation at 0.01 s");
    let a = fast.records[0].attitude.expect("push measures attitude");
    assert!(a.ended_before_impact, "{a:?}");

    let slow = push(0.02, 0.02, 250).expect("evaluation at 0.02 s");
    let r = &slow.records[0];
    assert_eq!(r.attitude_series_deg.len() as u64, r.result.steps);
    assert!(
        !r.result.fallen,
        "the open-loop gait stands the push: {:?}",
        r.result
    );
    let a = r.attitude.expect("push measures attitude");
    assert!(!a.ended_before_impact, "{a:?}");
    // Recovery is a whole number of 0.02 s steps after the impact.
    let recovery_s = a.recovery_s.expect("the open loop recovers within 1.9 s");
    let steps = recovery_s / 0.02;
    assert!((steps - steps.round()).abs() < 1e-9, "{recovery_s} s");
}

#[test]
fn a_plan_at_another_period_than_its_sim_is_refused() {
    let e = push(0.02, 0.01, 10).unwrap_err();
    assert!(
        e.to_string()
            .contains("0.01 s is not the sim config's 0.02 s"),
        "{e}"
    );
}
