//! Human output of evaluations and training: terminal tables, figures (PNG + SVG).
//!
//! Every figure function takes a list of `(label, data)` so that one evaluation run draws one
//! series and a reproduction draws the paper's three policies on one chart.

use crate::eval::{EvalError, EvalReport, EvalSummary, Experiment, PRE_IMPACT_WINDOW_S};
use crate::plot::{self, ReferenceLine, Series, SortedOptions, SortedSeries};
use crate::table::{self, SurvivalTable};
use ars::train::CurveRow;
use std::path::Path;

/// The terminal rendering of an evaluation summary.
pub fn summary_text(report: &EvalReport) -> String {
    summary_text_of(&[("policy", report)])
}

/// The terminal rendering of evaluations of the same plan by several policies (the policy and
/// the open-loop gait, θ = 0): one table, a row per policy.
pub fn summary_text_of(runs: &[(&str, &EvalReport)]) -> String {
    let Some((_, report)) = runs.first() else {
        return String::new();
    };
    let exp = report.plan.experiment;
    let mut out = format!(
        "{} ({} episodes, max {} steps, seed {}, policy {})\n",
        exp.name(),
        report.records.len(),
        report.plan.max_steps,
        report.plan.seed,
        report.plan.policy_hash
    );
    let tables: Vec<(&str, SurvivalTable)> = runs
        .iter()
        .filter_map(|(l, r)| r.survival_table()?.ok().map(|t| (*l, t)))
        .collect();
    if exp == Experiment::Sweep {
        out += &sweep_text(runs);
    } else if !tables.is_empty() {
        let refs: Vec<(&str, &SurvivalTable)> = tables.iter().map(|(l, t)| (*l, t)).collect();
        if let Ok(text) = table::survival_text(&refs, "m") {
            out += &text;
        }
        for (label, r) in runs {
            let v = EvalSummary::of(r);
            out += &format!(
                "{label}: mean distance {:.2} m, mean {:.0} steps; {} dead, {} alive\n",
                v.mean_distance_m, v.mean_steps, v.dead, v.alive
            );
        }
    } else {
        let (headers, rows) = attitude_rows(runs, exp);
        out += &table::text_table(&headers, &rows);
    }
    out
}

/// The flat and push table: headings and a row per policy (attitude figures in degrees; push
/// adds recoveries, episodes that ended before the impact, and falls).
pub fn attitude_rows(
    runs: &[(&str, &EvalReport)],
    exp: Experiment,
) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let mut headers = vec![
        "policy",
        "roll RMS °",
        "pitch RMS °",
        "roll peak °",
        "pitch peak °",
    ];
    if exp == Experiment::Push {
        headers.extend(["recovered", "recovery s", "ended before impact", "fallen"]);
    }
    let rows = runs
        .iter()
        .map(|(label, r)| {
            let v = EvalSummary::of(r);
            let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.2}"));
            let count = |x: Option<usize>| x.map_or("null".to_string(), |n| n.to_string());
            let mut row = vec![
                label.to_string(),
                f(v.roll_rms_deg),
                f(v.pitch_rms_deg),
                f(v.roll_peak_deg),
                f(v.pitch_peak_deg),
            ];
            if exp == Experiment::Push {
                row.extend([
                    // No episode reached the ball: nothing recovered or failed to.
                    v.recovered
                        .map_or("-".to_string(), |n| format!("{n}/{}", r.records.len())),
                    f(v.mean_recovery_s.flatten()),
                    count(v.ended_before_impact),
                    v.dead.to_string(),
                ]);
            }
            row
        })
        .collect();
    (headers, rows)
}

/// Per terrain height of a sweep: episodes, falls, mean distance (m), for each policy.
pub fn sweep_rows(runs: &[(&str, &EvalReport)]) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    for (label, r) in runs {
        for (h, n, falls, mean) in crate::eval::sweep_summary(r) {
            rows.push(vec![
                label.to_string(),
                format!("{h:.3}"),
                n.to_string(),
                falls.to_string(),
                format!("{mean:.2}"),
            ]);
        }
    }
    rows
}

