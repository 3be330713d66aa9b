//! The paper's claims (`PLAN.md` §5), each tested as §4 and its amendment 2 say: per
//! comparison a hierarchical-bootstrap difference with its 95 % interval and two-sided p, the
//! seed-level Mann–Whitney p beside it (and, for a metric with episodes, the paired sign-flip
//! p over the shared episodes); per claim the largest p of its comparisons; Holm over the
//! claims; a verdict per claim.
//!
//! Every number comes from the committed records and curves alone, and every resampling is
//! keyed by the claim and comparison numbers, so a rebuilt report prints the same figures.

use super::evaluate::{self, Run, Subject};
use super::{StudyError, StudyPlan, TrainingStatus};
use crate::eval::{EpisodeRecord, EvalReport};
use crate::stats;
use shared_types::observation::ObservationSpace;
use std::path::Path;

/// Resamples of every bootstrap (`PLAN.md` §4).
pub const RESAMPLES: usize = 10_000;

/// Random sign patterns of every sign-flip test with more than 20 episodes.
pub const SIGN_FLIPS: u64 = 100_000;

/// Family-wise error rate of the claims.
pub const ALPHA: f64 = 0.05;

/// What a comparison compares: one number per episode of a seed's evaluation, or one per seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// Evaluation return per step at iteration 1 (curve; one per seed).
    ReturnAtIteration1,
    /// Least-squares slope of the evaluation return per step over the iterations (per
    /// iteration; one per seed).
    ReturnSlope,
    /// Variance of the evaluation return per step over the last 20 iterations (one per seed).
    LateReturnVariance,
    /// The first iteration whose evaluation distance reaches 90 % of the last row's (one per
    /// seed).
    IterationsTo90,
    /// Survival: crossed the patch (1) or not (0).
    Survival,
    /// Survival: distance (m).
    SurvivalDistance,
    /// Survival: fell (1) or not (0).
    SurvivalFall,
    /// Survival: stuck (1) or not (0).
    Stuck,
    /// Survival: mean time alive of the top decile of episodes (s; one per seed).
    TopDecileTimeAlive,
    /// Adaptability: crossed (1) or not (0).
    Adapt,
    /// Crossed on survival minus crossed on adaptability, per shared episode.
    SurvivalDrop,
    /// Flat: speed, distance over time alive (m/s).
    FlatSpeed,
    /// Flat: roll RMS (deg).
    FlatRollRms,
    /// Flat: pitch RMS (deg).
    FlatPitchRms,
    /// Push: peak roll in the window after impact, ball minus twin (deg); episodes ended before
    /// the impact are left out.
    PushAddedRoll,
    /// Push: the same for pitch (deg).
    PushAddedPitch,
    /// Slope: reached [`evaluate::SLOPE_CROSSING_M`] (1) or not (0).
    SlopeCrossing,
}

impl Metric {
    /// Its name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Metric::ReturnAtIteration1 => "return/step at iteration 1",
            Metric::ReturnSlope => "slope of return/step per iteration",
            Metric::LateReturnVariance => "variance of return/step, last 20 iterations",
            Metric::IterationsTo90 => "iterations to 90 % of the final distance",
            Metric::Survival => "survival share",
            Metric::SurvivalDistance => "survival distance (m)",
            Metric::SurvivalFall => "survival fall share",
            Metric::Stuck => "stuck share",
            Metric::TopDecileTimeAlive => "time alive, top decile (s)",
            Metric::Adapt => "adaptability survival share",
            Metric::SurvivalDrop => "survival − adaptability share",
            Metric::FlatSpeed => "flat speed (m/s)",
            Metric::FlatRollRms => "flat roll RMS (°)",
            Metric::FlatPitchRms => "flat pitch RMS (°)",
            Metric::PushAddedRoll => "push added roll (°)",
            Metric::PushAddedPitch => "push added pitch (°)",
            Metric::SlopeCrossing => "slope crossing share",
        }
    }
}

