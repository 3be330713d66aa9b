//! The paper's tables as data, and their Markdown / terminal renderings.
//!
//! - [`SurvivalTable`]: episodes binned by distance, dead / alive counts per bin — Table III
//!   (edges `[5, 90]` m → bins `0-5`, `5-90`, `>90`) and Table IV (edges `[1, 2]` m → `0-1`,
//!   `1-2`, `>2`). Serializes to `{"bins": [{"range": "0-5", "dead": d, "alive": a}, …]}`;
//!   [`SurvivalTable::merge`] sums sharded evaluations.
//! - [`survival_markdown`] / [`survival_text`]: several policies as rows, one dead / alive
//!   column pair per bin, in the layout of the paper's Table III.
//! - [`markdown_table`] / [`text_table`]: any headers and rows, for the GRF tables (Tables I–II)
//!   and "ours vs paper" comparisons.
//!
//! # Binning
//!
//! With edges `e₀ < e₁ < … < eₖ₋₁` there are `k + 1` bins: `d < e₀`, `eᵢ₋₁ ≤ d < eᵢ`, and
//! `d ≥ eₖ₋₁`. **A distance exactly on an edge goes to the upper bin**: with edges `[5, 90]`,
//! 5.0 m counts in `5-90` and 90.0 m in `>90` (so a run stopped at the 100 m goal is always in
//! the last bin). The first bin is labelled `0-e₀` as in the paper but also holds negative
//! distances (a robot that went backwards); `-∞` and `+∞` fall in the first and last bins, NaN is
//! refused.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a table could not be built, merged, read or rendered.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TableError {
    /// The bin edges are empty, not finite, not positive, or not strictly increasing.
    #[error(
        "invalid survival bin edges {edges:?}: need at least one, all finite and > 0, \
         strictly increasing"
    )]
    InvalidEdges {
        /// The rejected edges.
        edges: Vec<f64>,
    },
    /// An episode's distance is NaN (it belongs to no bin).
    #[error("episode {index} has a NaN distance")]
    NanDistance {
        /// Its position in the input.
        index: usize,
    },
    /// Two tables with different bins were combined.
    #[error("survival tables have different bins: {left:?} vs {right:?}")]
    MismatchedBins {
        /// Bin ranges of the table merged into, or of the first rendered row.
        left: Vec<String>,
        /// Bin ranges of the other table.
        right: Vec<String>,
    },
    /// A deserialized bin list does not describe valid edges.
    #[error("invalid survival bin range {range:?} at position {index}: {reason}")]
    InvalidRange {
        /// Position of the bin.
        index: usize,
        /// Its `range` text.
        range: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A count would exceed `u64::MAX`.
    #[error("survival count overflow in bin {range:?}")]
    CountOverflow {
        /// The bin concerned.
        range: String,
    },
    /// A rendering was asked for with no policy rows (the bins would be unknown).
    #[error("no survival rows to render")]
    NoRows,
}

/// One distance bin: its label and its episodes by outcome.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SurvivalBin {
    /// `"0-5"`, `"5-90"`, `">90"` (edges formatted by `f64`'s `Display`, no unit).
    pub range: String,
    /// Episodes that ended by a fall with a distance in this bin.
    pub dead: u64,
    /// Episodes that did not fall (goal reached or time out) with a distance in this bin.
    pub alive: u64,
}

/// Episodes binned by distance travelled, dead / alive counts per bin (Tables III–IV).
///
/// See the [module documentation](self#binning) for the binning rule. The JSON form is
/// `{"bins": [{"range": "0-5", "dead": d, "alive": a}, …]}`; reading it back reconstructs the
/// edges from the range labels (and refuses labels that do not form valid edges).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SurvivalTableRepr", into = "SurvivalTableRepr")]
pub struct SurvivalTable {
    edges: Vec<f64>,
    bins: Vec<SurvivalBin>,
}

/// The serialized shape of a [`SurvivalTable`].
#[derive(Serialize, Deserialize)]
struct SurvivalTableRepr {
    bins: Vec<SurvivalBin>,
}

impl From<SurvivalTable> for SurvivalTableRepr {
    fn from(table: SurvivalTable) -> Self {
        Self { bins: table.bins }
    }
}

impl TryFrom<SurvivalTableRepr> for SurvivalTable {
    type Error = TableError;

