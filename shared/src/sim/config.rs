//! The simulation configuration: a TOML file whose sensor tables are those of `sensor.toml`.
//!
//! ```toml
//! seed = 0
//! motion = "random"              # a motion primitive, unless `trajectory` is given
//! measure_global_pose = false
//! # duration = 40.0              # optional (s): 40 s for a motion, the whole file for a trajectory
//! # trajectory = "path/tum.txt"  # optional: a TUM file, made continuous by a B-spline
//!
//! [motion_parameters]            # the trajectory module's MotionConfig
//! [features]                     # per_frame, min_depth, max_depth, optional max_track_length
//! [initial_bias]                 # gyro, accel: the true biases at the first IMU sample
//! [faults]                       # sensor faults (faults.rs), none by default
//!
//! [camera]                       # from here on, the layout of sensor.toml
//! [imu]
//! [global_pose]                  # its settings; measured only with measure_global_pose
//! [calibration.truth]
//! [calibration.initial]
//! ```
//!
//! A file may hold any part of this: it is laid over the defaults ([`SimConfig::default`], the
//! paper's Table II and MODEL.md's simulator settings) key by key, so a `sensor.toml` written by
//! `simulate` is itself a configuration that reproduces its sensors. The sensor tables are read by
//! the dataset module's own `sensor.toml` structs and checks; an unknown key anywhere is an error,
//! and every error names the file, the key and, for what the file holds, its line.

use crate::dataset::{
    format_sensor_toml, parse_sensor_table, read_text, toml_error, CalibrationPrior, CameraConfig,
    DatasetError, GlobalPoseConfig, ImuConfig, MeasurementKind, SensorConfig,
};
use crate::geometry::{rotation_from_jpl_xyzw, Rot3, Vec3};
use crate::imu::ImuNoise;
use crate::sensors::PinholeRadtan;
use crate::state::Calibration;
use crate::trajectory::{build_motion, Motion, MotionConfig};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::path::{Path, PathBuf};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

use super::faults::FaultConfig;
use super::SimError;

/// Length of a motion when the configuration gives none (s): the paper's localization runs.
pub const DEFAULT_DURATION: f64 = 40.0;

/// The top-level tables that have the layout of `sensor.toml`.
const SENSOR_TABLES: [&str; 4] = ["camera", "imu", "global_pose", "calibration"];

/// Everything a simulation needs; [`Default`] is the paper's Table II with MODEL.md's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Seed of every random stream (at most `i64::MAX`: TOML integers are signed).
    pub seed: u64,
    /// Length (s); `None`: [`DEFAULT_DURATION`] for a motion, the whole span of a trajectory file.
    pub duration: Option<f64>,
    /// The motion primitive, unless `trajectory` is given.
    pub motion: Motion,
    /// Parameters of the motion primitives.
    pub motion_parameters: MotionConfig,
    /// A TUM trajectory file to follow instead of `motion`.
    pub trajectory: Option<PathBuf>,
    /// Whether the global pose sensor measures (with the settings of `global_pose`).
    pub measure_global_pose: bool,
    pub features: FeatureConfig,
    /// True biases at the first IMU sample.
    pub initial_bias: ImuBias,
    pub camera: CameraConfig,
    pub imu: ImuConfig,
    /// Rate and noise of the global pose sensor.
    pub global_pose: GlobalPoseConfig,
    /// The true calibration of the aiding sensor.
    pub calibration_truth: Calibration,
    /// The estimators' initial guess and its 1-sigma.
    pub calibration_initial: CalibrationPrior,
    /// Sensor faults laid onto the clean simulation (`[faults]`, none by default).
    pub faults: FaultConfig,
}

/// How features are made (`[features]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    /// Features observed in every frame: new landmarks are spawned when fewer are tracked.
    pub per_frame: usize,
    /// Depth range (m, along the optical axis) of newly spawned landmarks.
    pub min_depth: f64,
    pub max_depth: f64,
    /// Frames after which a track ends even if its landmark is still in view; `None`: no limit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_track_length: Option<usize>,
}

impl Default for FeatureConfig {
    /// OpenVINS's simulation settings (MODEL.md): 100 features a frame, 5-7 m deep.
    fn default() -> Self {
        Self {
            per_frame: 100,
            min_depth: 5.0,
            max_depth: 7.0,
            max_track_length: None,
        }
    }
}

