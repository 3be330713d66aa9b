//! Figures of the paper's §V as PNG + SVG files, drawn with plotters' pure-Rust backends.
//!
//! Every figure is written twice into a directory, as `<stem>.png` (raster, for a quick look)
//! and `<stem>.svg` (vector, for the report), from the same drawing code:
//!
//! - [`line_chart`]: several named lines with a legend — Fig. 4 (reward per step vs ARS
//!   iteration, one line per policy), Fig. 7 (roll over time), Figs. 8–9 (roll / pitch around a
//!   ball impact).
//! - [`sorted_chart`]: per policy, the episodes' values sorted ascending against their rank, as
//!   lines or points, optionally with a horizontal reference line — Figs. 5–6 (survival distance
//!   and time, with the 100 m goal as reference).
//! - [`write_chart`]: the general form both are built on ([`Chart`]: marks, reference line, size).
//!
//! # Data handling
//!
//! Axis ranges come from the data: the smallest and largest finite coordinate of all series
//! (and the reference line), widened by a margin of 5 % of the span on each side, plus head
//! room at the top for the legend. A degenerate span (a single value) is widened to a window
//! around it. Points with a NaN or infinite coordinate are skipped. A series without a finite
//! point keeps its legend entry, marked "(no data)"; a chart without any finite point is drawn
//! with unit axes and a "no data" note — never a panic.
//!
//! # Determinism
//!
//! The output depends only on the inputs (and on the font file): no timestamps, no random
//! identifiers, series drawn in the given order with a fixed palette. Writing the same chart
//! twice gives byte-identical SVG (and PNG) files.
//!
//! # Fonts
//!
//! The pure-Rust feature set of plotters (`ab_glyph`) has no font of its own and no system font
//! lookup: text needs a TrueType font registered at start-up. [`ensure_font`] finds one the first
//! time a figure is drawn — the file named by the environment variable [`FONT_ENV`]
//! (`QUADSIM_FONT`) if set, otherwise the first usable file of [`FONT_CANDIDATES`] (DejaVu Sans,
//! Liberation Sans, at the usual Linux and macOS paths) — registers it once per process as
//! plotters' `"sans-serif"` family, and caches the outcome. When none is usable the error
//! ([`FontError::NotFound`]) lists every path tried and why, and says that
//! `apt-get install fonts-dejavu-core` provides one. No font is vendored in the repository.

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontStyle;
use thiserror::Error;

/// Environment variable naming a `.ttf` file to use instead of the standard paths.
pub const FONT_ENV: &str = "QUADSIM_FONT";

/// Standard locations of a sans-serif TrueType font, tried in this order after [`FONT_ENV`].
///
/// Debian/Ubuntu (`fonts-dejavu-core`, `fonts-liberation`, `fonts-liberation2`), Fedora, Arch,
/// and macOS layouts.
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/liberation2/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans-fonts/LiberationSans-Regular.ttf",
    "/usr/share/fonts/TTF/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

/// The plotters font family every text of a figure uses, and the one the found font is
/// registered under.
const FAMILY: &str = "sans-serif";

/// Default figure size in pixels (width, height); the SVG uses the same user units.
pub const DEFAULT_SIZE: (u32, u32) = (800, 500);

/// Line colours, in series order (the "tab10" palette; repeats after ten series).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Why no font could be registered.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FontError {
    /// None of the standard paths held a usable font (and [`FONT_ENV`] was not set).
    #[error(
        "no usable TrueType font for the figures; tried: {}; install one with \
         `apt-get install fonts-dejavu-core`, or set {FONT_ENV} to a .ttf file",
        describe_tried(.tried)
    )]
    NotFound {
        /// Every path tried, with why it was not usable.
        tried: Vec<(PathBuf, String)>,
    },
    /// The file named by [`FONT_ENV`] is not a usable font (an explicit choice is not
    /// silently replaced by another font).
    #[error("{FONT_ENV}={}: {reason}", path.display())]
    Override {
        /// The file named by the environment variable.
        path: PathBuf,
        /// Why it is not usable.
        reason: String,
    },
}