/// Headings of [`sweep_rows`].
pub const SWEEP_HEADINGS: [&str; 5] = [
    "policy",
    "terrain height m",
    "episodes",
    "fell",
    "mean distance m",
];

fn sweep_text(runs: &[(&str, &EvalReport)]) -> String {
    table::text_table(&SWEEP_HEADINGS, &sweep_rows(runs))
}

/// Writes an experiment's figures for one or more policies into `dir`:
/// survival/adapt: sorted distance (Fig. 5A / 6) and sorted time (Fig. 5B); slope: sorted
/// distance; flat: roll and pitch over time (Fig. 7); push: roll and pitch around the impact
/// (Figs. 8–9).
pub fn figures(runs: &[(&str, &EvalReport)], dir: &Path) -> Result<(), EvalError> {
    let Some((_, first)) = runs.first() else {
        return Ok(());
    };
    let exp = first.plan.experiment;
    let name = exp.name();
    match exp {
        Experiment::Survival | Experiment::Adapt | Experiment::Slope => {
            let goal = if exp == Experiment::Slope { 3.0 } else { 100.0 };
            let dist: Vec<SortedSeries> = runs
                .iter()
                .map(|(l, r)| {
                    SortedSeries::new(*l, r.records.iter().map(|e| e.result.distance_m).collect())
                })
                .collect();
            let opts = SortedOptions {
                reference: Some(ReferenceLine::new(goal, format!("goal {goal} m"))),
                ..SortedOptions::default()
            };
            plot::sorted_chart(
                dir,
                &format!("{name}-distance"),
                &format!("{name}: distance per episode, sorted"),
                "distance (m)",
                &dist,
                &opts,
            )?;
            if exp != Experiment::Slope {
                let time: Vec<SortedSeries> = runs
                    .iter()
                    .map(|(l, r)| {
                        SortedSeries::new(
                            *l,
                            r.records.iter().map(|e| e.result.steps as f64).collect(),
                        )
                    })
                    .collect();
                plot::sorted_chart(
                    dir,
                    &format!("{name}-time"),
                    &format!("{name}: time steps survived per episode, sorted"),
                    "time steps",
                    &time,
                    &SortedOptions::default(),
                )?;
            }
        }
        Experiment::Flat | Experiment::Push => {
            // The first episode of each run is drawn; degrees against seconds.
            let window = |r: &EvalReport| -> Vec<[f64; 2]> {
                r.records
                    .first()
                    .map(|e| e.attitude_series_deg.clone())
                    .unwrap_or_default()
            };
            // The push's figure starts a second before the release; its title names the impact.
            let ball = runs
                .first()
                .and_then(|(_, r)| r.records.first())
                .and_then(|e| e.spec.scenario.ball);
            let t0 = match (exp, ball) {
                (Experiment::Push, Some(b)) => b.time_s - PRE_IMPACT_WINDOW_S,
                _ => 0.0,
            };
            for (axis, label) in [(0usize, "roll"), (1, "pitch")] {
                let series: Vec<Series> = runs
                    .iter()
                    .map(|(l, r)| {
                        let pts = window(r)
                            .iter()
                            .enumerate()
                            .map(|(k, a)| ((k + 1) as f64 * r.plan.control_dt_s, a[axis]))
                            .filter(|(t, _)| *t >= t0)
                            .collect();
                        Series::new(*l, pts)
                    })
                    .collect();
                let title = match (exp, ball) {
                    (Experiment::Push, Some(b)) => format!(
                        "push: {label} around the ball impact at {:.2} s",
                        b.impact_time_s()
                    ),
                    (Experiment::Push, None) => format!("push: {label} (no ball in the episode)"),
                    _ => format!("flat ground: {label} while walking"),
                };
                plot::line_chart(
                    dir,
                    &format!("{name}-{label}"),
                    &title,
                    "time (s)",
                    &format!("{label} (deg)"),
                    &series,
                )?;
            }
        }
        Experiment::Sweep => {
            let per = |f: &dyn Fn(u64, u64, f64) -> f64| -> Vec<Series> {
                runs.iter()
                    .map(|(l, r)| {
                        let pts = crate::eval::sweep_summary(r)
                            .into_iter()
                            .map(|(h, n, falls, mean)| (h, f(n, falls, mean)))
                            .collect();
                        Series::new(*l, pts)
                    })
                    .collect()
            };
            plot::line_chart(
                dir,
                "sweep-distance",
                "terrain-height sweep: mean distance per episode",
                "max terrain height (m)",
                "mean distance (m)",
                &per(&|_, _, mean| mean),
            )?;
            plot::line_chart(
                dir,
                "sweep-survival",
                "terrain-height sweep: episodes alive",
                "max terrain height (m)",
                "alive (fraction)",
                &per(&|n, falls, _| 1.0 - falls as f64 / n.max(1) as f64),
            )?;
        }
    }
    Ok(())
}