/// One comparison: `a − b` (or `a` alone against 0), with the sign the paper claims.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// The metric.
    pub metric: Metric,
    /// The first space.
    pub a: ObservationSpace,
    /// The second, or `None` for `a` against 0.
    pub b: Option<ObservationSpace>,
    /// The paper's sign of `a − b`: +1 (a above), −1 (a below).
    pub sign: f64,
}

/// A claim of `PLAN.md` §5.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    /// `C1` … `C19`.
    pub id: &'static str,
    /// What the paper says.
    pub text: &'static str,
    /// Its comparisons; the claim holds only if each does.
    pub comparisons: Vec<Comparison>,
}

/// The claims of `PLAN.md` §5, in its order.
pub fn claims() -> Vec<Claim> {
    use Metric as M;
    use ObservationSpace::{Imu as I, ImuContacts as C, ImuForce as F};
    let cmp = |metric, a, b, sign| Comparison {
        metric,
        a,
        b: Some(b),
        sign,
    };
    let alone = |metric, a, sign| Comparison {
        metric,
        a,
        b: None,
        sign,
    };
    let claim = |id, text, comparisons| Claim {
        id,
        text,
        comparisons,
    };
    let (up, down) = (1.0, -1.0);
    vec![
        claim(
            "C1",
            "Fig. 4: return/step after the first iteration F > C > I",
            vec![
                cmp(M::ReturnAtIteration1, F, C, up),
                cmp(M::ReturnAtIteration1, C, I, up),
            ],
        ),
        claim(
            "C2",
            "IMU's reward trends downward",
            vec![alone(M::ReturnSlope, I, down)],
        ),
        claim(
            "C3",
            "IMU+Contacts shows no upward trend",
            vec![alone(M::ReturnSlope, C, down)],
        ),
        claim(
            "C4",
            "IMU+Force is stable and converges upward",
            vec![
                alone(M::ReturnSlope, F, up),
                cmp(M::LateReturnVariance, F, C, down),
                cmp(M::LateReturnVariance, F, I, down),
            ],
        ),
        claim(
            "C5",
            "richer inputs learn fastest",
            vec![
                cmp(M::IterationsTo90, C, I, down),
                cmp(M::IterationsTo90, F, I, down),
            ],
        ),
        claim(
            "C6",
            "Table III / Fig. 5: F and C outperform I in distance and survival",
            vec![
                cmp(M::Survival, F, I, up),
                cmp(M::Survival, C, I, up),
                cmp(M::SurvivalDistance, F, I, up),
                cmp(M::SurvivalDistance, C, I, up),
            ],
        ),
        claim(
            "C7",
            "Table III: most episodes across C > F > I",
            vec![cmp(M::Survival, C, F, up), cmp(M::Survival, F, I, up)],
        ),
        claim(
            "C8",
            "Fig. 5B: longest-lasting episodes F > C > I",
            vec![
                cmp(M::TopDecileTimeAlive, F, C, up),
                cmp(M::TopDecileTimeAlive, C, I, up),
            ],
        ),
        claim(
            "C9",
            "force policies slower but fall less than contact policies",
            vec![
                cmp(M::FlatSpeed, F, C, down),
                cmp(M::SurvivalFall, F, C, down),
            ],
        ),
        claim(
            "C10",
            "contact policies are rarely stuck",
            vec![cmp(M::Stuck, C, F, down), cmp(M::Stuck, C, I, down)],
        ),
        claim(
            "C11",
            "Fig. 6: on 1.23·H*, C > F > I",
            vec![cmp(M::Adapt, C, F, up), cmp(M::Adapt, F, I, up)],
        ),
        claim(
            "C12",
            "on 1.23·H*, the contact policies' survivors drop sharply",
            vec![
                cmp(M::SurvivalDrop, C, F, up),
                cmp(M::SurvivalDrop, C, I, up),
            ],
        ),
        claim(
            "C13",
            "Fig. 7: IMU+Force has the lowest roll on flat ground",
            vec![
                cmp(M::FlatRollRms, F, C, down),
                cmp(M::FlatRollRms, F, I, down),
            ],
        ),
        claim(
            "C14",
            "Figs. 8–9: roll peak after the push I > C > F",
            vec![
                cmp(M::PushAddedRoll, I, C, up),
                cmp(M::PushAddedRoll, C, F, up),
            ],
        ),
        claim(
            "C15",
            "Figs. 8–9: pitch peak after the push I > C > F",
            vec![
                cmp(M::PushAddedPitch, I, C, up),
                cmp(M::PushAddedPitch, C, F, up),
            ],
        ),
        claim(
            "C16",
            "force policies lower in roll and pitch",
            vec![
                cmp(M::FlatRollRms, F, I, down),
                cmp(M::FlatRollRms, F, C, down),
                cmp(M::FlatPitchRms, F, I, down),
                cmp(M::FlatPitchRms, F, C, down),
            ],
        ),
        claim(
            "C17",
            "Table IV: C crosses the slope more than F and I",
            vec![
                cmp(M::SlopeCrossing, C, F, up),
                cmp(M::SlopeCrossing, C, I, up),
            ],
        ),
        claim(
            "C18",
            "Table IV: F > I on the slope",
            vec![cmp(M::SlopeCrossing, F, I, up)],
        ),
        claim(
            "C19",
            "contacts give a clear advantage over GRF across terrains",
            vec![
                cmp(M::Survival, C, F, up),
                cmp(M::Adapt, C, F, up),
                cmp(M::SlopeCrossing, C, F, up),
            ],
        ),
    ]
}