/// `path (reason), path (reason), …` for [`FontError::NotFound`].
fn describe_tried(tried: &[(PathBuf, String)]) -> String {
    let mut out = String::new();
    for (i, (path, reason)) in tried.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let _ = write!(out, "{} ({reason})", path.display());
    }
    if out.is_empty() {
        out.push_str("no paths");
    }
    out
}

/// Why a figure could not be written; every variant names the file or directory concerned.
#[derive(Debug, Error)]
pub enum PlotError {
    /// No font to draw text with.
    #[error(transparent)]
    Font(#[from] FontError),
    /// The stem is empty, `.`/`..`, or contains a path separator.
    #[error("invalid figure name {stem:?}: expected a plain file stem without path separators")]
    InvalidStem {
        /// The rejected stem.
        stem: String,
    },
    /// Width or height is zero.
    #[error("invalid figure size {width}x{height} for {}: both must be positive", path.display())]
    InvalidSize {
        /// The figure that was asked for.
        path: PathBuf,
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// The output directory could not be created.
    #[error("cannot create figure directory {}: {source}", path.display())]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: io::Error,
    },
    /// plotters failed while drawing or encoding (for the PNG, this includes writing it).
    #[error("cannot draw {}: {message}", path.display())]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// plotters' error, as text (its error type is generic over the backend).
        message: String,
    },
    /// The SVG document could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: io::Error,
    },
}

/// Finds and registers the figure font once per process; returns the file used.
///
/// See the [module documentation](self#fonts) for the lookup order. The outcome, success or
/// failure, is cached: a font installed after the first call is not seen by this process.
/// Every figure function calls this first, so calling it directly is only needed to fail early
/// (e.g. at the start of a long evaluation, before any figure is due).
pub fn ensure_font() -> Result<&'static Path, FontError> {
    static FONT: OnceLock<Result<PathBuf, FontError>> = OnceLock::new();
    FONT.get_or_init(|| {
        let override_path = std::env::var_os(FONT_ENV)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from);
        let candidates: Vec<PathBuf> = FONT_CANDIDATES.iter().map(PathBuf::from).collect();
        let (path, bytes) = locate_font(override_path.as_deref(), &candidates)?;
        // plotters keeps `&'static` font data; this runs once per process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font(FAMILY, FontStyle::Normal, bytes).map_err(|_| {
            let reason = "rejected by the font parser".to_string();
            if override_path.is_some() {
                FontError::Override {
                    path: path.clone(),
                    reason,
                }
            } else {
                FontError::NotFound {
                    tried: vec![(path.clone(), reason)],
                }
            }
        })?;
        Ok(path)
    })
    .as_ref()
    .map(PathBuf::as_path)
    .map_err(Clone::clone)
}

/// The lookup behind [`ensure_font`], without the process-wide state: the override if given
/// (an unusable override is an error, not a fallback), otherwise the first candidate that
/// reads as a TrueType/OpenType file. Returns the path and the file's bytes.
pub fn locate_font(
    override_path: Option<&Path>,
    candidates: &[PathBuf],
) -> Result<(PathBuf, Vec<u8>), FontError> {
    if let Some(path) = override_path {
        return read_font(path)
            .map(|bytes| (path.to_path_buf(), bytes))
            .map_err(|reason| FontError::Override {
                path: path.to_path_buf(),
                reason,
            });
    }
    let mut tried = Vec::with_capacity(candidates.len());
    for path in candidates {
        match read_font(path) {
            Ok(bytes) => return Ok((path.clone(), bytes)),
            Err(reason) => tried.push((path.clone(), reason)),
        }
    }
    Err(FontError::NotFound { tried })
}

