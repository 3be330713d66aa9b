//! The paper's evaluations (§V) and what is made of them.
//!
//! - [`eval`]: the paper's evaluations, sharding and merging.
//! - [`table`]: the paper's tables as data, Markdown and terminal text.
//! - [`plot`]: figures as PNG and SVG.
//! - [`report`]: evaluation output and `report.md`.
//! - [`reproduce`]: the whole paper: three trainings, every evaluation, `report.md`.
//! - [`study`]: the multi-seed study of `docs/study/PLAN.md`, run in resumable pieces.
//! - [`recording`]: Rerun recordings of a trace (`--rerun FILE.rrd`; writing needs feature `rerun`).
//! - [`progress`]: progress bars and lines for long batches.

pub mod eval;
pub mod plot;
pub mod progress;
pub mod recording;
pub mod report;
pub mod reproduce;
pub mod stats;
pub mod study;
pub mod table;
#[cfg(test)]
mod test_support;
