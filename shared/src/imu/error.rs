//! Errors of the IMU routines (bad times or samples given by the caller).

use std::fmt;

/// Why an IMU routine could not run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImuError {
    /// The sample slice is empty.
    NoSamples,
    /// A requested time lies outside the samples' time span `[first, last]` (or is not finite).
    OutOfRange { t: f64, first: f64, last: f64 },
    /// The interval end precedes its start, or an end is not finite.
    InvalidInterval { t_a: f64, t_b: f64 },
    /// Sample times are not strictly increasing at `index` (compared with the sample before it).
    UnsortedSamples { index: usize },
    /// A covariance to invert is not positive definite (e.g. zero noise densities or a zero interval).
    SingularCovariance,
}

impl fmt::Display for ImuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoSamples => write!(f, "no IMU samples"),
            Self::OutOfRange { t, first, last } => {
                write!(
                    f,
                    "time {t} s is outside the IMU samples [{first}, {last}] s"
                )
            }
            Self::InvalidInterval { t_a, t_b } => {
                write!(f, "invalid IMU interval [{t_a}, {t_b}] s")
            }
            Self::UnsortedSamples { index } => {
                write!(
                    f,
                    "IMU sample times are not strictly increasing at sample {index}"
                )
            }
            Self::SingularCovariance => write!(f, "IMU covariance is not positive definite"),
        }
    }
}

impl std::error::Error for ImuError {}
