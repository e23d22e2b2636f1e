//! vicalib-experiments: scenarios, the Monte-Carlo runner, contrast tables and plots.

pub mod aggregate;
pub mod consistency;
pub mod job;
pub mod monitor;
pub mod monitor_protection;
pub mod monitor_random_flags;
pub mod pipeline;
pub mod plots;
pub mod prediction;
pub mod result;
pub mod runner;
pub mod scenario;
pub mod study;
pub mod tables;
