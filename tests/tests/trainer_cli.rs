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
    // The README's `steps_per_s`: the steps over the episode's wall time.
    let (rate, wall) = (
        v["steps_per_s"].as_f64().unwrap(),
        v["wall_s"].as_f64().unwrap(),
    );
    assert!(rate > 0.0 && wall > 0.0, "{v}");
    assert!((rate * wall - 300.0).abs() < 1e-6, "{v}");
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// `trainer bench` as a command: it times the four configurations (IPC and in process, 1 and 2
/// workers) on one iteration of the asked size, and its ratios are the quotients of its times.
/// What the figures are is the machine's; that they are consistent is the command's.
#[test]
fn trainer_bench_times_four_configurations_and_divides_them() {
    let v = run_json(
        "trainer",
        &[
            "bench",
            "--directions",
            "2",
            "--episode-steps",
            "100",
            "--json",
        ],
    );
    // 2 directions × 2 signs + 4 evaluation rollouts, 100 steps each (θ = 0 does not fall here).
    assert_eq!(v["rollouts"], 8, "{v}");
    assert_eq!(v["simulated_steps"], 800, "{v}");
    let timed = v["timed"].as_array().unwrap();
    let configs: Vec<(String, u64)> = timed
        .iter()
        .map(|t| {
            (
                t["backend"].as_str().unwrap().to_owned(),
                t["workers"].as_u64().unwrap(),
            )
        })
        .collect();
    let want = [("ipc", 1), ("inproc", 1), ("ipc", 2), ("inproc", 2)];
    assert_eq!(configs, want.map(|(b, w)| (b.to_owned(), w)));
    let median = |i: usize| timed[i]["iteration_s"]["median"].as_f64().unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
    assert!(
        close(
            f(&v["ipc_over_inproc_1_worker"], "median"),
            median(0) / median(1)
        ),
        "{v}"
    );
    assert!(
        close(
            f(&v["ipc_over_inproc_2_workers"], "median"),
            median(2) / median(3)
        ),
        "{v}"
    );
    assert!(
        close(f(&v["scaling_ipc"], "median"), median(0) / median(2)),
        "{v}"
    );
    assert!(
        close(f(&v["scaling_inproc"], "median"), median(1) / median(3)),
        "{v}"
    );
    for t in timed {
        let rate = f(t, "steps_per_s");
        assert!(
            close(rate, 800.0 / t["iteration_s"]["median"].as_f64().unwrap()),
            "{t}"
        );
    }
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