/// One training seed's data: its curve and its evaluations' records.
#[derive(Clone, Debug)]
pub struct SeedData {
    /// The training's curve.
    pub curve: Vec<ars::train::CurveRow>,
    /// Its records per run, where the run is done.
    pub runs: Vec<(Run, EvalReport)>,
    /// The push window peaks, ball and twin, where both are done.
    pub push: Option<(Vec<evaluate::PushWindow>, Vec<evaluate::PushWindow>)>,
    /// The control period of the evaluations (s).
    pub control_dt_s: f64,
}

impl SeedData {
    /// Reads a training's curve (from its status) and its evaluations.
    pub fn read(dir: &Path, t: &TrainingStatus) -> Result<Self, StudyError> {
        let subject = Subject::Policy(t.training);
        let mut runs = Vec::new();
        for run in Run::ALL {
            if evaluate::unit_done(dir, subject, run) {
                runs.push((run, evaluate::read_unit(dir, subject, run)?));
            }
        }
        let push = if evaluate::unit_done(dir, subject, Run::Push)
            && evaluate::unit_done(dir, subject, Run::PushTwin)
        {
            Some((
                evaluate::read_push_windows(&evaluate::unit_dir(dir, subject, Run::Push))?,
                evaluate::read_push_windows(&evaluate::unit_dir(dir, subject, Run::PushTwin))?,
            ))
        } else {
            None
        };
        let control_dt_s = runs.first().map_or(0.01, |(_, r)| r.plan.control_dt_s);
        Ok(Self {
            curve: t.curve.clone(),
            runs,
            push,
            control_dt_s,
        })
    }

    fn records(&self, run: Run) -> Option<&[EpisodeRecord]> {
        self.runs
            .iter()
            .find(|(r, _)| *r == run)
            .map(|(_, e)| e.records.as_slice())
    }

