//! Degenerate-motion monitor (issue #8).

pub mod information;
pub mod two_stage;
