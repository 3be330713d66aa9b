//! The study's evaluations (`PLAN.md` §1–§3): every training's best policy and the open-loop
//! gait, each on the same episode seeds, in units that a piece runs until its budget is spent.
//!
//! A unit is one [`Run`] of one [`Subject`]; its folder `evaluations/<subject>/<run>/` holds
//! `episodes.jsonl` and `summary.json` (written last, atomically: a unit is done when it is
//! there), and for the push runs `push-window.json`. The records keep every episode's inputs
//! and result (state hash included) and its attitude figures, not its per-step attitude series:
//! the one number of the series the study uses, a push's peak tilt in the second after its
//! impact, is in `push-window.json`, which keeps the committed state small.

use super::{training_dir, StudyError, StudyEvaluation, StudyPlan, Training};
use crate::eval::{
    self, EpisodeRecord, EvalError, EvalInputs, EvalPlan, EvalReport, Experiment, PushRelease,
    Shard,
};
use policy_runtime::PolicyFile;
use rollouts::backend::BackendFactory;
use rollouts::pool::{ControllerSetup, RolloutBackend};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use shared_types::config::SimConfig;
use shared_types::episode::EpisodeEnd;
use shared_types::fs::{FileError, FileOp};
use shared_types::robot::RobotDescription;
use std::path::{Path, PathBuf};

/// The evaluations' folder in the study folder.
pub const EVALUATIONS_DIR: &str = "evaluations";

/// The window after a push's impact whose peak roll and pitch are the push's tilt (s).
pub const PUSH_WINDOW_S: f64 = 1.0;

/// The push runs' window peaks, beside their `episodes.jsonl`.
pub const PUSH_WINDOW_FILE: &str = "push-window.json";

/// What a subject is evaluated on (`PLAN.md` §1, §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Run {
    /// The survival terrain, stopped at its patch edge.
    Survival,
    /// The same episodes with the heights × [`eval::ADAPT_HEIGHT_FACTOR`].
    Adapt,
    /// Flat ground: roll and pitch.
    Flat,
    /// Flat ground, a ball released at a time and from a side drawn per episode.
    Push,
    /// The push episodes without their ball: what a push's tilt is measured against.
    PushTwin,
    /// The Table IV slope course.
    Slope,
}

impl Run {
    /// Every run, in the order a subject's units are run.
    pub const ALL: [Run; 6] = [
        Run::Survival,
        Run::Adapt,
        Run::Flat,
        Run::Push,
        Run::PushTwin,
        Run::Slope,
    ];

    /// Its folder's name.
    pub fn name(self) -> &'static str {
        match self {
            Run::Survival => "survival",
            Run::Adapt => "adapt",
            Run::Flat => "flat",
            Run::Push => "push",
            Run::PushTwin => "push-twin",
            Run::Slope => "slope",
        }
    }

    /// Its evaluation plan for a policy with gait cycle `cycle_s` (s), without the hashes of
    /// the policy and the config (the caller's). Every run randomizes the dynamics as the plan
    /// says, drawn from the episode seed, so every subject meets the same episodes.
    pub fn plan(self, ev: &StudyEvaluation, cycle_s: f64, control_dt_s: f64) -> EvalPlan {
        let (experiment, episodes, max_steps, terrain, push) = match self {
            Run::Survival => (
                Experiment::Survival,
                ev.survival_episodes,
                ev.max_steps,
                Some(ev.terrain),
                PushRelease::Fixed,
            ),
            Run::Adapt => (
                Experiment::Adapt,
                ev.survival_episodes,
                ev.max_steps,
                Some(ev.terrain),
                PushRelease::Fixed,
            ),
            Run::Flat => (
                Experiment::Flat,
                ev.flat_episodes,
                0,
                None,
                PushRelease::Fixed,
            ),
            Run::Push => (
                Experiment::Push,
                ev.push_episodes,
                0,
                None,
                PushRelease::Drawn { cycle_s },
            ),
            Run::PushTwin => (
                Experiment::Push,
                ev.push_episodes,
                0,
                None,
                PushRelease::Withheld,
            ),
            Run::Slope => (
                Experiment::Slope,
                ev.slope_episodes,
                0,
                None,
                PushRelease::Fixed,
            ),
        };
        EvalPlan {
            experiment,
            episodes,
            max_steps: if max_steps == 0 {
                experiment.default_max_steps()
            } else {
                max_steps
            },
            seed: ev.seed,
            policy_hash: String::new(),
            config_hash: String::new(),
            control_dt_s,
            terrain,
            dynamics: Some(ev.dynamics),
            push,
        }
    }
}

