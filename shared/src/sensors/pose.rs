//! The pose of the IMU: an estimator's pose clone, an inverse-depth anchor, a global pose measurement.

use crate::geometry::{Rot3, Vec3};

/// Orientation and position of the IMU, with the error `[theta, p_GI]` of MODEL.md
/// (`R_IG = Exp(-theta) R_IG_hat`, `p_GI = p_GI_hat + dp`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuPose {
    /// Rotation from {G} into {I}.
    pub r_ig: Rot3,
    /// Position of the IMU in {G}.
    pub p_gi: Vec3,
}
