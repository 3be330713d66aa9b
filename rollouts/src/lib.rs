//! Rollouts: one episode of a policy over any sim endpoint, and the pools that run batches of
//! them on threads of this process or on sim-server processes over iceoryx2.
//!
//! - [`rollout`]: one episode with the in-process controller over any
//!   [`rollout::SimEndpoint`] (the loop itself is `shared_types::episode::run_episode`).
//! - [`ipc_link`]: the sim in a sim-server process over iceoryx2, as a `SimEndpoint`.
//! - [`runtime`]: the sim and the controller both in other processes (`--via runtime`).
//! - [`pool`]: rollout workers; batches in, outcomes out in task order; in-process threads.
//! - [`ipc_pool`]: rollout workers as sim-server processes, restarted when they die.
//! - [`backend`]: which pool a command runs on.
//! - [`supervise`]: child processes: sibling binaries, death with the parent, stderr tails.
//! - [`janitor`]: removing the shared memory that dead trainers left.
//! - [`trace`]: per-step episode traces and bit-exact replay.
//! - [`container`]: atomic files and the checksummed bincode container (traces, checkpoints).
//! - `fixtures` (feature `fixtures`): synthetic episode results for unit tests.
//! - [`bench`](mod@bench): one batch timed with 1 and 2 workers, IPC and in process.

pub mod backend;
pub mod bench;
pub mod container;
#[cfg(feature = "fixtures")]
pub mod fixtures;
pub mod ipc_link;
pub mod ipc_pool;
pub mod janitor;
pub mod pool;
pub mod rollout;
pub mod rt_replay;
pub mod runtime;
pub mod supervise;
pub mod trace;
