//! Errors of an estimate against ground truth, RMSE and NEES.
//!
//! Errors follow the error convention of MODEL.md, so they are the quantities the covariance describes:
//! orientation `e_theta` with `R_true = Exp(-e_theta) R_hat` ([`rotation_error`]), positions and the
//! time offset `truth - estimate`. NEES of a block is `e^T P^-1 e` with `P` that block's covariance.

use super::{EstimateSample, RunHistory};
use crate::dataset::GroundTruth;
use crate::geometry::{exp_so3, log_so3, rotation_error, Vec3};
use crate::state::{Calibration, CalibrationBlock};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Errors of one sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleError {
    pub t: f64,
    /// IMU orientation error (rad, local frame).
    pub orientation: Vec3,
    /// IMU position error (m).
    pub position: Vec3,
    /// Extrinsic rotation error (rad).
    pub calib_rotation: Vec3,
    /// Extrinsic translation error (m).
    pub calib_translation: Vec3,
    /// Time-offset error (s).
    pub time_offset: f64,
    pub nees: Nees,
}

/// NEES of one sample per block (MODEL.md "Consistency"); `None` where the covariance is singular
/// (e.g. a block held fixed).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Nees {
    /// IMU orientation, 3 dof.
    pub orientation: Option<f64>,
    /// IMU position, 3 dof.
    pub position: Option<f64>,
    /// Extrinsics `[theta_c, p_CI]`, 6 dof.
    pub extrinsics: Option<f64>,
    /// Extrinsic rotation alone, 3 dof.
    pub calib_rotation: Option<f64>,
    /// Extrinsic translation alone, 3 dof.
    pub calib_translation: Option<f64>,
    /// Time offset, 1 dof.
    pub time_offset: Option<f64>,
}

/// The final calibration errors a clean 40 s run of the paper setup stays within, for
/// [`FinalCalibrationError::within`]: rotation 0.1 deg, translation norm 5 mm, |time offset|
/// 0.5 ms. They are issue #4's accuracy bounds for both estimators on the test seed
/// (`filter/tests/calibration.rs`, `smoother/tests/accuracy.rs`); the fault tests and the
/// `fault-seeds` program compare against them. Over other seeds the clean runs miss the 5 mm on
/// about half (docs/RELIABILITY.md, "Over other seeds").
pub const CLEAN_BOUNDS: (f64, f64, f64) = (0.1, 5e-3, 0.5e-3);

/// Final calibration errors, as written to `summary.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FinalCalibrationError {
    /// Angle of the extrinsic rotation error (deg).
    pub rotation_deg: f64,
    /// Extrinsic translation error per axis (m, truth - estimate).
    pub translation_m: [f64; 3],
    /// Norm of the extrinsic translation error (m).
    pub translation_norm_m: f64,
    /// Time-offset error (s, truth - estimate).
    pub time_offset_s: f64,
}

impl FinalCalibrationError {
    /// The error of one block as the tables report it: rotation angle (deg), translation norm (m),
    /// |time offset| (s).
    pub fn of(&self, block: CalibrationBlock) -> f64 {
        match block {
            CalibrationBlock::Rotation => self.rotation_deg,
            CalibrationBlock::Translation => self.translation_norm_m,
            CalibrationBlock::TimeOffset => self.time_offset_s.abs(),
        }
    }

    /// `Err` naming every error at or beyond its bound: rotation (deg), translation norm (m) and
    /// |time offset| (s).
    pub fn within(
        &self,
        (rotation_deg, translation_m, time_offset_s): (f64, f64, f64),
    ) -> Result<(), String> {
        let checks = [
            ("rotation (deg)", self.rotation_deg, rotation_deg),
            ("translation (m)", self.translation_norm_m, translation_m),
            ("time offset (s)", self.time_offset_s.abs(), time_offset_s),
        ];
        let beyond: Vec<String> = checks
            .iter()
            .filter(|(_, error, bound)| error.partial_cmp(bound) != Some(std::cmp::Ordering::Less))
            .map(|(name, error, bound)| format!("{name} {error:e} >= {bound:e}"))
            .collect();
        if beyond.is_empty() {
            Ok(())
        } else {
            Err(beyond.join(", "))
        }
    }
}

/// The evaluation of a whole run against ground truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub samples: Vec<SampleError>,
    pub initial_calibration_error: FinalCalibrationError,
    pub final_calibration_error: FinalCalibrationError,
    /// RMSE of the IMU position over all samples (m).
    pub position_rmse_m: f64,
    /// RMSE of the IMU orientation angle over all samples (deg).
    pub orientation_rmse_deg: f64,
    /// Time average of each block's NEES over the samples where it is defined.
    pub mean_nees: MeanNees,
}

