//! The dataset directory of INTERFACE.md: the in-memory [`Dataset`], its writer and validating readers.
//!
//! The simulator produces a [`Dataset`]; `run` reads one from disk; estimators consume it in memory.
//!
//! | file | content |
//! |---|---|
//! | `imu.csv` | `timestamp_ns,w_x,w_y,w_z,a_x,a_y,a_z` |
//! | `features.csv` | `timestamp_ns,feature_id,u,v` (+ `range` when range is measured), grouped by frame |
//! | `global_pose.csv` | optional: `timestamp_ns,p_x,p_y,p_z,q_x,q_y,q_z,q_w` (IMU pose in {G}) |
//! | `groundtruth.csv` | optional: `timestamp_ns,p_x,p_y,p_z,q_w,q_x,q_y,q_z,v_x,v_y,v_z,bw_x,bw_y,bw_z,ba_x,ba_y,ba_z` |
//! | `groundtruth_tum.txt` | with `groundtruth.csv`, write-only: `t p_x p_y p_z q_x q_y q_z q_w` (s, for evo) |
//! | `landmarks.csv` | optional: `feature_id,x,y,z` (true positions in {G}) |
//! | `sensor.toml` | sensors, noise, calibration truth and initial guess: see [`read_sensor_config`] |
//!
//! Times are integer nanoseconds in files and seconds in memory ([`seconds_to_ns`], [`ns_to_seconds`]),
//! so a dataset whose times are whole nanoseconds survives writing and reading exactly; floats are
//! written in their shortest round-trip form and read back bit-exactly. Pose quaternions are Hamilton
//! of `R_GI`, calibration quaternions Hamilton of `R_CI`; rotations read back within 1e-15 (the
//! quaternion-matrix conversions round).
//!
//! Two things are not represented: a frame without observations (`features.csv` has one line per
//! observation, so such a frame is not written), and a time finer than a nanosecond (rounded).
//! Everything else the readers either reproduce exactly or reject with a [`DatasetError`] that names
//! the file, the line, the column or key and what was expected; nothing is skipped or repaired. What
//! is allowed but worth telling (an IMU gap) is listed by [`dataset_warnings`]. Empty data is an
//! error for `imu.csv` (fewer than two samples) and `features.csv` (no observation); an optional file
//! with only its header means none.

mod csv;
mod error;
mod features_csv;
mod files;
mod imu_csv;
mod landmarks_csv;
mod poses_csv;
mod quaternion;
mod sensor_toml;
mod time;
mod types;
mod warnings;

#[cfg(test)]
mod proptests;
#[cfg(test)]
mod tests;

pub use error::{DatasetError, Field};
pub use files::read_text;
pub use sensor_toml::toml_error;
pub(crate) use sensor_toml::{format as format_sensor_toml, parse_table as parse_sensor_table};
pub use time::{ns_to_seconds, seconds_to_ns};
pub use types::*;
pub use warnings::{dataset_warnings, DatasetWarning};

use crate::imu::ImuSample;
use std::path::Path;

/// File names inside a dataset directory.
pub mod file_names {
    pub const SENSOR: &str = "sensor.toml";
    pub const IMU: &str = "imu.csv";
    pub const FEATURES: &str = "features.csv";
    pub const GLOBAL_POSE: &str = "global_pose.csv";
    pub const GROUNDTRUTH: &str = "groundtruth.csv";
    pub const GROUNDTRUTH_TUM: &str = "groundtruth_tum.txt";
    pub const LANDMARKS: &str = "landmarks.csv";
}

use file_names::*;

/// The text of every file the readers look at; `None` for an absent optional file.
struct Texts {
    sensor: String,
    imu: String,
    features: String,
    global_pose: Option<String>,
    groundtruth: Option<String>,
    landmarks: Option<String>,
}

/// Reads and validates the dataset in `dir`. `sensor.toml`, `imu.csv` and `features.csv` are required;
/// an absent `global_pose.csv`, `groundtruth.csv` or `landmarks.csv` means none.
pub fn read_dataset(dir: &Path) -> Result<Dataset, DatasetError> {
    let texts = Texts {
        sensor: files::read_text(&dir.join(SENSOR))?,
        imu: files::read_text(&dir.join(IMU))?,
        features: files::read_text(&dir.join(FEATURES))?,
        global_pose: files::read_optional_text(&dir.join(GLOBAL_POSE))?,
        groundtruth: files::read_optional_text(&dir.join(GROUNDTRUTH))?,
        landmarks: files::read_optional_text(&dir.join(LANDMARKS))?,
    };
    parse_dataset(dir, &texts)
}

