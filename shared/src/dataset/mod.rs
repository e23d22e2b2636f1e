//! The dataset directory of INTERFACE.md: the in-memory [`Dataset`], its writer and validating readers.
//!
//! The simulator produces a [`Dataset`]; `run` reads one from disk; estimators consume it in memory.

mod types;

pub use types::*;