/// Time-averaged NEES per block.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanNees {
    pub orientation: Option<f64>,
    pub position: Option<f64>,
    pub extrinsics: Option<f64>,
    pub calib_rotation: Option<f64>,
    pub calib_translation: Option<f64>,
    pub time_offset: Option<f64>,
}

/// Ground truth at an arbitrary time, linear in position and velocity and geodesic in rotation
/// between the two bracketing samples. `None` outside the ground-truth span.
pub fn interpolate_truth(truth: &[GroundTruth], t: f64) -> Option<GroundTruth> {
    let first = truth.first()?;
    let last = truth.last()?;
    if t < first.t || t > last.t {
        return None;
    }
    let k = truth.partition_point(|g| g.t <= t);
    if k == truth.len() {
        return Some(*last);
    }
    let (a, b) = (&truth[k - 1], &truth[k]);
    let s = (t - a.t) / (b.t - a.t);
    let lerp = |x: &Vec3, y: &Vec3| x + (y - x) * s;
    let delta = log_so3(&(b.state.r_ig * a.state.r_ig.inverse()));
    let mut state = a.state;
    state.r_ig = exp_so3(&(delta * s)) * a.state.r_ig;
    state.p_gi = lerp(&a.state.p_gi, &b.state.p_gi);
    state.v_gi = lerp(&a.state.v_gi, &b.state.v_gi);
    state.b_g = lerp(&a.state.b_g, &b.state.b_g);
    state.b_a = lerp(&a.state.b_a, &b.state.b_a);
    Some(GroundTruth { t, state })
}

/// `e^T P^-1 e` by Cholesky; `None` if `P` is not positive definite.
fn nees<const N: usize>(e: &SVector<f64, N>, p: SMatrix<f64, N, N>) -> Option<f64> {
    let chol = p.cholesky()?;
    Some(e.dot(&chol.solve(e)))
}

fn calibration_error(truth: &Calibration, estimate: &Calibration) -> (Vec3, Vec3, f64) {
    (
        rotation_error(&truth.r_ci, &estimate.r_ci),
        truth.p_ci - estimate.p_ci,
        truth.t_d - estimate.t_d,
    )
}

fn summarize(truth: &Calibration, estimate: &Calibration) -> FinalCalibrationError {
    let (r, p, t) = calibration_error(truth, estimate);
    FinalCalibrationError {
        rotation_deg: r.norm().to_degrees(),
        translation_m: [p.x, p.y, p.z],
        translation_norm_m: p.norm(),
        time_offset_s: t,
    }
}

fn sample_error(s: &EstimateSample, truth: &GroundTruth, calib: &Calibration) -> SampleError {
    let orientation = rotation_error(&truth.state.r_ig, &s.imu.r_ig);
    let position = truth.state.p_gi - s.imu.p_gi;
    let (calib_rotation, calib_translation, time_offset) = calibration_error(calib, &s.calibration);
    let pc = &s.pose_covariance;
    let cc = &s.calibration_covariance;
    let ext = SVector::<f64, 6>::from_iterator(
        calib_rotation
            .iter()
            .chain(calib_translation.iter())
            .copied(),
    );
    let nees = Nees {
        orientation: nees(&orientation, pc.fixed_view::<3, 3>(0, 0).into_owned()),
        position: nees(&position, pc.fixed_view::<3, 3>(3, 3).into_owned()),
        extrinsics: nees(&ext, cc.fixed_view::<6, 6>(0, 0).into_owned()),
        calib_rotation: nees(&calib_rotation, cc.fixed_view::<3, 3>(0, 0).into_owned()),
        calib_translation: nees(&calib_translation, cc.fixed_view::<3, 3>(3, 3).into_owned()),
        time_offset: nees(
            &SVector::<f64, 1>::new(time_offset),
            cc.fixed_view::<1, 1>(6, 6).into_owned(),
        ),
    };
    SampleError {
        t: s.t,
        orientation,
        position,
        calib_rotation,
        calib_translation,
        time_offset,
        nees,
    }
}