/// Who is evaluated: the open-loop gait (θ = 0) or a training's best policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Subject {
    /// θ = 0 with the study's gait and action pipeline; it enters no test.
    OpenLoop,
    /// The policy of the training's best iteration (`best.json`).
    Policy(Training),
}

impl Subject {
    /// Its folder's name under [`EVALUATIONS_DIR`].
    pub fn name(&self) -> String {
        match self {
            Subject::OpenLoop => "open-loop".into(),
            Subject::Policy(t) => t.name(),
        }
    }
}

/// Every subject, the open loop first, then the trainings seed-major.
pub fn subjects(plan: &StudyPlan) -> Vec<Subject> {
    std::iter::once(Subject::OpenLoop)
        .chain(plan.trainings().into_iter().map(Subject::Policy))
        .collect()
}

/// A unit's folder.
pub fn unit_dir(dir: &Path, subject: Subject, run: Run) -> PathBuf {
    dir.join(EVALUATIONS_DIR)
        .join(subject.name())
        .join(run.name())
}

/// Whether a unit has run (its `summary.json` is written last).
pub fn unit_done(dir: &Path, subject: Subject, run: Run) -> bool {
    unit_dir(dir, subject, run).join("summary.json").exists()
}

/// One push episode's peak |roll| and |pitch| in the [`PUSH_WINDOW_S`] after its impact (deg).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushWindow {
    /// Episode index.
    pub index: u64,
    /// Control step of the impact (the drawn release plus the ball's flight).
    pub impact_step: u64,
    /// Peak |roll| in the window (deg); `None` if the episode ended before the impact.
    pub roll_peak_deg: Option<f64>,
    /// Peak |pitch| in the window (deg); `None` if the episode ended before the impact.
    pub pitch_peak_deg: Option<f64>,
}

/// The window peaks of push-run records; a twin's window is its ball episode's, found from the
/// drawn release of the same episode seed (`cycle_s`, the policy's gait cycle).
pub fn push_windows(report: &EvalReport, cycle_s: f64) -> Vec<PushWindow> {
    let drawn = EvalPlan {
        push: PushRelease::Drawn { cycle_s },
        ..report.plan.clone()
    };
    let dt = report.plan.control_dt_s;
    report
        .records
        .iter()
        .map(|r| {
            let ball = drawn.episode(r.index).scenario.ball;
            let impact = ball.map_or(0, |b| eval::steps_in(b.impact_time_s(), dt));
            let end = impact + eval::steps_in(PUSH_WINDOW_S, dt);
            let window = r
                .attitude_series_deg
                .get(impact..end.min(r.attitude_series_deg.len()));
            let peak = |k: usize| {
                window
                    .filter(|w| !w.is_empty())
                    .map(|w| w.iter().map(|a| a[k].abs()).fold(0.0, f64::max))
            };
            PushWindow {
                index: r.index,
                impact_step: impact as u64,
                roll_peak_deg: peak(0),
                pitch_peak_deg: peak(1),
            }
        })
        .collect()
}

/// Reads a push unit's window peaks.
pub fn read_push_windows(dir: &Path) -> Result<Vec<PushWindow>, StudyError> {
    let path = dir.join(PUSH_WINDOW_FILE);
    let text = shared_types::fs::read_limited(&path, 1 << 24)
        .map_err(FileError::of(FileOp::Read, &path))?;
    serde_json::from_str(&text).map_err(|source| StudyError::Parse { path, source })
}