/// Writes `dataset` into `dir` (created if needed), each file replaced atomically.
///
/// Every file is first formatted and read back with the readers, so nothing is written unless
/// [`read_dataset`] will accept the directory; the error then names the file and line the bad value
/// would have had. `global_pose.csv`, `groundtruth.csv` (with `groundtruth_tum.txt`) and
/// `landmarks.csv` are written only when they have rows; a stale copy from an earlier dataset in the
/// same directory is removed. Frames without observations are not written (see the module doc).
pub fn write_dataset(dir: &Path, dataset: &Dataset) -> Result<(), DatasetError> {
    let path = |name| dir.join(name);
    let truth = &dataset.groundtruth;
    let texts = Texts {
        sensor: sensor_toml::format(&path(SENSOR), &dataset.sensor)?,
        imu: imu_csv::format(&path(IMU), &dataset.imu)?,
        features: features_csv::format(
            &path(FEATURES),
            &dataset.frames,
            dataset.sensor.camera.measurement,
        )?,
        global_pose: (!dataset.global_poses.is_empty())
            .then(|| poses_csv::format_global_poses(&path(GLOBAL_POSE), &dataset.global_poses))
            .transpose()?,
        groundtruth: (!truth.is_empty())
            .then(|| poses_csv::format_groundtruth(&path(GROUNDTRUTH), truth))
            .transpose()?,
        landmarks: (!dataset.landmarks.is_empty())
            .then(|| landmarks_csv::format(&path(LANDMARKS), &dataset.landmarks)),
    };
    let tum = (!truth.is_empty())
        .then(|| poses_csv::format_tum(&path(GROUNDTRUTH_TUM), truth))
        .transpose()?;
    parse_dataset(dir, &texts)?;

    std::fs::create_dir_all(dir).map_err(|e| DatasetError::io(dir, e))?;
    let outputs = [
        (IMU, Some(&texts.imu)),
        (FEATURES, Some(&texts.features)),
        (GLOBAL_POSE, texts.global_pose.as_ref()),
        (GROUNDTRUTH, texts.groundtruth.as_ref()),
        (GROUNDTRUTH_TUM, tum.as_ref()),
        (LANDMARKS, texts.landmarks.as_ref()),
        (SENSOR, Some(&texts.sensor)),
    ];
    for (name, text) in outputs {
        match text {
            Some(text) => files::write_atomic(&path(name), text)?,
            None => files::remove_if_present(&path(name))?,
        }
    }
    Ok(())
}

/// Parses and cross-checks the files of a dataset directory `dir`.
fn parse_dataset(dir: &Path, texts: &Texts) -> Result<Dataset, DatasetError> {
    let sensor = sensor_toml::parse(&dir.join(SENSOR), &texts.sensor)?;
    let global_pose_path = dir.join(GLOBAL_POSE);
    let global_poses = match &texts.global_pose {
        Some(text) => poses_csv::parse_global_poses(&global_pose_path, text)?,
        None => Vec::new(),
    };
    if !global_poses.is_empty() && sensor.global_pose.is_none() {
        let field = Field::Column("timestamp_ns".to_owned());
        let expected = "no global pose measurements, as sensor.toml has no [global_pose] table";
        return Err(DatasetError::invalid(
            &global_pose_path,
            2,
            field,
            expected,
            "a measurement",
        ));
    }
    Ok(Dataset {
        imu: imu_csv::parse(&dir.join(IMU), &texts.imu)?,
        frames: features_csv::parse(
            &dir.join(FEATURES),
            &texts.features,
            sensor.camera.measurement,
        )?,
        global_poses,
        groundtruth: match &texts.groundtruth {
            Some(text) => poses_csv::parse_groundtruth(&dir.join(GROUNDTRUTH), text)?,
            None => Vec::new(),
        },
        landmarks: match &texts.landmarks {
            Some(text) => landmarks_csv::parse(&dir.join(LANDMARKS), text)?,
            None => Vec::new(),
        },
        sensor,
    })
}

