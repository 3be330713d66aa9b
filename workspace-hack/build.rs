//! Cargo builds a package's build-dependencies only when it has a build script; this one lets
//! the `[build-dependencies]` table set features of the host-side (build script, proc macro)
//! copies of the shared crates.
fn main() {}
