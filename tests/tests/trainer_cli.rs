//! `trainer` as a user runs it.

use quadsim_tests::{bin, run_failing, run_json, TempDir};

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
        // The workers' idle share at the batch's end is a share; one worker waits for no other.
        let idle = f(&t["tail_idle_share"], "median");
        assert!((0.0..1.0).contains(&idle), "{t}");
        if t["workers"] == 1 {
            assert_eq!(idle, 0.0, "{t}");
        }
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

/// `trainer bench` with 1 direction of 10 steps, in process, started by `sh -c "WRAP trainer …"`
/// (`exec`, after whatever pins it or puts it in a cgroup). Returns the CPUs it counted.
fn bench_cores(wrap: &str) -> u64 {
    let cmd = format!(
        "{wrap} '{}' bench --via inproc --directions 1 --episode-steps 10 --json",
        bin("trainer").display()
    );
    let out = std::process::Command::new("sh")
        .args(["-c", &cmd])
        .output()
        .expect("sh");
    assert!(
        out.status.success(),
        "{cmd}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    v["cores"]
        .as_u64()
        .unwrap_or_else(|| panic!("no cores in {v}"))
}

/// deploy/README.md's "the trainer reads the CPU limit (the cgroup quota) as its core count",
/// which decides whether its IPC workers may spin: the count `trainer bench` reports follows
/// the affinity mask and a cgroup CPU quota of 1 CPU. The cgroup part needs a writable cgroup
/// v1 `cpu` controller (root, as in CI); elsewhere it says so and checks the affinity only.
#[test]
fn the_trainer_counts_the_cpus_its_affinity_and_cgroup_allow() {
    let all = std::thread::available_parallelism().unwrap().get() as u64;
    assert_eq!(bench_cores("exec"), all);
    assert_eq!(bench_cores("exec taskset -c 0"), 1, "pinned to one CPU");
    if all < 2 {
        return;
    }
    let cg = std::path::PathBuf::from(format!(
        "/sys/fs/cgroup/cpu/quadsim-test-{}",
        std::process::id()
    ));
    if std::fs::create_dir(&cg).is_err() {
        eprintln!("skipped the cgroup part: cannot create {}", cg.display());
        return;
    }
    struct Remove(std::path::PathBuf);
    impl Drop for Remove {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir(&self.0);
        }
    }
    let _rm = Remove(cg.clone());
    std::fs::write(cg.join("cpu.cfs_period_us"), "100000").unwrap();
    std::fs::write(cg.join("cpu.cfs_quota_us"), "100000").unwrap();
    let procs = cg.join("cgroup.procs");
    let wrap = format!("echo $$ > '{}' && exec", procs.display());
    assert_eq!(bench_cores(&wrap), 1, "a quota of 1 CPU");
}
