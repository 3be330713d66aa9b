//! `policy-runtime bench` over real processes: it pins itself and its echo peer to two cores and
//! reports ordered percentiles for every transport.

use quadsim_tests::run_json;

#[test]
fn bench_pins_both_processes_and_reports_every_transport() {
    let v = run_json(
        "policy-runtime",
        &["bench", "--iterations", "300", "--json"],
    );
    for t in [
        "iceoryx2_event",
        "iceoryx2_futex",
        "iceoryx2_futex_spin",
        "iceoryx2_spin",
        "uds",
    ] {
        let p = |k: &str| {
            v[t][k]
                .as_f64()
                .unwrap_or_else(|| panic!("{t}.{k} missing: {v}"))
        };
        let (p50, p99, p999, max) = (p("p50_us"), p("p99_us"), p("p999_us"), p("max_us"));
        assert!(
            0.0 < p50 && p50 <= p99 && p99 <= p999 && p999 <= max,
            "{t}: {v}"
        );
    }
    assert_eq!(v["iterations"], 300);
    assert!(v["controller_ns_per_step"]
        .as_f64()
        .is_some_and(|ns| ns > 0.0));
    check_rounds(&v, 5);
}

/// The blocking transports run in interleaved rounds: each round's p99 is kept, and the count of
/// rounds whose p99 was below the socket's is those rounds' count.
fn check_rounds(v: &serde_json::Value, rounds: usize) {
    assert_eq!(v["rounds"], rounds as u64, "{v}");
    let per_round = |t: &str| -> Vec<f64> {
        let r = v[t]["p99_rounds_us"]
            .as_array()
            .unwrap_or_else(|| panic!("{t}: {v}"));
        r.iter().map(|x| x.as_f64().unwrap()).collect()
    };
    let uds = per_round("uds");
    assert_eq!(uds.len(), rounds, "{v}");
    for t in ["iceoryx2_event", "iceoryx2_futex", "iceoryx2_futex_spin"] {
        let r = per_round(t);
        assert_eq!(r.len(), rounds, "{t}: {v}");
        let below = r.iter().zip(&uds).filter(|(a, b)| a < b).count();
        assert_eq!(v[t]["rounds_p99_below_uds"], below as u64, "{t}: {v}");
        // The pooled p99 lies within the rounds' p99s.
        let p99 = v[t]["p99_us"].as_f64().unwrap();
        let (lo, hi) = r
            .iter()
            .fold((f64::MAX, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(
            lo * 0.999 <= p99 && p99 <= hi * 1.001,
            "{t}: {p99} not in [{lo}, {hi}]: {v}"
        );
    }
}

/// `--same-core`: this side and the blocking transports' echo share core 0, which the report's
/// scheduling names; `--rounds` sets the rounds; 0 rounds is refused.
#[test]
fn bench_on_one_core_reports_its_placement_and_rounds() {
    let v = run_json(
        "policy-runtime",
        &[
            "bench",
            "--iterations",
            "300",
            "--rounds",
            "3",
            "--same-core",
            "--json",
        ],
    );
    check_rounds(&v, 3);
    assert_eq!(v["scheduling"]["cpus"], serde_json::json!([0]), "{v}");
    let err = quadsim_tests::run_failing("policy-runtime", &["bench", "--rounds", "0"]);
    assert!(err.contains("--rounds 0"), "{err}");
}

/// `policy-runtime run`'s exit 1 cases: no sim-server within `--connect-timeout-s`, a bad
/// policy file, and `--obs` that disagrees with the file; each says what was wrong.
#[test]
fn run_exits_1_naming_what_is_wrong() {
    use quadsim_tests::{run, TempDir};
    let code_and_err = |args: &[&str]| {
        let out = run("policy-runtime", args);
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let instance = format!("t-rt-exit-{}", std::process::id());
    let (code, err) = code_and_err(&["run", "--instance", &instance, "--connect-timeout-s", "0.3"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains(&instance), "names the instance: {err}");

    let dir = TempDir::new("rt-exit");
    let bad = dir.join("cut.json");
    let shipped = std::fs::read_to_string(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/reproduction/policies/imu.json"
    )))
    .unwrap();
    std::fs::write(&bad, &shipped[..shipped.len() / 2]).unwrap();
    let bad = bad.to_str().unwrap();
    let (code, err) = code_and_err(&["run", "--instance", &instance, "--policy", bad]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("cut.json"), "names the file: {err}");

    let good = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/reproduction/policies/imu.json"
    ));
    let (code, err) = code_and_err(&[
        "run",
        "--instance",
        &instance,
        "--policy",
        good.to_str().unwrap(),
        "--obs",
        "imu-contacts",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("imu-contacts") && err.contains("imu"),
        "names both spaces: {err}"
    );
}

/// A controller and a server that disagree on the robot notice it at the first observation:
/// `policy-runtime run` on the default robot and config, against a server with another control
/// period or another URDF (longer lower legs), exits 1 naming both fingerprints and what to do,
/// before it sends a single action. With the server's `--config`, it runs.
#[test]
fn a_controller_refuses_a_server_of_another_robot() {
    use quadsim_tests::{run, Proc, TempDir};
    let dir = TempDir::new("robot-agree");
    let slow = dir.join("slow.json");
    std::fs::write(&slow, r#"{"control_dt_s": 0.02}"#).unwrap();
    let longer = dir.join("longer.urdf");
    std::fs::write(
        &longer,
        shared_types::robot::BUNDLED_URDF.replace("0.145", "0.160"),
    )
    .unwrap();
    let cases: [(&str, &str, &std::path::Path); 2] =
        [("dt", "--config", &slow), ("urdf", "--urdf", &longer)];
    for (tag, flag, file) in cases {
        let instance = format!("t-rt-robot-{tag}-{}", std::process::id());
        let file = file.to_str().unwrap();
        // A self-driving server of one 50-step episode on the case's robot or config.
        let serve = |instance: &str| {
            Proc::spawn_quiet(
                "sim-server",
                &[
                    flag,
                    file,
                    "serve",
                    "--instance",
                    instance,
                    "--episodes",
                    "1",
                    "--steps",
                    "50",
                ],
            )
        };
        let mut server = serve(&instance);
        let out = run(
            "policy-runtime",
            &["run", "--instance", &instance, "--connect-timeout-s", "20"],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{tag}: {err}");
        assert!(
            err.contains("are not this controller's") && err.contains("same --urdf and --config"),
            "{tag}: {err}"
        );
        server.kill9();
        if tag == "dt" {
            // The same flag on both sides: they agree, the episode runs to its end.
            let instance = format!("t-rt-robot-ok-{}", std::process::id());
            let mut server = serve(&instance);
            let out = run(
                "policy-runtime",
                &[
                    flag,
                    file,
                    "run",
                    "--instance",
                    &instance,
                    "--connect-timeout-s",
                    "20",
                ],
            );
            assert_eq!(
                out.status.code(),
                Some(0),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(server.exited_within(std::time::Duration::from_secs(20)));
        }
    }
}

/// A policy whose actions overflow (θ = ±1e308) over `--via runtime`: the trainer's error leads
/// with the controller's refusal, not with the sim's "peer lost" that follows from it.
#[test]
fn an_overflowing_policy_over_the_runtime_is_named_as_the_cause() {
    use quadsim_tests::{run, TempDir};
    let shipped: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../docs/reproduction/policies/imu.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let mut huge = shipped.clone();
    let n = huge["theta"]["values"].as_array().unwrap().len();
    huge["theta"]["values"] = (0..n)
        .map(|i| if i % 2 == 0 { 1e308 } else { -1e308 })
        .collect();
    let dir = TempDir::new("huge-theta");
    let file = dir.join("huge.json");
    std::fs::write(&file, serde_json::to_string(&huge).unwrap()).unwrap();
    let out = run(
        "trainer",
        &[
            "rollout",
            "--policy",
            file.to_str().unwrap(),
            "--via",
            "runtime",
            "--steps",
            "20",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.contains("the controller gave no action") && first.contains("is not finite"),
        "{err}"
    );
}
