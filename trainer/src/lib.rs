//! Training and evaluation of the paper's linear policies.
//!
//! - [`rollout`]: one episode in process, the pure definition every other path must match.
//! - [`ars`]: Augmented Random Search V2-t: noise, update, normalizer merge, seeds.
//! - [`pool`]: rollout workers; batches in, outcomes out in task order.
//! - [`ipc`]: rollouts over iceoryx2 with sim-server processes as workers.
//! - [`train`]: the training run: iterations, run folder, checkpoints, resume.
//! - [`checkpoint`]: atomic files and the checksummed bincode container.
//! - [`trace`]: per-step episode traces and bit-exact replay.
//! - [`eval`]: the paper's evaluations, sharding and merging.
//! - [`table`]: the paper's tables as data, Markdown and terminal text.
//! - [`plot`]: figures as PNG and SVG.
//! - [`report`]: evaluation output and `report.md`.

pub mod ars;
pub mod checkpoint;
pub mod eval;
pub mod ipc;
pub mod lock;
pub mod plot;
pub mod pool;
pub mod report;
pub mod rollout;
pub mod table;
pub mod trace;
pub mod train;
