//! `sim-server` as a user runs it: stand, determinism across processes, refused input.

use quadsim_tests::{run_failing, run_json, TempDir};

#[test]
fn stand_json_matches_table_one() {
    let v = run_json("sim-server", &["stand", "--json"]);
    let w = v["weight_n"].as_f64().unwrap();
    let fz = v["total_n"][2].as_f64().unwrap();
    assert!((w - 28.6).abs() <= 0.3);
    assert!((fz - w).abs() <= 0.02 * w, "Fz {fz}");
    for leg in ["FL", "FR", "BL", "BR"] {
        assert_eq!(v["feet"][leg].as_array().unwrap().len(), 3);
    }
    let truth = v["contact_total_n"][2].as_f64().unwrap();
    assert!((truth - w).abs() <= 0.02 * w);
}

#[test]
fn incline_json_leans_five_degrees() {
    let v = run_json("sim-server", &["stand", "--incline", "5", "--json"]);
    let a = v["angle_deg"].as_f64().unwrap();
    assert!((a - 5.0).abs() <= 0.3, "theta {a}");
}

#[test]
fn two_processes_give_the_same_state_hash() {
    let args = [
        "run",
        "--seed",
        "9",
        "--steps",
        "2000",
        "--terrain",
        "rough:0.104",
        "--json",
    ];
    let a = run_json("sim-server", &args);
    let b = run_json("sim-server", &args);
    assert_eq!(a["steps"], 2000);
    assert_eq!(a["state_hash"], b["state_hash"]);
    let c = run_json(
        "sim-server",
        &[
            "run",
            "--seed",
            "10",
            "--steps",
            "2000",
            "--terrain",
            "rough:0.104",
            "--json",
        ],
    );
    assert_ne!(a["state_hash"], c["state_hash"]);
}

#[test]
fn malformed_urdf_is_refused_with_file_and_element() {
    let dir = TempDir::new("bad-urdf");
    let path = dir.join("robot.urdf");
    let text = shared_urdf().replace("<parent link=\"FL_upper\"/>", "<parent link=\"FL_thigh\"/>");
    std::fs::write(&path, text).unwrap();
    let err = run_failing("sim-server", &["--urdf", path.to_str().unwrap(), "stand"]);
    assert!(err.contains("robot.urdf"), "{err}");
    assert!(
        err.contains("FL_lower_joint") && err.contains("FL_thigh"),
        "{err}"
    );
}

#[test]
fn config_with_unknown_field_is_refused() {
    let dir = TempDir::new("bad-config");
    let path = dir.join("sim.json");
    std::fs::write(
        &path,
        r#"{"control_dt_s": 0.01, "solver": {"iterations": 8}}"#,
    )
    .unwrap();
    let err = run_failing("sim-server", &["--config", path.to_str().unwrap(), "stand"]);
    assert!(
        err.contains("sim.json") && err.contains("iterations"),
        "{err}"
    );
}

fn shared_urdf() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared-types/assets/quadsim_minimal.urdf"
    ))
    .unwrap()
}

/// `sim-server bench` as a command: steps per second on both terrains, each the median of its
/// repeats, and the real-time rate it is compared with (100 Hz control).
#[test]
fn sim_server_bench_reports_both_terrains() {
    let v = run_json(
        "sim-server",
        &["bench", "--steps", "200", "--repeats", "3", "--json"],
    );
    assert_eq!(v["real_time_steps_per_s"], 100.0, "{v}");
    for terrain in ["flat", "rough"] {
        let rate = v[format!("{terrain}_steps_per_s")].as_f64().unwrap();
        let spread = &v[format!("{terrain}_steps_per_s_spread")];
        let values: Vec<f64> = spread["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(values.len(), 3, "{v}");
        assert!(values.iter().all(|x| *x > 0.0 && x.is_finite()), "{v}");
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(rate, sorted[1], "the median: {v}");
        assert_eq!(spread["min"].as_f64().unwrap(), sorted[0]);
        assert_eq!(spread["max"].as_f64().unwrap(), sorted[2]);
    }
}
