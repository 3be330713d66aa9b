//! The paper's evaluations as commands: tables that add up, bit-exact replay, sharding.

use quadsim_tests::{run, run_failing, run_json, TempDir};

const EXPERIMENTS: [&str; 5] = ["survival", "adapt", "flat", "push", "slope"];

fn trained_policy(dir: &TempDir) -> String {
    let out = dir.join("train");
    run_json(
        "trainer",
        &[
            "train",
            "--json",
            "--out",
            out.to_str().unwrap(),
            "--iterations",
            "1",
            "--directions",
            "2",
            "--top-b",
            "2",
            "--episode-steps",
            "150",
            "--seed",
            "3",
        ],
    );
    out.join("policy.json").to_str().unwrap().to_string()
}

#[test]
fn every_evaluation_adds_up_for_zero_and_trained_policies() {
    let dir = TempDir::new("evals");
    let trained = trained_policy(&dir);
    for policy in ["zero", trained.as_str()] {
        for exp in EXPERIMENTS {
            let v = run_json(
                "trainer",
                &[
                    "eval",
                    exp,
                    "--policy",
                    policy,
                    "--episodes",
                    "3",
                    "--max-steps",
                    "300",
                    "--json",
                ],
            );
            assert_eq!(v["experiment"], exp);
            assert_eq!(v["episodes"], 3);
            let dead = v["dead"].as_u64().unwrap();
            let alive = v["alive"].as_u64().unwrap();
            assert_eq!(dead + alive, 3, "{exp}: {v}");
            if let Some(bins) = v["bins"].as_array() {
                let sum: u64 = bins
                    .iter()
                    .map(|b| b["dead"].as_u64().unwrap() + b["alive"].as_u64().unwrap())
                    .sum();
                assert_eq!(sum, 3, "{exp}: bins {v}");
                assert_eq!(bins.len(), 3);
            } else if exp == "push" {
                // 300 steps end before the ball's impact (step 311): every episode is written
                // and counted as such, none is averaged as a push.
                assert_eq!(v["ended_before_impact"], 3, "{exp}: {v}");
                assert!(v["roll_rms_deg"].is_null(), "{exp}: {v}");
            } else {
                assert!(v["roll_rms_deg"].as_f64().unwrap() > 0.0, "{exp}: {v}");
            }
        }
    }
}

#[test]
fn figures_and_records_are_written() {
    let dir = TempDir::new("evalfiles");
    let out = dir.join("survival");
    run_json(
        "trainer",
        &[
            "eval",
            "survival",
            "--episodes",
            "2",
            "--max-steps",
            "200",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ],
    );
    for f in [
        "episodes.jsonl",
        "summary.json",
        "survival-distance.png",
        "survival-distance.svg",
        "survival-time.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let lines = std::fs::read_to_string(out.join("episodes.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 3, "plan line + 2 episodes");
    // The plan line, then one record per episode with its spec and result.
    let json: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(json[0]["experiment"], "survival");
    assert_eq!(
        (json[0]["episodes"].as_u64(), json[0]["max_steps"].as_u64()),
        (Some(2), Some(200))
    );
    let keys =
        |v: &serde_json::Value| -> Vec<String> { v.as_object().unwrap().keys().cloned().collect() };
    let mut distances = Vec::new();
    for (i, r) in json[1..].iter().enumerate() {
        let mut k = keys(r);
        k.sort();
        assert_eq!(
            k,
            [
                "attitude",
                "attitude_series_deg",
                "index",
                "result",
                "spec",
                "trace_file"
            ]
        );
        assert_eq!(r["index"], i);
        assert_eq!(r["spec"]["horizon_steps"], 200);
        let mut rk = keys(&r["result"]);
        rk.sort();
        assert_eq!(
            rk,
            [
                "distance_m",
                "end",
                "fallen",
                "last_reward",
                "lateral_m",
                "return_per_step",
                "state_hash",
                "steps"
            ]
        );
        assert!(r["result"]["steps"].as_u64().unwrap() <= 200);
        distances.push(r["result"]["distance_m"].as_f64().unwrap());
    }
    // summary.json agrees with the records it summarizes.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["episodes"], 2);
    assert_eq!(
        summary["dead"].as_u64().unwrap() + summary["alive"].as_u64().unwrap(),
        2
    );
    let mean = distances.iter().sum::<f64>() / 2.0;
    assert_eq!(summary["mean_distance_m"].as_f64().unwrap(), mean);
    let binned: u64 = summary["bins"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["dead"].as_u64().unwrap() + b["alive"].as_u64().unwrap())
        .sum();
    assert_eq!(binned, 2);
    quadsim_tests::check_figure(&out, "survival-distance", 1000, "trainer eval survival");
}

