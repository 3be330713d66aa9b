//! The subcommands, one module each: the arguments and a thin body over the library.

pub mod bench;
pub mod eval;
pub mod export;
pub mod merge;
pub mod plot_timing;
pub mod replay;
pub mod reproduce;
pub mod rollout;
pub mod study;
pub mod train;