/// Largest font file read (DejaVuSans is 0.7 MB; the largest CJK collections are ~30 MB).
const MAX_FONT_BYTES: u64 = 64 << 20;

/// Reads a font file and checks its sfnt signature (TrueType, OpenType, or a collection).
fn read_font(path: &Path) -> Result<Vec<u8>, String> {
    let bytes =
        shared_types::fs::read_limited_bytes(path, MAX_FONT_BYTES).map_err(|e| e.to_string())?;
    let signature_ok = bytes.len() >= 12
        && matches!(
            &bytes[..4],
            [0x00, 0x01, 0x00, 0x00] | b"true" | b"OTTO" | b"ttcf"
        );
    if signature_ok {
        Ok(bytes)
    } else {
        Err("not a TrueType/OpenType font file".to_string())
    }
}

/// One named line (or point set) of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry (e.g. the policy, "IMU+Force").
    pub name: String,
    /// `(x, y)` points in drawing order; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a name and its points.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
        }
    }
}

/// One policy's per-episode values for a [`sorted_chart`] (e.g. distances in m).
#[derive(Debug, Clone, PartialEq)]
pub struct SortedSeries {
    /// Legend entry (the policy).
    pub name: String,
    /// Values in any order; non-finite values are dropped before ranking.
    pub values: Vec<f64>,
}

impl SortedSeries {
    /// A sorted series from a name and its unsorted values.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            values,
        }
    }

    /// The plotted form: the finite values sorted ascending, as `(rank, value)` with ranks
    /// `1, 2, …, n` (so the number of episodes below a level can be read off the x axis).
    pub fn to_series(&self) -> Series {
        let mut values: Vec<f64> = self
            .values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        values.sort_by(f64::total_cmp);
        let points = values
            .into_iter()
            .enumerate()
            .map(|(i, v)| ((i + 1) as f64, v))
            .collect();
        Series::new(self.name.clone(), points)
    }
}

/// How the series of a chart are marked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Marks {
    /// Connected lines, 2 px wide (a lone point gets a dot).
    #[default]
    Lines,
    /// Unconnected dots, 2 px radius.
    Points,
}

/// Where the legend box sits inside the plotting area.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LegendPosition {
    /// Top left corner.
    UpperLeft,
    /// Top right corner.
    #[default]
    UpperRight,
    /// Bottom left corner.
    LowerLeft,
    /// Bottom right corner.
    LowerRight,
}

