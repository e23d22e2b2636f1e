//! The analytic route: the observability matrix `M` of MODEL.md (paper eq. 14),
//! `M = [H_1 Phi(t_1, t0); H_2 Phi(t_2, t0); ...]`, one block row per measurement.
//!
//! - A feature measurement of frame `k` at IMU time `t_k = stamp_k - t_d` contributes
//!   `[H_theta, H_p] [Phi_theta; Phi_p](t_k, t0)` on the IMU columns and the shared model's
//!   Jacobians ([`crate::sensors::feature_measurement`]) on `theta_c`, `p_CI`, `t_d` (direct route: the pose moves
//!   along the trajectory with its velocity and rate at `t_k`) and `p_Gf`.
//! - A global pose measurement (paper eq. 13) at IMU time `t` contributes
//!   `H_pose [Phi_theta; Phi_p](t, t0)` on the IMU columns only, with `H_pose` of
//!   [`global_pose_residual`] at zero residual (`I6`).
//!
//! Rows: all feature measurements first (frames in order, landmarks ascending, the rows of
//! [`crate::sensors::MeasurementKind`]), then the global poses (`[theta; p_GI]` each). Every row is
//! divided by its nominal measurement sigma ([`Scenario::row_sigmas`]): pixels, metres and radians
//! become comparable, which conditions the SVD (the nullspace does not depend on row weights).

use faer::Mat;

use crate::sensors::{global_pose_residual, pose_rows, ImuPose};
use crate::state::index;

use super::timeline::{integrate, Timeline};
use super::{ObservabilityError, Scenario};

/// `M` with the feature rows first; the local-sensing matrix is its first `camera_rows` rows.
#[derive(Clone, Debug)]
pub struct StackedMatrix {
    pub matrix: Mat<f64>,
    pub camera_rows: usize,
}

impl StackedMatrix {
    /// The rows of one sensing case: feature measurements, plus the global poses if asked.
    pub fn rows(&self, global_pose: bool) -> faer::MatRef<'_, f64> {
        let rows = if global_pose {
            self.matrix.nrows()
        } else {
            self.camera_rows
        };
        self.matrix.as_ref().subrows(0, rows)
    }
}

/// `M` at the scenario's truth (integrated noise-free, see [`integrate`]), with the timeline it was
/// linearized along.
pub fn observability_matrix(
    scenario: &Scenario,
) -> Result<(StackedMatrix, Timeline), ObservabilityError> {
    let timeline = integrate(scenario, &scenario.initial, scenario.calibration.t_d)?;
    let camera_rows = scenario.camera_rows();
    let mut m = Mat::<f64>::zeros(camera_rows + scenario.pose_rows(), scenario.state_dim());
    let dim = scenario.kind.dim();
    let mut row = 0;
    for item in timeline.feature_measurements(scenario, &scenario.calibration, &scenario.landmarks)
    {
        let (at, j, measured) = item?;
        let jac = measured.jacobians;
        let blocks = [
            (index::THETA_C, jac.theta_c),
            (index::P_CI, jac.p_ci),
            (index::feature(j), jac.p_gf),
        ];
        for r in 0..dim {
            let imu = jac.theta.row(r) * at.phi.fixed_rows::<3>(index::THETA)
                + jac.p_gi.row(r) * at.phi.fixed_rows::<3>(index::P);
            for c in 0..index::IMU_DIM {
                m[(row + r, c)] = imu[c];
            }
            for (offset, block) in &blocks {
                for c in 0..3 {
                    m[(row + r, offset + c)] = block[(r, c)];
                }
            }
            m[(row + r, index::TD)] = jac.t_d[r];
        }
        row += dim;
    }
    for at in &timeline.poses {
        let pose = ImuPose::of(&at.state);
        let h = global_pose_residual(&pose, &pose).jacobian;
        let block = h * pose_rows(&at.phi);
        for r in 0..6 {
            for c in 0..index::IMU_DIM {
                m[(row + r, c)] = block[(r, c)];
            }
        }
        row += 6;
    }
    whiten(&mut m, &scenario.row_sigmas);
    Ok((
        StackedMatrix {
            matrix: m,
            camera_rows,
        },
        timeline,
    ))
}

/// Divides row `i` of `m` by `sigmas[i]`.
pub(super) fn whiten(m: &mut Mat<f64>, sigmas: &[f64]) {
    for (i, sigma) in sigmas.iter().enumerate() {
        for j in 0..m.ncols() {
            m[(i, j)] /= sigma;
        }
    }
}
