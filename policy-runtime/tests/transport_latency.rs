//! The round-trip benchmark's transports (iceoryx2 event, spin, hybrid; the Unix-socket
//! baseline) each carry 200 round trips with ordered percentiles, and leave nothing behind.

#[path = "../../ipc/tests/common/mod.rs"]
mod common;

use std::time::Duration;

use common::{assert_clean, child_role, instance, ChildProc, T};
use policy_runtime::bench::{self, Endpoint, Transport};

/// Child roles, run when this test binary is re-executed with `QUADSIM_IPC_TEST_ROLE` set; a no-op
/// otherwise.
#[test]
fn child_process_entry() {
    let Some((role, instance)) = child_role() else {
        return;
    };
    match role.as_str() {
        "echo-event" | "echo-spin" | "echo-uds" => {
            let transport = match role.as_str() {
                "echo-event" => Transport::IceoryxEvent,
                "echo-spin" => Transport::IceoryxSpin,
                _ => Transport::Uds,
            };
            println!("READY");
            bench::run_echo_peer(transport, &Endpoint::for_transport(transport, &instance), T)
                .expect("echo peer");
        }
        other => panic!("unknown child role {other}"),
    }
}

#[test]
fn latency_helper_measures_all_transports() {
    for (tag, transport) in [
        ("lat-event", Transport::IceoryxEvent),
        ("lat-spin", Transport::IceoryxSpin),
        (
            "lat-hybrid",
            Transport::IceoryxHybrid(Duration::from_micros(20)),
        ),
        ("lat-futex", Transport::IceoryxFutex(Duration::ZERO)),
        (
            "lat-futex-spin",
            Transport::IceoryxFutex(Duration::from_micros(20)),
        ),
        ("lat-uds", Transport::Uds),
    ] {
        let name = instance(tag);
        let mut config = bench::BenchConfig::new(&name, 200);
        config.warmup = 20;
        let s = bench::measure_round_trip(transport, &config).expect("measure");
        assert_eq!(s.round_trips, 200);
        assert!(s.min_us > 0.0 && s.min_us <= s.p50_us && s.p50_us <= s.p99_us);
        assert!(s.p99_us <= s.p999_us && s.p999_us <= s.max_us);
        assert_clean(&name);
    }
}

/// Prints the latency figures (run with `--release -- --ignored --nocapture`).
#[test]
#[ignore = "benchmark: run explicitly in release"]
fn latency_report() {
    let n = std::env::var("QUADSIM_LATENCY_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    println!("round trip ObservationSample out, ActionSample back; n = {n}");
    println!("-- two threads");
    for (tag, transport) in [
        ("rep-t-event", Transport::IceoryxEvent),
        ("rep-t-spin", Transport::IceoryxSpin),
        (
            "rep-t-hybrid",
            Transport::IceoryxHybrid(Duration::from_micros(50)),
        ),
        ("rep-t-futex", Transport::IceoryxFutex(Duration::ZERO)),
        ("rep-t-uds", Transport::Uds),
    ] {
        let name = instance(tag);
        let s = bench::measure_round_trip(transport, &bench::BenchConfig::new(&name, n))
            .expect("measure");
        println!("{s}");
        assert_clean(&name);
    }
    println!("-- two processes");
    for (tag, role, transport) in [
        ("rep-p-event", "echo-event", Transport::IceoryxEvent),
        ("rep-p-spin", "echo-spin", Transport::IceoryxSpin),
        ("rep-p-uds", "echo-uds", Transport::Uds),
    ] {
        let name = instance(tag);
        let mut child = ChildProc::spawn(role, &name);
        child.wait_ready();
        let endpoint = Endpoint::for_transport(transport, &name);
        let s = bench::measure_with_peer(transport, &endpoint, &bench::BenchConfig::new(&name, n))
            .expect("measure");
        child.wait_success();
        println!("{s}");
        assert_clean(&name);
    }
}
