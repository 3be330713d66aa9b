//! `trainer study` as a user runs it: a smoke-sized study run over real sim-server processes,
//! then `trainer study verify`, which reruns its committed evaluation episodes and finds their
//! bits, and names the episode and field of a record that was changed.

use quadsim_tests::{run, TempDir};

/// `docs/study/plan.json` cut to one training of 1 iteration and small evaluations.
fn smoke_plan() -> serde_json::Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/study/plan.json");
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    p["spaces"] = serde_json::json!(["imu-contacts"]);
    p["training_seeds"] = serde_json::json!([11]);
    p["iterations"] = serde_json::json!(1);
    // The runs whose records differ in kind: terrain episodes, and the push with its window
    // peaks (the 1000-step flat and 6000-step slope runs add time, not cases).
    p["runs"] = serde_json::json!(["survival", "push", "push-twin"]);
    for (k, v) in [
        ("directions", 2),
        ("top_b", 2),
        ("episode_steps", 60),
        ("eval_episodes", 1),
    ] {
        p["ars"][k] = serde_json::json!(v);
    }
    for (k, v) in [
        ("survival_episodes", 2),
        ("max_steps", 200),
        ("flat_episodes", 1),
        ("push_episodes", 1),
        ("slope_episodes", 1),
    ] {
        p["evaluation"][k] = serde_json::json!(v);
    }
    p
}

fn stdout(args: &[&str]) -> (bool, String, String) {
    let out = run("trainer", args);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn verify_reruns_a_studys_committed_evaluations_and_names_a_changed_record() {
    let tmp = TempDir::new("study-cli");
    let dir = tmp.join("study");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("plan.json"), smoke_plan().to_string()).unwrap();
    let d = dir.to_str().unwrap();

    let (ok, out, err) = stdout(&["study", "verify", "--dir", d]);
    assert!(
        !ok && err.contains("no committed evaluation unit"),
        "{out}{err}"
    );

    let (ok, out, err) = stdout(&["study", "status", "--dir", d]);
    assert!(ok, "{out}{err}");
    assert!(
        out.contains("left: 1 training iterations; then the extension rule (§6), which may continue every training; 6 evaluation units"),
        "{out}"
    );
    let (ok, out, err) = stdout(&["study", "run", "--dir", d, "--workers", "1"]);
    assert!(ok, "{out}{err}");
    assert!(out.contains("evaluation units run in this piece"), "{out}");
    assert!(
        out.contains("left: 0 training iterations; 0 evaluation units"),
        "{out}"
    );

    // Every unit of both subjects, every episode.
    let (ok, out, err) = stdout(&["study", "verify", "--dir", d, "--shard", "0/1"]);
    assert!(ok, "{out}{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 6, "2 subjects × 3 runs: {out}");
    assert!(
        lines.iter().all(|l| l.ends_with(": the committed bits")),
        "{out}"
    );
    assert!(
        out.contains("imu-contacts-11 survival: 2 of 2 episodes rerun: the committed bits"),
        "{out}"
    );

    // One float of one record changed: verify names the unit, the episode and the field, and
    // exits non-zero.
    let file = dir.join("evaluations/imu-contacts-11/survival/episodes.jsonl");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut record: serde_json::Value = serde_json::from_str(&lines[2]).unwrap();
    assert_eq!(record["index"], 1);
    let hash = record["result"]["state_hash"].as_u64().unwrap();
    record["result"]["state_hash"] = serde_json::json!(hash ^ 1);
    lines[2] = record.to_string();
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let (ok, out, err) = stdout(&[
        "study",
        "verify",
        "--dir",
        d,
        "--subject",
        "imu-contacts-11",
        "--run",
        "survival",
        "--shard",
        "1/2",
    ]);
    assert!(!ok, "{out}");
    assert!(
        out.contains("imu-contacts-11 survival: 1 of 2 episodes rerun: 1 difference"),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "  episode 1: result.state_hash: committed {}, rerun {hash}",
            hash ^ 1
        )),
        "{out}"
    );
    assert!(
        err.contains("1 of 1 units differ from their committed records"),
        "{err}"
    );
    std::fs::write(&file, &text).unwrap();

    // A shard that holds none of the chosen units' episodes checks nothing: not a pass.
    let (ok, out, err) = stdout(&[
        "study", "verify", "--dir", d, "--run", "survival", "--shard", "5/7",
    ]);
    assert!(!ok, "{out}");
    assert!(
        out.contains(
            "imu-contacts-11 survival: 0 of 2 episodes rerun: none of its episodes is in shard 5/7"
        ),
        "{out}"
    );
    assert!(
        err.contains("--shard 5/7: holds no episode of the 2 units chosen (their episodes: 2, 2)"),
        "{err}"
    );

    // A committed record twice: named before any episode runs.
    let file = dir.join("evaluations/open-loop/push/episodes.jsonl");
    let text = std::fs::read_to_string(&file).unwrap();
    let twice = format!("{text}{}\n", text.lines().nth(1).unwrap());
    std::fs::write(&file, twice).unwrap();
    let (ok, out, _) = stdout(&[
        "study",
        "verify",
        "--dir",
        d,
        "--subject",
        "open-loop",
        "--run",
        "push",
    ]);
    assert!(!ok, "{out}");
    assert!(
        out.contains("open-loop push: 0 of 1 episodes rerun: 1 difference\n  the committed records: 1 episodes duplicated: 0\n"),
        "{out}"
    );
}

/// A bad plan is named with what is wrong in it, once: the parse error is both the message's
/// tail and its cause, and the printed line holds it a single time.
#[test]
fn a_bad_plan_is_named_with_its_error_once() {
    let tmp = TempDir::new("study-bad-plan");
    std::fs::write(tmp.join("plan.json"), r#"{"spaces": 3}"#).unwrap();
    let d = tmp.0.to_str().unwrap();
    let err = quadsim_tests::run_failing("trainer", &["study", "status", "--dir", d]);
    let what = "invalid type: integer `3`, expected a sequence";
    assert!(err.contains("plan.json: ") && err.contains(what), "{err}");
    assert_eq!(err.matches(what).count(), 1, "{err}");
}
