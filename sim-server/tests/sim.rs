//! The simulation core against the paper's Tables I–II and the determinism contract, for the
//! default physics and for the v1 physics (`SimConfig::v1()`: single multibody, 4 substeps;
//! the `_v1` tests run the same checks with it).

use shared_types::config::{GrfMode, JointLayout, SimConfig};
use shared_types::robot::RobotDescription;
use shared_types::scenario::{Scenario, Terrain};
use sim_server::bench::gait_like_targets;
use sim_server::stand::{stand, StandReport};
use sim_server::terrain::TerrainLayout;
use sim_server::{Sim, StepError};

fn sim_with(cfg: SimConfig) -> Sim {
    let layout = TerrainLayout {
        x_max_m: 8.0,
        ..TerrainLayout::default()
    };
    Sim::with_layout(RobotDescription::bundled(), cfg, layout).unwrap()
}

fn sim() -> Sim {
    sim_with(SimConfig::default())
}

fn stand_on(cfg: SimConfig, incline_deg: f64) -> StandReport {
    stand(&mut sim_with(cfg), incline_deg.to_radians(), 3.0)
}

fn check_weight(cfg: SimConfig) {
    let r = stand_on(cfg, 0.0);
    assert!((r.weight_n - 28.6).abs() <= 0.3, "weight {}", r.weight_n);
}

#[test]
fn weight_is_the_papers() {
    check_weight(SimConfig::default());
}

#[test]
fn weight_is_the_papers_v1() {
    check_weight(SimConfig::v1());
}

fn check_flat(cfg: SimConfig) {
    let r = stand_on(cfg, 0.0);
    let w = r.weight_n;
    let [fx, fy, fz] = r.total_n;
    // The foot-joint reading is 0.69 % under the weight with either layout (README: 28.399 N
    // of 28.596 N); 1 % holds that and fails a reading twice as far off.
    assert!((fz - w).abs() <= 0.01 * w, "Fz {fz} vs W {w}");
    // The contact impulses (the truth) carry the weight to 0.01 % (28.595 N of 28.596 N).
    assert!(
        (r.contact_total_n[2] - w).abs() <= 1e-3 * w,
        "contact Fz {} vs W {w}",
        r.contact_total_n[2]
    );
    assert!(
        fx.abs() <= 0.02 * w && fy.abs() <= 0.02 * w,
        "Fx {fx} Fy {fy}"
    );
    // Every foot carries load, and it stands still.
    assert!(r.feet_n.iter().all(|f| f[2] > 3.0), "{:?}", r.feet_n);
    // Measured 0.24 mm/s (default) and 0.25 mm/s (v1) in the last second of 3 s.
    assert!(r.creep_last_s_m < 0.5e-3, "creep {} m/s", r.creep_last_s_m);
    // It stands at its height (0.186 m measured with either layout).
    assert!(
        (r.base_height_m - 0.186).abs() < 0.002,
        "height {}",
        r.base_height_m
    );
}

#[test]
fn flat_ground_grf_sums_to_weight() {
    check_flat(SimConfig::default());
}

#[test]
fn flat_ground_grf_sums_to_weight_v1() {
    check_flat(SimConfig::v1());
}

fn check_incline(cfg: SimConfig) {
    let r = stand_on(cfg, 5.0);
    let w = r.weight_n;
    assert!(
        (r.resultant_n - w).abs() <= 0.02 * w,
        "F {} vs W {w}",
        r.resultant_n
    );
    assert!((r.angle_deg - 5.0).abs() <= 0.3, "theta {}", r.angle_deg);
    // It stands on the incline rather than sliding down it: measured 0.09 mm/s (default) and
    // 0.06 mm/s (v1) over the last second; a robot sliding at constant speed, which the force
    // balance alone cannot tell apart, moves millimetres per second or more.
    assert!(
        r.creep_last_s_m < 0.5e-3,
        "creep on 5°: {} m/s",
        r.creep_last_s_m
    );
}