    /// The metric's numbers for this seed, in episode order (NaN where an episode has none),
    /// or one number; `None` while what it needs has not run.
    pub fn values(&self, m: Metric) -> Option<Vec<f64>> {
        let per = |run: Run, f: &dyn Fn(&EpisodeRecord) -> f64| {
            self.records(run)
                .map(|r| r.iter().map(f).collect::<Vec<f64>>())
        };
        let bit = |b: bool| if b { 1.0 } else { 0.0 };
        let returns =
            || -> Vec<f64> { self.curve.iter().map(|r| r.eval_return_per_step).collect() };
        let dt = self.control_dt_s;
        match m {
            Metric::ReturnAtIteration1 => self
                .curve
                .iter()
                .find(|r| r.iteration == 1)
                .map(|r| vec![r.eval_return_per_step]),
            Metric::ReturnSlope => (self.curve.len() >= 2).then(|| {
                let x: Vec<f64> = self.curve.iter().map(|r| r.iteration as f64).collect();
                vec![slope(&x, &returns())]
            }),
            Metric::LateReturnVariance => (self.curve.len() >= 20).then(|| {
                let r = returns();
                vec![variance(&r[r.len() - 20..])]
            }),
            Metric::IterationsTo90 => self.curve.last().map(|last| {
                let goal = 0.9 * last.eval_distance_m;
                let first = self
                    .curve
                    .iter()
                    .find(|r| r.eval_distance_m >= goal)
                    .map_or(last.iteration, |r| r.iteration);
                vec![first as f64]
            }),
            Metric::Survival => per(Run::Survival, &|e| bit(evaluate::crossed(e))),
            Metric::SurvivalDistance => per(Run::Survival, &|e| e.result.distance_m),
            Metric::SurvivalFall => per(Run::Survival, &|e| bit(e.result.fallen)),
            Metric::Stuck => per(Run::Survival, &|e| bit(evaluate::stuck(e))),
            Metric::TopDecileTimeAlive => {
                per(Run::Survival, &|e| e.result.steps as f64 * dt).map(|mut t| {
                    t.sort_by(|a, b| b.total_cmp(a));
                    let k = (t.len() / 10).max(1);
                    vec![t[..k].iter().sum::<f64>() / k as f64]
                })
            }
            Metric::Adapt => per(Run::Adapt, &|e| bit(evaluate::crossed(e))),
            Metric::SurvivalDrop => {
                let s = per(Run::Survival, &|e| bit(evaluate::crossed(e)))?;
                let a = per(Run::Adapt, &|e| bit(evaluate::crossed(e)))?;
                Some(s.iter().zip(&a).map(|(s, a)| s - a).collect())
            }
            Metric::FlatSpeed => per(Run::Flat, &|e| {
                e.result.distance_m / (e.result.steps.max(1) as f64 * dt)
            }),
            Metric::FlatRollRms => per(Run::Flat, &|e| {
                e.attitude.map_or(f64::NAN, |a| a.roll_rms_deg)
            }),
            Metric::FlatPitchRms => per(Run::Flat, &|e| {
                e.attitude.map_or(f64::NAN, |a| a.pitch_rms_deg)
            }),
            Metric::PushAddedRoll | Metric::PushAddedPitch => {
                let (ball, twin) = self.push.as_ref()?;
                let roll = m == Metric::PushAddedRoll;
                Some(
                    ball.iter()
                        .zip(twin)
                        .map(|(b, t)| {
                            let (x, y) = if roll {
                                (b.roll_peak_deg, t.roll_peak_deg)
                            } else {
                                (b.pitch_peak_deg, t.pitch_peak_deg)
                            };
                            x.zip(y).map_or(f64::NAN, |(x, y)| x - y)
                        })
                        .collect(),
                )
            }
            Metric::SlopeCrossing => per(Run::Slope, &|e| {
                bit(e.result.distance_m >= evaluate::SLOPE_CROSSING_M)
            }),
        }
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn variance(v: &[f64]) -> f64 {
    let m = mean(v);
    v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len().max(2) - 1) as f64
}

/// Least-squares slope of `y` on `x`.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let (mx, my) = (mean(x), mean(y));
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// A comparison's figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComparisonResult {
    /// What was compared.
    pub comparison: Comparison,
    /// The hierarchical bootstrap of the difference (or of the one space's mean).
    pub bootstrap: stats::Bootstrap,
    /// Seed-level two-sided Mann–Whitney p on the seeds' means (two spaces), or the two-sided
    /// sign test of the seeds' values against 0 (one space).
    pub seed_p: f64,
    /// Paired sign-flip p over the shared episodes of the seed-averaged difference (two spaces,
    /// a metric with episodes).
    pub paired_p: Option<f64>,
    /// Episodes compared (shared, with a number in every seed of both spaces); 1 for a metric
    /// with one number per seed.
    pub episodes: usize,
}

impl ComparisonResult {
    /// Whether the estimate has the paper's sign.
    pub fn paper_sign(&self) -> bool {
        self.bootstrap.estimate * self.comparison.sign > 0.0
    }
}

