//! The motion monitor over a finished estimator run: the dataset's IMU and the estimated states as
//! they streamed (one per update), the same for every estimator.

use super::events::{motion_events, stretches, Event, Stretch};
use super::motion::{
    classify_stream, Classification, MotionMonitorConfig, StateSample, Thresholds,
};
use crate::dataset::Dataset;
use crate::estimate::RunHistory;
use crate::geometry::Rot3;

/// What the monitor found in one run.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionReport {
    /// One classification per estimator update once a window lies behind it.
    pub timeline: Vec<(f64, Classification)>,
    pub stretches: Vec<Stretch>,
    pub events: Vec<Event>,
    /// Whether the dataset measures global pose (it changes the unsupported directions).
    pub global_pose: bool,
    /// Mean time between the estimator's updates (s).
    pub update_interval: f64,
    /// The thresholds the timeline was classified with (the config's, for this IMU and interval).
    pub thresholds: Thresholds,
}

/// Runs the classifier over `dataset.imu` and the states of `history`; directions are rotated by
/// the last `R_CI` estimate (the identity without updates).
pub fn monitor_history(
    dataset: &Dataset,
    history: &RunHistory,
    config: &MotionMonitorConfig,
) -> MotionReport {
    let states: Vec<StateSample> = history.samples.iter().map(StateSample::from).collect();
    let state_dt = match (states.first(), states.last()) {
        (Some(a), Some(b)) if states.len() > 1 => (b.t - a.t) / (states.len() - 1) as f64,
        _ => 1.0 / dataset.sensor.camera.rate_hz,
    };
    let imu = &dataset.sensor.imu;
    let thresholds = config.thresholds(&imu.noise, 1.0 / imu.rate_hz, state_dt);
    let timeline = classify_stream(&dataset.imu, &states, config.window_s, &thresholds);
    let stretches = stretches(&timeline);
    let global_pose = dataset.sensor.global_pose.is_some();
    let r_ci = history
        .samples
        .last()
        .map_or_else(Rot3::identity, |s| s.calibration.r_ci);
    let events = motion_events(&stretches, global_pose, &r_ci);
    MotionReport {
        timeline,
        stretches,
        events,
        global_pose,
        update_interval: state_dt,
        thresholds,
    }
}