#[test]
fn five_degree_incline_leans_five_degrees() {
    check_incline(SimConfig::default());
}

#[test]
fn five_degree_incline_leans_five_degrees_v1() {
    check_incline(SimConfig::v1());
}

fn check_grf_truth(cfg: &SimConfig) {
    for deg in [0.0, 5.0] {
        let r = stand_on(cfg.clone(), deg);
        let w = r.weight_n;
        for a in 0..3 {
            let d = r.total_n[a] - r.contact_total_n[a];
            assert!(d.abs() <= 0.02 * w, "{deg}°, axis {a}: {d} N");
        }
    }
}

#[test]
fn foot_joint_grf_matches_contact_truth() {
    check_grf_truth(&SimConfig::default());
}

#[test]
fn foot_joint_grf_matches_contact_truth_v1() {
    check_grf_truth(&SimConfig::v1());
}

/// The per-leg layout (default) reads its impulse hip joints from body poses: at rest it must
/// read what the single multibody (v1) reads from its coordinates, with the same sign (hips posed at ±0.2 rad,
/// the other joints at the stand pose), and after standing 1 s the two still agree closely.
#[test]
fn per_leg_joint_angles_match_the_multibody_at_rest() {
    for hip in [0.2, -0.2] {
        let mut q_stand = SimConfig::default().stand_q_joint;
        q_stand[0] = hip;
        let mk = |base: SimConfig| {
            sim_with(SimConfig {
                stand_q_joint: q_stand,
                ..base
            })
        };
        let (mut single, mut per_leg) = (mk(SimConfig::v1()), mk(SimConfig::default()));
        single.reset(&Scenario::flat(), 0);
        per_leg.reset(&Scenario::flat(), 0);
        let targets = single.stand_targets();
        for (i, target) in targets.iter().enumerate() {
            let (a, b) = (single.sample().q_joint[i], per_leg.sample().q_joint[i]);
            assert!((a - target).abs() < 1e-6, "joint {i}: {a} vs {target}");
            assert!(
                (a - b).abs() < 1e-5,
                "joint {i}: multibody {a}, per-leg {b}"
            );
        }
        for _ in 0..100 {
            single.step(&targets).unwrap();
            per_leg.step(&targets).unwrap();
        }
        for i in 0..12 {
            let (a, b) = (single.sample().q_joint[i], per_leg.sample().q_joint[i]);
            assert!(
                (a - b).abs() < 0.03,
                "hip {hip}, joint {i}: multibody {a}, per-leg {b}"
            );
        }
    }
}

#[test]
fn contact_mode_reads_the_same_forces() {
    let cfg = SimConfig {
        grf_mode: GrfMode::Contacts,
        ..SimConfig::default()
    };
    let mut s = Sim::new(RobotDescription::bundled(), cfg).unwrap();
    let r = stand(&mut s, 5f64.to_radians(), 3.0);
    assert!((r.angle_deg - 5.0).abs() <= 0.3, "theta {}", r.angle_deg);
    for a in 0..3 {
        assert!((r.total_n[a] - r.contact_total_n[a]).abs() < 1e-9);
    }
}

fn run(sim: &mut Sim, scenario: &Scenario, seed: u64, steps: u64) -> u64 {
    sim.reset(scenario, seed);
    let stand = sim.stand_targets();
    for k in 0..steps {
        sim.step(&gait_like_targets(&stand, k, 0.01)).unwrap();
    }
    sim.state_hash()
}

fn check_determinism(cfg: SimConfig) {
    let rough = Scenario::on(Terrain::Rough {
        max_height_m: 0.104,
    });
    let mut a = sim_with(cfg.clone());
    let h1 = run(&mut a, &rough, 42, 2000);
    let h2 = run(&mut a, &rough, 42, 2000);
    let h3 = run(&mut sim_with(cfg), &rough, 42, 2000);
    assert_eq!(h1, h2, "same sim, reset");
    assert_eq!(h1, h3, "fresh sim");
    let other = run(&mut a, &rough, 43, 2000);
    assert_ne!(h1, other, "another seed builds another terrain");
}