impl LegendPosition {
    fn to_plotters(self) -> SeriesLabelPosition {
        match self {
            Self::UpperLeft => SeriesLabelPosition::UpperLeft,
            Self::UpperRight => SeriesLabelPosition::UpperRight,
            Self::LowerLeft => SeriesLabelPosition::LowerLeft,
            Self::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

/// A horizontal reference line across the whole chart (dashed black, with a legend entry).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceLine {
    /// Its height in data units (e.g. 100.0 for the 100 m goal); ignored if not finite.
    pub y: f64,
    /// Its legend entry (e.g. "goal 100 m").
    pub label: String,
}

impl ReferenceLine {
    /// A reference line at `y` with a legend label.
    pub fn new(y: f64, label: impl Into<String>) -> Self {
        Self {
            y,
            label: label.into(),
        }
    }
}

/// Everything a figure shows; [`line_chart`] and [`sorted_chart`] fill it in for the common
/// cases, [`write_chart`] draws it.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Caption above the plot.
    pub title: String,
    /// Horizontal axis description.
    pub x_label: String,
    /// Vertical axis description.
    pub y_label: String,
    /// The series, drawn in this order (later ones on top), coloured by position.
    pub series: Vec<Series>,
    /// Lines or points.
    pub marks: Marks,
    /// An optional horizontal reference line.
    pub reference: Option<ReferenceLine>,
    /// Legend placement.
    pub legend: LegendPosition,
    /// Size in pixels (width, height).
    pub size: (u32, u32),
}

impl Chart {
    /// A line chart with the defaults: lines, no reference, legend upper right, 800×500.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<Series>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
            marks: Marks::default(),
            reference: None,
            legend: LegendPosition::default(),
            size: DEFAULT_SIZE,
        }
    }

    /// Whether any series has at least one finite point.
    fn has_data(&self) -> bool {
        self.series
            .iter()
            .any(|s| s.points.iter().any(|&p| finite_point(p)))
    }

    /// Number of legend entries (series plus a finite reference line).
    fn legend_entries(&self) -> usize {
        self.series.len() + usize::from(self.reference_y().is_some())
    }

    /// The reference line's height, if it is to be drawn.
    fn reference_y(&self) -> Option<f64> {
        self.reference
            .as_ref()
            .map(|r| r.y)
            .filter(|y| y.is_finite())
    }

    /// The axis ranges: finite data (and reference) extent with margins; head room on top for
    /// the legend; `0..1` on an axis without data.
    fn ranges(&self) -> (Range<f64>, Range<f64>) {
        let points = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter().copied())
                .filter(|&p| finite_point(p))
        };
        let x = axis_range(points().map(|p| p.0), 0.05, 0.05);
        let legend_room = if self.legend_entries() > 0 {
            (0.07 * self.legend_entries() as f64).min(0.5)
        } else {
            0.0
        };
        let y = axis_range(
            points().map(|p| p.1).chain(self.reference_y()),
            0.05,
            0.05 + legend_room,
        );
        (x, y)
    }
}

/// Whether both coordinates are finite.
fn finite_point((x, y): (f64, f64)) -> bool {
    x.is_finite() && y.is_finite()
}

/// `[min, max]` of the values widened by `low`/`high` times the span; a single value is
/// centred in a window of ±max(5 % of its magnitude, 0.5); no values give `0..1`.
fn axis_range(values: impl Iterator<Item = f64>, low: f64, high: f64) -> Range<f64> {
    let extent = values.fold(None, |acc: Option<(f64, f64)>, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    });
    let Some((mut lo, mut hi)) = extent else {
        return 0.0..1.0;
    };
    if hi - lo <= f64::EPSILON * lo.abs().max(hi.abs()).max(1.0) {
        let half = (lo.abs() * 0.05).max(0.5);
        lo -= half;
        hi += half;
    }
    let span = hi - lo;
    (lo - low * span)..(hi + high * span)
}

/// The two files a figure was written to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChartFiles {
    /// `<dir>/<stem>.png`.
    pub png: PathBuf,
    /// `<dir>/<stem>.svg`.
    pub svg: PathBuf,
}