#[test]
fn recorded_episode_replays_bit_for_bit_and_a_flipped_byte_is_caught() {
    let dir = TempDir::new("replay");
    let out = dir.join("push");
    run_json(
        "trainer",
        &[
            "eval",
            "push",
            "--episodes",
            "1",
            "--max-steps",
            "400",
            "--trace",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ],
    );
    let trace = out.join("traces").join("push-episode-00000.trace");
    let ok = run(
        "trainer",
        &[
            "replay",
            trace.to_str().unwrap(),
            "--verify",
            "--csv",
            dir.join("t.csv").to_str().unwrap(),
        ],
    );
    let text = String::from_utf8_lossy(&ok.stdout);
    assert!(
        ok.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(text.contains("bit-identical"), "{text}");
    let csv = std::fs::read_to_string(dir.join("t.csv")).unwrap();
    assert_eq!(csv.lines().count(), 401, "header + 400 steps");

    let mut bytes = std::fs::read(&trace).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0x40;
    let bad = dir.join("flipped.trace");
    std::fs::write(&bad, &bytes).unwrap();
    let err = run_failing("trainer", &["replay", bad.to_str().unwrap(), "--verify"]);
    assert!(
        err.contains("flipped.trace") && err.contains("checksum"),
        "{err}"
    );

    let short = dir.join("short.trace");
    std::fs::write(&short, &bytes[..k]).unwrap();
    let err = run_failing("trainer", &["replay", short.to_str().unwrap()]);
    assert!(err.contains("truncated"), "{err}");
}

#[test]
fn sharded_and_merged_equals_unsharded() {
    let dir = TempDir::new("shards");
    let args = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "eval",
            "slope",
            "--episodes",
            "5",
            "--max-steps",
            "250",
            "--json",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let whole = dir.join("whole");
    let w = args(&["--out", whole.to_str().unwrap()]);
    let unsharded = run_json("trainer", &w.iter().map(String::as_str).collect::<Vec<_>>());
    let mut shard_dirs = Vec::new();
    for k in 0..3 {
        let d = dir.join(&format!("shard{k}"));
        let spec = format!("{k}/3");
        let a = args(&["--shard", &spec, "--out", d.to_str().unwrap()]);
        run_json("trainer", &a.iter().map(String::as_str).collect::<Vec<_>>());
        shard_dirs.push(d);
    }
    let mut m: Vec<&str> = vec!["merge", "--json"];
    // Merge order must not matter.
    let order = [2usize, 0, 1];
    for &i in &order {
        m.push(shard_dirs[i].to_str().unwrap());
    }
    let merged = run_json("trainer", &m);
    assert_eq!(merged, unsharded);
    // An incomplete set is refused.
    let err = run_failing(
        "trainer",
        &[
            "merge",
            shard_dirs[0].to_str().unwrap(),
            shard_dirs[1].to_str().unwrap(),
        ],
    );
    assert!(err.contains("episodes missing: 2"), "{err}");
}

/// The README's "every table carries the open-loop gait on the same episodes" and
/// `--no-open-loop`: beside a trained policy, the open loop runs the very episodes the policy
/// ran (same specs, line for line), its records go to `OUT/open-loop/`, and its summary equals
/// a `--policy zero` evaluation of those episodes; `--no-open-loop` leaves all of it out.
#[test]
fn the_open_loop_runs_the_policys_episodes_unless_told_not_to() {
    let dir = TempDir::new("openloop");
    let trained = trained_policy(&dir);
    let eval = |policy: &str, out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "eval",
            "survival",
            "--policy",
            policy,
            "--episodes",
            "3",
            "--max-steps",
            "200",
            "--seed",
            "4",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        run_json("trainer", &args)
    };
    let specs = |dir: &std::path::Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(dir.join("episodes.jsonl"))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["spec"].clone())
            .collect()
    };
    let with = eval(&trained, &dir.join("with"), &[]);
    let ol_dir = dir.join("with").join("open-loop");
    assert_eq!(
        specs(&dir.join("with")),
        specs(&ol_dir),
        "the same episodes"
    );
    assert_eq!(specs(&ol_dir).len(), 3);
    let zero = eval("zero", &dir.join("zero"), &[]);
    assert!(
        zero["open_loop"].is_null(),
        "θ = 0 is its own open loop: {zero}"
    );
    for key in [
        "mean_distance_m",
        "mean_steps",
        "dead",
        "alive",
        "bins",
        "policy_hash",
    ] {
        assert_eq!(with["open_loop"][key], zero[key], "{key}: {with}");
    }
    assert_ne!(with["policy_hash"], zero["policy_hash"]);

    let without = eval(&trained, &dir.join("without"), &["--no-open-loop"]);
    assert!(without["open_loop"].is_null(), "{without}");
    assert!(!dir.join("without").join("open-loop").exists());
    assert_eq!(without["mean_distance_m"], with["mean_distance_m"]);
}

/// The command applies the experiments' default sizes (all of them are held by
/// `evaluation::eval`'s `default_sizes_are_the_readmes`; these two are cheap enough to run).
#[test]
fn flat_and_push_run_their_default_sizes() {
    for (exp, episodes, steps) in [("flat", 1, 1000), ("push", 1, 800)] {
        let v = run_json(
            "trainer",
            &["eval", exp, "--policy", "zero", "--no-open-loop", "--json"],
        );
        assert_eq!(v["episodes"], episodes, "{exp}: {v}");
        assert_eq!(v["max_steps"], steps, "{exp}: {v}");
    }
}
