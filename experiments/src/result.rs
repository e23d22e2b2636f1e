//! The record of one finished job, written as `jobs/<key>.json`.

use crate::job::Job;
use serde::{Deserialize, Serialize};
use vicalib_shared::estimate::null_information::NullGain;
use vicalib_shared::estimate::{Evaluation, FinalCalibrationError, MeanNees, Nees, RunHistory};

/// Per-update series of one run, for the plots and the Monte-Carlo aggregation over time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// IMU time of each update (s).
    pub t: Vec<f64>,
    /// IMU position error norm (m).
    pub position: Vec<f64>,
    /// IMU orientation error angle (deg).
    pub orientation_deg: Vec<f64>,
    /// Extrinsic rotation error angle (deg).
    pub calib_rotation_deg: Vec<f64>,
    /// Extrinsic translation error per axis (m, truth - estimate).
    pub calib_translation: Vec<[f64; 3]>,
    /// Time-offset error (s, truth - estimate).
    pub time_offset: Vec<f64>,
    /// 1-sigma of the extrinsic translation per axis (m).
    pub sigma_translation: Vec<[f64; 3]>,
    /// 1-sigma of the time offset (s).
    pub sigma_time_offset: Vec<f64>,
    pub nees: Vec<Nees>,
}

impl Series {
    pub fn new(run: &RunHistory, evaluation: &Evaluation) -> Self {
        let mut s = Self::default();
        // `evaluate` keeps the samples inside the ground-truth span in order; pair them by time.
        let mut runs = run.samples.iter().peekable();
        for e in &evaluation.samples {
            while runs.peek().is_some_and(|r| r.t < e.t) {
                runs.next();
            }
            let Some(r) = runs.peek() else { break };
            let sd = r.calibration_sigma();
            s.t.push(e.t);
            s.position.push(e.position.norm());
            s.orientation_deg.push(e.orientation.norm().to_degrees());
            s.calib_rotation_deg
                .push(e.calib_rotation.norm().to_degrees());
            s.calib_translation.push([
                e.calib_translation.x,
                e.calib_translation.y,
                e.calib_translation.z,
            ]);
            s.time_offset.push(e.time_offset);
            s.sigma_translation.push([sd[3], sd[4], sd[5]]);
            s.sigma_time_offset.push(sd[6]);
            s.nees.push(e.nees);
        }
        s
    }
}

/// What a finished job measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    pub initial_error: FinalCalibrationError,
    pub final_error: FinalCalibrationError,
    pub position_rmse_m: f64,
    pub orientation_rmse_deg: f64,
    pub mean_nees: MeanNees,
    pub series: Series,
    /// Information gained along each null vector of the job's motion and sensing
    /// (`vicalib_shared::estimate::null_information`); empty in records written before it existed.
    #[serde(default)]
    pub null_information: Vec<NullGain>,
}

/// A job's record: its metrics, or why it failed (a failure is a result, not a lost job).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    pub job: Job,
    /// Wall time of simulation and estimation (s); never part of a table, so tables stay
    /// byte-identical across machines and thread counts.
    pub wall_time_s: f64,
    pub outcome: Result<RunMetrics, String>,
}