/// A claim's verdict (`PLAN.md` §4, amendment 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Adjusted p < α and every comparison has the paper's sign.
    Reproduced,
    /// Adjusted p < α and every comparison has the opposite sign.
    Contradicted,
    /// Adjusted p < α with signs that differ between comparisons.
    Mixed,
    /// Adjusted p ≥ α.
    Inconclusive,
}

/// A claim's figures and verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct ClaimResult {
    /// The claim.
    pub claim: Claim,
    /// Its comparisons.
    pub comparisons: Vec<ComparisonResult>,
    /// The largest bootstrap p of its comparisons.
    pub p: f64,
    /// Holm-adjusted over the claims tested.
    pub p_adjusted: f64,
    /// The verdict.
    pub verdict: Verdict,
}

/// Every seed's data per space, in the plan's seed order; a space with a seed lacking a metric's
/// input leaves the metric untestable.
pub type SpaceSeeds<'a> = dyn Fn(ObservationSpace) -> Vec<&'a SeedData> + 'a;

/// Tests one comparison; `None` while a seed lacks what the metric needs.
pub fn compare(seeds: &SpaceSeeds<'_>, c: Comparison, key: u64) -> Option<ComparisonResult> {
    let rows = |space| -> Option<Vec<Vec<f64>>> {
        seeds(space).iter().map(|s| s.values(c.metric)).collect()
    };
    let mut x = rows(c.a)?;
    let mut y = match c.b {
        Some(b) => Some(rows(b)?),
        None => None,
    };
    if x.is_empty() || y.as_ref().is_some_and(|y| y.is_empty()) {
        return None;
    }
    // Only the episodes with a number in every seed of both spaces (a push that ended before
    // its impact has none), so that the pairing by episode holds.
    let width = x[0].len();
    let keep: Vec<usize> = (0..width)
        .filter(|&e| {
            x.iter()
                .chain(y.iter().flatten())
                .all(|r| r.get(e).is_some_and(|v| v.is_finite()))
        })
        .collect();
    if keep.is_empty() {
        return None;
    }
    let pick = |rows: &mut Vec<Vec<f64>>| {
        for r in rows.iter_mut() {
            *r = keep.iter().map(|&e| r[e]).collect();
        }
    };
    pick(&mut x);
    if let Some(y) = y.as_mut() {
        pick(y);
    }
    let bootstrap = stats::hierarchical_bootstrap(&x, y.as_deref(), RESAMPLES, key);
    let seed_means = |rows: &[Vec<f64>]| rows.iter().map(|r| mean(r)).collect::<Vec<f64>>();
    let (seed_p, paired_p) = match &y {
        Some(y) => {
            let mw = stats::mann_whitney(&seed_means(&x), &seed_means(y));
            let paired = (keep.len() > 1).then(|| {
                let d: Vec<f64> = (0..keep.len())
                    .map(|e| {
                        mean(&x.iter().map(|r| r[e]).collect::<Vec<_>>())
                            - mean(&y.iter().map(|r| r[e]).collect::<Vec<_>>())
                    })
                    .collect();
                stats::sign_flip(&d, SIGN_FLIPS, key).p
            });
            (mw.p, paired)
        }
        None => {
            let m = seed_means(&x);
            let above = m.iter().filter(|v| **v > 0.0).count();
            let below = m.iter().filter(|v| **v < 0.0).count();
            let n = above + below;
            let p = if n == 0 {
                1.0
            } else {
                (2.0 * stats::sign_test_upper(above.max(below), n)).min(1.0)
            };
            (p, None)
        }
    };
    Some(ComparisonResult {
        comparison: c,
        bootstrap,
        seed_p,
        paired_p,
        episodes: keep.len(),
    })
}

