//! The `#[repr(C)]` samples exchanged over shared memory.