    fn try_from(repr: SurvivalTableRepr) -> Result<Self, TableError> {
        let n = repr.bins.len();
        let invalid = |index: usize, range: &str, reason: &str| TableError::InvalidRange {
            index,
            range: range.to_string(),
            reason: reason.to_string(),
        };
        if n < 2 {
            return Err(invalid(0, "", "need at least two bins"));
        }
        let parse = |index: usize, range: &str, text: &str| {
            text.parse::<f64>()
                .map_err(|_| invalid(index, range, "edge is not a number"))
        };
        let mut edges = Vec::with_capacity(n - 1);
        for (index, bin) in repr.bins.iter().enumerate() {
            let range = bin.range.as_str();
            if index + 1 == n {
                let lower = range
                    .strip_prefix('>')
                    .ok_or_else(|| invalid(index, range, "last bin must read \">edge\""))?;
                let lower = parse(index, range, lower)?;
                if edges.last() != Some(&lower) {
                    return Err(invalid(index, range, "does not continue the previous bin"));
                }
            } else {
                let (lower, upper) = range
                    .split_once('-')
                    .ok_or_else(|| invalid(index, range, "bin must read \"lower-upper\""))?;
                let lower = parse(index, range, lower)?;
                let expected_lower = edges.last().copied().unwrap_or(0.0);
                if lower != expected_lower {
                    return Err(invalid(index, range, "does not continue the previous bin"));
                }
                edges.push(parse(index, range, upper)?);
            }
        }
        let mut table = Self::new(&edges)?;
        if table.ranges()
            != repr
                .bins
                .iter()
                .map(|b| b.range.as_str())
                .collect::<Vec<_>>()
        {
            return Err(invalid(
                0,
                &repr.bins[0].range,
                "labels are not in canonical form",
            ));
        }
        for (bin, read) in table.bins.iter_mut().zip(repr.bins) {
            bin.dead = read.dead;
            bin.alive = read.alive;
        }
        Ok(table)
    }
}

impl SurvivalTable {
    /// An empty table (all counts zero) with the given bin edges (m).
    ///
    /// Edges must be finite, positive and strictly increasing, at least one:
    /// `[5.0, 90.0]` gives the bins `0-5`, `5-90`, `>90`.
    pub fn new(edges: &[f64]) -> Result<Self, TableError> {
        let valid = !edges.is_empty()
            && edges.iter().all(|e| e.is_finite() && *e > 0.0)
            && edges.windows(2).all(|w| w[0] < w[1]);
        if !valid {
            return Err(TableError::InvalidEdges {
                edges: edges.to_vec(),
            });
        }
        let mut bins = Vec::with_capacity(edges.len() + 1);
        let mut lower = 0.0;
        for &upper in edges {
            bins.push(SurvivalBin {
                range: format!("{lower}-{upper}"),
                dead: 0,
                alive: 0,
            });
            lower = upper;
        }
        bins.push(SurvivalBin {
            range: format!(">{lower}"),
            dead: 0,
            alive: 0,
        });
        Ok(Self {
            edges: edges.to_vec(),
            bins,
        })
    }

    /// The table of `episodes`, each `(distance_m, alive)`, binned by `edges` (see [`new`]).
    ///
    /// [`new`]: SurvivalTable::new
    pub fn survival(episodes: &[(f64, bool)], edges: &[f64]) -> Result<Self, TableError> {
        let mut table = Self::new(edges)?;
        for (index, &(distance, alive)) in episodes.iter().enumerate() {
            if distance.is_nan() {
                return Err(TableError::NanDistance { index });
            }
            table.count(distance, alive)?;
        }
        Ok(table)
    }

    /// Adds one episode; refuses a NaN distance (reported as index 0).
    pub fn record(&mut self, distance_m: f64, alive: bool) -> Result<(), TableError> {
        if distance_m.is_nan() {
            return Err(TableError::NanDistance { index: 0 });
        }
        self.count(distance_m, alive)
    }

    /// Counts a non-NaN distance in its bin (on an edge → the upper bin).
    fn count(&mut self, distance_m: f64, alive: bool) -> Result<(), TableError> {
        let index = self.bin_index(distance_m);
        let bin = &mut self.bins[index];
        let slot = if alive { &mut bin.alive } else { &mut bin.dead };
        *slot = slot
            .checked_add(1)
            .ok_or_else(|| TableError::CountOverflow {
                range: bin.range.clone(),
            })?;
        Ok(())
    }