/// Tests every claim, Holm over all of them (the pre-registered family): a claim whose
/// comparisons cannot all be made (a space short of the plan's seeds, a plan of one seed, a
/// metric with no episode) has no comparisons, p = 1 and stays inconclusive. The bootstrap of claim k's
/// comparison j is keyed by `100 k + j`.
pub fn test_claims(plan: &StudyPlan, data: &[(ObservationSpace, SeedData)]) -> Vec<ClaimResult> {
    let seeds = |space: ObservationSpace| -> Vec<&SeedData> {
        data.iter()
            .filter(|(s, _)| *s == space)
            .map(|(_, d)| d)
            .collect()
    };
    // Every seed of the plan, and at least two: a bootstrap over one seed has no spread.
    let expected = plan.training_seeds.len();
    let complete = |space| expected >= 2 && seeds(space).len() == expected;
    let mut results: Vec<ClaimResult> = claims()
        .into_iter()
        .enumerate()
        .map(|(k, claim)| {
            let comparisons: Vec<ComparisonResult> = claim
                .comparisons
                .iter()
                .enumerate()
                .map(|(j, &c)| {
                    if !(complete(c.a) && c.b.is_none_or(complete)) {
                        return None;
                    }
                    compare(&seeds, c, 100 * (k as u64 + 1) + j as u64)
                })
                .collect::<Option<_>>()
                .unwrap_or_default();
            let p = if comparisons.is_empty() {
                1.0
            } else {
                comparisons
                    .iter()
                    .map(|c| c.bootstrap.p)
                    .fold(0.0, f64::max)
            };
            ClaimResult {
                claim,
                comparisons,
                p,
                p_adjusted: 1.0,
                verdict: Verdict::Inconclusive,
            }
        })
        .collect();
    let ps: Vec<f64> = results.iter().map(|c| c.p).collect();
    for (c, adj) in results.iter_mut().zip(stats::holm(&ps)) {
        c.p_adjusted = adj;
        let agree = c.comparisons.iter().filter(|r| r.paper_sign()).count();
        c.verdict = if adj >= ALPHA || c.comparisons.is_empty() {
            Verdict::Inconclusive
        } else if agree == c.comparisons.len() {
            Verdict::Reproduced
        } else if agree == 0 {
            Verdict::Contradicted
        } else {
            Verdict::Mixed
        };
    }
    results
}

impl Verdict {
    /// Its word in the report.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Contradicted => "contradicted",
            Verdict::Mixed => "mixed",
            Verdict::Inconclusive => "inconclusive",
        }
    }
}