/// IMU biases (`[initial_bias]`): gyro (rad/s) and accelerometer (m/s^2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuBias {
    pub gyro: [f64; 3],
    pub accel: [f64; 3],
}

/// Why a configuration file cannot be used.
#[derive(Debug)]
pub enum ConfigError {
    /// The file cannot be read, is not TOML of the configuration's shape, or a sensor table holds a
    /// value out of range: the error names the file, the line and the key.
    File(DatasetError),
    /// A simulation setting of the file `path` is out of range ([`SimConfig::validate`]).
    Setting { path: PathBuf, error: SimError },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::File(error) => error.fmt(f),
            Self::Setting { path, error } => write!(f, "{}: {error}", path.display()),
        }
    }
}

impl std::error::Error for ConfigError {}

/// The simulation part of the file (the sensor tables go to the dataset module). Every key is
/// present once the file is laid over the defaults, except the optional ones.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SimFile {
    seed: u64,
    motion: Motion,
    measure_global_pose: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duration: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    trajectory: Option<PathBuf>,
    motion_parameters: MotionConfig,
    features: FeatureConfig,
    initial_bias: ImuBias,
    #[serde(default)]
    faults: FaultConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        // The paper's initial guess, a JPL quaternion (vector first).
        let initial_rotation = rotation_from_jpl_xyzw([0.0099, 0.0198, -0.0099, 0.9997])
            .expect("a non-zero quaternion");
        Self {
            seed: 0,
            duration: None,
            motion: Motion::Random,
            motion_parameters: MotionConfig::default(),
            trajectory: None,
            measure_global_pose: false,
            features: FeatureConfig::default(),
            initial_bias: ImuBias::default(),
            camera: CameraConfig {
                model: PinholeRadtan::default(),
                rate_hz: 10.0,
                pixel_sigma: 1.0,
                range_sigma: 0.01,
                measurement: MeasurementKind::Bearing,
            },
            imu: ImuConfig {
                rate_hz: 400.0,
                noise: ImuNoise::default(),
            },
            // A motion-capture-like sensor: 10 Hz, 0.01 rad and 0.01 m per axis.
            global_pose: GlobalPoseConfig {
                rate_hz: 10.0,
                sigma_theta: 0.01,
                sigma_p: 0.01,
            },
            calibration_truth: Calibration {
                r_ci: Rot3::identity(),
                p_ci: Vec3::new(0.01, 0.02, 0.02),
                t_d: 0.04,
            },
            calibration_initial: CalibrationPrior {
                guess: Calibration {
                    r_ci: initial_rotation,
                    p_ci: Vec3::new(0.05, 0.06, -0.02),
                    t_d: 0.02,
                },
                sigma_theta: 0.04,
                sigma_p: 0.05,
                sigma_t_d: 0.02,
            },
            faults: FaultConfig::default(),
        }
    }
}

impl SimConfig {
    /// The same configuration with every sensor noise set to zero (pixel and range noise, IMU white
    /// noise and bias random walks, global pose noise): exact measurements of the truth, for tests
    /// that an estimator stays at the truth or that a model reproduces the measurements.
    pub fn noise_free(mut self) -> Self {
        self.camera.pixel_sigma = 0.0;
        self.camera.range_sigma = 0.0;
        self.imu.noise = crate::imu::ImuNoise {
            gyro_noise_density: 0.0,
            gyro_random_walk: 0.0,
            accel_noise_density: 0.0,
            accel_random_walk: 0.0,
        };
        self.global_pose.sigma_theta = 0.0;
        self.global_pose.sigma_p = 0.0;
        self
    }

    /// Reads a configuration file: its keys laid over the defaults. A relative `trajectory` path is
    /// taken relative to the file's directory.
    pub fn from_toml_file(path: &Path) -> Result<Self, ConfigError> {
        let text = read_text(path).map_err(ConfigError::File)?;
        let mut config = Self::from_toml_str(&text, path)?;
        if let (Some(trajectory), Some(dir)) = (&config.trajectory, path.parent()) {
            config.trajectory = Some(dir.join(trajectory));
        }
        Ok(config)
    }