    /// The bin of a non-NaN distance: the number of edges at or below it.
    pub fn bin_index(&self, distance_m: f64) -> usize {
        self.edges.partition_point(|&e| e <= distance_m)
    }

    /// The bin edges (m).
    pub fn edges(&self) -> &[f64] {
        &self.edges
    }

    /// The bins, lowest distance first.
    pub fn bins(&self) -> &[SurvivalBin] {
        &self.bins
    }

    /// The bins' range labels, lowest distance first.
    pub fn ranges(&self) -> Vec<&str> {
        self.bins.iter().map(|b| b.range.as_str()).collect()
    }

    /// Number of episodes counted (dead + alive over all bins).
    pub fn total(&self) -> u64 {
        self.dead() + self.alive()
    }

    /// Number of episodes that fell.
    pub fn dead(&self) -> u64 {
        self.bins.iter().map(|b| b.dead).sum()
    }

    /// Number of episodes that did not fall.
    pub fn alive(&self) -> u64 {
        self.bins.iter().map(|b| b.alive).sum()
    }

    /// Adds `other`'s counts to this table (sharded evaluations of one experiment).
    ///
    /// Refuses, leaving `self` unchanged, when the bins differ or a count would overflow.
    pub fn merge(&mut self, other: &SurvivalTable) -> Result<(), TableError> {
        if self.edges != other.edges {
            return Err(TableError::MismatchedBins {
                left: self.ranges().iter().map(|r| r.to_string()).collect(),
                right: other.ranges().iter().map(|r| r.to_string()).collect(),
            });
        }
        let mut merged = self.bins.clone();
        for (bin, add) in merged.iter_mut().zip(&other.bins) {
            let overflow = || TableError::CountOverflow {
                range: bin.range.clone(),
            };
            let dead = bin.dead.checked_add(add.dead).ok_or_else(overflow)?;
            let alive = bin.alive.checked_add(add.alive).ok_or_else(overflow)?;
            bin.dead = dead;
            bin.alive = alive;
        }
        self.bins = merged;
        Ok(())
    }

    /// The paper's column heading of each bin: `"0 to 5 m"`, `"5 to 90 m"`, `">90 m"` (no
    /// unit suffix if `unit` is empty).
    pub fn headings(&self, unit: &str) -> Vec<String> {
        let suffix = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        let mut lower = 0.0;
        let mut out = Vec::with_capacity(self.bins.len());
        for &upper in &self.edges {
            out.push(format!("{lower} to {upper}{suffix}"));
            lower = upper;
        }
        out.push(format!(">{lower}{suffix}"));
        out
    }
}

/// Checks that all rows share the first row's bins and returns that first table.
fn common_bins<'a>(rows: &[(&str, &'a SurvivalTable)]) -> Result<&'a SurvivalTable, TableError> {
    let (_, first) = rows.first().ok_or(TableError::NoRows)?;
    for (_, table) in &rows[1..] {
        if table.edges != first.edges {
            return Err(TableError::MismatchedBins {
                left: first.ranges().iter().map(|r| r.to_string()).collect(),
                right: table.ranges().iter().map(|r| r.to_string()).collect(),
            });
        }
    }
    Ok(first)
}

/// A policies × bins survival table in the paper's Markdown layout (Table III):
///
/// ```text
/// | Distance | 0 to 5 m | | 5 to 90 m | | >90 m | |
/// |---|---|---|---|---|---|---|
/// | Policy | *dead* | *alive* | *dead* | *alive* | *dead* | *alive* |
/// | IMU | 352 | 15 | 276 | 9 | 0 | 348 |
/// ```
///
/// `rows` are `(policy, table)`; all tables must have the same bins, and there must be one.
pub fn survival_markdown(
    rows: &[(&str, &SurvivalTable)],
    unit: &str,
) -> Result<String, TableError> {
    let first = common_bins(rows)?;
    let mut headers = vec!["Distance".to_string()];
    for heading in first.headings(unit) {
        headers.push(heading);
        headers.push(String::new());
    }
    let mut body = Vec::with_capacity(rows.len() + 1);
    let mut sub = vec!["Policy".to_string()];
    for _ in first.bins() {
        sub.push("*dead*".to_string());
        sub.push("*alive*".to_string());
    }
    body.push(sub);
    for (policy, table) in rows {
        let mut row = vec![policy.to_string()];
        for bin in table.bins() {
            row.push(bin.dead.to_string());
            row.push(bin.alive.to_string());
        }
        body.push(row);
    }
    Ok(markdown_table(&headers, &body))
}

