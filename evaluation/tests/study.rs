//! The study in pieces ends with the bits of the study in one go: every training's θ,
//! normalizer, best iteration and curve (wall times aside) are the same.

use ars::search::ArsConfig;
use evaluation::study::{self, evaluate, StudyEvaluation, StudyInputs, StudyPlan, PLAN_FILE};
use rollouts::pool::{ControllerSetup, InProcessPool, PoolError, RolloutBackend};
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::{DynamicsRandomization, Terrain};
use std::path::Path;

fn plan() -> StudyPlan {
    StudyPlan::new(
        vec![ObservationSpace::Imu, ObservationSpace::ImuContacts],
        vec![11],
        2,
        ArsConfig {
            directions: 2,
            top_b: 2,
            episode_steps: 60,
            eval_episodes: 1,
            terrain: Terrain::Rough { max_height_m: 0.08 },
            action_scaling: policy_runtime::ActionScaling::ref9(),
            raw_contacts: true,
            normalizer_min_std: 0.1,
            dynamics: DynamicsRandomization {
                friction_range: [0.8, 1.5],
                ..DynamicsRandomization::default()
            },
            ..ArsConfig::default()
        },
        StudyEvaluation::smoke(Terrain::Ref9 { height_m: 0.05 }, 1, 10),
    )
}

fn piece(dir: &Path, max_iterations: Option<u64>) -> study::PieceReport {
    let mut backend = |s: &ControllerSetup| -> Result<Box<dyn RolloutBackend>, PoolError> {
        Ok(Box::new(InProcessPool::new(s, 2)?))
    };
    let mut log = |_: &str| {};
    study::run(StudyInputs {
        dir,
        robot: RobotDescription::bundled(),
        sim: SimConfig::default(),
        backend: &mut backend,
        budget: None,
        max_iterations,
        log: &mut log,
    })
    .unwrap()
}

fn folder() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join(PLAN_FILE),
        serde_json::to_string_pretty(&plan()).unwrap(),
    )
    .unwrap();
    d
}