    /// Reads configuration text; `path` names it in errors (and is not opened).
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let user =
            DeTable::parse(text).map_err(|e| ConfigError::File(toml_error(path, text, &e)))?;
        let defaults_text = Self::default().to_toml();
        let mut merged = DeTable::parse(&defaults_text).expect("the default configuration parses");
        overlay(merged.get_mut(), user.into_inner());
        let span = merged.span();
        let (sensor_table, sim_table): (DeTable, DeTable) = merged
            .into_inner()
            .into_iter()
            .partition(|(key, _)| SENSOR_TABLES.contains(&key.get_ref().as_ref()));
        let sensor = parse_sensor_table(path, text, Spanned::new(span.clone(), sensor_table))
            .map_err(ConfigError::File)?;
        let sim = SimFile::deserialize(toml::de::Deserializer::from(Spanned::new(span, sim_table)))
            .map_err(|e| ConfigError::File(toml_error(path, text, &e)))?;
        let config = Self::from_parts(sim, sensor);
        config.validate().map_err(|error| ConfigError::Setting {
            path: path.to_owned(),
            error,
        })?;
        Ok(config)
    }

    /// The whole configuration as TOML (what `simulate --print-config` prints), readable by
    /// [`Self::from_toml_str`]. The optional keys that are unset appear as comments.
    ///
    /// Panics if `seed` exceeds `i64::MAX`, which TOML cannot hold ([`Self::validate`] rejects it).
    pub fn to_toml(&self) -> String {
        let trajectory = self
            .trajectory
            .as_ref()
            .map(|p| PathBuf::from(p.to_string_lossy().into_owned()));
        let sim = SimFile {
            seed: self.seed,
            motion: self.motion,
            measure_global_pose: self.measure_global_pose,
            duration: self.duration,
            trajectory,
            motion_parameters: self.motion_parameters.clone(),
            features: self.features,
            initial_bias: self.initial_bias,
            faults: self.faults.clone(),
        };
        let sim_text = toml::to_string(&sim).expect("a seed within TOML's integers");
        let sensor = SensorConfig {
            global_pose: Some(self.global_pose),
            ..self.sensor_config()
        };
        let sensor_text =
            format_sensor_toml(Path::new("sensor.toml"), &sensor).expect("sensor tables serialize");
        format!("{}{sim_text}\n{sensor_text}", unset_keys(self))
    }

    /// The sensors as the dataset's `sensor.toml` holds them (`global_pose` only when measured).
    pub fn sensor_config(&self) -> SensorConfig {
        SensorConfig {
            camera: self.camera,
            imu: self.imu,
            global_pose: self.measure_global_pose.then_some(self.global_pose),
            calibration_truth: Some(self.calibration_truth),
            calibration_initial: self.calibration_initial,
        }
    }

    /// Checks every setting the simulator uses (not the trajectory file, which is only read by the
    /// simulation). Noise sigmas may be zero here (noise-free data), though not in a file.
    pub fn validate(&self) -> Result<(), SimError> {
        self.validate_settings()?;
        if self.trajectory.is_none() {
            build_motion(self.motion, &self.motion_parameters, self.duration())
                .map_err(SimError::Motion)?;
        }
        Ok(())
    }

    /// [`Self::validate`] without the motion parameters: what a simulation along any trajectory needs.
    pub(super) fn validate_settings(&self) -> Result<(), SimError> {
        self.faults.validate()?;
        let at_least_zero = "a finite number at least zero";
        let above_zero = "a finite number above zero";
        let n = &self.imu.noise;
        let mut non_negative = vec![
            ("camera.pixel_sigma", self.camera.pixel_sigma),
            ("camera.range_sigma", self.camera.range_sigma),
            ("imu.gyro_noise_density", n.gyro_noise_density),
            ("imu.gyro_random_walk", n.gyro_random_walk),
            ("imu.accel_noise_density", n.accel_noise_density),
            ("imu.accel_random_walk", n.accel_random_walk),
        ];
        let mut rates = vec![
            ("camera.rate_hz", self.camera.rate_hz),
            ("imu.rate_hz", self.imu.rate_hz),
        ];
        if self.measure_global_pose {
            non_negative.push(("global_pose.sigma_theta", self.global_pose.sigma_theta));
            non_negative.push(("global_pose.sigma_p", self.global_pose.sigma_p));
            rates.push(("global_pose.rate_hz", self.global_pose.rate_hz));
        }
        for (key, value) in non_negative {
            check(key, value.is_finite() && value >= 0.0, at_least_zero, value)?;
        }
        for (key, value) in rates {
            let period_ok = value.is_finite() && value > 0.0 && value <= 1e9;
            check(
                key,
                period_ok,
                "a rate above zero and at most 1e9 Hz",
                value,
            )?;
        }
        let f = &self.features;
        let mut positive = vec![
            ("features.min_depth", f.min_depth),
            ("camera.intrinsics[0]", self.camera.model.fx()),
            ("camera.intrinsics[1]", self.camera.model.fy()),
        ];
        if let Some(duration) = self.duration {
            positive.push(("duration", duration));
        }
        for (key, value) in positive {
            check(key, value.is_finite() && value > 0.0, above_zero, value)?;
        }
        let depth_ok = f.max_depth.is_finite() && f.max_depth >= f.min_depth;
        let expected = format!("a depth at least features.min_depth ({})", f.min_depth);
        check("features.max_depth", depth_ok, &expected, f.max_depth)?;
        check(
            "features.per_frame",
            f.per_frame > 0,
            "at least 1",
            f.per_frame,
        )?;
        if let Some(length) = f.max_track_length {
            check(
                "features.max_track_length",
                length > 0,
                "at least 1",
                length,
            )?;
        }
        let size = (self.camera.model.width, self.camera.model.height);
        let size_ok = size.0 > 0 && size.1 > 0;
        check(
            "camera.width",
            size_ok,
            "an image of at least one pixel",
            format!("{}x{}", size.0, size.1),
        )?;
        let truth = &self.calibration_truth;
        let finite = [
            ("initial_bias.gyro", self.initial_bias.gyro.to_vec()),
            ("initial_bias.accel", self.initial_bias.accel.to_vec()),
            (
                "calibration.truth.p_CI",
                truth.p_ci.iter().copied().collect(),
            ),
            ("calibration.truth.t_d", vec![truth.t_d]),
        ];
        for (key, values) in finite {
            let ok = values.iter().all(|x| x.is_finite());
            check(key, ok, "finite numbers", format!("{values:?}"))?;
        }
        let seed_ok = i64::try_from(self.seed).is_ok();
        check(
            "seed",
            seed_ok,
            "at most 2^63 - 1 (a TOML integer)",
            self.seed,
        )
    }

    /// The simulated length (s) of a motion: `duration`, or [`DEFAULT_DURATION`].
    pub fn duration(&self) -> f64 {
        self.duration.unwrap_or(DEFAULT_DURATION)
    }

    fn from_parts(sim: SimFile, sensor: SensorConfig) -> Self {
        let defaults = Self::default();
        Self {
            seed: sim.seed,
            duration: sim.duration,
            motion: sim.motion,
            motion_parameters: sim.motion_parameters,
            trajectory: sim.trajectory,
            measure_global_pose: sim.measure_global_pose,
            features: sim.features,
            initial_bias: sim.initial_bias,
            camera: sensor.camera,
            imu: sensor.imu,
            global_pose: sensor.global_pose.unwrap_or(defaults.global_pose),
            calibration_truth: sensor
                .calibration_truth
                .unwrap_or(defaults.calibration_truth),
            calibration_initial: sensor.calibration_initial,
            faults: sim.faults,
        }
    }
}