/// The same table for a terminal, with aligned columns (counts right-aligned):
///
/// ```text
/// Policy    | 0 to 5 m    | 5 to 90 m   | >90 m
///           | dead  alive | dead  alive | dead  alive
/// ----------+-------------+-------------+-------------
/// IMU       |  352     15 |  276      9 |    0    348
/// ```
///
/// Lines end with `\n` and carry no trailing spaces.
pub fn survival_text(rows: &[(&str, &SurvivalTable)], unit: &str) -> Result<String, TableError> {
    let first = common_bins(rows)?;
    let headings = first.headings(unit);
    let width = |s: &str| s.chars().count();
    let policy_w = rows
        .iter()
        .map(|(p, _)| width(p))
        .chain([width("Policy")])
        .max()
        .unwrap_or(0);
    // Per bin: (dead column width, alive column width); the pair plus its 2-space gap must
    // fit the heading.
    let columns: Vec<(usize, usize)> = headings
        .iter()
        .enumerate()
        .map(|(i, heading)| {
            let dead_w = rows
                .iter()
                .map(|(_, t)| t.bins[i].dead.to_string().len())
                .chain([width("dead")])
                .max()
                .unwrap_or(0);
            let alive_w = rows
                .iter()
                .map(|(_, t)| t.bins[i].alive.to_string().len())
                .chain([width("alive")])
                .max()
                .unwrap_or(0);
            let alive_w = alive_w.max(width(heading).saturating_sub(dead_w + 2));
            (dead_w, alive_w)
        })
        .collect();

    let mut lines: Vec<String> = Vec::with_capacity(rows.len() + 3);
    let mut line = pad_right("Policy", policy_w);
    for (heading, (dead_w, alive_w)) in headings.iter().zip(&columns) {
        line.push_str(" | ");
        line.push_str(&pad_right(heading, dead_w + 2 + alive_w));
    }
    lines.push(line);
    let mut line = " ".repeat(policy_w);
    for (dead_w, alive_w) in &columns {
        let _ = write!(line, " | {:>dead_w$}  {:>alive_w$}", "dead", "alive");
    }
    lines.push(line);
    let mut line = "-".repeat(policy_w + 1);
    for (dead_w, alive_w) in &columns {
        line.push('+');
        line.push_str(&"-".repeat(dead_w + alive_w + 4));
    }
    lines.push(line);
    for (policy, table) in rows {
        let mut line = pad_right(policy, policy_w);
        for (bin, (dead_w, alive_w)) in table.bins().iter().zip(&columns) {
            let _ = write!(line, " | {:>dead_w$}  {:>alive_w$}", bin.dead, bin.alive);
        }
        lines.push(line);
    }
    Ok(finish_lines(lines))
}

/// A GitHub-flavoured Markdown table: a header row, a `|---|` rule, then the rows, columns
/// padded to their widest cell (rendered by `comfy-table`).
///
/// Rows may have fewer cells than there are headers (e.g. a "Resultant" row spanning the
/// table, as in Tables I–II); every line is padded with empty cells to the widest of the
/// headers and rows. `|` in a cell is escaped as `\|`, line breaks become spaces.
pub fn markdown_table<H: AsRef<str>, C: AsRef<str>>(headers: &[H], rows: &[Vec<C>]) -> String {
    let escape = |cell: &str| cell.replace('|', "\\|").replace(['\r', '\n'], " ");
    let mut t = new_table(comfy_table::presets::ASCII_MARKDOWN, headers, rows, escape);
    for column in t.column_iter_mut() {
        column.set_padding((1, 1));
    }
    render(&mut t)
}

/// A plain-text table for a terminal: columns separated by ` | `, a `-+-` rule under the
/// header, the first column left-aligned and the others right-aligned (numbers line up);
/// rendered by `comfy-table`.
///
/// Short rows are padded with empty cells as in [`markdown_table`]; widths count characters,
/// not bytes (`°`, `θ` are one column). Lines end with `\n` and carry no trailing spaces.
pub fn text_table<H: AsRef<str>, C: AsRef<str>>(headers: &[H], rows: &[Vec<C>]) -> String {
    // Only the header rule and the inner vertical lines: `-` with `+` where they cross, `|`.
    const RULED: &str = "     -+ |          ";
    let mut t = new_table(RULED, headers, rows, str::to_string);
    let last = t.column_count().saturating_sub(1);
    for (i, column) in t.column_iter_mut().enumerate() {
        column.set_padding((u16::from(i > 0), u16::from(i < last)));
        if i > 0 {
            column.set_cell_alignment(comfy_table::CellAlignment::Right);
        }
    }
    render(&mut t)
}

