//! Augmented Random Search (paper §IV) over a rollout backend.
//!
//! - [`search`]: ARS V2-t: noise, update, normalizer merge, seeds.
//! - [`train`]: the training run: iterations, run folder, checkpoints, resume.
//! - [`checkpoint`]: the training checkpoint's container kind.
//! - [`lock`]: one training run per folder.

pub mod checkpoint;
pub mod lock;
pub mod search;
pub mod train;
