//! Errors of the smoother.

use std::fmt;
use vicalib_shared::imu::{ImuError, ImuGap};

/// Why a smoother run or window solve failed.
#[derive(Clone, Debug, PartialEq)]
pub enum SmootherError {
    /// The configuration is unusable (the message says which value).
    Config(String),
    /// The IMU samples do not cover a keyframe interval, or its factor is singular.
    Imu(ImuError),
    /// No camera frame falls within the IMU samples.
    NoFrames,
    /// The normal equations are not positive definite even with the largest damping.
    Singular,
    /// The bounded step's quadratic program did not solve.
    BoundedStep(String),
    /// The IMU has a gap longer than `imu_checks.max_gap`: the run stops before it starts.
    ImuGap(ImuGap),
    /// The health check failed at IMU time `t` (`health.rs`).
    Unhealthy { t: f64, what: String },
}

impl fmt::Display for SmootherError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(m) => write!(f, "smoother configuration: {m}"),
            Self::Imu(e) => write!(f, "smoother IMU factor: {e}"),
            Self::NoFrames => f.write_str("no camera frame within the IMU samples"),
            Self::Singular => f.write_str("smoother normal equations are singular"),
            Self::BoundedStep(m) => write!(f, "bounded calibration step: {m}"),
            Self::ImuGap(gap) => write!(f, "IMU: {gap}"),
            Self::Unhealthy { t, what } => write!(f, "smoother window at IMU time {t} s: {what}"),
        }
    }
}

impl std::error::Error for SmootherError {}

impl From<ImuError> for SmootherError {
    fn from(e: ImuError) -> Self {
        Self::Imu(e)
    }
}
