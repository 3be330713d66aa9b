//! quadsim for Python: the Gymnasium environment's Rust side.
//!
//! - [`env`]: one in-process sim and the controller's gait and IK, stepped with actions from
//!   outside, with `trainer rollout --via inproc`'s semantics and bits.
//! - [`vector`]: N of them stepped together by long-lived threads.
//! - [`view`]: pictures of an env's current step (`render_mode="rgb_array"`).
//! - [`bench`](mod@bench): the Rust in-process baseline of the Python benchmark.
//! - [`remote`]: ARS training with the rollouts run by workers elsewhere (`quadsim.ray_ars`'s
//!   Ray actors), with `trainer train`'s update code and θ bits.
//! - `bindings` (feature `python`): the PyO3 extension module `quadsim._quadsim`; the
//!   Gymnasium classes around it are Python (`python/py/quadsim/`).
//!
//! Without the `python` feature this crate is plain Rust (no interpreter, no libpython), so
//! `cargo test --workspace` and clippy build and test it like any other member; maturin builds
//! the extension with the feature on (see `pyproject.toml`).

pub mod bench;
pub mod env;
pub mod remote;
pub mod vector;
pub mod view;

#[cfg(feature = "python")]
mod bindings;
