//! Why the filter could not run.

use std::fmt;
use vicalib_shared::imu::{ImuError, ImuGap};

/// A failure of the filter: bad settings or inputs, or a numerical breakdown.
#[derive(Clone, Debug, PartialEq)]
pub enum FilterError {
    /// A setting is invalid (the message says which and why).
    Config(String),
    /// The dataset cannot be filtered as given (e.g. no ground truth for a ground-truth start).
    Input(String),
    /// IMU propagation failed (times outside the samples, unsorted samples).
    Imu(ImuError),
    /// A covariance lost positive definiteness (the update named).
    NotPositiveDefinite(&'static str),
    /// The IMU has a gap longer than `imu_checks.max_gap`: the filter stops there (the estimates
    /// before it stand).
    ImuGap(ImuGap),
    /// The health check failed at IMU time `t` (`health.rs`): the filter stops rather than carry
    /// the fault on.
    Unhealthy { t: f64, what: String },
}

impl fmt::Display for FilterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(m) => write!(f, "invalid filter settings: {m}"),
            Self::Input(m) => write!(f, "invalid filter input: {m}"),
            Self::Imu(e) => write!(f, "IMU propagation: {e}"),
            Self::NotPositiveDefinite(what) => {
                write!(f, "{what}: innovation covariance is not positive definite")
            }
            Self::ImuGap(gap) => write!(f, "IMU: {gap}"),
            Self::Unhealthy { t, what } => write!(f, "filter state at IMU time {t} s: {what}"),
        }
    }
}

impl std::error::Error for FilterError {}

impl From<ImuError> for FilterError {
    fn from(e: ImuError) -> Self {
        Self::Imu(e)
    }
}
