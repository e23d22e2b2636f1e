//! Observability of the spatial and temporal calibration: the matrix `M` of MODEL.md over a window
//! of any motion, its numerical nullspace, the paper's null vectors, per-block identifiability, and
//! the paper's claims (Table I, Lemma 5) beside the numbers.
//!
//! Pipeline, per motion ([`analyze_motion`]):
//!
//! 1. [`Scenario`]: the window (default 10 s), noise-free IMU samples, landmarks, which frame sees
//!    which landmark, camera frames at IMU times `stamp - t_d`, global poses at IMU times;
//! 2. [`integrate`]: the IMU state at every measurement time by the shared propagation from the true
//!    state at `t0`, with `Phi(t, t0)`. **Linearization point**: this integrated truth, not the
//!    analytic trajectory. The two differ by the integration error (reported, at most 6e-5 m over
//!    the window at 600 Hz), and only the integrated one is consistent with `Phi`: linearizing the
//!    rows at the analytic poses breaks the exact global-yaw and -position symmetries by that error;
//! 3. two routes to `d z / d x(t0)`: [`observability_matrix`] (analytic: `H_k Phi(t_k, t0)`, the
//!    shared sensor models' Jacobians, MODEL.md's direct `t_d` column) and [`numerical_jacobian`]
//!    (central differences of the whole nonlinear map, re-integrating the IMU);
//! 4. [`Nullspace`] of each (rows weighted by nominal sigmas, columns equilibrated, relative
//!    threshold [`RANK_THRESHOLD`], gap reported) and the largest principal angle between the two;
//! 5. [`PaperVector`] residuals, the calibration part of the nullspace ([`CalibrationNull`], local
//!    and with the IMU trajectory known), and [`check`] of the paper's row.
//!
//! The threshold sits between two populations of singular values measured over all motions and
//! sensing cases: observable directions at `sigma / sigma_max >= 1.8e-5`, exact null directions at
//! round-off (~1e-15) or, where the IMU discretization breaks an exact continuous-time symmetry (the
//! circle's body velocity drifts by ~1e-7 m/s over the window), at most ~5e-10. Each case's gap is
//! reported; [`MIN_GAP`] and [`MIN_MARGIN`] flag an unresolved rank.

mod claims;
mod finite_difference;
mod identifiability;
mod markdown;
mod matrix;
mod null_vectors;
mod nullspace;
mod report;
mod scenario;
mod subspace;
mod timeline;

pub use claims::{check, paper_row, Claim, ClaimCheck, Outcome, PaperRow};
pub use finite_difference::{measurements, numerical_jacobian};
pub use identifiability::{BlockRanks, CalibrationDirection, CalibrationNull};
pub use markdown::markdown;
pub use matrix::{observability_matrix, StackedMatrix};
pub use null_vectors::{PaperVector, VectorPoint};
pub use nullspace::{Equilibration, Nullspace, MIN_GAP, MIN_MARGIN, RANK_THRESHOLD};
pub use report::{analyze_motion, CaseReport, IntegrationError, RouteComparison, RowResiduals};
pub use scenario::{AnalysisConfig, Frame, Scenario};
pub use timeline::{integrate, Timeline};

use std::fmt;

/// Why the analysis could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum ObservabilityError {
    /// Settings that cannot produce the window (bad numbers, a motion that cannot be built).
    Config(String),
    /// The IMU propagation failed (times outside the samples).
    Imu(crate::imu::ImuError),
    /// A scheduled feature measurement cannot be predicted (behind the camera or at the sensor).
    Unmeasurable { stamp: f64, feature: usize },
    /// An SVD did not converge.
    Svd,
    /// A worker thread of the finite differences panicked.
    Worker,
}

impl fmt::Display for ObservabilityError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(why) => write!(f, "observability analysis: {why}"),
            Self::Imu(e) => write!(f, "observability analysis: {e}"),
            Self::Unmeasurable { stamp, feature } => write!(
                f,
                "observability analysis: landmark {feature} cannot be measured at stamp {stamp} s"
            ),
            Self::Svd => write!(f, "observability analysis: an SVD did not converge"),
            Self::Worker => write!(f, "observability analysis: a worker thread failed"),
        }
    }
}

impl std::error::Error for ObservabilityError {}

impl From<crate::imu::ImuError> for ObservabilityError {
    fn from(e: crate::imu::ImuError) -> Self {
        Self::Imu(e)
    }
}
