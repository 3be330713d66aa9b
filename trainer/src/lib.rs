//! Training and evaluation of the paper's linear policies.
//!
//! - [`rollout`]: one episode with the in-process controller over any
//!   [`rollout::SimEndpoint`] (the loop itself is `shared_types::episode::run_episode`).
//! - [`ipc_link`]: the sim in a sim-server process over iceoryx2, as a `SimEndpoint`.
//! - [`runtime`]: the sim and the controller both in other processes (`--via runtime`).
//! - [`ars`]: Augmented Random Search V2-t: noise, update, normalizer merge, seeds.
//! - [`pool`]: rollout workers; batches in, outcomes out in task order; in-process threads.
//! - [`ipc_pool`]: rollout workers as sim-server processes, restarted when they die.
//! - [`backend`]: which pool a command runs on.
//! - [`supervise`]: child processes: sibling binaries, death with the parent, stderr tails.
//! - [`janitor`]: removing the shared memory that dead trainers left.
//! - [`train`]: the training run: iterations, run folder, checkpoints, resume.
//! - [`checkpoint`]: atomic files and the checksummed bincode container.
//! - [`trace`]: per-step episode traces and bit-exact replay.
//! - [`recording`]: Rerun recordings of a trace (`--rerun FILE.rrd`; writing needs feature `rerun`).
//! - [`eval`]: the paper's evaluations, sharding and merging.
//! - [`table`]: the paper's tables as data, Markdown and terminal text.
//! - [`plot`]: figures as PNG and SVG.
//! - [`report`]: evaluation output and `report.md`.
//! - [`reproduce`]: the whole paper: three trainings, every evaluation, `report.md`.
//! - [`bench`](mod@bench): one ARS iteration timed with 1 and 2 workers, IPC and in process.
//! - [`progress`]: progress bars and lines for long batches.

pub mod ars;
pub mod backend;
pub mod bench;
pub mod checkpoint;
pub mod eval;
pub mod ipc_link;
pub mod ipc_pool;
pub mod janitor;
pub mod lock;
pub mod plot;
pub mod pool;
pub mod progress;
pub mod recording;
pub mod report;
pub mod reproduce;
pub mod rollout;
pub mod runtime;
pub mod supervise;
pub mod table;
#[cfg(test)]
mod test_support;
pub mod trace;
pub mod train;
