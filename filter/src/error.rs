//! Why the filter could not run.

use std::fmt;
use vicalib_shared::imu::ImuError;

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
        }
    }
}

impl std::error::Error for FilterError {}

impl From<ImuError> for FilterError {
    fn from(e: ImuError) -> Self {
        Self::Imu(e)
    }
}
