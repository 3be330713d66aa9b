//! Training and evaluation of the paper's linear policies.
//!
//! - [`rollout`]: one episode in process, the pure definition every other path must match.

pub mod rollout;
