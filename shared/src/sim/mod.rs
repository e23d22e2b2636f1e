//! Simulator of IMU, feature and global-pose measurements along a trajectory.
//!
//! [`simulate`] turns a [`SimConfig`] into a [`Dataset`]: the trajectory (a motion primitive, or a
//! TUM file fitted by a B-spline), then, from one seed with one independent random stream per
//! sensor (`noise.rs`, so enabling the global pose sensor does not change the IMU noise):
//!
//! - the IMU at its rate on an integer-nanosecond grid `t_k = k * period` covering the duration, with
//!   white noise and bias random walks, and the ground truth at every sample (`imu.rs`);
//! - the aiding sensor's frames at its rate on the *sensor* clock: stamp `s` (integer ns) is taken at
//!   IMU time `s - t_d`; only stamps whose IMU time lies inside the IMU span are kept. Each frame
//!   observes `per_frame` landmarks of a persistent map, spawning new ones as tracks are lost
//!   (`features.rs`);
//! - optionally the global pose, at IMU time on its own grid (`global_pose.rs`);
//! - the landmark map, ids equal to the track ids;
//! - then the configured sensor faults, from their own stream (`faults.rs`).
//!
//! Every time is a whole number of nanoseconds (`clock.rs`), so writing and reading the dataset
//! returns it exactly.

mod clock;
mod config;
mod faults;
mod features;
mod global_pose;
mod imu;
mod noise;
#[cfg(test)]
mod tests;

pub use config::{ConfigError, FeatureConfig, ImuBias, SimConfig, DEFAULT_DURATION};
pub use faults::{FaultConfig, Interval, OutlierBurst, Saturation};

use crate::dataset::{ns_to_seconds, Dataset};
use crate::trajectory::{
    build_motion, load_tum_trajectory, MotionConfigError, Trajectory, TrajectoryLoadError,
};
use clock::Period;
use noise::{stream, Stream};
use std::fmt;

/// Why a simulation cannot run.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// A setting is out of range; `key` is its dotted name in the TOML configuration.
    Setting {
        key: String,
        expected: String,
        found: String,
    },
    /// The motion parameters do not define the motion.
    Motion(MotionConfigError),
    /// The trajectory file cannot be read or fitted.
    Trajectory(TrajectoryLoadError),
    /// The duration asked for is longer than the trajectory (s).
    DurationBeyondTrajectory { duration: f64, available: f64 },
    /// The duration holds fewer than two IMU samples.
    TooShort { duration: f64, imu_period: f64 },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Setting {
                key,
                expected,
                found,
            } => write!(f, "key '{key}': expected {expected}, found '{found}'"),
            Self::Motion(error) => write!(f, "{error}"),
            Self::Trajectory(error) => write!(f, "{error}"),
            Self::DurationBeyondTrajectory {
                duration,
                available,
            } => write!(
                f,
                "duration {duration} s is longer than the trajectory, which spans {available} s"
            ),
            Self::TooShort {
                duration,
                imu_period,
            } => write!(
                f,
                "duration {duration} s holds fewer than two IMU samples {imu_period} s apart"
            ),
        }
    }
}

impl std::error::Error for SimError {}

/// Simulates `config`: along its trajectory file if it names one, else along its motion primitive
/// over [`SimConfig::duration`].
pub fn simulate(config: &SimConfig) -> Result<Dataset, SimError> {
    config.validate()?;
    match &config.trajectory {
        Some(path) => {
            let spline = load_tum_trajectory(path, None).map_err(SimError::Trajectory)?;
            simulate_along(config, &spline)
        }
        None => {
            let motion = build_motion(config.motion, &config.motion_parameters, config.duration())
                .map_err(SimError::Motion)?;
            simulate_along(config, &motion)
        }
    }
}

/// Simulates `config` along `trajectory` (its `motion`, `motion_parameters` and `trajectory` are
/// not used), over `[start, start + duration]`, the whole trajectory when `duration` is `None`.
pub fn simulate_along(
    config: &SimConfig,
    trajectory: &dyn Trajectory,
) -> Result<Dataset, SimError> {
    config.validate_settings()?;
    let start = trajectory.start();
    let available = trajectory.end() - start;
    let duration = config.duration.unwrap_or(available);
    // A relative nanosecond of slack: a duration given as the span itself must pass.
    if duration > available * (1.0 + 1e-12) + 1e-9 {
        return Err(SimError::DurationBeyondTrajectory {
            duration,
            available,
        });
    }
    let imu_period = Period::from_rate(config.imu.rate_hz);
    let ticks: Vec<i64> = imu_period.ticks(start, start + duration).collect();
    if ticks.len() < 2 {
        return Err(SimError::TooShort {
            duration,
            imu_period: imu_period.seconds(),
        });
    }
    let span = (
        ns_to_seconds(ticks[0]),
        ns_to_seconds(ticks[ticks.len() - 1]),
    );
    let seed = config.seed;
    let imu = imu::simulate_imu(
        trajectory,
        &ticks,
        imu_period.seconds(),
        &config.imu.noise,
        &config.initial_bias,
        &mut stream(seed, Stream::Imu),
    );
    let features =
        features::simulate_features(trajectory, config, span, &mut stream(seed, Stream::Camera));
    let global_poses = if config.measure_global_pose {
        let rng = &mut stream(seed, Stream::GlobalPose);
        global_pose::simulate_global_poses(trajectory, &config.global_pose, span, rng)
    } else {
        Vec::new()
    };
    let mut dataset = Dataset {
        sensor: config.sensor_config(),
        imu: imu.samples,
        frames: features.frames,
        global_poses,
        groundtruth: imu.truth,
        landmarks: features.landmarks,
    };
    config
        .faults
        .apply(&mut dataset, &config.calibration_truth, seed);
    Ok(dataset)
}