/// Reads and validates `sensor.toml`:
///
/// ```toml
/// [camera]
/// model = "pinhole-radtan"
/// width = 752
/// height = 480
/// intrinsics = [fx, fy, cx, cy]
/// distortion = [k1, k2, p1, p2]
/// rate_hz = 20.0
/// pixel_sigma = 1.0
/// range_sigma = 0.01
/// measurement = "bearing"        # or "range", "range-bearing"
///
/// [imu]
/// rate_hz, gyro_noise_density, gyro_random_walk, accel_noise_density, accel_random_walk
///
/// [global_pose]                  # optional: present when global pose is measured
/// rate_hz, sigma_theta, sigma_p
///
/// [calibration.truth]            # optional: the true calibration (simulation)
/// q_CI = [x, y, z, w]            # Hamilton quaternion of R_CI (IMU to sensor)
/// p_CI = [x, y, z]
/// t_d = 0.04                     # t_C - t_I (s)
///
/// [calibration.initial]          # the estimators' initial guess and its 1-sigma
/// q_CI, p_CI, t_d, sigma_theta, sigma_p, sigma_t_d
/// ```
///
/// Every key is required except the `[global_pose]` and `[calibration.truth]` tables, and no other key
/// is allowed. Rates, noise densities, random walks, sigmas, image size and focal lengths must be
/// above zero, every number finite, quaternions (Hamilton `x, y, z, w` of `R_CI`) of unit norm within
/// 1e-6.
pub fn read_sensor_config(path: &Path) -> Result<SensorConfig, DatasetError> {
    parse_sensor_config(path, &files::read_text(path)?)
}

/// [`read_sensor_config`] of text already read from `path` (which names it in errors, unopened).
pub fn parse_sensor_config(path: &Path, text: &str) -> Result<SensorConfig, DatasetError> {
    sensor_toml::parse(path, text)
}

/// Reads `imu.csv`; timestamps must strictly increase.
pub fn read_imu(path: &Path) -> Result<Vec<ImuSample>, DatasetError> {
    parse_imu(path, &files::read_text(path)?)
}

/// [`read_imu`] of text already read from `path`.
pub fn parse_imu(path: &Path, text: &str) -> Result<Vec<ImuSample>, DatasetError> {
    imu_csv::parse(path, text)
}

/// Reads `features.csv` for a sensor that measures `measurement` (which decides the `range` column).
pub fn read_features(
    path: &Path,
    measurement: MeasurementKind,
) -> Result<Vec<Frame>, DatasetError> {
    parse_features(path, &files::read_text(path)?, measurement)
}

/// [`read_features`] of text already read from `path`.
pub fn parse_features(
    path: &Path,
    text: &str,
    measurement: MeasurementKind,
) -> Result<Vec<Frame>, DatasetError> {
    features_csv::parse(path, text, measurement)
}

/// Reads `global_pose.csv` (required here; [`read_dataset`] treats it as optional).
pub fn read_global_poses(path: &Path) -> Result<Vec<GlobalPose>, DatasetError> {
    parse_global_poses(path, &files::read_text(path)?)
}

/// [`read_global_poses`] of text already read from `path`.
pub fn parse_global_poses(path: &Path, text: &str) -> Result<Vec<GlobalPose>, DatasetError> {
    poses_csv::parse_global_poses(path, text)
}

/// Reads `groundtruth.csv` (required here; [`read_dataset`] treats it as optional).
pub fn read_groundtruth(path: &Path) -> Result<Vec<GroundTruth>, DatasetError> {
    parse_groundtruth(path, &files::read_text(path)?)
}

/// [`read_groundtruth`] of text already read from `path`.
pub fn parse_groundtruth(path: &Path, text: &str) -> Result<Vec<GroundTruth>, DatasetError> {
    poses_csv::parse_groundtruth(path, text)
}

/// Reads `landmarks.csv` (required here; [`read_dataset`] treats it as optional).
pub fn read_landmarks(path: &Path) -> Result<Vec<Landmark>, DatasetError> {
    parse_landmarks(path, &files::read_text(path)?)
}

/// [`read_landmarks`] of text already read from `path`.
pub fn parse_landmarks(path: &Path, text: &str) -> Result<Vec<Landmark>, DatasetError> {
    landmarks_csv::parse(path, text)
}