/// Several named lines with a legend, at the default size: Fig. 4 (reward per step vs
/// iteration), Fig. 7 (roll vs time), Figs. 8–9 (roll / pitch around an impact).
///
/// Writes `<dir>/<stem>.png` and `<dir>/<stem>.svg` (creating `dir` if needed) and returns
/// their paths.
pub fn line_chart(
    dir: &Path,
    stem: &str,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<ChartFiles, PlotError> {
    write_chart(
        dir,
        stem,
        &Chart::new(title, x_label, y_label, series.to_vec()),
    )
}

/// Options of a [`sorted_chart`] beyond its title and data.
#[derive(Debug, Clone, PartialEq)]
pub struct SortedOptions {
    /// Horizontal axis description (default "episode (sorted ascending)").
    pub x_label: String,
    /// Lines (default) or points.
    pub marks: Marks,
    /// E.g. `ReferenceLine::new(100.0, "goal 100 m")` (default none).
    pub reference: Option<ReferenceLine>,
    /// Size in pixels (default [`DEFAULT_SIZE`]).
    pub size: (u32, u32),
}

impl Default for SortedOptions {
    fn default() -> Self {
        Self {
            x_label: "episode (sorted ascending)".to_string(),
            marks: Marks::Lines,
            reference: None,
            size: DEFAULT_SIZE,
        }
    }
}

/// Survival figures (Figs. 5–6): per policy, its episodes' values sorted ascending against
/// rank `1..=n` (see [`SortedSeries::to_series`]), legend upper left (where ascending curves
/// leave room).
///
/// Writes `<dir>/<stem>.png` and `<dir>/<stem>.svg` (creating `dir` if needed) and returns
/// their paths.
pub fn sorted_chart(
    dir: &Path,
    stem: &str,
    title: &str,
    y_label: &str,
    samples: &[SortedSeries],
    options: &SortedOptions,
) -> Result<ChartFiles, PlotError> {
    let chart = Chart {
        marks: options.marks,
        reference: options.reference.clone(),
        legend: LegendPosition::UpperLeft,
        size: options.size,
        ..Chart::new(
            title,
            options.x_label.as_str(),
            y_label,
            samples.iter().map(SortedSeries::to_series).collect(),
        )
    };
    write_chart(dir, stem, &chart)
}

/// Draws `chart` into `<dir>/<stem>.png` and `<dir>/<stem>.svg`, creating `dir` if needed.
///
/// The stem must be a plain file name without extension or separators. Existing files are
/// overwritten.
pub fn write_chart(dir: &Path, stem: &str, chart: &Chart) -> Result<ChartFiles, PlotError> {
    if stem.is_empty() || stem == "." || stem == ".." || stem.contains(['/', '\\']) {
        return Err(PlotError::InvalidStem {
            stem: stem.to_string(),
        });
    }
    let files = ChartFiles {
        png: dir.join(format!("{stem}.png")),
        svg: dir.join(format!("{stem}.svg")),
    };
    let (width, height) = chart.size;
    if width == 0 || height == 0 {
        return Err(PlotError::InvalidSize {
            path: files.png,
            width,
            height,
        });
    }
    ensure_font()?;
    fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })?;

    let draw_error = |path: &Path, message: String| PlotError::Draw {
        path: path.to_path_buf(),
        message,
    };

    {
        let root = BitMapBackend::new(&files.png, chart.size).into_drawing_area();
        draw(&root, chart).map_err(|e| draw_error(&files.png, e.to_string()))?;
        root.present()
            .map_err(|e| draw_error(&files.png, e.to_string()))?;
    }

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, chart.size).into_drawing_area();
        draw(&root, chart).map_err(|e| draw_error(&files.svg, e.to_string()))?;
        root.present()
            .map_err(|e| draw_error(&files.svg, e.to_string()))?;
    }
    fs::write(&files.svg, svg.as_bytes()).map_err(|source| PlotError::Write {
        path: files.svg.clone(),
        source,
    })?;
    Ok(files)
}