/// The claims as a Markdown table, one row per comparison (the claim's figures on its first).
pub fn claims_table(results: &[ClaimResult]) -> String {
    let mut rows = Vec::new();
    for r in results {
        if r.comparisons.is_empty() {
            rows.push(vec![
                r.claim.id.to_string(),
                r.claim.text.to_string(),
                "not testable (missing data)".into(),
                "-".into(),
                "-".into(),
                "-".into(),
                "-".into(),
                "1".into(),
                format!("{:.3}", r.p_adjusted),
                r.verdict.word().into(),
            ]);
        }
        for (j, c) in r.comparisons.iter().enumerate() {
            let cmp = &c.comparison;
            let what = match cmp.b {
                Some(b) => format!(
                    "{}: {} {} {}",
                    cmp.metric.name(),
                    cmp.a,
                    if cmp.sign > 0.0 { ">" } else { "<" },
                    b
                ),
                None => format!(
                    "{}: {} {} 0",
                    cmp.metric.name(),
                    cmp.a,
                    if cmp.sign > 0.0 { ">" } else { "<" }
                ),
            };
            let b = c.bootstrap;
            let first = j == 0;
            rows.push(vec![
                if first {
                    r.claim.id.into()
                } else {
                    String::new()
                },
                if first {
                    r.claim.text.into()
                } else {
                    String::new()
                },
                what,
                format!("{:+.4} [{:+.4}, {:+.4}]", b.estimate, b.lo, b.hi),
                format!("{:.4}", b.p),
                format!("{:.4}", c.seed_p),
                c.paired_p.map_or("-".into(), |p| format!("{p:.4}")),
                if first {
                    format!("{:.4}", r.p)
                } else {
                    String::new()
                },
                if first {
                    format!("{:.4}", r.p_adjusted)
                } else {
                    String::new()
                },
                if first {
                    r.verdict.word().into()
                } else {
                    String::new()
                },
            ]);
        }
    }
    crate::table::markdown_table(
        &[
            "claim",
            "the paper",
            "comparison (paper's sign)",
            "difference [95 % interval]",
            "bootstrap p",
            "seed p (MWU / sign)",
            "paired p",
            "claim p",
            "Holm p",
            "verdict",
        ],
        &rows,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use ars::train::CurveRow;
    use ObservationSpace::{Imu, ImuContacts, ImuForce};

    /// A seed whose evaluation return per step runs `start + per_iteration × i` (plus a wobble
    /// of its own) over 30 iterations, and that has no evaluation yet.
    fn seed(start: f64, per_iteration: f64, wobble: f64) -> SeedData {
        SeedData {
            curve: (0..=30)
                .map(|i| CurveRow {
                    iteration: i,
                    eval_return_per_step: start
                        + per_iteration * i as f64
                        + wobble * ((i * 7 % 5) as f64 - 2.0),
                    eval_distance_m: 1.0 + i as f64,
                    eval_falls: 0,
                    mean_return_per_step: 0.0,
                    max_return_per_step: 0.0,
                    steps: 0,
                    wall_s: 0.0,
                })
                .collect(),
            runs: Vec::new(),
            push: None,
            control_dt_s: 0.01,
        }
    }

    fn plan() -> StudyPlan {
        let text = include_str!("../../../docs/study/plan.json");
        serde_json::from_str(text).unwrap()
    }

    #[test]
    fn claims_on_curves_alone_get_verdicts_and_the_rest_stay_untestable() {
        let mut data = Vec::new();
        for s in 0..5 {
            let w = 0.01 * (s + 1) as f64;
            // imu falls, contacts fall too, force rises: C2 and C3 hold, and C4's slope.
            data.push((Imu, seed(1.0 + w, -0.05, w)));
            data.push((ImuContacts, seed(2.0 - w, -0.02, w)));
            data.push((ImuForce, seed(3.0 + w, 0.04, w)));
        }
        let results = test_claims(&plan(), &data);
        assert_eq!(results.len(), 19, "the whole family, always");
        let by = |id: &str| results.iter().find(|r| r.claim.id == id).unwrap();
        // Every seed agrees: the bootstrap's smallest p, times at most 19 by Holm.
        for id in ["C2", "C3"] {
            let c = by(id);
            assert_eq!(c.verdict, Verdict::Reproduced, "{c:?}");
            assert_eq!(c.p, 2.0 / (RESAMPLES + 1) as f64);
            assert!(c.p_adjusted <= 19.0 * c.p, "{c:?}");
            // Five seeds of one sign: the sign test's smallest two-sided p.
            assert_eq!(c.comparisons[0].seed_p, 2.0 / 32.0);
        }
        // C1 at iteration 1: F (≈ 3.04) > C (≈ 1.98) > I (≈ 0.95), every seed.
        let c1 = by("C1");
        assert_eq!(c1.verdict, Verdict::Reproduced, "{c1:?}");
        assert!(c1
            .comparisons
            .iter()
            .all(|c| c.paper_sign() && c.episodes == 1));
        // The evaluation claims have no records: untestable, p = 1, inconclusive.
        let c6 = by("C6");
        assert!(c6.comparisons.is_empty() && c6.p == 1.0);
        assert_eq!(c6.verdict, Verdict::Inconclusive);
        // A curve that rises where the paper says it falls contradicts C2.
        let mut rising = data.clone();
        for (space, d) in rising.iter_mut() {
            if *space == Imu {
                *d = seed(1.0, 0.05, 0.01);
            }
        }
        let again = test_claims(&plan(), &rising);
        assert_eq!(
            again.iter().find(|r| r.claim.id == "C2").unwrap().verdict,
            Verdict::Contradicted
        );
        // The same data, the same figures: every resampling is keyed.
        assert_eq!(test_claims(&plan(), &data), results);
        // A space short of the plan's five seeds leaves its claims untestable.
        let short: Vec<_> = data.clone().into_iter().skip(1).collect();
        assert!(test_claims(&plan(), &short)
            .iter()
            .find(|r| r.claim.id == "C2")
            .unwrap()
            .comparisons
            .is_empty());
    }
}
