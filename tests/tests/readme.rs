//! The README's printed outputs are what the binaries print now: each example line the README
//! shows is produced again here by the same command and must appear in it verbatim (state
//! hashes, distances, returns), so a change that moves a result fails until the README says so.

use quadsim_tests::{run, run_json};

fn readme() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The first stdout line of a successful run.
fn line_of(name: &str, args: &[&str]) -> String {
    let out = run(name, args);
    assert!(
        out.status.success(),
        "{name} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string()
}

fn assert_in_readme(what: &str, text: &str) {
    assert!(
        readme().contains(text),
        "README.md does not show what {what} prints now:\n{text}"
    );
}

#[test]
fn sim_server_run_prints_the_readme_line() {
    let line = line_of(
        "sim-server",
        &[
            "run",
            "--terrain",
            "rough:0.104",
            "--seed",
            "9",
            "--steps",
            "2000",
        ],
    );
    assert_in_readme(
        "sim-server run --terrain rough:0.104 --seed 9 --steps 2000",
        &line,
    );
}

#[test]
fn trainer_rollout_prints_the_readme_lines_on_every_path() {
    let line = line_of("trainer", &["rollout"]);
    assert_in_readme("trainer rollout", &line);
    let v = run_json("trainer", &["rollout", "--via", "runtime", "--json"]);
    for key in ["distance_m", "state_hash", "return_per_step"] {
        assert_in_readme(
            "trainer rollout --via runtime --json",
            &format!("\"{key}\":{}", v[key]),
        );
    }
}

#[test]
fn the_v1_physics_hash_is_the_readme_one() {
    let line = line_of(
        "trainer",
        &[
            "--config",
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../sim-server/configs/v1-single-multibody.json"
            ),
            "rollout",
        ],
    );
    let hash = line.rsplit(' ').next().unwrap_or_default();
    assert_eq!(hash.len(), 16, "{line}");
    assert_in_readme("the v1 rollout", &format!("ends in state hash\n{hash}"));
}
