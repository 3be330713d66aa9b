//! The policy's observation spaces (paper §IV).
