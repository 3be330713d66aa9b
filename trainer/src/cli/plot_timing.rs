//! `trainer plot-timing`: the period and latency histograms of a real-time run, drawn.

use anyhow::{bail, Context, Result};
use evaluation::plot::{write_chart, Chart, Marks, Series};
use std::path::PathBuf;

/// `trainer plot-timing`.
#[derive(clap::Args)]
pub struct PlotTimingArgs {
    /// A report of a real-time run: the JSON that `sim-server serve --mode realtime --json` or
    /// `policy-runtime run --json` printed (its `histograms` object).
    pub report: PathBuf,
    /// The folder for `period.png`, `period.svg`, `latency.png` and `latency.svg`.
    #[arg(long)]
    pub out: PathBuf,
}

/// One histogram of the report: (bucket top µs, count) pairs.
fn buckets(report: &serde_json::Value, key: &str, file: &str) -> Result<Vec<(f64, f64)>> {
    let Some(rows) = report["histograms"][key].as_array() else {
        bail!("{file}: no `histograms.{key}` array (write the report with --json)");
    };
    rows.iter()
        .enumerate()
        .map(|(i, r)| match (r[0].as_f64(), r[1].as_f64()) {
            (Some(us), Some(n)) if us.is_finite() && n >= 1.0 => Ok((us, n)),
            _ => bail!("{file}: `histograms.{key}[{i}]` is not [µs, count ≥ 1]: {r}"),
        })
        .collect()
}

/// Draws both histograms, counts on a log scale (log10 of the count: one decade per unit),
/// which is what shows a tail.
pub fn run(args: PlotTimingArgs) -> Result<()> {
    let file = args.report.display().to_string();
    let text = std::fs::read_to_string(&args.report).with_context(|| format!("reading {file}"))?;
    let report: serde_json::Value =
        serde_json::from_str(text.trim()).with_context(|| format!("{file}: not JSON"))?;
    for (key, title, x) in [
        ("period", "observation period", "period (µs)"),
        ("latency", "observation → action latency", "latency (µs)"),
    ] {
        let b = buckets(&report, key, &file)?;
        if b.is_empty() {
            bail!("{file}: `histograms.{key}` is empty: the run recorded no {key}");
        }
        let points = b.iter().map(|&(us, n)| (us, n.log10())).collect();
        let chart = Chart {
            marks: Marks::Points,
            ..Chart::new(
                format!("{title}: {} samples", b.iter().map(|p| p.1).sum::<f64>()),
                x,
                "count (log10)",
                vec![Series::new(key, points)],
            )
        };
        let files = write_chart(&args.out, key, &chart)?;
        println!("wrote {} and {}", files.png.display(), files.svg.display());
    }
    Ok(())
}
