//! The global pose update (MODEL.md, paper eq. 13): the IMU orientation and position measured at IMU
//! time, residual and Jacobian from the shared [`global_pose_residual`], whitened by the per-axis
//! sigmas of `sensor.toml`'s `[global_pose]` table.

use crate::error::FilterError;
use crate::protection::{update, CalibrationChange};
use crate::state::FilterState;
use nalgebra::{DMatrix, DVector};
use vicalib_shared::dataset::GlobalPose;
use vicalib_shared::sensors::{global_pose_residual, ImuPose};
use vicalib_shared::state::index;

/// Updates `state` (already at the measurement's time) with the global pose `measured`, holding the
/// calibration along the columns of `held` ([`crate::protection`]); returns the calibration
/// covariance around the update.
pub fn update_global_pose(
    state: &mut FilterState,
    measured: &GlobalPose,
    sigma_theta: f64,
    sigma_p: f64,
    held: Option<&DMatrix<f64>>,
) -> Result<CalibrationChange, FilterError> {
    let estimate = ImuPose {
        r_ig: state.imu.r_ig,
        p_gi: state.imu.p_gi,
    };
    let measured = ImuPose {
        r_ig: measured.r_ig,
        p_gi: measured.p_gi,
    };
    let g = global_pose_residual(&measured, &estimate);
    // Columns 0..15 (the IMU block); the Jacobian sits on theta (0..3) and p_GI (12..15).
    let mut h = DMatrix::zeros(6, index::IMU_DIM);
    let mut r = DVector::zeros(6);
    for row in 0..6 {
        let w = 1.0 / if row < 3 { sigma_theta } else { sigma_p };
        r[row] = w * g.residual[row];
        for c in 0..3 {
            h[(row, index::THETA + c)] = w * g.jacobian[(row, c)];
            h[(row, index::P + c)] = w * g.jacobian[(row, 3 + c)];
        }
    }
    update(state, 0, &h, &r, "global pose update", held)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::geometry::{exp_so3, perturb, rotation_error, Rot3, Vec3};
    use vicalib_shared::state::{Calibration, ImuState};

    #[test]
    fn a_precise_global_pose_pulls_the_estimate_onto_it() {
        let imu = ImuState::at_rest(exp_so3(&Vec3::new(0.1, 0.0, 0.3)), Vec3::new(1.0, 0.0, 2.0));
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let p = DMatrix::from_diagonal(&DVector::from_element(22, 0.01));
        let mut state = FilterState::new(0.0, imu, calibration, p);
        let measured = GlobalPose {
            t: 0.0,
            r_ig: perturb(&imu.r_ig, &Vec3::new(0.05, -0.02, 0.01)),
            p_gi: imu.p_gi + Vec3::new(0.1, 0.0, -0.1),
        };
        update_global_pose(&mut state, &measured, 1e-4, 1e-4, None).unwrap();
        assert!(rotation_error(&measured.r_ig, &state.imu.r_ig).norm() < 1e-5);
        assert!((measured.p_gi - state.imu.p_gi).norm() < 1e-5);
        assert!(state.covariance[(0, 0)] < 1e-7 && state.covariance[(13, 13)] < 1e-7);
        // Velocity is uncorrelated here: untouched.
        assert_eq!(state.imu.v_gi, imu.v_gi);
    }
}