/// The policy file a subject is evaluated with: a training's `best.json`, or for the open loop
/// θ = 0 with the first training's gait and action pipeline (the plan's, the same for all).
pub fn subject_policy(
    dir: &Path,
    plan: &StudyPlan,
    subject: Subject,
) -> Result<PolicyFile, StudyError> {
    let t = match subject {
        Subject::Policy(t) => t,
        Subject::OpenLoop => *plan
            .trainings()
            .first()
            .ok_or_else(|| StudyError::Invalid {
                path: dir.join(super::PLAN_FILE),
                what: "no training".into(),
            })?,
    };
    let path = training_dir(dir, t).join("best.json");
    let file = PolicyFile::load(&path).map_err(|e| StudyError::Invalid {
        path: path.clone(),
        what: e.to_string(),
    })?;
    Ok(match subject {
        Subject::OpenLoop => file.open_loop(),
        Subject::Policy(_) => file,
    })
}

/// Everything the evaluation units need.
pub struct UnitInputs<'a> {
    /// The study folder.
    pub dir: &'a Path,
    /// The plan.
    pub plan: &'a StudyPlan,
    /// Robot.
    pub robot: &'a RobotDescription,
    /// Sim config.
    pub sim: &'a SimConfig,
    /// Makes a rollout backend for a controller setup.
    pub backend: &'a mut BackendFactory<'a>,
    /// Progress lines.
    pub log: &'a mut dyn FnMut(&str),
}

/// A subject's policy, its JSON text and its rollout setup: what every unit of the subject runs.
struct SubjectSetup {
    file: PolicyFile,
    json: String,
    setup: ControllerSetup,
}

impl SubjectSetup {
    fn of(inp: &UnitInputs<'_>, subject: Subject) -> Result<Self, StudyError> {
        let file = subject_policy(inp.dir, inp.plan, subject)?;
        let json = file.to_json_string().map_err(|e| StudyError::Invalid {
            path: inp.dir.join(EVALUATIONS_DIR).join(subject.name()),
            what: e.to_string(),
        })?;
        let setup = ControllerSetup {
            robot: inp.robot.clone(),
            sim: inp.sim.clone(),
            obs: file.observation_space,
            gait: file.gait.clone(),
            scaling: file.action_scaling.clone(),
        };
        Ok(Self { file, json, setup })
    }

    /// The evaluation plan of one of its runs, with the policy's and the sim config's hashes.
    fn plan(&self, inp: &UnitInputs<'_>, run: Run) -> EvalPlan {
        EvalPlan {
            policy_hash: shared_types::hash::hex(shared_types::hash::of_bytes(
                self.json.as_bytes(),
            )),
            config_hash: inp.sim.hash_hex(),
            ..run.plan(
                &inp.plan.evaluation,
                self.file.gait.cycle_period_s(),
                inp.sim.control_dt_s,
            )
        }
    }

    /// Evaluates one run (the episodes of `shard`, or all), as the unit's files hold it: the
    /// records without their attitude series, and for the push runs the window peaks.
    fn evaluate(
        &self,
        inp: &UnitInputs<'_>,
        backend: &mut dyn RolloutBackend,
        run: Run,
        shard: Option<Shard>,
    ) -> Result<(EvalReport, Option<Vec<PushWindow>>), EvalError> {
        let cycle_s = self.file.gait.cycle_period_s();
        let inputs = EvalInputs {
            plan: self.plan(inp, run),
            policy: &self.file,
            policy_json: &self.json,
            sim: inp.sim,
            // Only traces store the URDF's text, and the study writes none.
            robot_urdf: "",
            robot_source: &inp.robot.source,
            shard,
            trace_dir: None,
        };
        let mut report = eval::run(backend, &inputs, &|_| {})?;
        let windows =
            matches!(run, Run::Push | Run::PushTwin).then(|| push_windows(&report, cycle_s));
        strip_series(&mut report.records);
        Ok((report, windows))
    }
}