#[test]
fn same_inputs_same_state_hash() {
    check_determinism(SimConfig::default());
}

#[test]
fn same_inputs_same_state_hash_v1() {
    check_determinism(SimConfig::v1());
}

#[test]
fn layouts_are_different_physics() {
    let flat = Scenario::flat();
    let single = SimConfig {
        joint_layout: JointLayout::SingleMultibody,
        ..SimConfig::default()
    };
    let a = run(&mut sim_with(single), &flat, 1, 50);
    let b = run(&mut sim(), &flat, 1, 50);
    assert_ne!(a, b, "the config's joint layout reaches the world");
}

#[test]
fn default_physics_trots_upright() {
    let mut s = sim();
    s.reset(&Scenario::flat(), 0);
    let stand = s.stand_targets();
    for k in 0..500 {
        let smp = s.step(&gait_like_targets(&stand, k, 0.01)).unwrap();
        assert!(smp.fallen == 0, "fell at step {k}");
        assert!(smp.imu.roll_rad.abs() < 0.3 && smp.imu.pitch_rad.abs() < 0.3);
    }
}

#[test]
fn non_finite_target_is_refused_before_physics() {
    let mut s = sim();
    s.reset(&Scenario::flat(), 1);
    let before = s.state_hash();
    let mut q = s.stand_targets();
    q[4] = f64::NAN;
    let e = s.step(&q).unwrap_err();
    let StepError::NonFiniteTarget { index, joint, .. } = &e else {
        panic!("not a non-finite target: {e}");
    };
    assert_eq!(*index, 4);
    assert_eq!(joint, "FR_upper_joint");
    assert!(e.to_string().contains("FR_upper_joint"), "{e}");
    assert_eq!(s.state_hash(), before, "nothing was stepped");
    q[4] = f64::INFINITY;
    assert!(s.step(&q).is_err());
}

#[test]
fn out_of_limit_targets_are_clipped_and_counted() {
    let mut s = sim();
    s.reset(&Scenario::flat(), 1);
    let mut q = s.stand_targets();
    q[2] = 10.0; // FL knee, upper limit 2.8 rad
    q[0] = -3.0; // FL hip, lower limit -0.6 rad
    let sample = s.step(&q).unwrap();
    assert_eq!(sample.clipped_targets, 2);
}

/// Stands under a ball of launch velocity `speed_m_s` along y released at 1 s; returns the
/// base's y velocity just after the impact and the signed roll of largest size after it.
fn pushed_by(speed_m_s: f64) -> (f64, f64) {
    let mut s = sim();
    let scenario = Scenario {
        terrain: Terrain::Flat,
        ball: Some(shared_types::scenario::BallLaunch {
            time_s: 1.0,
            speed_m_s,
            ..Default::default()
        }),
        dynamics: None,
    };
    s.reset(&scenario, 3);
    let stand = s.stand_targets();
    let mut peak_roll: f64 = 0.0;
    let mut vy_after = 0.0;
    for k in 0..200 {
        let smp = s.step(&stand).unwrap();
        if k > 100 && smp.imu.roll_rad.abs() > peak_roll.abs() {
            peak_roll = smp.imu.roll_rad;
        }
        if k == 115 {
            vy_after = smp.truth.base_linvel_f_world[1];
        }
    }
    (vy_after, peak_roll)
}

#[test]
fn ball_hits_the_robot_from_either_side() {
    // Along +y (the paper's), the ball pushes the base that way and rolls it.
    let (vy, roll) = pushed_by(3.5);
    assert!(vy > 0.02, "base vy after impact {vy}");
    assert!(roll.abs() > 0.02, "peak roll {roll}");
    // A negative speed launches it from +y along −y: the mirror push, of about the same size.
    let (vy_m, roll_m) = pushed_by(-3.5);
    assert!(vy_m < -0.02, "base vy after impact {vy_m}");
    assert!(roll_m * roll < 0.0, "roll {roll_m} against {roll}");
    assert!(
        (roll_m.abs() / roll.abs() - 1.0).abs() < 0.5,
        "{roll_m} {roll}"
    );
}