/// One evaluation's figures.
pub fn eval_figures(report: &EvalReport, dir: &Path) -> Result<(), EvalError> {
    figures(&[("policy", report)], dir)
}

/// Training figures of one or more runs: `STEM.png/svg` the mean evaluation return per step
/// against iteration (Fig. 4) and `STEM-distance.png/svg` the mean evaluation distance.
pub fn training_figures(
    runs: &[(&str, &[CurveRow])],
    dir: &Path,
    stem: &str,
) -> Result<(), plot::PlotError> {
    training_curve(runs, dir, stem)?;
    curve_chart(
        runs,
        dir,
        &format!("{stem}-distance"),
        "evaluation distance (mean over the evaluation seeds)",
        "distance per episode (m)",
        |r| r.eval_distance_m,
    )
}

/// The training curve (paper Fig. 4): evaluation return per step against iteration, one series
/// per run.
pub fn training_curve(
    runs: &[(&str, &[CurveRow])],
    dir: &Path,
    stem: &str,
) -> Result<(), plot::PlotError> {
    curve_chart(
        runs,
        dir,
        stem,
        "learning performance (cf. paper Fig. 4)",
        "evaluation reward per time step",
        |r| r.eval_return_per_step,
    )
}

/// One figure of a curve column against iteration, a series per run.
fn curve_chart(
    runs: &[(&str, &[CurveRow])],
    dir: &Path,
    stem: &str,
    title: &str,
    y_label: &str,
    y: fn(&CurveRow) -> f64,
) -> Result<(), plot::PlotError> {
    let series: Vec<Series> = runs
        .iter()
        .map(|(l, rows)| {
            Series::new(
                *l,
                rows.iter().map(|r| (r.iteration as f64, y(r))).collect(),
            )
        })
        .collect();
    plot::line_chart(dir, stem, title, "iteration", y_label, &series).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{AttitudeMetrics, EpisodeRecord};

    /// Episode `index` of `exp`: 1000 steps, or 10 when it fell.
    fn record(exp: Experiment, index: u64, distance_m: f64, fallen: bool) -> EpisodeRecord {
        let steps = if fallen { 10 } else { 1000 };
        crate::test_support::record(exp, index, 1000, distance_m, steps, fallen)
    }

    fn report(exp: Experiment, records: Vec<EpisodeRecord>) -> EvalReport {
        crate::test_support::report(exp, 1000, records)
    }

    #[test]
    fn survival_summary_has_the_table_and_a_line_per_policy() {
        let exp = Experiment::Survival;
        let policy = report(
            exp,
            vec![
                record(exp, 0, 1.0, true),
                record(exp, 1, 40.0, false),
                record(exp, 2, 95.0, false),
            ],
        );
        let open_loop = report(
            exp,
            vec![record(exp, 0, 2.0, true), record(exp, 1, 3.0, true)],
        );
        let text = summary_text_of(&[("policy", &policy), ("open loop", &open_loop)]);
        let lines: Vec<&str> = text.lines().collect();
        assert!(
            lines[0].contains("(3 episodes, max 1000 steps, seed 7, policy 00ff)"),
            "{text}"
        );
        let row = |label: &str| {
            *lines
                .iter()
                .find(|l| l.starts_with(label) && l.contains('|'))
                .unwrap_or_else(|| panic!("no {label} row: {text}"))
        };
        let counts = |l: &str| -> Vec<u64> {
            l.split(|c: char| !c.is_ascii_digit())
                .filter(|s| !s.is_empty())
                .map(|s| s.parse().unwrap())
                .collect()
        };
        // Bins 0-5, 5-90, >90: (dead, alive) per bin.
        assert_eq!(counts(row("policy ")), [1, 0, 0, 1, 0, 1]);
        assert_eq!(counts(row("open loop")), [2, 0, 0, 0, 0, 0]);
        assert!(
            text.contains("policy: mean distance 45.33 m, mean 670 steps; 1 dead, 2 alive"),
            "{text}"
        );
        assert!(text.contains("open loop: mean distance 2.50 m, mean 10 steps; 2 dead, 0 alive"));
        assert_eq!(summary_text_of(&[]), "");
    }

    #[test]
    fn push_rows_count_recoveries_and_episodes_that_ended_before_the_impact() {
        let exp = Experiment::Push;
        let with = |mut r: EpisodeRecord, recovery_s: Option<f64>, ended: bool| {
            r.attitude = Some(AttitudeMetrics {
                roll_rms_deg: 1.0,
                pitch_rms_deg: 2.0,
                roll_peak_deg: 10.0,
                pitch_peak_deg: 4.0,
                recovery_s,
                ended_before_impact: ended,
            });
            r
        };
        let r = report(
            exp,
            vec![
                with(record(exp, 0, 1.0, false), Some(0.5), false),
                with(record(exp, 1, 1.0, false), Some(1.5), false),
                with(record(exp, 2, 0.1, true), None, true),
            ],
        );
        let (headers, rows) = attitude_rows(&[("p", &r)], exp);
        assert_eq!(headers.len(), 9);
        let cell = |name: &str| rows[0][headers.iter().position(|h| *h == name).unwrap()].clone();
        assert_eq!(cell("recovered"), "2/3");
        assert_eq!(cell("recovery s"), "1.00");
        assert_eq!(cell("ended before impact"), "1");
        assert_eq!(cell("fallen"), "1");
        let (flat_headers, _) = attitude_rows(&[("p", &r)], Experiment::Flat);
        assert_eq!(flat_headers.len(), 5, "flat has no push columns");
        // Every episode ended before the ball: no count of recoveries, and no `null`.
        let none = report(exp, vec![with(record(exp, 0, 0.1, true), None, true)]);
        let (headers, rows) = attitude_rows(&[("p", &none)], exp);
        let cell = |name: &str| rows[0][headers.iter().position(|h| *h == name).unwrap()].clone();
        assert_eq!(cell("recovered"), "-");
        assert!(!rows[0].iter().any(|c| c.contains("null")), "{:?}", rows[0]);
    }

    #[test]
    fn sweep_rows_are_per_height_and_policy() {
        let exp = Experiment::Sweep;
        let records = (0..12)
            .map(|i| record(exp, i, i as f64, i % 6 == 5))
            .collect();
        let r = report(exp, records);
        let rows = sweep_rows(&[("p", &r)]);
        assert_eq!(rows.len(), SWEEP_HEIGHTS.len());
        assert_eq!(
            rows[0],
            ["p", "0.000", "2", "0", "3.00"],
            "episodes 0 and 6"
        );
        assert_eq!(
            rows[5],
            ["p", "0.128", "2", "2", "8.00"],
            "episodes 5 and 11 fell"
        );
    }

    const SWEEP_HEIGHTS: [f64; 6] = crate::eval::SWEEP_HEIGHTS_M;
}