/// Runs the units not yet done, subject by subject, until `spent()` says the piece's budget is
/// used up (looked at between units). Returns how many units ran.
pub fn run_units(inp: UnitInputs<'_>, spent: &dyn Fn(u64) -> bool) -> Result<u64, StudyError> {
    let mut ran = 0;
    for subject in subjects(inp.plan) {
        let pending: Vec<Run> = inp
            .plan
            .runs()
            .into_iter()
            .filter(|&r| !unit_done(inp.dir, subject, r))
            .collect();
        if pending.is_empty() {
            continue;
        }
        if spent(ran) {
            break;
        }
        let s = SubjectSetup::of(&inp, subject)?;
        let mut backend = (inp.backend)(&s.setup)?;
        for run in pending {
            if spent(ran) {
                return Ok(ran);
            }
            let name = format!("{} {}", subject.name(), run.name());
            (inp.log)(&format!("evaluating {name}"));
            let err = |source| StudyError::Eval {
                name: name.clone(),
                source,
            };
            let (report, windows) = s.evaluate(&inp, backend.as_mut(), run, None).map_err(err)?;
            let out = unit_dir(inp.dir, subject, run);
            std::fs::create_dir_all(&out).map_err(FileError::of(FileOp::CreateFolder, &out))?;
            if let Some(windows) = windows {
                let text = serde_json::to_string_pretty(&windows).expect("numbers serialize");
                let path = out.join(PUSH_WINDOW_FILE);
                rollouts::container::write_atomic(&path, text.as_bytes())
                    .map_err(|e| err(e.into()))?;
            }
            eval::write(&report, &out).map_err(err)?;
            let s = eval::EvalSummary::of(&report);
            (inp.log)(&format!(
                "  {name}: {} of {} alive, mean distance {:.2} m",
                s.alive, s.episodes, s.mean_distance_m
            ));
            ran += 1;
        }
    }
    Ok(ran)
}

/// One thing a unit's files hold that its rerun does not give: a field of an episode's record
/// or push window, an episode missing or duplicated, or a field of the plan line.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// Episode index (`None`: the unit as a whole: its plan line, which names the policy and
    /// config hashes, or its set of records).
    pub index: Option<u64>,
    /// What differs, committed against rerun.
    pub what: String,
}

/// A committed unit's episodes run again ([`verify_unit`]).
#[derive(Clone, Debug, PartialEq)]
pub struct UnitCheck {
    /// The subject.
    pub subject: Subject,
    /// The run.
    pub run: Run,
    /// The episodes run again (none when the shard holds none of the unit's, or the plan line
    /// already differs).
    pub episodes: Vec<u64>,
    /// The unit's episodes.
    pub of: u64,
    /// What differed; empty when every rerun episode has the committed bits.
    pub mismatches: Vec<Mismatch>,
}

/// Runs a committed unit's episodes (those of `shard`, or all) again, with the inputs a study
/// piece would give them, and compares each with its committed record, leaf by leaf of the
/// JSON (which holds every float exactly, and each episode's final state hash), and for the
/// push runs with its committed window peaks. First, before any episode runs, the plan line
/// must be the one a piece would write (a different policy or sim config names itself there)
/// and the records must hold each of the unit's episodes exactly once.
pub fn verify_unit(
    inp: &mut UnitInputs<'_>,
    subject: Subject,
    run: Run,
    shard: Option<Shard>,
) -> Result<UnitCheck, StudyError> {
    let name = format!("{} {}", subject.name(), run.name());
    let err = |source| StudyError::Eval {
        name: name.clone(),
        source,
    };
    let committed = read_unit(inp.dir, subject, run)?;
    let s = SubjectSetup::of(inp, subject)?;
    let mut check = UnitCheck {
        subject,
        run,
        episodes: Vec::new(),
        of: committed.plan.episodes,
        mismatches: Vec::new(),
    };
    for (field, a, b) in json_differences(&committed.plan, &s.plan(inp, run)) {
        check.mismatches.push(Mismatch {
            index: None,
            what: format!("plan {field}: committed {a}, rerun {b}"),
        });
    }
    if let Some(problem) =
        eval::coverage_problem(&committed.records, committed.plan.episodes, false)
    {
        check.mismatches.push(Mismatch {
            index: None,
            what: format!("the committed records: {problem}"),
        });
    }
    if !check.mismatches.is_empty() {
        return Ok(check);
    }
    let (rerun, windows) = {
        let mut backend = (inp.backend)(&s.setup)?;
        s.evaluate(inp, backend.as_mut(), run, shard).map_err(err)?
    };
    let committed_windows = match windows {
        Some(_) => Some(read_push_windows(&unit_dir(inp.dir, subject, run))?),
        None => None,
    };
    for (k, r) in rerun.records.iter().enumerate() {
        check.episodes.push(r.index);
        let mut differ = |what: String| {
            check.mismatches.push(Mismatch {
                index: Some(r.index),
                what,
            })
        };
        match committed.records.iter().find(|c| c.index == r.index) {
            None => differ("not among the committed records".into()),
            Some(c) => {
                for (field, a, b) in json_differences(c, r) {
                    differ(format!("{field}: committed {a}, rerun {b}"));
                }
            }
        }
        if let (Some(cw), Some(rw)) = (&committed_windows, &windows) {
            match cw.iter().find(|w| w.index == r.index) {
                None => differ(format!("not in {PUSH_WINDOW_FILE}")),
                Some(w) => {
                    for (field, a, b) in json_differences(w, &rw[k]) {
                        differ(format!(
                            "{PUSH_WINDOW_FILE} {field}: committed {a}, rerun {b}"
                        ));
                    }
                }
            }
        }
    }
    Ok(check)
}