#[test]
fn randomized_dynamics_change_mass_deterministically() {
    let mut s = sim();
    let scenario = Scenario {
        terrain: Terrain::Flat,
        ball: None,
        dynamics: Some(Default::default()),
    };
    s.reset(&scenario, 5);
    let m5 = s.robot_mass_kg();
    s.reset(&scenario, 6);
    let m6 = s.robot_mass_kg();
    s.reset(&scenario, 5);
    assert_eq!(m5, s.robot_mass_kg());
    assert_ne!(m5, m6);
    assert!((m5 - 2.915).abs() < 0.2 * 2.915 + 1e-9, "mass {m5} {m6}");
}

/// The README's "friction randomized per episode": with randomized dynamics each seed draws the
/// ground's (and the feet's) friction from [0.6, 1.0], the same again for the same seed; without,
/// it is the config's 0.8.
#[test]
fn randomized_dynamics_draw_friction_per_episode() {
    // Ground colliders have no parent body; the feet are the robot's colliders with friction.
    let ground = |s: &Sim| -> Vec<f32> {
        let c = &s.world().colliders;
        c.iter()
            .filter(|(_, c)| c.parent().is_none())
            .map(|(_, c)| c.friction())
            .collect()
    };
    let mut s = sim();
    let randomized = Scenario {
        terrain: Terrain::Flat,
        ball: None,
        dynamics: Some(Default::default()),
    };
    let mut seen = Vec::new();
    for seed in 0..8 {
        s.reset(&randomized, seed);
        let f = ground(&s);
        assert!(!f.is_empty());
        assert!(
            f.iter().all(|&x| x == f[0] && (0.6..=1.0).contains(&x)),
            "seed {seed}: {f:?}"
        );
        seen.push(f[0]);
    }
    s.reset(&randomized, 3);
    assert_eq!(ground(&s)[0], seen[3], "the same seed, the same friction");
    let spread =
        seen.iter().fold(f32::MIN, |a, &b| a.max(b)) - seen.iter().fold(f32::MAX, |a, &b| a.min(b));
    assert!(spread > 0.1, "8 seeds drew {seen:?}");
    s.reset(&Scenario::flat(), 3);
    let f = ground(&s);
    assert_eq!(f, vec![0.8; f.len()]);
}

/// The walking GRF check: while the open-loop gait walks 1000 steps on flat ground,
/// the foot-joint GRF sensor stays close to the contact truth. Measured RMS |F_joint −
/// F_contact| (base frame): 4.84 % of the weight with the default physics, 9.26 % with the v1
/// physics (its joint reading is the last of 4 substeps, the contact truth the whole step).
/// Bound: 6 % for the default, 11 % for v1.
#[test]
fn walking_grf_matches_contact_truth() {
    for (cfg, bound) in [(SimConfig::default(), 6.0), (SimConfig::v1(), 11.0)] {
        let r = sim_server::walk::walk(&mut sim_with(cfg.clone()), 1000).unwrap();
        assert_eq!(r.steps, 1000);
        assert!(!r.fallen);
        assert!(
            r.grf_rms_pct_of_weight <= bound,
            "{:?}: walking GRF RMS {} % of the weight",
            cfg.joint_layout,
            r.grf_rms_pct_of_weight
        );
    }
}

/// The open-loop gait walks as far with the default physics as with the v1 physics
/// (3.261 m in 1000 steps): within 5 % (measured 3.241 m).
#[test]
fn open_loop_gait_walks_as_far_as_with_v1_physics() {
    let r = sim_server::walk::walk(&mut sim(), 1000).unwrap();
    assert!(
        (r.distance_m - 3.261).abs() <= 0.05 * 3.261,
        "walked {} m",
        r.distance_m
    );
    assert!(r.lateral_m.abs() < 0.2, "drifted {} m", r.lateral_m);
}