/// A table of `headers` and `rows` (cells through `cell`) in the style `preset`, never
/// wrapped, whatever the terminal.
fn new_table<H: AsRef<str>, C: AsRef<str>>(
    preset: &str,
    headers: &[H],
    rows: &[Vec<C>],
    cell: impl Fn(&str) -> String,
) -> comfy_table::Table {
    let columns = rows
        .iter()
        .map(Vec::len)
        .chain([headers.len()])
        .max()
        .unwrap_or(0);
    let padded = |cells: Vec<String>| {
        let mut cells = cells;
        cells.resize(columns, String::new());
        cells
    };
    let mut t = comfy_table::Table::new();
    t.load_preset(preset)
        .set_content_arrangement(comfy_table::ContentArrangement::Disabled)
        .set_header(padded(headers.iter().map(|h| cell(h.as_ref())).collect()));
    for row in rows {
        t.add_row(padded(row.iter().map(|c| cell(c.as_ref())).collect()));
    }
    t
}

/// The table's lines, each ended by `\n`, trailing spaces trimmed; nothing for a table
/// without columns.
fn render(t: &mut comfy_table::Table) -> String {
    if t.column_count() == 0 {
        return String::new();
    }
    let lines: Vec<String> = t.lines().collect();
    finish_lines(lines)
}

/// `text` followed by spaces up to `width` characters.
fn pad_right(text: &str, width: usize) -> String {
    let n = text.chars().count();
    format!("{text}{}", " ".repeat(width.saturating_sub(n)))
}

