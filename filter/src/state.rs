//! The filter state: IMU, calibration, time offset and a sliding window of pose clones, with one
//! dense covariance over the error state.
//!
//! Error-state layout (the first 22 entries are MODEL.md's order):
//!
//! ```text
//!     [ theta, b_g, v_GI, b_a, p_GI | theta_c, p_CI | t_d | clone_0 | clone_1 | ... ]
//!       0      3    6     9    12     15       18     21    22        28
//! ```
//!
//! Each clone is an IMU pose `[theta, p_GI]` (6) at the IMU time of one camera frame, oldest first.
//! A calibration block that is held fixed keeps zero rows and columns in the covariance, so no update
//! can move it (its gain rows are exactly zero).

use nalgebra::{DMatrix, DVector};
use std::collections::VecDeque;
use vicalib_shared::estimate::{
    CalibrationCovariance, EstimateSample, JointCovariance, PoseCovariance,
};
use vicalib_shared::geometry::{perturb, rotation_error, Vec3};
use vicalib_shared::sensors::{ImuPose, PoseAtMeasurement};
use vicalib_shared::state::{index, Calibration, ImuState};

/// Offset of the first clone in the error state.
pub const CLONES: usize = index::BASE_DIM;
/// Error-state size of one clone `[theta, p_GI]`.
pub const CLONE_DIM: usize = 6;

/// The IMU pose at the IMU time `stamp - t_d_hat` of one camera frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseClone {
    /// Sequence number of the frame (unique, increasing).
    pub frame: u64,
    /// Sensor stamp of the frame (s).
    pub stamp: f64,
    /// IMU time of the clone, `stamp - t_d_hat` with the estimate of the cloning moment (s).
    pub t: f64,
    /// Current estimate.
    pub pose: ImuPose,
    /// First estimate (the pose when cloned, before any update), for FEJ Jacobians.
    pub first_estimate: ImuPose,
    /// Velocity at cloning (m/s), for [`PoseAtMeasurement`].
    pub v_gi: Vec3,
    /// Bias-corrected angular rate at cloning (rad/s), for [`PoseAtMeasurement`].
    pub w_i: Vec3,
}

impl PoseClone {
    /// A clone of frame `frame` at rest at time 0 with its first estimate equal to `pose`: the
    /// fixture of the unit tests.
    #[cfg(test)]
    pub(crate) fn at_rest(frame: u64, pose: ImuPose) -> Self {
        Self {
            frame,
            stamp: 0.0,
            t: 0.0,
            pose,
            first_estimate: pose,
            v_gi: Vec3::zeros(),
            w_i: Vec3::zeros(),
        }
    }

    /// The pose as the shared measurement model takes it: the estimate, or the first estimate.
    pub fn at_measurement(&self, first_estimate: bool) -> PoseAtMeasurement {
        let pose = if first_estimate {
            self.first_estimate
        } else {
            self.pose
        };
        PoseAtMeasurement {
            r_ig: pose.r_ig,
            p_gi: pose.p_gi,
            v_gi: self.v_gi,
            w_i: self.w_i,
        }
    }
}

/// Mean and covariance of the filter.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterState {
    /// IMU time of `imu` (s).
    pub t: f64,
    pub imu: ImuState,
    /// The first estimate of the IMU state at `t` (the propagated mean before any update at `t`).
    pub imu_first_estimate: ImuState,
    pub calibration: Calibration,
    /// Oldest first; clone `k` has error-state offset [`FilterState::clone_offset`]`(k)`.
    pub clones: VecDeque<PoseClone>,
    /// Covariance of the error state, `dim() x dim()`.
    pub covariance: DMatrix<f64>,
}

impl FilterState {
    /// A state without clones; `covariance` must be `22 x 22`.
    pub fn new(t: f64, imu: ImuState, calibration: Calibration, covariance: DMatrix<f64>) -> Self {
        assert_eq!(covariance.shape(), (CLONES, CLONES));
        Self {
            t,
            imu,
            imu_first_estimate: imu,
            calibration,
            clones: VecDeque::new(),
            covariance,
        }
    }

    /// Size of the error state.
    pub fn dim(&self) -> usize {
        CLONES + CLONE_DIM * self.clones.len()
    }

    /// Error-state offset of clone `k` (0 = oldest).
    pub fn clone_offset(k: usize) -> usize {
        CLONES + CLONE_DIM * k
    }

    /// Applies the correction `dx` (the error estimate, state layout) with MODEL.md's conventions.
    pub fn correct(&mut self, dx: &DVector<f64>) {
        let d = dx.as_slice();
        self.imu = self.imu.perturbed(&d[..index::IMU_DIM]);
        self.calibration = self.calibration.perturbed(&d[index::THETA_C..CLONES]);
        for (k, clone) in self.clones.iter_mut().enumerate() {
            let o = Self::clone_offset(k);
            clone.pose.r_ig = perturb(&clone.pose.r_ig, &Vec3::new(d[o], d[o + 1], d[o + 2]));
            clone.pose.p_gi += Vec3::new(d[o + 3], d[o + 4], d[o + 5]);
        }
    }

