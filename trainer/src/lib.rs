//! Training and evaluation of the paper's linear policies.
//!
//! - [`rollout`]: one episode in process, the pure definition every other path must match.
//! - [`plot`]: the paper's figures (training curves, sorted survival, roll/pitch traces) as PNG
//!   and SVG.
//! - [`table`]: the paper's tables (survival bins, GRF and comparison tables) as data, Markdown
//!   and terminal text.

pub mod plot;
pub mod rollout;
pub mod table;
