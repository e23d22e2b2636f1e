//! Quaternions as the files hold them: Hamilton `(x, y, z, w)`, unit norm required.

use crate::geometry::{rotation_from_hamilton_xyzw, Rot3};

/// How far from 1 a file quaternion's norm may be. Files are written with every digit, so a larger
/// deviation means a corrupted or hand-edited value, which is reported rather than normalized away.
pub(super) const UNIT_TOLERANCE: f64 = 1e-6;

/// What a quaternion must be, for error messages.
pub(super) const EXPECTED_UNIT: &str = "a unit quaternion (norm 1 within 1e-6)";

/// The rotation of the Hamilton quaternion `xyzw`, or `Err(norm)` when its norm is off 1 by more than
/// [`UNIT_TOLERANCE`] (or not finite). Within the tolerance the quaternion is normalized.
pub(super) fn unit_rotation(xyzw: [f64; 4]) -> Result<Rot3, f64> {
    let norm = xyzw.iter().map(|c| c * c).sum::<f64>().sqrt();
    if (norm - 1.0).abs() <= UNIT_TOLERANCE {
        rotation_from_hamilton_xyzw(xyzw).ok_or(norm)
    } else {
        Err(norm)
    }
}

/// How a rejected quaternion is shown: its components and norm.
pub(super) fn describe(xyzw: [f64; 4], norm: f64) -> String {
    format!(
        "[{}, {}, {}, {}] of norm {norm}",
        xyzw[0], xyzw[1], xyzw[2], xyzw[3]
    )
}
