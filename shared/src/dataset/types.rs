use crate::geometry::{Rot3, Vec3};
use crate::imu::{ImuNoise, ImuSample};
pub use crate::sensors::MeasurementKind;
use crate::sensors::PinholeRadtan;
use crate::state::{Calibration, ImuState};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// One measurement of one feature in one frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureObservation {
    /// Track identity (the same physical feature in every frame; equals its landmark id).
    pub id: u64,
    /// Distorted pixel coordinates.
    pub uv: Vector2<f64>,
    /// Range to the feature (m), when range is measured.
    pub range: Option<f64>,
}

/// All feature measurements of one sensor frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Sensor time stamp (s, sensor clock): taken at IMU time `stamp - t_d`.
    pub stamp: f64,
    pub observations: Vec<FeatureObservation>,
}

/// A global pose measurement (e.g. motion capture) of the IMU, at IMU time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GlobalPose {
    pub t: f64,
    /// Measured rotation from {G} into {I}.
    pub r_ig: Rot3,
    /// Measured position of the IMU in {G}.
    pub p_gi: Vec3,
}

/// True state of the IMU at IMU time `t`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub t: f64,
    pub state: ImuState,
}

/// A true feature position in {G}.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Landmark {
    pub id: u64,
    pub p_gf: Vec3,
}

/// The `[camera]` table of `sensor.toml`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraConfig {
    #[serde(flatten)]
    pub model: PinholeRadtan,
    pub rate_hz: f64,
    /// Pixel noise, 1-sigma (px).
    pub pixel_sigma: f64,
    /// Range noise, 1-sigma (m), used when range is measured.
    pub range_sigma: f64,
    pub measurement: MeasurementKind,
}

/// The `[imu]` table of `sensor.toml`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuConfig {
    pub rate_hz: f64,
    #[serde(flatten)]
    pub noise: ImuNoise,
}

/// The `[global_pose]` table of `sensor.toml`, present when global pose is measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GlobalPoseConfig {
    pub rate_hz: f64,
    /// Orientation noise, 1-sigma per axis (rad).
    pub sigma_theta: f64,
    /// Position noise, 1-sigma per axis (m).
    pub sigma_p: f64,
}

/// The estimators' initial calibration guess and its 1-sigma (`[calibration.initial]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationPrior {
    pub guess: Calibration,
    pub sigma_theta: f64,
    pub sigma_p: f64,
    pub sigma_t_d: f64,
}

/// Everything `sensor.toml` holds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorConfig {
    pub camera: CameraConfig,
    pub imu: ImuConfig,
    pub global_pose: Option<GlobalPoseConfig>,
    /// True calibration, when known (simulation).
    pub calibration_truth: Option<Calibration>,
    pub calibration_initial: CalibrationPrior,
}

/// A whole dataset in memory: what `simulate` writes and `run` reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    pub sensor: SensorConfig,
    /// IMU samples, strictly increasing in time.
    pub imu: Vec<ImuSample>,
    /// Sensor frames, strictly increasing in stamp.
    pub frames: Vec<Frame>,
    pub global_poses: Vec<GlobalPose>,
    /// True IMU states (empty for real data).
    pub groundtruth: Vec<GroundTruth>,
    /// True landmarks (empty for real data).
    pub landmarks: Vec<Landmark>,
}
