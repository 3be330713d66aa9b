//! No code: see `Cargo.toml`. This crate exists for its dependency table, which turns on in
//! every workspace build the features the Rerun SDK turns on in shared dependencies.
