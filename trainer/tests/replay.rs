//! Replay: a recorded closed-loop episode re-runs bit-identically; an altered step is found at
//! its index and makes `trainer replay --verify` fail; every way a trace file can be wrong
//! (truncated, appended to, another format version, another kind of file) is refused with the
//! file's name and what is wrong.

use ars::checkpoint::CHECKPOINT;
use policy_runtime::PolicyFile;
use rollouts::container::{self, ContainerError};
use rollouts::rollout::{run_episode, EpisodeSpec};
use rollouts::trace::{self, Trace, TraceHeader, TraceStep, TRACE};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::{RobotDescription, BUNDLED_URDF};
use shared_types::scenario::{Scenario, Terrain};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A 150-step episode on the 0.104 m heightfield with a nonzero θ, so the sensors reach the
/// actions and a replay must reproduce the observation path too.
fn recorded() -> Trace {
    let mut file = PolicyFile::zero(ObservationSpace::ImuForce, Default::default());
    for (i, v) in file.theta.values.iter_mut().enumerate() {
        *v = 0.01 * ((i % 7) as f64 - 3.0);
    }
    let policy_json = file.to_json_string().expect("policy JSON");
    let desc = RobotDescription::bundled();
    let spec = EpisodeSpec {
        scenario: Scenario::on(Terrain::Rough {
            max_height_m: 0.104,
        }),
        seed: 3,
        horizon_steps: 150,
        stop_at_distance_m: None,
    };
    let mut header = TraceHeader {
        quadsim_version: env!("CARGO_PKG_VERSION").to_string(),
        policy_hash: shared_types::hash::of_bytes(policy_json.as_bytes()),
        policy_json,
        spec,
        sim: SimConfig::default(),
        robot_urdf: BUNDLED_URDF.to_string(),
        robot_source: desc.source.clone(),
        state_hash: 0,
    };
    let (mut sim, mut controller) = trace::rebuild(&header, "test").expect("rebuild");
    let mut steps = Vec::new();
    let result = run_episode(&mut sim, &mut controller, &spec, |s, q| {
        steps.push(TraceStep {
            q_target: *q,
            sample: *s,
        })
    })
    .expect("episode");
    header.state_hash = result.state_hash;
    Trace {
        header,
        steps,
        result,
    }
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadsim-replay-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join("episode.trace")
}

fn replay_cli(path: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(["replay", "--verify"])
        .arg(path)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("run trainer replay")
}

#[test]
fn a_replay_is_bit_identical_and_an_altered_step_is_found() {
    let t = recorded();
    assert_eq!(t.steps.len(), 150);
    let r = trace::replay(&t, "test").expect("replay");
    assert!(r.identical(), "{}", trace::describe(&r));
    assert_eq!(r.first_divergence, None);
    assert_eq!(r.replayed_hash, t.header.state_hash);
    assert_eq!(r.other_version, None, "written by this build");

    // Written by another quadsim version: still compared bit for bit, and said so.
    let mut older = t.clone();
    older.header.quadsim_version = "0.0.1".into();
    let r = trace::replay(&older, "test").expect("replay");
    assert!(r.identical());
    assert_eq!(r.other_version.as_deref(), Some("0.0.1"));
    assert!(trace::describe(&r).contains("recorded by quadsim \"0.0.1\""));

    // One bit of one recorded sample: the replay must find that very step.
    let mut altered = t.clone();
    let roll = &mut altered.steps[40].sample.imu.roll_rad;
    *roll = f64::from_bits(roll.to_bits() ^ 1);
    let r = trace::replay(&altered, "test").expect("replay");
    assert!(!r.identical());
    assert_eq!(r.first_divergence, Some(40), "{}", trace::describe(&r));

    // A recorded final hash that the re-run does not reach.
    let mut wrong_hash = t.clone();
    wrong_hash.header.state_hash ^= 1;
    let r = trace::replay(&wrong_hash, "test").expect("replay");
    assert!(!r.identical() && r.first_divergence.is_none());

    // The CLI: exit 0 for the faithful trace, non-zero with the reason for the altered one.
    let good = temp("good");
    trace::save(&t, &good).expect("save");
    let out = replay_cli(&good);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bad = temp("bad");
    trace::save(&altered, &bad).expect("save");
    let out = replay_cli(&bad);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("not bit-identical"), "{stderr}");
    assert!(stderr.contains(&bad.display().to_string()), "{stderr}");
    for p in [good, bad] {
        let _ = std::fs::remove_dir_all(p.parent().expect("temp dir"));
    }
}

#[test]
fn every_kind_of_bad_trace_file_is_refused_with_its_name() {
    let t = recorded();
    let path = temp("refusals");
    trace::save(&t, &path).expect("save");
    assert_eq!(trace::load(&path).expect("load").steps, t.steps);
    let bytes = std::fs::read(&path).expect("read");
    let name = path.display().to_string();
    let refused = |bytes: &[u8]| -> ContainerError {
        std::fs::write(&path, bytes).expect("write");
        let e = trace::load(&path).expect_err("must be refused");
        assert!(e.to_string().contains(&name), "{e}");
        e
    };

    let e = refused(&bytes[..bytes.len() / 2]);
    assert!(matches!(e, ContainerError::Truncated { .. }), "{e}");
    let mut appended = bytes.clone();
    appended.extend_from_slice(b"more");
    let e = refused(&appended);
    assert!(
        matches!(e, ContainerError::Trailing { extra: 4, .. }),
        "{e}"
    );
    // The header: 8 magic bytes, then the format version (u32, little-endian).
    let mut newer = bytes.clone();
    newer[8..12].copy_from_slice(&(TRACE.version + 1).to_le_bytes());
    let e = refused(&newer);
    assert!(
        matches!(e, ContainerError::Version { got, want, .. } if got == TRACE.version + 1 && want == TRACE.version),
        "{e}"
    );
    // A checkpoint is a container too, of another kind.
    container::save(CHECKPOINT, &(1u64, 2u64), &path).expect("save checkpoint");
    let other = std::fs::read(&path).expect("read");
    let e = refused(&other);
    assert!(matches!(e, ContainerError::Foreign { .. }), "{e}");
    assert!(e.to_string().contains("trace"), "{e}");
    let _ = std::fs::remove_dir_all(path.parent().expect("temp dir"));
}
