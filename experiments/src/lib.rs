//! vicalib-experiments: scenarios, the Monte-Carlo runner, contrast tables and plots.

pub mod aggregate;
pub mod job;
pub mod plots;
pub mod result;
pub mod runner;
pub mod scenario;
pub mod tables;
