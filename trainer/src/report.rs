//! Human output of evaluations and training: terminal tables, figures (PNG + SVG).
//!
//! Every figure function takes a list of `(label, data)` so that one evaluation run draws one
//! series and a reproduction draws the paper's three policies on one chart.

use crate::eval::{summary_json, EvalError, EvalReport, Experiment, PUSH_TIME_S};
use crate::plot::{self, ReferenceLine, Series, SortedOptions, SortedSeries};
use crate::table::{self, SurvivalTable};
use crate::train::CurveRow;
use std::path::Path;

fn plot_err(e: plot::PlotError) -> EvalError {
    EvalError::File {
        file: "figure".into(),
        message: e.to_string(),
    }
}

/// The survival table of a binned report (`None` for flat and push).
pub fn survival_table(report: &EvalReport) -> Option<SurvivalTable> {
    let edges = report.plan.experiment.bin_edges()?;
    let eps: Vec<(f64, bool)> = report
        .records
        .iter()
        .map(|r| (r.result.distance_m, r.alive()))
        .collect();
    SurvivalTable::survival(&eps, edges).ok()
}

/// The terminal rendering of an evaluation summary.
pub fn summary_text(report: &EvalReport) -> String {
    let v = summary_json(report);
    let exp = report.plan.experiment;
    let mut out = format!(
        "{} ({} episodes, max {} steps, seed {}, policy {})\n",
        exp.name(),
        report.records.len(),
        report.plan.max_steps,
        report.plan.seed,
        report.plan.policy_hash
    );
    if let Some(t) = survival_table(report) {
        if let Ok(text) = table::survival_text(&[("policy", &t)], "m") {
            out += &text;
        }
        out += &format!(
            "mean distance {:.2} m, mean {:.0} steps; {} dead, {} alive\n",
            v["mean_distance_m"].as_f64().unwrap_or(f64::NAN),
            v["mean_steps"].as_f64().unwrap_or(f64::NAN),
            v["dead"],
            v["alive"]
        );
    } else {
        let f = |k: &str| v[k].as_f64().map_or("-".to_string(), |x| format!("{x:.2}"));
        let mut headers = vec!["roll RMS °", "pitch RMS °", "roll peak °", "pitch peak °"];
        let mut row = vec![
            f("roll_rms_deg"),
            f("pitch_rms_deg"),
            f("roll_peak_deg"),
            f("pitch_peak_deg"),
        ];
        if exp == Experiment::Push {
            headers.extend(["recovered", "recovery s", "fallen"]);
            row.extend([
                format!("{}/{}", v["recovered"], report.records.len()),
                f("mean_recovery_s"),
                v["dead"].to_string(),
            ]);
        }
        out += &table::text_table(&headers, &[row]);
    }
    out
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
            )
            .map_err(plot_err)?;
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
                )
                .map_err(plot_err)?;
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
            let t0 = if exp == Experiment::Push {
                PUSH_TIME_S - 1.0
            } else {
                0.0
            };
            for (axis, label) in [(0usize, "roll"), (1, "pitch")] {
                let series: Vec<Series> = runs
                    .iter()
                    .map(|(l, r)| {
                        let pts = window(r)
                            .iter()
                            .enumerate()
                            .map(|(k, a)| ((k + 1) as f64 * 0.01, a[axis]))
                            .filter(|(t, _)| *t >= t0)
                            .collect();
                        Series::new(*l, pts)
                    })
                    .collect();
                let title = if exp == Experiment::Push {
                    format!(
                        "push: {label} around the ball impact at {:.2} s",
                        PUSH_TIME_S + 0.4 / 3.5
                    )
                } else {
                    format!("flat ground: {label} while walking")
                };
                plot::line_chart(
                    dir,
                    &format!("{name}-{label}"),
                    &title,
                    "time (s)",
                    &format!("{label} (deg)"),
                    &series,
                )
                .map_err(plot_err)?;
            }
        }
    }
    Ok(())
}

/// One evaluation's figures.
pub fn eval_figures(report: &EvalReport, dir: &Path) -> Result<(), EvalError> {
    figures(&[("policy", report)], dir)
}

/// The training curve (paper Fig. 4): evaluation return per step against iteration, one series
/// per run.
pub fn training_curve(
    runs: &[(&str, &[CurveRow])],
    dir: &Path,
    stem: &str,
) -> Result<(), plot::PlotError> {
    let series: Vec<Series> = runs
        .iter()
        .map(|(l, rows)| {
            Series::new(
                *l,
                rows.iter()
                    .map(|r| (r.iteration as f64, r.eval_return_per_step))
                    .collect(),
            )
        })
        .collect();
    plot::line_chart(
        dir,
        stem,
        "learning performance (cf. paper Fig. 4)",
        "iteration",
        "evaluation reward per time step",
        &series,
    )
    .map(|_| ())
}
