//! vicalib-smoother: a Gauss-Newton (Levenberg-Marquardt) sliding-window smoother over IMU
//! preintegration, time-shifted feature measurements (anchored inverse depth) and global poses, with
//! online spatial and temporal calibration, marginalization into a linear prior, optional bounds on
//! the calibration, and an inspection of the window's information matrix.
//!
//! Every measurement model is vicalib-shared's (the filter uses the same): `ImuFactor`,
//! `inverse_depth_measurement`, `global_pose_residual`, `propagate`, and `shifted_pose` for the time
//! offset. Modules:
//!
//! - [`window`](crate::window): the keyframes (one per camera frame, at IMU time `stamp - t_d_lin`),
//!   factors, features, calibration, prior;
//! - `normal_equations`: the reduced system (features eliminated in pose space);
//! - `solver`, `bounded`: Levenberg-Marquardt, the box-constrained step (clarabel);
//! - `marginalization`, `prior`: the oldest keyframe into a first-estimate linear prior;
//! - [`inspection`]: spectrum, rank, nullspace and marginal information of the window;
//! - `protection`: the information monitor and the step that holds weak calibration directions;
//! - `recovery`: the calibration's restarts after an inconsistency report;
//! - `replay`: a restart early in the run re-runs the smoother from its start at the current
//!   estimate;
//! - `stream`: [`SmootherStream`], the smoother fed one measurement at a time with bounded buffers.

mod bounded;
mod config;
mod error;
mod factors;
mod features;
mod health;
mod imu_gaps;
mod initial;
pub mod inspection;
mod linear;
mod marginalization;
mod normal_equations;
mod prior;
mod protection;
mod recovery;
mod replay;
mod run;
mod smoother;
mod solver;
mod stream;
/// The synthetic datasets of the integration tests, for the unit tests.
#[cfg(test)]
#[path = "../tests/support/mod.rs"]
mod test_data;
mod window;

pub use config::{CalibrationBounds, SmootherConfig, StateSigma};
pub use error::SmootherError;
pub use run::{run_smoother, run_smoother_detailed, FaultReport, SmootherRun};
pub use smoother::Smoother;
pub use solver::SolveReport;
pub use stream::{SmootherStream, StreamSizes};
