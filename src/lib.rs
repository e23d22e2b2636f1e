//! vicalib: online spatial and temporal calibration of aided INS, and its degenerate motions.
//!
//! This facade re-exports the workspace crates; the `vicalib` binary is its command line.

pub use vicalib_experiments as experiments;
pub use vicalib_filter as filter;
pub use vicalib_shared as shared;
pub use vicalib_smoother as smoother;
