//! The recorder's own contract, without reading the file back: errors name the file, bad
//! input is refused before anything is written.

use quadsim_viewer::*;

fn one_link_robot() -> RobotModel {
    RobotModel {
        name: "probe".into(),
        links: vec![RobotLink {
            name: "base".into(),
            parent: None,
            geometry: vec![LinkGeometry {
                role: GeometryRole::Collision,
                shape: LinkShape::Box {
                    half_extents_m: [0.13, 0.055, 0.035],
                },
                pose_f_link: Pose::IDENTITY,
                color_rgba: None,
            }],
        }],
    }
}

fn frame(poses: &[Pose]) -> StepFrame<'_> {
    StepFrame {
        time_s: 0.01,
        grf_f_world_n: [[0.0, 0.0, 7.0]; 4],
        contact: [true; 4],
        base_height_m: 0.19,
        ..StepFrame::at_rest(poses)
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name)
}

fn flat() -> TerrainMesh {
    TerrainMesh::incline([-1.0, 1.0], [-1.0, 1.0], 0.0)
}

#[test]
fn create_error_names_the_file() {
    let path = tmp("no-such-dir/x.rrd");
    let err = Recorder::create(&path, &RecordingInfo::default(), &one_link_robot(), &flat())
        .err()
        .expect("a missing directory must fail");
    assert!(matches!(err, RecordError::Create { .. }), "{err:?}");
    assert!(err.to_string().contains("no-such-dir/x.rrd"), "{err}");
}

#[test]
fn wrong_number_of_link_poses_is_refused() {
    let path = tmp("wrong-links.rrd");
    let mut rec =
        Recorder::create(&path, &RecordingInfo::default(), &one_link_robot(), &flat()).unwrap();
    let poses = [Pose::IDENTITY, Pose::IDENTITY];
    let err = rec.log_step(&frame(&poses)).unwrap_err();
    assert!(
        matches!(err, RecordError::InvalidStep { step: 0, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("wrong-links.rrd"), "{err}");
    assert!(
        err.to_string()
            .contains("2 link poses for a robot of 1 links"),
        "{err}"
    );
    let poses = [Pose::IDENTITY];
    rec.log_step(&frame(&poses)).unwrap();
    assert_eq!(rec.finish().unwrap(), 1);
}

#[test]
fn non_unit_quaternion_is_refused() {
    let path = tmp("bad-quat.rrd");
    let mut rec =
        Recorder::create(&path, &RecordingInfo::default(), &one_link_robot(), &flat()).unwrap();
    // Euler angles passed as a quaternion: not unit.
    let poses = [Pose::new([0.0, 0.0, 0.2], [0.1, 0.2, 0.0, 0.0])];
    let err = rec.log_step(&frame(&poses)).unwrap_err();
    assert!(err.to_string().contains("unit quaternion"), "{err}");
}

#[test]
fn bad_static_input_is_refused_naming_the_file() {
    let mut robot = one_link_robot();
    robot.links.push(robot.links[0].clone());
    let err = Recorder::create(tmp("dup.rrd"), &RecordingInfo::default(), &robot, &flat())
        .err()
        .unwrap();
    assert!(err.to_string().contains("dup.rrd"), "{err}");
    assert!(err.to_string().contains("`base` appears twice"), "{err}");

    let bad_terrain = TerrainMesh {
        vertices_f_world: vec![[0.0; 3]; 3],
        triangles: vec![[0, 1, 3]],
    };
    let err = Recorder::create(
        tmp("terrain.rrd"),
        &RecordingInfo::default(),
        &one_link_robot(),
        &bad_terrain,
    )
    .err()
    .unwrap();
    assert!(
        err.to_string().contains("indexes past its 3 vertices"),
        "{err}"
    );
}

#[test]
fn ball_pose_must_match_the_options() {
    let path = tmp("ball.rrd");
    let mut rec =
        Recorder::create(&path, &RecordingInfo::default(), &one_link_robot(), &flat()).unwrap();
    let poses = [Pose::IDENTITY];
    let mut f = frame(&poses);
    f.ball_pose_f_world = Some(Pose::from_translation([1.0, 0.0, 0.04]));
    let err = rec.log_step(&f).unwrap_err();
    assert!(err.to_string().contains("without a ball"), "{err}");
}

#[test]
fn dropping_without_finish_still_closes_the_file() {
    let path = tmp("dropped.rrd");
    {
        let mut rec =
            Recorder::create(&path, &RecordingInfo::default(), &one_link_robot(), &flat()).unwrap();
        rec.log_step(&frame(&[Pose::IDENTITY])).unwrap();
    }
    assert!(std::fs::metadata(&path).unwrap().len() > 0);
}