    /// The error `self [-] from` (state layout, MODEL.md's conventions): the `dx` with
    /// `from.correct(dx) == self`. Both states hold the same clones.
    pub fn difference(&self, from: &FilterState) -> DVector<f64> {
        debug_assert!(self
            .clones
            .iter()
            .map(|c| c.frame)
            .eq(from.clones.iter().map(|c| c.frame)));
        let mut d = DVector::zeros(self.dim());
        let mut put = |o: usize, v: Vec3| d.rows_mut(o, 3).copy_from(&v);
        let (a, b) = (&self.imu, &from.imu);
        put(index::THETA, rotation_error(&a.r_ig, &b.r_ig));
        put(index::BG, a.b_g - b.b_g);
        put(index::V, a.v_gi - b.v_gi);
        put(index::BA, a.b_a - b.b_a);
        put(index::P, a.p_gi - b.p_gi);
        let (a, b) = (&self.calibration, &from.calibration);
        put(index::THETA_C, rotation_error(&a.r_ci, &b.r_ci));
        put(index::P_CI, a.p_ci - b.p_ci);
        for (k, (a, b)) in self.clones.iter().zip(&from.clones).enumerate() {
            let o = Self::clone_offset(k);
            put(o, rotation_error(&a.pose.r_ig, &b.pose.r_ig));
            put(o + 3, a.pose.p_gi - b.pose.p_gi);
        }
        d[index::TD] = self.calibration.t_d - from.calibration.t_d;
        d
    }

    /// The estimate as reported: IMU pose and calibration with their covariance blocks.
    pub fn sample(&self, stamp: f64) -> EstimateSample {
        let p = &self.covariance;
        let mut pose_covariance = PoseCovariance::zeros();
        for (r, &row) in [index::THETA, index::P].iter().enumerate() {
            for (c, &col) in [index::THETA, index::P].iter().enumerate() {
                pose_covariance
                    .fixed_view_mut::<3, 3>(3 * r, 3 * c)
                    .copy_from(&p.fixed_view::<3, 3>(row, col));
            }
        }
        EstimateSample {
            stamp,
            t: self.t,
            imu: self.imu,
            pose_covariance,
            calibration: self.calibration,
            calibration_covariance: self.calibration_covariance(),
        }
    }

    /// The calibration block's marginal covariance `P_cc` (MODEL order `[theta_c, p_CI, t_d]`).
    pub fn calibration_covariance(&self) -> CalibrationCovariance {
        CalibrationCovariance::from(
            self.covariance
                .fixed_view::<7, 7>(index::THETA_C, index::THETA_C),
        )
    }

    /// The joint covariance of the IMU and calibration errors (the first `CLONES` rows), for the
    /// null-vector information of `vicalib_shared::estimate::null_information`.
    pub fn joint_covariance(&self) -> JointCovariance {
        JointCovariance {
            t: self.t,
            covariance: self
                .covariance
                .fixed_view::<CLONES, CLONES>(0, 0)
                .into_owned(),
        }
    }

    /// Makes the covariance exactly symmetric: `P = (P + P^T) / 2`.
    pub fn symmetrize(&mut self) {
        let n = self.dim();
        let p = &mut self.covariance;
        for c in 0..n {
            for r in (c + 1)..n {
                let m = 0.5 * (p[(r, c)] + p[(c, r)]);
                p[(r, c)] = m;
                p[(c, r)] = m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::geometry::{exp_so3, rotation_error, Rot3};

    fn test_state() -> FilterState {
        let imu = ImuState::at_rest(
            exp_so3(&Vec3::new(0.1, 0.2, -0.3)),
            Vec3::new(1.0, 2.0, 3.0),
        );
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::new(0.01, 0.02, 0.03),
            t_d: 0.04,
        };
        FilterState::new(0.0, imu, calibration, DMatrix::identity(CLONES, CLONES))
    }

    #[test]
    fn correction_follows_the_error_convention_of_every_block() {
        let mut s = test_state();
        let pose = ImuPose {
            r_ig: exp_so3(&Vec3::new(0.3, 0.0, 0.1)),
            p_gi: Vec3::new(-1.0, 0.5, 0.0),
        };
        s.clones.push_back(PoseClone::at_rest(0, pose));
        let before = s.clone();
        let dx = DVector::from_fn(s.dim(), |i, _| 1e-3 * (i as f64 + 1.0));
        s.correct(&dx);
        let d = |o: usize| Vec3::new(dx[o], dx[o + 1], dx[o + 2]);
        assert!((rotation_error(&s.imu.r_ig, &before.imu.r_ig) - d(0)).norm() < 1e-12);
        assert!((s.imu.p_gi - before.imu.p_gi - d(12)).norm() < 1e-15);
        assert!(
            (rotation_error(&s.calibration.r_ci, &before.calibration.r_ci) - d(15)).norm() < 1e-12
        );
        assert!((s.calibration.t_d - before.calibration.t_d - dx[21]).abs() < 1e-15);
        let c = &s.clones[0];
        assert!((rotation_error(&c.pose.r_ig, &pose.r_ig) - d(22)).norm() < 1e-12);
        assert!((c.pose.p_gi - pose.p_gi - d(25)).norm() < 1e-15);
        assert_eq!(c.first_estimate, pose);
        assert!((s.difference(&before) - dx).norm() < 1e-12);
    }

    #[test]
    fn sample_reports_the_pose_and_calibration_blocks() {
        let mut s = test_state();
        s.covariance = DMatrix::from_fn(CLONES, CLONES, |r, c| (r * 100 + c) as f64);
        let e = s.sample(1.0);
        assert_eq!(e.pose_covariance[(0, 0)], 0.0);
        assert_eq!(e.pose_covariance[(3, 4)], (12 * 100 + 13) as f64);
        assert_eq!(e.pose_covariance[(1, 5)], (100 + 14) as f64);
        assert_eq!(e.calibration_covariance[(6, 0)], (21 * 100 + 15) as f64);
    }
}