/// The drawing shared by both backends.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (x_range, y_range) = chart.ranges();
    let mut ctx = ChartBuilder::on(root)
        .caption(&chart.title, (FAMILY, 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x_range.clone(), y_range.clone())?;
    // An axis of whole numbers (iterations) is labelled in whole numbers: at most one label per
    // unit, printed without decimals (plotters would print 0.0, 2.0, …).
    let whole_x = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .all(|p| p.0.fract() == 0.0);
    let span = (x_range.end - x_range.start).abs();
    let whole = |x: &f64| format!("{x:.0}");
    let mut mesh = ctx.configure_mesh();
    mesh.x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .light_line_style(RGBColor(236, 236, 236))
        .bold_line_style(RGBColor(200, 200, 200));
    if whole_x {
        mesh.x_labels((span as usize + 1).clamp(2, 10))
            .x_label_formatter(&whole);
    }
    mesh.draw()?;

    for (i, series) in chart.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let points: Vec<(f64, f64)> = series
            .points
            .iter()
            .copied()
            .filter(|&p| finite_point(p))
            .collect();
        let label = if points.is_empty() {
            format!("{} (no data)", series.name)
        } else {
            series.name.clone()
        };
        let dots = chart.marks == Marks::Points || points.len() == 1;
        let annotation = if dots {
            ctx.draw_series(points.iter().map(|&p| Circle::new(p, 2, color.filled())))?
        } else {
            ctx.draw_series(LineSeries::new(points, color.stroke_width(2)))?
        };
        if dots {
            annotation
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        } else {
            annotation.label(label).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
    }

    if let (Some(y), Some(reference)) = (chart.reference_y(), chart.reference.as_ref()) {
        ctx.draw_series(DashedLineSeries::new(
            [(x_range.start, y), (x_range.end, y)],
            8,
            5,
            BLACK.stroke_width(1),
        ))?
        .label(reference.label.as_str())
        .legend(|(x, y)| {
            plotters::element::DashedPathElement::new(
                [(x, y), (x + 20, y)],
                6,
                3,
                BLACK.stroke_width(1),
            )
        });
    }

    if !chart.has_data() {
        let centre = (
            (x_range.start + x_range.end) / 2.0,
            (y_range.start + y_range.end) / 2.0,
        );
        let grey = RGBColor(110, 110, 110);
        let style = TextStyle::from((FAMILY, 20).into_font())
            .color(&grey)
            .pos(Pos::new(HPos::Center, VPos::Center));
        ctx.draw_series(std::iter::once(Text::new("no data", centre, style)))?;
    }

    if chart.legend_entries() > 0 {
        ctx.configure_series_labels()
            .position(chart.legend.to_plotters())
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FAMILY, 14))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            use std::sync::atomic::{AtomicU64, Ordering};
            static COUNTER: AtomicU64 = AtomicU64::new(0);
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let dir =
                std::env::temp_dir().join(format!("quadsim-plot-{tag}-{}-{n}", std::process::id()));
            let _ = fs::remove_dir_all(&dir);
            Self(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    /// Width and height from a PNG's signature and IHDR chunk.
    fn png_size(bytes: &[u8]) -> (u32, u32) {
        assert!(bytes.len() > 24, "PNG too short");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR", "first chunk is IHDR");
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        (be(&bytes[16..20]), be(&bytes[20..24]))
    }

    fn training_curves() -> Vec<Series> {
        let curve = |name: &str, slope: f64, offset: f64| {
            Series::new(
                name,
                (0..50)
                    .map(|i| {
                        let x = f64::from(i);
                        (x, offset + slope * x + 0.1 * (x * 0.7).sin())
                    })
                    .collect(),
            )
        };
        vec![
            curve("IMU", -0.005, 0.3),
            curve("IMU+Contacts", 0.0, 0.5),
            curve("IMU+Force", 0.02, 0.6),
        ]
    }

    #[test]
    fn line_chart_writes_png_of_default_size_and_svg() {
        let tmp = TempDir::new("line");
        let files = line_chart(
            &tmp.0,
            "fig4",
            "Fig. 4: reward per step during ARS training",
            "iteration",
            "reward per step",
            &training_curves(),
        )
        .expect("line chart");
        assert_eq!(files.png, tmp.0.join("fig4.png"));
        assert_eq!(files.svg, tmp.0.join("fig4.svg"));
        let png = fs::read(&files.png).expect("read png");
        assert_eq!(png_size(&png), DEFAULT_SIZE);
        let svg = fs::read_to_string(&files.svg).expect("read svg");
        assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);
        assert!(svg.contains("width=\"800\"") && svg.contains("height=\"500\""));
        for text in ["IMU+Contacts", "IMU+Force", "reward per step", "iteration"] {
            assert!(svg.contains(text), "svg lacks {text:?}");
        }
        // The iteration axis is labelled in whole numbers.
        let texts: Vec<&str> = svg
            .split("</text>")
            .filter_map(|t| t.rsplit('>').next())
            .map(str::trim)
            .collect();
        assert!(
            texts.contains(&"20"),
            "no whole-number tick label: {texts:?}"
        );
        assert!(
            !texts.contains(&"20.0"),
            "iterations labelled 20.0: {texts:?}"
        );
    }

    #[test]
    fn output_is_byte_deterministic() {
        let a = TempDir::new("det-a");
        let b = TempDir::new("det-b");
        let series = training_curves();
        let first = line_chart(&a.0, "c", "t", "x", "y", &series).expect("first");
        let again = line_chart(&a.0, "c", "t", "x", "y", &series).expect("again");
        let other = line_chart(&b.0, "c", "t", "x", "y", &series).expect("other dir");
        let read = |p: &Path| fs::read(p).expect("read");
        let svg = read(&first.svg);
        assert_eq!(svg, read(&again.svg));
        assert_eq!(svg, read(&other.svg));
        assert_eq!(read(&first.png), read(&other.png));
    }

    #[test]
    fn sorted_chart_with_points_reference_and_custom_size() {
        let tmp = TempDir::new("sorted");
        let samples = vec![
            SortedSeries::new("IMU", vec![100.0, 3.0, f64::NAN, 45.0, 1.0, 100.0]),
            SortedSeries::new("IMU+Force", vec![12.0, 100.0, 80.0, f64::INFINITY]),
        ];
        let options = SortedOptions {
            marks: Marks::Points,
            reference: Some(ReferenceLine::new(100.0, "goal 100 m")),
            size: (640, 400),
            ..SortedOptions::default()
        };
        let files = sorted_chart(
            &tmp.0,
            "fig5a",
            "Fig. 5(A): survival distance",
            "distance (m)",
            &samples,
            &options,
        )
        .expect("sorted chart");
        let png = fs::read(&files.png).expect("read png");
        assert_eq!(png_size(&png), (640, 400));
        let svg = fs::read_to_string(&files.svg).expect("read svg");
        assert!(svg.contains("goal 100 m"));
        assert!(svg.contains("episode (sorted ascending)"));
    }

    #[test]
    fn sorted_series_drops_non_finite_and_ranks_ascending() {
        let s = SortedSeries::new("p", vec![3.0, f64::NAN, -1.0, f64::NEG_INFINITY, 2.0]);
        assert_eq!(
            s.to_series().points,
            vec![(1.0, -1.0), (2.0, 2.0), (3.0, 3.0)]
        );
    }

    #[test]
    fn empty_and_degenerate_charts_do_not_panic() {
        let tmp = TempDir::new("empty");
        let files = line_chart(&tmp.0, "none", "nothing", "x", "y", &[]).expect("no series");
        let svg = fs::read_to_string(&files.svg).expect("read svg");
        assert!(svg.contains("no data"));

        let blank = [
            Series::new("empty", vec![]),
            Series::new("nan", vec![(f64::NAN, 1.0), (0.0, f64::INFINITY)]),
        ];
        let files = line_chart(&tmp.0, "blank", "blank", "x", "y", &blank).expect("blank");
        let svg = fs::read_to_string(&files.svg).expect("read svg");
        assert!(svg.contains("no data"));
        assert!(svg.contains("empty (no data)"));

        let single = [Series::new("one", vec![(2.0, 5.0)])];
        line_chart(&tmp.0, "single", "single", "x", "y", &single).expect("single point");
        let flat = [Series::new("flat", vec![(0.0, 0.0), (1.0, 0.0)])];
        line_chart(&tmp.0, "flat", "flat", "x", "y", &flat).expect("flat line");
    }

    #[test]
    fn axis_ranges_come_from_finite_data_with_margins() {
        let chart = Chart {
            reference: Some(ReferenceLine::new(20.0, "ref")),
            ..Chart::new(
                "t",
                "x",
                "y",
                vec![Series::new(
                    "s",
                    vec![
                        (0.0, 0.0),
                        (10.0, 10.0),
                        (f64::NAN, 1e9),
                        (5.0, f64::INFINITY),
                    ],
                )],
            )
        };
        let (x, y) = chart.ranges();
        assert!(
            (x.start - -0.5).abs() < 1e-12 && (x.end - 10.5).abs() < 1e-12,
            "{x:?}"
        );
        // Span 0..20 (the reference counts), 5 % below, 5 % + 2 legend entries × 7 % above.
        assert!(
            (y.start - -1.0).abs() < 1e-12 && (y.end - 23.8).abs() < 1e-12,
            "{y:?}"
        );
        assert_eq!(axis_range(std::iter::empty(), 0.05, 0.05), 0.0..1.0);
        let r = axis_range([100.0, 100.0].into_iter(), 0.0, 0.0);
        assert_eq!(r, 95.0..105.0);
    }

    #[test]
    fn invalid_stem_and_size_are_refused() {
        let tmp = TempDir::new("invalid");
        for stem in ["", "a/b", "..", "a\\b"] {
            let err = line_chart(&tmp.0, stem, "t", "x", "y", &[]).expect_err(stem);
            assert!(matches!(err, PlotError::InvalidStem { .. }), "{err}");
        }
        let chart = Chart {
            size: (0, 10),
            ..Chart::new("t", "x", "y", vec![])
        };
        let err = write_chart(&tmp.0, "zero", &chart).expect_err("zero size");
        assert!(err.to_string().contains("zero.png"), "{err}");
    }

    #[test]
    fn unwritable_directory_error_names_it() {
        let tmp = TempDir::new("unwritable");
        fs::create_dir_all(&tmp.0).expect("mkdir");
        let file = tmp.0.join("a-file");
        fs::write(&file, b"x").expect("write");
        let err = line_chart(&file.join("sub"), "c", "t", "x", "y", &[]).expect_err("not a dir");
        assert!(matches!(err, PlotError::CreateDir { .. }), "{err}");
        assert!(err.to_string().contains("a-file"), "{err}");
    }

    #[test]
    fn font_lookup_reports_paths_tried_and_the_package() {
        let tmp = TempDir::new("font");
        fs::create_dir_all(&tmp.0).expect("mkdir");
        let not_a_font = tmp.0.join("fake.ttf");
        fs::write(&not_a_font, b"definitely not a font file").expect("write");
        let missing = tmp.0.join("missing.ttf");
        let err = locate_font(None, &[missing.clone(), not_a_font.clone()]).expect_err("none");
        let FontError::NotFound { tried } = &err else {
            panic!("unexpected {err:?}");
        };
        assert_eq!(tried.len(), 2);
        let message = err.to_string();
        assert!(message.contains(&*missing.to_string_lossy()), "{message}");
        assert!(
            message.contains(&*not_a_font.to_string_lossy()),
            "{message}"
        );
        assert!(
            message.contains("not a TrueType/OpenType font"),
            "{message}"
        );
        assert!(
            message.contains("apt-get install fonts-dejavu-core"),
            "{message}"
        );
        assert!(message.contains(FONT_ENV), "{message}");

        let err = locate_font(Some(&missing), &[]).expect_err("bad override");
        assert!(matches!(err, FontError::Override { .. }), "{err:?}");
        assert!(err.to_string().contains("QUADSIM_FONT="), "{err}");
    }

    #[test]
    fn font_lookup_accepts_the_first_usable_candidate() {
        let registered = ensure_font().expect("a system font (apt-get install fonts-dejavu-core)");
        let (found, bytes) = locate_font(
            None,
            &[
                PathBuf::from("/nonexistent/font.ttf"),
                registered.to_path_buf(),
            ],
        )
        .expect("found");
        assert_eq!(found, registered);
        assert!(bytes.len() > 1000);
        let (overridden, _) = locate_font(Some(registered), &[]).expect("override");
        assert_eq!(overridden, registered);
    }
}