/// Runs [`verify_unit`] on every committed unit that `chosen` picks, subject by subject in the
/// order a piece runs them; `each` hears each unit's check as it ends. Units not yet run are
/// passed over.
pub fn verify_units(
    inp: &mut UnitInputs<'_>,
    chosen: &dyn Fn(Subject, Run) -> bool,
    shard: Option<Shard>,
    each: &mut dyn FnMut(&UnitCheck),
) -> Result<Vec<UnitCheck>, StudyError> {
    let mut checks = Vec::new();
    for subject in subjects(inp.plan) {
        for run in inp.plan.runs() {
            if chosen(subject, run) && unit_done(inp.dir, subject, run) {
                let c = verify_unit(inp, subject, run, shard)?;
                each(&c);
                checks.push(c);
            }
        }
    }
    Ok(checks)
}

/// The leaves where two values' JSON differ: (path, committed, rerun), object keys in
/// alphabetical order (serde_json's map). A key one side lacks compares as `null`; both sides
/// are always of one type, so a field is never missing from one of them only.
fn json_differences<T: Serialize>(committed: &T, rerun: &T) -> Vec<(String, String, String)> {
    fn walk(path: &str, a: &Value, b: &Value, out: &mut Vec<(String, String, String)>) {
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                for (k, va) in x {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(&p, va, y.get(k).unwrap_or(&Value::Null), out);
                }
                for (k, vb) in y.iter().filter(|(k, _)| !x.contains_key(*k)) {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(&p, &Value::Null, vb, out);
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                    walk(&format!("{path}[{i}]"), va, vb, out);
                }
            }
            _ if a != b => out.push((path.to_string(), a.to_string(), b.to_string())),
            _ => {}
        }
    }
    let to = |v: &T| serde_json::to_value(v).expect("records serialize");
    let mut out = Vec::new();
    walk("", &to(committed), &to(rerun), &mut out);
    out
}

/// Drops the per-step attitude series (the figures they feed are not the study's).
fn strip_series(records: &mut [EpisodeRecord]) {
    for r in records {
        r.attitude_series_deg = Vec::new();
    }
}

/// A unit's records, read back.
pub fn read_unit(dir: &Path, subject: Subject, run: Run) -> Result<EvalReport, StudyError> {
    let d = unit_dir(dir, subject, run);
    eval::read(&d).map_err(|source| StudyError::Eval {
        name: format!("{} {}", subject.name(), run.name()),
        source,
    })
}

/// Whether a survival or adaptability episode crossed the patch: it reached its stop distance
/// (the patch edge) and did not fall on the way (`PLAN.md` §3, survival).
pub fn crossed(r: &EpisodeRecord) -> bool {
    r.result.end == EpisodeEnd::Distance
}

/// Whether a survival or adaptability episode is stuck: alive at the horizon, short of the edge.
pub fn stuck(r: &EpisodeRecord) -> bool {
    r.result.end == EpisodeEnd::Horizon
}

/// Distance along the slope course an episode counts as crossing it (m, Table IV's 2 m bin).
pub const SLOPE_CROSSING_M: f64 = 2.0;

