//! `run_smoother`: the whole dataset through the smoother, one estimate per keyframe.
//!
//! The IMU samples first pass the shared screen (`vicalib_shared::imu::screen_all`,
//! `config.imu_checks`): saturated and frozen samples are dropped, leaving gaps the smoother
//! integrates across with raised noise (`imu_gaps.rs`) and puts no keyframe in; a gap longer than
//! `imu_checks.max_gap` stops the run before it starts with [`SmootherError::ImuGap`] naming its
//! times (the smoother's start needs the first keyframe's state, which after a long gap it has no
//! way to get, so it does not reset). [`Smoother::new`] takes the IMU as given.

use crate::{Smoother, SmootherConfig, SmootherError};
use std::borrow::Cow;
use std::time::Instant;
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::RunHistory;
use vicalib_shared::imu::{screen_all, ScreenReport};
use vicalib_shared::monitor::information::InformationFlag;
use vicalib_shared::rejection::Inconsistency;

/// Runs the smoother over every frame of `dataset`; the history holds the newest keyframe's
/// estimate after each window solve (the same outputs as the filter).
pub fn run_smoother(
    dataset: &Dataset,
    config: &SmootherConfig,
) -> Result<RunHistory, SmootherError> {
    Ok(run_smoother_detailed(dataset, config)?.history)
}

/// What a run met of the sensor faults.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultReport {
    /// What the IMU screen dropped and bridged.
    pub imu: ScreenReport,
    /// Features tested and rejected by the chi-squared gate (`features.rs`; zero without one).
    pub gate_tested: usize,
    pub gate_rejected: usize,
    /// Detections of an estimate the data contradict.
    pub inconsistencies: Vec<Inconsistency>,
    /// IMU time at which the initial calibration prior was removed on the first detection
    /// (`drop_prior_on_inconsistency`); `None` if it was not.
    pub prior_dropped: Option<f64>,
    /// IMU times of the calibration restarts (`restart_calibration_on_inconsistency`): at the
    /// detections that restart and while the calibration converges after one (`recovery.rs`).
    pub calibration_restarts: Vec<f64>,
}

/// A smoother run with what it met on the way.
#[derive(Clone, Debug, PartialEq)]
pub struct SmootherRun {
    pub history: RunHistory,
    /// What it met of the sensor faults.
    pub faults: FaultReport,
    /// The information monitor's flags ([`Smoother::flags`]; empty unless `config.monitor` is
    /// active).
    pub flags: Vec<InformationFlag>,
}

/// [`run_smoother`], with the fault report and the information monitor's flags.
pub fn run_smoother_detailed(
    dataset: &Dataset,
    config: &SmootherConfig,
) -> Result<SmootherRun, SmootherError> {
    let start = Instant::now();
    config.validate().map_err(SmootherError::Config)?;
    let (kept, imu) = screen_all(&dataset.imu, config.imu_checks).map_err(SmootherError::ImuGap)?;
    let dataset = if kept.len() == dataset.imu.len() {
        Cow::Borrowed(dataset)
    } else {
        Cow::Owned(Dataset {
            imu: kept,
            ..dataset.clone()
        })
    };
    let mut smoother = Smoother::new(&dataset, config)?;
    let mut samples = Vec::with_capacity(dataset.frames.len());
    for frame in &dataset.frames {
        if let Some(sample) = smoother.step(frame)? {
            samples.push(sample);
        }
    }
    if samples.is_empty() {
        return Err(SmootherError::NoFrames);
    }
    let history = RunHistory {
        estimator: "smoother".into(),
        settings: serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        samples,
        wall_time_s: start.elapsed().as_secs_f64(),
        initial_covariance: smoother.initial_covariance(),
        final_covariance: smoother.last_joint_covariance(),
    };
    let (gate_tested, gate_rejected) = smoother.gate_count();
    let faults = FaultReport {
        imu,
        gate_tested,
        gate_rejected,
        inconsistencies: smoother.inconsistencies().to_vec(),
        prior_dropped: smoother.prior_dropped(),
        calibration_restarts: smoother.calibration_restarts().to_vec(),
    };
    Ok(SmootherRun {
        history,
        faults,
        flags: smoother.take_flags(),
    })
}
