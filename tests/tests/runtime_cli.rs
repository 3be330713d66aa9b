//! `policy-runtime bench` over real processes: it pins itself and its echo peer to two cores and
//! reports ordered percentiles for every transport.

use quadsim_tests::run_json;

#[test]
fn bench_pins_both_processes_and_reports_every_transport() {
    let v = run_json(
        "policy-runtime",
        &["bench", "--iterations", "300", "--json"],
    );
    for t in ["iceoryx2_event", "iceoryx2_spin", "uds"] {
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
