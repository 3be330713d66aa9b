//! `trainer` as a user runs it.

use quadsim_tests::{run_failing, run_json, TempDir};

#[test]
fn rollout_json_has_the_contract_fields() {
    let v = run_json(
        "trainer",
        &["rollout", "--policy", "zero", "--steps", "300", "--json"],
    );
    for k in [
        "distance_m",
        "lateral_m",
        "steps",
        "fallen",
        "return_per_step",
        "state_hash",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    assert_eq!(v["steps"], 300);
    assert_eq!(v["state_hash"].as_str().unwrap().len(), 16);
}

#[test]
fn truncated_policy_file_is_refused() {
    let dir = TempDir::new("truncated-policy");
    let path = dir.join("policy.json");
    std::fs::write(
        &path,
        "{\"format_version\": 1, \"observation_space\": \"imu\", \"theta\": {\"rows\"",
    )
    .unwrap();
    let err = run_failing("trainer", &["rollout", "--policy", path.to_str().unwrap()]);
    assert!(err.contains("policy.json"), "{err}");
}
