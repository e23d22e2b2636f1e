//! vicalib-filter: the MSCKF with online extrinsic (`R_CI`, `p_CI`) and time-offset (`t_d`)
//! calibration, built only on the models of vicalib-shared (IMU propagation, `Phi`, `Q_d`, the
//! time-shifted feature measurement, inverse depth, global pose).
//!
//! - [`state`]: the state layout, pose clones and the covariance;
//! - [`propagator`]: mean and covariance propagation, first-estimate transition;
//! - [`state_helper`]: cloning with the `t_d` column, marginalization, the EKF update;
//! - [`triangulation`], [`update_msckf`]: the feature update (nullspace projection, chi-squared
//!   gate, QR compression); [`update_global_pose`];
//! - [`msckf`]: the incremental filter; [`run_msckf`] runs it over a whole [`Dataset`];
//! - [`consistency`]: Monte-Carlo NEES and the information gained along the global-yaw direction;
//! - [`protection`]: the information monitor and the update that holds weak calibration directions.
//!
//! Measurements are residuals in pixels (distorted, through the shared camera model) whitened by
//! `pixel_sigma` (and `range_sigma` for a range row), so the noise of every row is `N(0, 1)`.

pub mod chi2;
pub mod config;
pub mod consistency;
pub mod error;
pub mod health;
pub mod init;
pub mod msckf;
pub mod propagator;
pub mod protection;
pub mod reinit;
pub mod state;
pub mod state_helper;
pub mod tracks;
pub mod triangulation;
pub mod update_global_pose;
pub mod update_msckf;

pub use config::{InitMode, MsckfConfig};
pub use error::FilterError;
pub use msckf::{FilterStats, Msckf, Start};

use state::FilterState;
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::RunHistory;
use vicalib_shared::monitor::information::InformationFlag;

/// Name of this estimator in run outputs.
pub const ESTIMATOR: &str = "msckf";

/// Runs the filter over a whole dataset in memory (no files).
pub fn run_msckf(dataset: &Dataset, config: &MsckfConfig) -> Result<RunHistory, FilterError> {
    run_msckf_with_progress(dataset, config, |_, _| {})
}

/// [`run_msckf`], calling `progress(imu_samples_done, imu_samples_total)` every 1000 IMU samples
/// and at the end.
pub fn run_msckf_with_progress(
    dataset: &Dataset,
    config: &MsckfConfig,
    progress: impl FnMut(usize, usize),
) -> Result<RunHistory, FilterError> {
    run_msckf_with_flags(dataset, config, progress).map(|(history, _)| history)
}

/// [`run_msckf_with_progress`], also returning the information monitor's flags
/// ([`Msckf::flags`]; empty unless `config.monitor` is active).
pub fn run_msckf_with_flags(
    dataset: &Dataset,
    config: &MsckfConfig,
    progress: impl FnMut(usize, usize),
) -> Result<(RunHistory, Vec<InformationFlag>), FilterError> {
    let clock = std::time::Instant::now();
    let start = msckf::start_for(config.init.mode, &dataset.imu, &dataset.groundtruth)?;
    let mut filter = Msckf::new(config, &dataset.sensor, start)?;
    let initial_covariance = filter.state().map(FilterState::joint_covariance);
    feed_dataset(&mut filter, dataset, progress)?;
    let history = RunHistory {
        estimator: ESTIMATOR.to_owned(),
        settings: serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        samples: filter.take_estimates(),
        wall_time_s: clock.elapsed().as_secs_f64(),
        initial_covariance,
        final_covariance: filter.state().map(FilterState::joint_covariance),
    };
    Ok((history, filter.take_flags()))
}

/// Feeds a whole dataset to `filter` in time order: each IMU sample after the frames and global
/// poses up to one second past it (the filter holds them until the IMU covers them).
pub fn feed_dataset(
    filter: &mut Msckf,
    dataset: &Dataset,
    mut progress: impl FnMut(usize, usize),
) -> Result<(), FilterError> {
    let mut frames = dataset.frames.iter().peekable();
    let mut poses = dataset.global_poses.iter().peekable();
    let total = dataset.imu.len();
    for (k, sample) in dataset.imu.iter().enumerate() {
        let horizon = sample.t + 1.0;
        while let Some(frame) = frames.next_if(|f| f.stamp <= horizon) {
            filter.feed_frame(frame.clone())?;
        }
        while let Some(pose) = poses.next_if(|p| p.t <= horizon) {
            filter.feed_global_pose(*pose)?;
        }
        filter.feed_imu(*sample)?;
        if k % 1000 == 0 {
            progress(k, total);
        }
    }
    filter.finish_imu()?;
    progress(total, total);
    Ok(())
}