fn mean(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let (sum, n) = values
        .flatten()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Evaluates a run against ground truth and the true calibration. Samples outside the ground-truth
/// span are not evaluated. `initial` is the calibration the estimator started from.
/// Returns `None` when no sample can be evaluated.
pub fn evaluate(
    run: &RunHistory,
    truth: &[GroundTruth],
    calibration: &Calibration,
    initial: &Calibration,
) -> Option<Evaluation> {
    let samples: Vec<SampleError> = run
        .samples
        .iter()
        .filter_map(|s| interpolate_truth(truth, s.t).map(|g| sample_error(s, &g, calibration)))
        .collect();
    let last = run.samples.last()?;
    if samples.is_empty() {
        return None;
    }
    let n = samples.len() as f64;
    let position_rmse_m = (samples
        .iter()
        .map(|e| e.position.norm_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    let orientation_rmse_deg = (samples
        .iter()
        .map(|e| e.orientation.norm_squared())
        .sum::<f64>()
        / n)
        .sqrt()
        .to_degrees();
    let mean_nees = MeanNees {
        orientation: mean(samples.iter().map(|e| e.nees.orientation)),
        position: mean(samples.iter().map(|e| e.nees.position)),
        extrinsics: mean(samples.iter().map(|e| e.nees.extrinsics)),
        calib_rotation: mean(samples.iter().map(|e| e.nees.calib_rotation)),
        calib_translation: mean(samples.iter().map(|e| e.nees.calib_translation)),
        time_offset: mean(samples.iter().map(|e| e.nees.time_offset)),
    };
    Some(Evaluation {
        initial_calibration_error: summarize(calibration, initial),
        final_calibration_error: summarize(calibration, &last.calibration),
        samples,
        position_rmse_m,
        orientation_rmse_deg,
        mean_nees,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{CalibrationCovariance, PoseCovariance};
    use crate::geometry::perturb;
    use crate::state::ImuState;

    fn truth_line() -> Vec<GroundTruth> {
        (0..=10)
            .map(|k| {
                let t = k as f64 * 0.1;
                let mut s = ImuState::at_rest(
                    exp_so3(&Vec3::new(0.0, 0.0, 0.5 * t)),
                    Vec3::new(t, 0.0, 0.0),
                );
                s.v_gi = Vec3::new(1.0, 0.0, 0.0);
                GroundTruth { t, state: s }
            })
            .collect()
    }

    #[test]
    fn interpolation_is_exact_for_constant_rate_and_velocity() {
        let g = interpolate_truth(&truth_line(), 0.437).unwrap();
        assert!((g.state.p_gi - Vec3::new(0.437, 0.0, 0.0)).norm() < 1e-15);
        let expected = exp_so3(&Vec3::new(0.0, 0.0, 0.5 * 0.437));
        assert!(rotation_error(&g.state.r_ig, &expected).norm() < 1e-15);
        assert!(interpolate_truth(&truth_line(), 1.01).is_none());
        assert!(interpolate_truth(&truth_line(), -0.01).is_none());
    }

    #[test]
    fn errors_and_nees_follow_the_error_convention() {
        let truth = truth_line();
        let calib = Calibration {
            r_ci: exp_so3(&Vec3::zeros()),
            p_ci: Vec3::new(0.01, 0.02, 0.02),
            t_d: 0.04,
        };
        let e_theta = Vec3::new(0.01, -0.02, 0.005);
        let g = interpolate_truth(&truth, 0.5).unwrap();
        // An estimate whose orientation error is e_theta: R_true = Exp(-e) R_hat  =>  R_hat = Exp(e) R_true.
        let mut imu = g.state;
        imu.r_ig = perturb(&g.state.r_ig, &-e_theta);
        imu.p_gi += Vec3::new(0.1, 0.0, 0.0);
        let sigma = 0.1;
        let sample = EstimateSample {
            stamp: 0.54,
            t: 0.5,
            imu,
            pose_covariance: PoseCovariance::identity() * sigma * sigma,
            calibration: Calibration { t_d: 0.03, ..calib },
            calibration_covariance: CalibrationCovariance::identity() * 0.01 * 0.01,
        };
        let run = RunHistory {
            estimator: "test".into(),
            settings: serde_json::Value::Null,
            samples: vec![sample],
            wall_time_s: 0.0,
            initial_covariance: None,
            final_covariance: None,
        };
        let ev = evaluate(&run, &truth, &calib, &calib).unwrap();
        let s = &ev.samples[0];
        assert!((s.orientation - e_theta).norm() < 1e-12);
        assert!((s.position - Vec3::new(-0.1, 0.0, 0.0)).norm() < 1e-12);
        assert!(
            (s.nees.orientation.unwrap() - e_theta.norm_squared() / (sigma * sigma)).abs() < 1e-9
        );
        assert!((s.nees.position.unwrap() - 1.0).abs() < 1e-9);
        assert!((s.nees.time_offset.unwrap() - 1.0).abs() < 1e-9);
        assert!((ev.final_calibration_error.time_offset_s - 0.01).abs() < 1e-15);
        assert_eq!(ev.initial_calibration_error.translation_norm_m, 0.0);
    }
}