/// `Err(SimError::Setting)` unless `ok`.
fn check(key: &str, ok: bool, expected: &str, found: impl fmt::Display) -> Result<(), SimError> {
    if ok {
        Ok(())
    } else {
        Err(SimError::Setting {
            key: key.to_owned(),
            expected: expected.to_owned(),
            found: found.to_string(),
        })
    }
}

/// Comment lines naming the optional keys that `config` leaves unset, with their meaning.
fn unset_keys(config: &SimConfig) -> String {
    let mut text = String::from(
        "# vicalib simulate configuration: a file may hold any part of it.\n\
         # Optional keys, unset here:\n",
    );
    if config.duration.is_none() {
        text += "#   duration = 40.0         (s; unset: 40 s for a motion, the whole trajectory file)\n";
    }
    if config.trajectory.is_none() {
        text += "#   trajectory = \"tum.txt\"  (a TUM trajectory to follow instead of `motion`)\n";
    }
    if config.features.max_track_length.is_none() {
        text += "#   [features] max_track_length = 20  (frames; unset: tracks end out of view)\n";
    }
    text
}

/// Lays `over` onto `base` key by key: tables merge recursively, any other value replaces.
fn overlay<'i>(base: &mut DeTable<'i>, over: DeTable<'i>) {
    for (key, value) in over {
        let span = value.span();
        let existing = base.get_mut(key.get_ref().as_ref()).map(Spanned::get_mut);
        match (value.into_inner(), existing) {
            (DeValue::Table(over), Some(DeValue::Table(inner))) => overlay(inner, over),
            (value, _) => {
                base.remove(key.get_ref().as_ref());
                base.insert(key, Spanned::new(span, value));
            }
        }
    }
}

