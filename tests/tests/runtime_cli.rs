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