#[test]
fn a_study_in_pieces_ends_with_the_bits_of_one_run() {
    let whole = folder();
    let report = piece(whole.path(), None);
    assert!(report.trainings_done());
    // 2 trainings × (2 updates + the final evaluation row).
    assert_eq!(report.iterations_run, 6);
    // Then the extension rule (a 2-iteration plan is never extended) and every evaluation:
    // the open loop and both policies, six runs each.
    assert_eq!(report.evaluations_run, 18);
    let ext = study::read_extension(whole.path()).unwrap().unwrap();
    assert!(!ext.extend && ext.iterations == 2, "{ext:?}");

    let parts = folder();
    let mut pieces = 0;
    loop {
        let r = piece(parts.path(), Some(1));
        pieces += 1;
        if r.trainings_done() {
            break;
        }
        assert_eq!(r.iterations_run, 1);
    }
    assert_eq!(pieces, 6);
    let r = study::report(
        parts.path(),
        &SimConfig::default(),
        &RobotDescription::bundled(),
    )
    .unwrap();
    let md = study::render(&r);
    assert!(md.contains("2 of 2 trainings finished"), "{md}");
    assert!(md.contains("| imu-contacts-11 | 2/2 "), "{md}");
    assert!(
        !md.contains("## Evaluations"),
        "no evaluation before the last training has finished: {md}"
    );
    let again = piece(parts.path(), None);
    assert_eq!(
        again.iterations_run, 0,
        "a finished study trains nothing more"
    );
    assert_eq!(again.evaluations_run, 18, "its evaluations follow");
    assert_eq!(piece(parts.path(), None).evaluations_run, 0);
    // The same evaluation records, bit for bit (they carry every episode's state hash).
    for s in evaluate::subjects(&plan()) {
        for run in evaluate::Run::ALL {
            let file = |d: &Path| {
                std::fs::read(evaluate::unit_dir(d, s, run).join("episodes.jsonl")).unwrap()
            };
            assert!(
                file(whole.path()) == file(parts.path()),
                "{} {}",
                s.name(),
                run.name()
            );
        }
        let f = evaluate::subject_figures(parts.path(), s).unwrap();
        assert!(f.survival.is_some() && f.slope.is_some(), "{f:?}");
        assert!(f.push_added_deg.is_some_and(|(_, n)| n <= 1), "{f:?}");
    }
    // `verify` reruns the committed units and finds their bits; a changed record it names.
    let verify = |dir: &Path, only: Option<(evaluate::Subject, evaluate::Run)>| {
        let mut backend = |s: &ControllerSetup| -> Result<Box<dyn RolloutBackend>, PoolError> {
            Ok(Box::new(InProcessPool::new(s, 2)?))
        };
        let mut log = |_: &str| {};
        let plan = plan();
        let sim = plan.sim(&SimConfig::default());
        let robot = RobotDescription::bundled();
        let mut inp = evaluate::UnitInputs {
            dir,
            plan: &plan,
            robot: &robot,
            sim: &sim,
            backend: &mut backend,
            log: &mut log,
        };
        let chosen = |s, r| only.is_none_or(|o| o == (s, r));
        evaluate::verify_units(&mut inp, &chosen, None, &mut |_| {}).unwrap()
    };
    let checks = verify(parts.path(), None);
    assert_eq!(checks.len(), 18);
    for c in &checks {
        assert!(c.mismatches.is_empty(), "{c:?}");
        assert_eq!(c.episodes.len() as u64, c.of, "{c:?}");
    }
    let subject = evaluate::Subject::Policy(plan().trainings()[1]);
    let file =
        evaluate::unit_dir(parts.path(), subject, evaluate::Run::Survival).join("episodes.jsonl");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut record: serde_json::Value = serde_json::from_str(&lines[1]).unwrap();
    let d = record["result"]["distance_m"].as_f64().unwrap();
    record["result"]["distance_m"] = serde_json::json!(d + 1e-9);
    lines[1] = record.to_string();
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let checks = verify(parts.path(), Some((subject, evaluate::Run::Survival)));
    assert_eq!(checks.len(), 1);
    let m = &checks[0].mismatches;
    assert_eq!(m.len(), 1, "{m:?}");
    assert_eq!(m[0].index, Some(0));
    assert!(
        m[0].what.starts_with("result.distance_m: committed "),
        "{m:?}"
    );
    std::fs::write(&file, text).unwrap();

    let md = study::render(
        &study::report(
            parts.path(),
            &SimConfig::default(),
            &RobotDescription::bundled(),
        )
        .unwrap(),
    );
    assert!(
        md.contains("## Evaluations") && md.contains("| open-loop "),
        "{md}"
    );
    // One training seed per space: the claims are listed, and none can be decided.
    assert!(md.contains("| C19 ") && !md.contains("reproduced"), "{md}");

    for t in plan().trainings() {
        let a = ars::train::load_state(&study::training_dir(whole.path(), t)).unwrap();
        let b = ars::train::load_state(&study::training_dir(parts.path(), t)).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.theta), bits(&b.theta), "{}: θ", t.name());
        assert_eq!(a.normalizer, b.normalizer, "{}: normalizer", t.name());
        assert_eq!(
            a.best.as_ref().map(|x| (x.iteration, bits(&x.theta))),
            b.best.as_ref().map(|x| (x.iteration, bits(&x.theta))),
            "{}: best",
            t.name()
        );
        let rows = |s: &ars::train::TrainState| {
            s.curve
                .iter()
                .map(|r| {
                    (
                        r.iteration,
                        r.eval_return_per_step.to_bits(),
                        r.eval_distance_m.to_bits(),
                        r.eval_falls,
                        r.mean_return_per_step.to_bits(),
                        r.steps,
                    )
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(rows(&a), rows(&b), "{}: curve", t.name());
        // The trained policy carries the plan's action pipeline.
        let best = policy_runtime::PolicyFile::load(
            &study::training_dir(parts.path(), t).join("best.json"),
        )
        .unwrap();
        assert_eq!(best.action_scaling, policy_runtime::ActionScaling::ref9());
        let raw = if t.space == ObservationSpace::ImuContacts {
            0b1111 << 12
        } else {
            0
        };
        assert_eq!(best.normalizer.raw_slots, raw, "{}", t.name());
        assert_eq!(best.normalizer.min_std, 0.1);
    }
}

#[test]
fn an_ablation_is_its_own_study_and_the_main_report_compares_it() {
    let main = folder();
    piece(main.path(), None);
    let dir = main
        .path()
        .join(study::ablations::ABLATIONS_DIR)
        .join("forward-step");
    std::fs::create_dir_all(&dir).unwrap();
    let ablation = StudyPlan {
        training_seeds: vec![12],
        forward_term: Some(shared_types::config::ForwardTerm::Step),
        extension: false,
        runs: Some(study::ablations::RUNS.to_vec()),
        ..plan()
    };
    std::fs::write(
        dir.join(PLAN_FILE),
        serde_json::to_string_pretty(&ablation).unwrap(),
    )
    .unwrap();
    let r = piece(&dir, None);
    assert!(r.trainings_done());
    // The open loop and both policies, survival and adaptability each.
    assert_eq!(r.evaluations_run, 6);
    // Its own report says it has no extension rule (not that it is too short for one).
    let own = study::render(
        &study::report(&dir, &SimConfig::default(), &RobotDescription::bundled()).unwrap(),
    );
    assert!(
        own.contains(
            "This plan has none (`\"extension\": false`): its trainings end at 2 iterations."
        ),
        "{own}"
    );
    let main_md = study::render(
        &study::report(
            main.path(),
            &SimConfig::default(),
            &RobotDescription::bundled(),
        )
        .unwrap(),
    );
    assert!(
        main_md.contains("The plan's 2 iterations are fewer than two windows of 15"),
        "{main_md}"
    );
    let report = study::report(
        main.path(),
        &SimConfig::default(),
        &RobotDescription::bundled(),
    )
    .unwrap();
    let a = &report.ablations;
    assert_eq!(a.main_seeds, [11]);
    assert_eq!(a.ablations.len(), 1);
    assert_eq!(a.ablations[0].name, "forward-step");
    assert_eq!(a.ablations[0].rows.len(), 4);
    for row in &a.ablations[0].rows {
        let (x, y, d) = (
            row.ablation.unwrap(),
            row.main.unwrap(),
            row.difference.unwrap(),
        );
        assert!(
            (d.estimate - (x.estimate - y.estimate)).abs() < 1e-12,
            "{row:?}"
        );
        assert!(d.lo <= d.estimate && d.estimate <= d.hi, "{row:?}");
    }
    let md = study::render(&report);
    fn row(l: &str) -> Vec<&str> {
        l.split('|').map(str::trim).collect()
    }
    assert!(md.contains("## Ablations (§8)"), "{md}");
    assert!(
        md.lines().any(|l| row(l).starts_with(&[
            "",
            "forward-step",
            "12 × 2 it.",
            "2/2",
            "imu",
            "survival"
        ])),
        "{md}"
    );
    // The ablation's own report has its trainings and no claims.
    let own = study::render(
        &study::report(&dir, &SimConfig::default(), &RobotDescription::bundled()).unwrap(),
    );
    assert!(
        own.contains("2 of 2 trainings finished") && !own.contains("| C19 "),
        "{own}"
    );
}

/// PLAN.md §7 on the committed state: a committed training's best policy (`best.json`, the θ
/// and normalizer of its best iteration, also in its checkpoint), evaluated again on the
/// training's fixed evaluation episodes, gives that iteration's curve row bit for bit: one
/// training per space, seed 1001, as committed under `docs/study/runs/`.
#[test]
fn the_committed_best_policies_reevaluate_to_their_curve_rows_bit_for_bit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/study");
    let plan = StudyPlan::load(&root).unwrap();
    for space in &plan.spaces {
        let t = study::Training {
            space: *space,
            seed: 1001,
        };
        let dir = study::training_dir(&root, t);
        let state = ars::train::load_state(&dir).unwrap();
        let best = state
            .best
            .clone()
            .expect("a finished training has a best iteration");
        let file = policy_runtime::PolicyFile::load(&dir.join("best.json")).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&file.theta.values), bits(&best.theta), "{}", t.name());
        let evaluated = ars::train::TrainState {
            theta: best.theta.clone(),
            normalizer: best.normalizer.clone(),
            ..state.clone()
        };
        let (tasks, _) = ars::train::iteration_tasks(&evaluated, false);
        assert_eq!(tasks.len(), plan.ars.eval_episodes);
        let setup = state.plan.controller_setup(RobotDescription::bundled());
        let outcomes = InProcessPool::new(&setup, 2)
            .unwrap()
            .run_batch(&tasks)
            .unwrap();
        let f = ars::train::evaluation_figures(&state.plan.ars, &outcomes);
        let row = &state.curve[best.iteration as usize];
        assert_eq!(row.iteration, best.iteration);
        assert_eq!(
            (f.return_per_step.to_bits(), f.distance_m.to_bits(), f.falls),
            (
                row.eval_return_per_step.to_bits(),
                row.eval_distance_m.to_bits(),
                row.eval_falls
            ),
            "{}: iteration {} re-evaluated to {f:?}, its row says {row:?}",
            t.name(),
            best.iteration
        );
    }
}