/// Joins lines with `\n` (each terminated), trailing spaces trimmed.
fn finish_lines(lines: Vec<String>) -> String {
    let mut out = String::new();
    for line in lines {
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// Table III's IMU row as episodes: (dead, alive) per bin 0-5, 5-90, >90.
    fn episodes(counts: [(usize, usize); 3]) -> Vec<(f64, bool)> {
        let distances = [2.0, 40.0, 100.0];
        let mut out = Vec::new();
        for (d, (dead, alive)) in distances.iter().zip(counts) {
            out.extend(std::iter::repeat_n((*d, false), dead));
            out.extend(std::iter::repeat_n((*d, true), alive));
        }
        out
    }

    #[test]
    fn bins_are_labelled_from_edges() {
        let t3 = SurvivalTable::new(&[5.0, 90.0]).expect("table III");
        assert_eq!(t3.ranges(), ["0-5", "5-90", ">90"]);
        let t4 = SurvivalTable::new(&[1.0, 2.0]).expect("table IV");
        assert_eq!(t4.ranges(), ["0-1", "1-2", ">2"]);
        let fractional = SurvivalTable::new(&[0.5, 2.25]).expect("fractional");
        assert_eq!(fractional.ranges(), ["0-0.5", "0.5-2.25", ">2.25"]);
        assert_eq!(t3.headings("m"), ["0 to 5 m", "5 to 90 m", ">90 m"]);
        assert_eq!(t4.headings(""), ["0 to 1", "1 to 2", ">2"]);
    }

    #[test]
    fn distance_on_an_edge_goes_to_the_upper_bin() {
        let t = SurvivalTable::survival(
            &[
                (5.0, false),
                (90.0, true),
                (4.999, false),
                (89.999, true),
                (-3.0, false),
                (0.0, false),
                (f64::NEG_INFINITY, false),
                (f64::INFINITY, true),
            ],
            &[5.0, 90.0],
        )
        .expect("table");
        let counts: Vec<(u64, u64)> = t.bins().iter().map(|b| (b.dead, b.alive)).collect();
        assert_eq!(counts, [(4, 0), (1, 1), (0, 2)]);
        assert_eq!(t.bin_index(5.0), 1);
        assert_eq!(t.bin_index(90.0), 2);
        assert_eq!(t.bin_index(4.999_999), 0);
    }

    #[test]
    fn total_equals_episode_count() {
        let eps = episodes([(352, 15), (276, 9), (0, 348)]);
        let t = SurvivalTable::survival(&eps, &[5.0, 90.0]).expect("table");
        assert_eq!(t.total(), eps.len() as u64);
        assert_eq!(t.total(), 1000);
        assert_eq!((t.dead(), t.alive()), (628, 372));
        let empty = SurvivalTable::survival(&[], &[1.0, 2.0]).expect("empty");
        assert_eq!(empty.total(), 0);
    }

    #[test]
    fn invalid_edges_and_nan_are_refused() {
        for edges in [
            &[][..],
            &[0.0, 5.0],
            &[5.0, 5.0],
            &[90.0, 5.0],
            &[-1.0],
            &[f64::NAN],
            &[f64::INFINITY],
        ] {
            let err = SurvivalTable::new(edges).expect_err("invalid edges");
            assert!(matches!(err, TableError::InvalidEdges { .. }), "{err}");
        }
        let err =
            SurvivalTable::survival(&[(1.0, true), (f64::NAN, false)], &[5.0]).expect_err("nan");
        assert_eq!(err, TableError::NanDistance { index: 1 });
        let mut t = SurvivalTable::new(&[5.0]).expect("table");
        assert!(t.record(f64::NAN, true).is_err());
        t.record(7.0, true).expect("record");
        assert_eq!(t.bins()[1].alive, 1);
    }

    #[test]
    fn merge_sums_counts_and_refuses_other_bins() {
        let a_eps = episodes([(3, 1), (2, 0), (0, 4)]);
        let b_eps = episodes([(1, 0), (5, 2), (0, 7)]);
        let mut a = SurvivalTable::survival(&a_eps, &[5.0, 90.0]).expect("a");
        let b = SurvivalTable::survival(&b_eps, &[5.0, 90.0]).expect("b");
        a.merge(&b).expect("merge");
        let all: Vec<(f64, bool)> = a_eps.iter().chain(&b_eps).copied().collect();
        assert_eq!(a, SurvivalTable::survival(&all, &[5.0, 90.0]).expect("all"));
        assert_eq!(a.total(), 25);

        let other = SurvivalTable::new(&[1.0, 2.0]).expect("other");
        let before = a.clone();
        let err = a.merge(&other).expect_err("mismatch");
        assert!(matches!(err, TableError::MismatchedBins { .. }), "{err}");
        assert!(err.to_string().contains("5-90") && err.to_string().contains("1-2"));
        assert_eq!(a, before);
    }

    #[test]
    fn json_has_exactly_the_bins_shape_and_round_trips() {
        let t = SurvivalTable::survival(&episodes([(2, 1), (0, 3), (0, 4)]), &[5.0, 90.0])
            .expect("table");
        let value = serde_json::to_value(&t).expect("serialize");
        assert_eq!(
            value,
            json!({"bins": [
                {"range": "0-5", "dead": 2, "alive": 1},
                {"range": "5-90", "dead": 0, "alive": 3},
                {"range": ">90", "dead": 0, "alive": 4},
            ]})
        );
        let back: SurvivalTable = serde_json::from_value(value).expect("deserialize");
        assert_eq!(back, t);
        assert_eq!(back.edges(), [5.0, 90.0]);

        // The caller's wrapper fields are tolerated when reading the table back.
        let wrapped = json!({"experiment": "slope", "episodes": 0, "bins": [
            {"range": "0-0.5", "dead": 0, "alive": 0},
            {"range": ">0.5", "dead": 0, "alive": 0},
        ]});
        let read: SurvivalTable = serde_json::from_value(wrapped).expect("wrapped");
        assert_eq!(read.edges(), [0.5]);

        for bad in [
            json!({"bins": [{"range": "0-5", "dead": 0, "alive": 0}]}),
            json!({"bins": [{"range": "1-5", "dead": 0, "alive": 0},
                            {"range": ">5", "dead": 0, "alive": 0}]}),
            json!({"bins": [{"range": "0-5", "dead": 0, "alive": 0},
                            {"range": ">6", "dead": 0, "alive": 0}]}),
            json!({"bins": [{"range": "0-5.0", "dead": 0, "alive": 0},
                            {"range": ">5.0", "dead": 0, "alive": 0}]}),
            json!({"bins": [{"range": "0-x", "dead": 0, "alive": 0},
                            {"range": ">x", "dead": 0, "alive": 0}]}),
        ] {
            assert!(
                serde_json::from_value::<SurvivalTable>(bad.clone()).is_err(),
                "accepted {bad}"
            );
        }
    }

    fn paper_table_iii() -> Vec<(&'static str, SurvivalTable)> {
        [
            ("IMU", [(352, 15), (276, 9), (0, 348)]),
            ("IMU+Force", [(194, 66), (207, 123), (0, 410)]),
            ("IMU+C", [(281, 18), (199, 12), (0, 490)]),
        ]
        .into_iter()
        .map(|(p, c)| {
            (
                p,
                SurvivalTable::survival(&episodes(c), &[5.0, 90.0]).expect("table"),
            )
        })
        .collect()
    }

    #[test]
    fn survival_markdown_matches_the_paper_layout() {
        let tables = paper_table_iii();
        let rows: Vec<(&str, &SurvivalTable)> = tables.iter().map(|(p, t)| (*p, t)).collect();
        let md = survival_markdown(&rows, "m").expect("markdown");
        let expected = "\
| Distance  | 0 to 5 m |         | 5 to 90 m |         | >90 m  |         |
|-----------|----------|---------|-----------|---------|--------|---------|
| Policy    | *dead*   | *alive* | *dead*    | *alive* | *dead* | *alive* |
| IMU       | 352      | 15      | 276       | 9       | 0      | 348     |
| IMU+Force | 194      | 66      | 207       | 123     | 0      | 410     |
| IMU+C     | 281      | 18      | 199       | 12      | 0      | 490     |
";
        assert_eq!(md, expected);
    }

    #[test]
    fn survival_text_is_aligned() {
        let tables = paper_table_iii();
        let rows: Vec<(&str, &SurvivalTable)> = tables.iter().map(|(p, t)| (*p, t)).collect();
        let text = survival_text(&rows, "m").expect("text");
        let expected = "\
Policy    | 0 to 5 m    | 5 to 90 m   | >90 m
          | dead  alive | dead  alive | dead  alive
----------+-------------+-------------+-------------
IMU       |  352     15 |  276      9 |    0    348
IMU+Force |  194     66 |  207    123 |    0    410
IMU+C     |  281     18 |  199     12 |    0    490
";
        assert_eq!(text, expected);
    }

    #[test]
    fn survival_renderings_refuse_mixed_bins_and_no_rows() {
        let a = SurvivalTable::new(&[5.0, 90.0]).expect("a");
        let b = SurvivalTable::new(&[1.0, 2.0]).expect("b");
        let rows = [("a", &a), ("b", &b)];
        assert!(matches!(
            survival_markdown(&rows, "m"),
            Err(TableError::MismatchedBins { .. })
        ));
        assert!(matches!(
            survival_text(&rows, "m"),
            Err(TableError::MismatchedBins { .. })
        ));
        assert_eq!(survival_markdown(&[], "m"), Err(TableError::NoRows));
        assert_eq!(survival_text(&[], "m"), Err(TableError::NoRows));
    }

    #[test]
    fn markdown_table_pads_short_rows_and_escapes_pipes() {
        let headers = ["Foot", "f_x", "f_y", "f_z"];
        let rows = vec![
            vec!["FL", "2.461", "2.004", "6.075"],
            vec!["Resultant F = 29.611 N; θ = 0.007°"],
            vec!["a|b", "line\nbreak"],
        ];
        let md = markdown_table(&headers, &rows);
        let expected = "\
| Foot                               | f_x        | f_y   | f_z   |
|------------------------------------|------------|-------|-------|
| FL                                 | 2.461      | 2.004 | 6.075 |
| Resultant F = 29.611 N; θ = 0.007° |            |       |       |
| a\\|b                               | line break |       |       |
";
        assert_eq!(md, expected);
        assert_eq!(
            markdown_table::<&str, &str>(&[], &[]),
            "",
            "no columns, no table"
        );
        assert_eq!(text_table::<&str, &str>(&[], &[]), "");
    }

    #[test]
    fn text_table_aligns_by_characters() {
        let headers = ["quantity", "ours", "paper"];
        let rows = vec![
            vec![
                "θ flat (°)".to_string(),
                "0.01".to_string(),
                "0.007".to_string(),
            ],
            vec![
                "F (N)".to_string(),
                "13.49".to_string(),
                "29.611".to_string(),
            ],
        ];
        let text = text_table(&headers, &rows);
        let expected = "\
quantity   |  ours |  paper
-----------+-------+-------
θ flat (°) |  0.01 |  0.007
F (N)      | 13.49 | 29.611
";
        assert_eq!(text, expected);
    }
}
