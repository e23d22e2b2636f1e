//! The pose of the IMU: an estimator's pose clone, an inverse-depth anchor, a global pose measurement.

use crate::geometry::{Rot3, Vec3};
use crate::imu::Matrix15;
use crate::state::{index, ImuState};
use nalgebra::SMatrix;

/// Orientation and position of the IMU, with the error `[theta, p_GI]` of MODEL.md
/// (`R_IG = Exp(-theta) R_IG_hat`, `p_GI = p_GI_hat + dp`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuPose {
    /// Rotation from {G} into {I}.
    pub r_ig: Rot3,
    /// Position of the IMU in {G}.
    pub p_gi: Vec3,
}

impl ImuPose {
    /// The pose part of a full IMU state.
    pub fn of(state: &ImuState) -> Self {
        Self {
            r_ig: state.r_ig,
            p_gi: state.p_gi,
        }
    }
}

/// The `[theta; p_GI]` rows of a 15x15 IMU error transition `Phi(t, t0)`: how the pose error at `t`
/// depends on the full IMU error at `t0`. A pose measurement at `t` (global pose, eq. 13) enters the
/// observability matrix and the smoother's factors through these rows.
pub fn pose_rows(phi: &Matrix15) -> SMatrix<f64, 6, 15> {
    let mut rows = SMatrix::<f64, 6, 15>::zeros();
    rows.fixed_rows_mut::<3>(0)
        .copy_from(&phi.fixed_rows::<3>(index::THETA));
    rows.fixed_rows_mut::<3>(3)
        .copy_from(&phi.fixed_rows::<3>(index::P));
    rows
}
