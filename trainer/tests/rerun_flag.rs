//! Without the `rerun` feature (the default build), `--rerun` is refused at once with how to
//! rebuild, before any episode runs, and no file is written.

#![cfg(not(feature = "rerun"))]

use std::process::Command;

fn refused(args: &[&str], out: &std::path::Path) {
    let o = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .arg("--rerun")
        .arg(out)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("run trainer");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} succeeded: {err}");
    assert!(
        err.contains("built without Rerun recordings")
            && err.contains("cargo build --release --features rerun")
            && err.contains(&out.display().to_string()),
        "{args:?}: {err}"
    );
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

#[test]
fn rerun_without_the_feature_says_how_to_rebuild() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rrd = dir.path().join("a.rrd");
    // 100 000 steps would take minutes: the refusal comes before the episode.
    refused(&["rollout", "--steps", "100000"], &rrd);
    // Before the trace is even opened.
    refused(&["replay", "no-such.trace"], &rrd);
    let out = dir.path().join("eval");
    let out = out.to_str().expect("utf-8 temp dir");
    refused(
        &["eval", "flat", "--trace", "--out", out],
        &dir.path().join("rrd"),
    );
    assert!(!std::path::Path::new(out).exists(), "eval ran");
}