impl Serialize for SimConfig {
    /// As [`SimConfig::to_toml`]'s tables.
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let table: toml::Table =
            toml::from_str(&self.to_toml()).map_err(serde::ser::Error::custom)?;
        table.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for SimConfig {
    /// Any subset of the configuration, laid over the defaults (as [`SimConfig::from_toml_str`]; the
    /// errors name the key, and a line of the subset as TOML).
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let table = toml::Table::deserialize(deserializer)?;
        let text = toml::to_string(&table).map_err(serde::de::Error::custom)?;
        Self::from_toml_str(&text, Path::new("simulation configuration"))
            .map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation_error;

    fn read(text: &str) -> Result<SimConfig, ConfigError> {
        SimConfig::from_toml_str(text, Path::new("sim.toml"))
    }

    fn message(text: &str) -> String {
        read(text)
            .expect_err("an invalid configuration")
            .to_string()
    }

    /// `config` with the rotations of `reference`, after checking that they agree within 1e-15
    /// (rotations pass through quaternions in the file).
    fn with_rotations_of(mut config: SimConfig, reference: &SimConfig) -> SimConfig {
        let pairs = [
            (
                &mut config.calibration_truth.r_ci,
                reference.calibration_truth.r_ci,
            ),
            (
                &mut config.calibration_initial.guess.r_ci,
                reference.calibration_initial.guess.r_ci,
            ),
        ];
        for (read, expected) in pairs {
            assert!(rotation_error(read, &expected).norm() < 1e-15);
            *read = expected;
        }
        config
    }

    #[test]
    fn the_printed_default_reads_back_as_the_default() {
        let default = SimConfig::default();
        let text = default.to_toml();
        let read_back = read(&text).expect("the default");
        assert_eq!(read_back.to_toml(), text);
        assert_eq!(with_rotations_of(read_back, &default), default);
        assert_eq!(read("").expect("an empty file"), default);
        assert!(text.contains("#   duration = 40.0") && text.contains("[calibration.initial]"));
        let q = rotation_from_jpl_xyzw([0.0099, 0.0198, -0.0099, 0.9997]).expect("rotation");
        assert!(rotation_error(&default.calibration_initial.guess.r_ci, &q).norm() < 1e-15);
    }

    #[test]
    fn a_file_overrides_only_the_keys_it_holds() {
        let text = "seed = 5\nduration = 30.0\nmotion = \"one-axis-rotation\"\n\
                    [motion_parameters]\nspeed = 2.0\n[features]\nmax_track_length = 7\n\
                    [camera]\npixel_sigma = 2.0\n[calibration.truth]\nt_d = 0.0\n";
        let mut expected = SimConfig {
            seed: 5,
            duration: Some(30.0),
            motion: Motion::OneAxisRotation,
            ..SimConfig::default()
        };
        expected.motion_parameters.speed = 2.0;
        expected.features.max_track_length = Some(7);
        expected.camera.pixel_sigma = 2.0;
        expected.calibration_truth.t_d = 0.0;
        let config = read(text).expect("a partial file");
        assert_eq!(with_rotations_of(config, &expected), expected);
    }

    #[test]
    fn a_written_sensor_toml_configures_the_same_sensors() {
        let mut source = SimConfig {
            measure_global_pose: true,
            ..SimConfig::default()
        };
        source.camera.rate_hz = 20.0;
        source.camera.measurement = MeasurementKind::RangeBearing;
        source.camera.model.distortion = [-0.28, 0.07, 2e-4, 2e-5];
        source.imu.rate_hz = 200.0;
        source.global_pose.sigma_p = 0.002;
        source.calibration_truth.t_d = -0.01;
        source.calibration_initial.sigma_t_d = 0.05;
        let sensor = source.sensor_config();
        let text = format_sensor_toml(Path::new("sensor.toml"), &sensor).expect("formatted");
        let config = read(&text).expect("a sensor.toml");
        let expected = SimConfig {
            measure_global_pose: false,
            ..source
        };
        assert_eq!(with_rotations_of(config, &expected), expected);
    }

    #[test]
    fn unknown_keys_are_errors_naming_file_line_and_key() {
        let cases = [
            ("colour = 1", "sim.toml:1: unknown field `colour`"),
            (
                "seed = 1\n[camera]\nextra = 1",
                "sim.toml:3: unknown field `extra`",
            ),
            (
                "[features]\ndepth = 3.0",
                "sim.toml:2: unknown field `depth`",
            ),
            (
                "[motion_parameters]\nradius = 1.0",
                "sim.toml:2: unknown field `radius`",
            ),
            (
                "[calibration.initia]\nt_d = 0.0",
                "sim.toml:1: unknown field `initia`",
            ),
        ];
        for (text, start) in cases {
            let message = message(text);
            assert!(message.starts_with(start), "{text}: {message}");
        }
    }

    #[test]
    fn values_out_of_range_are_errors_naming_file_and_key() {
        let cases: [(&str, &[&str]); 6] = [
            (
                "[camera]\nrate_hz = 0.0",
                &["sim.toml:2:", "key 'camera.rate_hz'", "above zero"],
            ),
            (
                "[features]\nper_frame = 0",
                &["sim.toml: key 'features.per_frame'", "at least 1"],
            ),
            (
                "[motion_parameters]\nspeed = nan",
                &["sim.toml:", "`speed`", "finite"],
            ),
            (
                "motion = \"circle\"",
                &["sim.toml:1:", "unknown variant `circle`", "random"],
            ),
            ("seed = -1", &["sim.toml:1:", "seed = -1"]),
            ("[camera\nrate_hz = 1.0", &["sim.toml:1:"]),
        ];
        for (text, parts) in cases {
            let message = message(text);
            for part in parts {
                assert!(message.contains(part), "{text}: {message} lacks {part}");
            }
            assert!(!message.contains('\n'), "{message}");
        }
    }

    #[test]
    fn a_relative_trajectory_is_found_beside_the_file() {
        let dir = tempfile::tempdir().expect("temporary directory");
        let path = dir.path().join("sim.toml");
        std::fs::write(&path, "trajectory = \"tum.txt\"\n").expect("written");
        let config = SimConfig::from_toml_file(&path).expect("a configuration");
        assert_eq!(config.trajectory, Some(dir.path().join("tum.txt")));
        let missing = SimConfig::from_toml_file(&dir.path().join("none.toml")).unwrap_err();
        assert!(matches!(
            missing,
            ConfigError::File(DatasetError::Missing { .. })
        ));
    }

    #[test]
    fn serde_reads_a_subset_inside_another_document() {
        #[derive(Debug, Serialize, Deserialize)]
        struct Study {
            simulation: SimConfig,
        }
        let study: Study =
            toml::from_str("[simulation]\nseed = 3\n[simulation.camera]\npixel_sigma = 2.0\n")
                .expect("a study");
        assert_eq!(
            (study.simulation.seed, study.simulation.camera.pixel_sigma),
            (3, 2.0)
        );
        let error = toml::from_str::<Study>("[simulation]\ncolour = 1\n").unwrap_err();
        assert!(
            error.to_string().contains("unknown field `colour`"),
            "{error}"
        );
        let default = Study {
            simulation: SimConfig::default(),
        };
        let text = toml::to_string(&default).expect("serialized");
        let back: Study = toml::from_str(&text).expect("read back");
        let expected = SimConfig::default();
        assert_eq!(with_rotations_of(back.simulation, &expected), expected);
    }
}