/// The per-subject figures of `PLAN.md` §3 from its units' records; `None` where a unit has
/// not run. Shares are of the unit's episodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SubjectFigures {
    /// Survival: episodes crossing the patch, and episodes.
    pub survival: Option<(u64, u64)>,
    /// Survival: mean distance (m).
    pub survival_distance_m: Option<f64>,
    /// Survival: episodes stuck.
    pub survival_stuck: Option<u64>,
    /// Adaptability: episodes crossing, and episodes.
    pub adapt: Option<(u64, u64)>,
    /// Flat: mean over episodes of roll RMS and pitch RMS (deg).
    pub flat_rms_deg: Option<[f64; 2]>,
    /// Flat: mean speed, distance over time alive (m/s).
    pub flat_speed_m_s: Option<f64>,
    /// Push: mean over episodes pushed (not ended before the impact) of the added peak roll and
    /// pitch in the window, ball minus twin (deg), and those episodes.
    pub push_added_deg: Option<([f64; 2], u64)>,
    /// Push: falls with the ball, and episodes.
    pub push_falls: Option<(u64, u64)>,
    /// Slope: episodes reaching [`SLOPE_CROSSING_M`], and episodes.
    pub slope: Option<(u64, u64)>,
}

/// Reads a subject's figures from the units it has run.
pub fn subject_figures(dir: &Path, subject: Subject) -> Result<SubjectFigures, StudyError> {
    let read = |run: Run| -> Result<Option<EvalReport>, StudyError> {
        if unit_done(dir, subject, run) {
            read_unit(dir, subject, run).map(Some)
        } else {
            Ok(None)
        }
    };
    let count = |r: &EvalReport, f: &dyn Fn(&EpisodeRecord) -> bool| {
        (
            r.records.iter().filter(|e| f(e)).count() as u64,
            r.records.len() as u64,
        )
    };
    let mean = |v: &mut dyn Iterator<Item = f64>| {
        let (s, n) = v.fold((0.0, 0u64), |(s, n), x| (s + x, n + 1));
        s / n.max(1) as f64
    };
    let mut f = SubjectFigures::default();
    if let Some(r) = read(Run::Survival)? {
        f.survival = Some(count(&r, &crossed));
        f.survival_stuck = Some(count(&r, &stuck).0);
        f.survival_distance_m = Some(mean(&mut r.records.iter().map(|e| e.result.distance_m)));
    }
    if let Some(r) = read(Run::Adapt)? {
        f.adapt = Some(count(&r, &crossed));
    }
    if let Some(r) = read(Run::Flat)? {
        let rms = |k: usize| {
            mean(&mut r.records.iter().filter_map(|e| e.attitude).map(|a| {
                if k == 0 {
                    a.roll_rms_deg
                } else {
                    a.pitch_rms_deg
                }
            }))
        };
        f.flat_rms_deg = Some([rms(0), rms(1)]);
        let dt = r.plan.control_dt_s;
        f.flat_speed_m_s =
            Some(mean(&mut r.records.iter().map(|e| {
                e.result.distance_m / (e.result.steps.max(1) as f64 * dt)
            })));
    }
    if let Some(r) = read(Run::Push)? {
        f.push_falls = Some(count(&r, &|e| e.result.fallen));
    }
    if unit_done(dir, subject, Run::Push) && unit_done(dir, subject, Run::PushTwin) {
        let ball = read_push_windows(&unit_dir(dir, subject, Run::Push))?;
        let twin = read_push_windows(&unit_dir(dir, subject, Run::PushTwin))?;
        let added: Vec<[f64; 2]> = ball
            .iter()
            .zip(&twin)
            .filter_map(|(b, t)| {
                Some([
                    b.roll_peak_deg? - t.roll_peak_deg?,
                    b.pitch_peak_deg? - t.pitch_peak_deg?,
                ])
            })
            .collect();
        let n = added.len() as u64;
        let m = |k: usize| mean(&mut added.iter().map(|a| a[k]));
        f.push_added_deg = Some(([m(0), m(1)], n));
    }
    if let Some(r) = read(Run::Slope)? {
        f.slope = Some(count(&r, &|e| e.result.distance_m >= SLOPE_CROSSING_M));
    }
    Ok(f)
}
