//! Realtime runs over real processes: a realtime episode whose runtime is stopped for 0.3 s
//! (deadline misses the server holds through) is traced and replays without a clock to the
//! recorded state hash; the reports say what ran; a realtime trace of another version or cut
//! short is refused naming the file.
//!
//! Nothing here is timed: the assertions are on exit codes, hashes, counts and keys.

use quadsim_tests::{
    run, run_failing, run_json, stop_runtime_mid_episode, wait_served, InstanceGuard, Proc, TempDir,
};
use std::time::Duration;

fn name(tag: &str) -> String {
    format!("rt-{tag}-{}", std::process::id())
}

#[test]
fn a_realtime_episode_with_misses_replays_to_its_state_hash() {
    let inst = name("replay");
    let _c = InstanceGuard::new(&inst);
    let dir = TempDir::new("rt-trace");
    let trace_dir = dir.join("traces");
    let trace_dir_s = trace_dir.to_str().unwrap().to_string();
    let mut s = Proc::spawn(
        "sim-server",
        &[
            "serve",
            "--instance",
            &inst,
            "--mode",
            "realtime",
            "--episodes",
            "1",
            "--steps",
            "300",
            "--wait",
            "futex",
            "--trace",
            &trace_dir_s,
            "--json",
        ],
    );
    wait_served(&inst);
    let mut r = Proc::spawn(
        "policy-runtime",
        &["run", "--instance", &inst, "--wait", "futex", "--json"],
    );
    stop_runtime_mid_episode(&inst, &r, Duration::from_millis(300));
    let (code, _) = s
        .exit_within(Duration::from_secs(60))
        .expect("episode ends");
    let err = s.stderr();
    let out = s.stdout();
    assert_eq!(code, Some(0), "{err}");
    let line = err
        .lines()
        .find(|l| l.contains("episode 1 (flat"))
        .unwrap_or_else(|| panic!("no episode line: {err}"));
    let hash = line
        .rsplit("state hash ")
        .next()
        .expect("a state hash")
        .trim()
        .to_string();
    let report: serde_json::Value = serde_json::from_str(out.trim()).expect(&out);
    let misses = report["deadline_misses"].as_u64().unwrap();
    // 0.3 s stopped at 100 Hz: ~30 periods without an answer; at least a third are counted.
    assert!(misses >= 10, "{misses} misses: {err}");
    for key in ["period_us", "latency_us"] {
        for q in ["p50", "p99", "p999", "max"] {
            assert!(report[key][q].as_f64().unwrap() > 0.0, "{key}.{q}: {out}");
        }
    }
    assert!(report["jitter_us"].as_f64().is_some(), "{out}");
    assert_eq!(report["wait"], "futex", "{out}");
    assert!(report["scheduling"]["policy"].is_string(), "{out}");
    assert!(report["exact_percentiles"].as_bool().unwrap(), "{out}");
    let (code, _) = r
        .exit_within(Duration::from_secs(10))
        .expect("runtime exits");
    assert_eq!(code, Some(0), "{}", r.stderr());
    let rt: serde_json::Value = serde_json::from_str(r.stdout().trim()).unwrap();
    assert_eq!(rt["wait"], "futex");
    assert!(rt["period_us"]["p999"].as_f64().unwrap() > 0.0, "{rt}");

    let trace = trace_dir.join("episode-1.trace");
    let trace_s = trace.to_str().unwrap();
    let out = run("trainer", &["replay", trace_s, "--verify"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("bit-identical"), "{stdout}");
    assert!(
        stdout.contains(&format!(
            "state hash {hash}; replayed state hash {hash}: bit-identical"
        )),
        "the server's hash {hash}: {stdout}"
    );
    assert!(
        stdout.contains(&format!("{misses} deadline misses replayed")),
        "{misses} misses: {stdout}"
    );
    assert!(stdout.contains("held the action of step"), "{stdout}");

    // Another version, and a cut file, are refused naming the file.
    let bytes = std::fs::read(&trace).unwrap();
    let mut other = bytes.clone();
    other[8..12].copy_from_slice(&7u32.to_le_bytes());
    let other_path = dir.join("other-version.trace");
    std::fs::write(&other_path, &other).unwrap();
    let err = run_failing(
        "trainer",
        &["replay", other_path.to_str().unwrap(), "--verify"],
    );
    assert!(
        err.contains("other-version.trace") && err.contains("version 7"),
        "{err}"
    );
    let cut_path = dir.join("cut.trace");
    std::fs::write(&cut_path, &bytes[..bytes.len() / 2]).unwrap();
    let err = run_failing(
        "trainer",
        &["replay", cut_path.to_str().unwrap(), "--verify"],
    );
    assert!(
        err.contains("cut.trace") && err.contains("truncated"),
        "{err}"
    );
}

/// `policy-runtime bench --realtime --json`: per repeat, the bare pacing loop's and the real
/// loop's reports, and the medians over the repeats of their jitters and of what the real loop
/// adds, each `p99` and `p999` (µs), with the scheduling in force. The figures themselves are
/// the machine's; what is held is that the summary is the medians of the runs it reports.
#[test]
fn the_realtime_bench_reports_the_median_of_what_the_real_loop_adds() {
    let v = run_json(
        "policy-runtime",
        &[
            "bench",
            "--realtime",
            "--repeats",
            "3",
            "--periods",
            "40",
            "--rate-hz",
            "200",
            "--json",
        ],
    );
    let runs = v["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 3, "{v}");
    let median = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        x[1]
    };
    let jitter = |r: &serde_json::Value, q: &str| {
        let p = &r["period_us"];
        p[q].as_f64().unwrap() - p["p50"].as_f64().unwrap()
    };
    for q in ["p99", "p999"] {
        let floor: Vec<f64> = runs.iter().map(|r| jitter(&r["bare"], q)).collect();
        let real: Vec<f64> = runs.iter().map(|r| jitter(&r["server"], q)).collect();
        let added: Vec<f64> = floor.iter().zip(&real).map(|(f, l)| l - f).collect();
        assert_eq!(v["floor_jitter_us"][q].as_f64(), Some(median(floor)), "{v}");
        assert_eq!(v["loop_jitter_us"][q].as_f64(), Some(median(real)), "{v}");
        assert_eq!(v["added_jitter_us"][q].as_f64(), Some(median(added)), "{v}");
    }
    for r in runs {
        // 200 Hz: both loops' median period is 5 ms.
        for side in ["bare", "server"] {
            let p50 = r[side]["period_us"]["p50"].as_f64().unwrap();
            assert!((4500.0..5500.0).contains(&p50), "{side} p50 {p50} µs: {r}");
        }
        assert!(r["server"]["scheduling"]["policy"].is_string(), "{r}");
    }
    assert_eq!(v["wait"], "futex", "{v}");
}
