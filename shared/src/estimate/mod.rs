//! What an estimator reports, the same for the filter and the smoother: the estimate after each
//! update with the covariance blocks needed for NEES, and the errors against ground truth.

mod metrics;
pub mod null_information;
pub mod output;

pub use metrics::{
    evaluate, interpolate_truth, Evaluation, FinalCalibrationError, MeanNees, Nees, SampleError,
    CLEAN_BOUNDS,
};

use crate::geometry::Vec3;
use crate::state::{index, Calibration, ImuState};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// 6x6 covariance of the IMU pose error `[theta, p_GI]`.
pub type PoseCovariance = SMatrix<f64, 6, 6>;
/// 7x7 covariance of the calibration error `[theta_c, p_CI, t_d]`.
pub type CalibrationCovariance = SMatrix<f64, 7, 7>;

/// Joint covariance of the IMU and calibration errors `[IMU 15, theta_c, p_CI, t_d]` (MODEL.md
/// state order, `index::BASE_DIM` rows) at one IMU time: the part of an estimator's covariance the
/// null-vector information ([`null_information`]) needs. Blocks held fixed have zero rows.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointCovariance {
    /// IMU time (s) at which the covariance holds.
    pub t: f64,
    pub covariance: SMatrix<f64, { index::BASE_DIM }, { index::BASE_DIM }>,
}

/// Which calibration blocks an estimator estimates; a block not estimated is held at its initial guess.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatedBlocks {
    /// Extrinsic rotation `R_CI`.
    pub rotation: bool,
    /// Extrinsic translation `p_CI`.
    pub translation: bool,
    /// Time offset `t_d`.
    pub time_offset: bool,
}

impl Default for EstimatedBlocks {
    fn default() -> Self {
        Self {
            rotation: true,
            translation: true,
            time_offset: true,
        }
    }
}

/// The estimate after one update.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EstimateSample {
    /// Sensor stamp of the frame that produced this update (s, sensor clock).
    pub stamp: f64,
    /// IMU time at which `imu` holds (s): `stamp - t_d_hat` for a camera update.
    pub t: f64,
    pub imu: ImuState,
    /// Covariance of `[theta, p_GI]`.
    pub pose_covariance: PoseCovariance,
    pub calibration: Calibration,
    /// Covariance of `[theta_c, p_CI, t_d]`.
    pub calibration_covariance: CalibrationCovariance,
}

impl EstimateSample {
    /// 1-sigma of `[theta_c, p_CI, t_d]`: square roots of the covariance diagonal.
    pub fn calibration_sigma(&self) -> SVector<f64, 7> {
        self.calibration_covariance
            .diagonal()
            .map(|v| v.max(0.0).sqrt())
    }

    /// 1-sigma of the extrinsic translation.
    pub fn translation_sigma(&self) -> Vec3 {
        let s = self.calibration_sigma();
        Vec3::new(s[3], s[4], s[5])
    }
}

/// The full history of one estimator run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunHistory {
    /// `msckf` or `smoother`.
    pub estimator: String,
    /// The estimator's settings, as it serializes them.
    pub settings: serde_json::Value,
    pub samples: Vec<EstimateSample>,
    /// Wall-clock time of the run (s).
    pub wall_time_s: f64,
    /// The joint covariance the estimator started from (its prior), when it reports it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_covariance: Option<JointCovariance>,
    /// The joint covariance of its last estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_covariance: Option<JointCovariance>,
}
