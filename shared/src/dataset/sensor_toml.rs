//! `sensor.toml`: camera, IMU, global pose sensor, true calibration and the estimators' initial guess.
//!
//! The layout is documented on [`super::read_sensor_config`].
//!
//! The file structs below mirror the text one to one (`deny_unknown_fields`: an unknown key is an
//! error, as is a missing one) and keep each value's span, so that a value that parses but makes no
//! sense (a zero rate, a non-unit quaternion, `nan`) is reported with its line.

use super::error::{DatasetError, Field};
use super::quaternion::{self, unit_rotation};
use super::types::{
    CalibrationPrior, CameraConfig, GlobalPoseConfig, ImuConfig, MeasurementKind, SensorConfig,
};
use crate::geometry::{hamilton_xyzw, Rot3, Vec3};
use crate::imu::ImuNoise;
use crate::sensors::PinholeRadtan;
use crate::state::Calibration;
use serde::{Deserialize, Serialize};
use std::fmt::Display;
use std::path::Path;
use toml::de::DeTable;
use toml::Spanned;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorFile {
    camera: CameraTable,
    imu: ImuTable,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    global_pose: Option<GlobalPoseTable>,
    calibration: CalibrationTables,
}

/// The only camera model so far.
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum CameraModel {
    PinholeRadtan,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraTable {
    model: CameraModel,
    width: Spanned<u32>,
    height: Spanned<u32>,
    intrinsics: Spanned<[f64; 4]>,
    distortion: Spanned<[f64; 4]>,
    rate_hz: Spanned<f64>,
    pixel_sigma: Spanned<f64>,
    range_sigma: Spanned<f64>,
    measurement: MeasurementKind,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImuTable {
    rate_hz: Spanned<f64>,
    gyro_noise_density: Spanned<f64>,
    gyro_random_walk: Spanned<f64>,
    accel_noise_density: Spanned<f64>,
    accel_random_walk: Spanned<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GlobalPoseTable {
    rate_hz: Spanned<f64>,
    sigma_theta: Spanned<f64>,
    sigma_p: Spanned<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationTables {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    truth: Option<CalibrationTable>,
    initial: InitialCalibrationTable,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationTable {
    #[serde(rename = "q_CI")]
    q_ci: Spanned<[f64; 4]>,
    #[serde(rename = "p_CI")]
    p_ci: Spanned<[f64; 3]>,
    t_d: Spanned<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct InitialCalibrationTable {
    #[serde(rename = "q_CI")]
    q_ci: Spanned<[f64; 4]>,
    #[serde(rename = "p_CI")]
    p_ci: Spanned<[f64; 3]>,
    t_d: Spanned<f64>,
    sigma_theta: Spanned<f64>,
    sigma_p: Spanned<f64>,
    sigma_t_d: Spanned<f64>,
}

/// The text of `sensor.toml` (to be written at `path`).
pub(crate) fn format(path: &Path, sensor: &SensorConfig) -> Result<String, DatasetError> {
    toml::to_string(&SensorFile::from(sensor)).map_err(|e| DatasetError::Toml {
        path: path.to_owned(),
        line: None,
        message: e.to_string(),
        source_line: String::new(),
    })
}

/// The sensor configuration of `sensor.toml` text read from `path`.
pub(super) fn parse(path: &Path, text: &str) -> Result<SensorConfig, DatasetError> {
    let table = DeTable::parse(text).map_err(|e| toml_error(path, text, &e))?;
    parse_table(path, text, table)
}

/// The sensor configuration held by `table`, a parsed TOML document whose spans point into `text`
/// (read from `path`). Besides [`parse`], the simulator's configuration uses it: its sensor tables
/// have the layout of `sensor.toml`, laid over the defaults before they come here.
pub(crate) fn parse_table(
    path: &Path,
    text: &str,
    table: Spanned<DeTable<'_>>,
) -> Result<SensorConfig, DatasetError> {
    let file = SensorFile::deserialize(toml::de::Deserializer::from(table))
        .map_err(|e| toml_error(path, text, &e))?;
    file.to_config(&Checker { path, text })
}

/// A TOML error of `text` (read from `path`), with the line and the text of the line it points at.
pub fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> DatasetError {
    let line = e.span().map(|span| line_of(text, span.start));
    let source_line = line
        .and_then(|l| text.lines().nth(l - 1))
        .unwrap_or("")
        .trim()
        .to_owned();
    DatasetError::Toml {
        path: path.to_owned(),
        line,
        message: e.message().trim().to_owned(),
        source_line,
    }
}

/// The 1-based line of byte `offset` of `text`.
fn line_of(text: &str, offset: usize) -> usize {
    1 + text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// A value as written, without a span (spans only matter when reading).
fn unspanned<T>(value: T) -> Spanned<T> {
    Spanned::new(0..0, value)
}

/// What the values of `sensor.toml` must be; errors name the key and the line of the value.
struct Checker<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Checker<'_> {
    fn invalid(
        &self,
        key: &str,
        span: std::ops::Range<usize>,
        expected: &str,
        found: impl Display,
    ) -> DatasetError {
        DatasetError::invalid(
            self.path,
            line_of(self.text, span.start),
            Field::Key(key.to_owned()),
            expected,
            found,
        )
    }

    fn finite(&self, key: &str, value: &Spanned<f64>) -> Result<f64, DatasetError> {
        let x = *value.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.invalid(key, value.span(), "a finite number", x))
        }
    }

    /// A rate, a noise density, a sigma or a focal length: finite and above zero.
    fn positive(&self, key: &str, value: &Spanned<f64>) -> Result<f64, DatasetError> {
        let x = *value.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.invalid(key, value.span(), "a finite number above zero", x))
        }
    }

    /// An image size in pixels.
    fn pixels(&self, key: &str, value: &Spanned<u32>) -> Result<u32, DatasetError> {
        match *value.get_ref() {
            0 => Err(self.invalid(key, value.span(), "a size of at least one pixel", 0)),
            n => Ok(n),
        }
    }

    /// Every element of an array finite.
    fn finite_array<const N: usize>(
        &self,
        key: &str,
        value: &Spanned<[f64; N]>,
    ) -> Result<[f64; N], DatasetError> {
        let array = *value.get_ref();
        match array.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(self.invalid(
                &format!("{key}[{i}]"),
                value.span(),
                "a finite number",
                array[i],
            )),
            None => Ok(array),
        }
    }

    fn rotation(&self, key: &str, value: &Spanned<[f64; 4]>) -> Result<Rot3, DatasetError> {
        let q = self.finite_array(key, value)?;
        unit_rotation(q).map_err(|norm| {
            self.invalid(
                key,
                value.span(),
                quaternion::EXPECTED_UNIT,
                quaternion::describe(q, norm),
            )
        })
    }

    /// The calibration held in the keys `table.q_CI`, `table.p_CI`, `table.t_d`.
    fn calibration(
        &self,
        table: &str,
        q_ci: &Spanned<[f64; 4]>,
        p_ci: &Spanned<[f64; 3]>,
        t_d: &Spanned<f64>,
    ) -> Result<Calibration, DatasetError> {
        Ok(Calibration {
            r_ci: self.rotation(&format!("{table}.q_CI"), q_ci)?,
            p_ci: Vec3::from(self.finite_array(&format!("{table}.p_CI"), p_ci)?),
            t_d: self.finite(&format!("{table}.t_d"), t_d)?,
        })
    }
}

impl SensorFile {
    fn to_config(&self, check: &Checker) -> Result<SensorConfig, DatasetError> {
        let c = &self.camera;
        let intrinsics = check.finite_array("camera.intrinsics", &c.intrinsics)?;
        for (i, name) in [(0, "fx"), (1, "fy")] {
            if intrinsics[i] <= 0.0 {
                let expected = format!("a focal length {name} above zero");
                return Err(check.invalid(
                    &format!("camera.intrinsics[{i}]"),
                    c.intrinsics.span(),
                    &expected,
                    intrinsics[i],
                ));
            }
        }
        let camera = CameraConfig {
            model: PinholeRadtan {
                width: check.pixels("camera.width", &c.width)?,
                height: check.pixels("camera.height", &c.height)?,
                intrinsics,
                distortion: check.finite_array("camera.distortion", &c.distortion)?,
            },
            rate_hz: check.positive("camera.rate_hz", &c.rate_hz)?,
            pixel_sigma: check.positive("camera.pixel_sigma", &c.pixel_sigma)?,
            range_sigma: check.positive("camera.range_sigma", &c.range_sigma)?,
            measurement: c.measurement,
        };
        let i = &self.imu;
        let imu = ImuConfig {
            rate_hz: check.positive("imu.rate_hz", &i.rate_hz)?,
            noise: ImuNoise {
                gyro_noise_density: check
                    .positive("imu.gyro_noise_density", &i.gyro_noise_density)?,
                gyro_random_walk: check.positive("imu.gyro_random_walk", &i.gyro_random_walk)?,
                accel_noise_density: check
                    .positive("imu.accel_noise_density", &i.accel_noise_density)?,
                accel_random_walk: check.positive("imu.accel_random_walk", &i.accel_random_walk)?,
            },
        };
        let global_pose = match &self.global_pose {
            Some(g) => Some(GlobalPoseConfig {
                rate_hz: check.positive("global_pose.rate_hz", &g.rate_hz)?,
                sigma_theta: check.positive("global_pose.sigma_theta", &g.sigma_theta)?,
                sigma_p: check.positive("global_pose.sigma_p", &g.sigma_p)?,
            }),
            None => None,
        };
        let calibration_truth = match &self.calibration.truth {
            Some(t) => Some(check.calibration("calibration.truth", &t.q_ci, &t.p_ci, &t.t_d)?),
            None => None,
        };
        let init = &self.calibration.initial;
        let calibration_initial = CalibrationPrior {
            guess: check.calibration("calibration.initial", &init.q_ci, &init.p_ci, &init.t_d)?,
            sigma_theta: check.positive("calibration.initial.sigma_theta", &init.sigma_theta)?,
            sigma_p: check.positive("calibration.initial.sigma_p", &init.sigma_p)?,
            sigma_t_d: check.positive("calibration.initial.sigma_t_d", &init.sigma_t_d)?,
        };
        Ok(SensorConfig {
            camera,
            imu,
            global_pose,
            calibration_truth,
            calibration_initial,
        })
    }
}

impl From<&SensorConfig> for SensorFile {
    fn from(s: &SensorConfig) -> Self {
        let (c, n) = (&s.camera, &s.imu.noise);
        let init = &s.calibration_initial;
        Self {
            camera: CameraTable {
                model: CameraModel::PinholeRadtan,
                width: unspanned(c.model.width),
                height: unspanned(c.model.height),
                intrinsics: unspanned(c.model.intrinsics),
                distortion: unspanned(c.model.distortion),
                rate_hz: unspanned(c.rate_hz),
                pixel_sigma: unspanned(c.pixel_sigma),
                range_sigma: unspanned(c.range_sigma),
                measurement: c.measurement,
            },
            imu: ImuTable {
                rate_hz: unspanned(s.imu.rate_hz),
                gyro_noise_density: unspanned(n.gyro_noise_density),
                gyro_random_walk: unspanned(n.gyro_random_walk),
                accel_noise_density: unspanned(n.accel_noise_density),
                accel_random_walk: unspanned(n.accel_random_walk),
            },
            global_pose: s.global_pose.map(|g| GlobalPoseTable {
                rate_hz: unspanned(g.rate_hz),
                sigma_theta: unspanned(g.sigma_theta),
                sigma_p: unspanned(g.sigma_p),
            }),
            calibration: CalibrationTables {
                truth: s.calibration_truth.map(|t| CalibrationTable {
                    q_ci: unspanned(hamilton_xyzw(&t.r_ci)),
                    p_ci: unspanned(t.p_ci.into()),
                    t_d: unspanned(t.t_d),
                }),
                initial: InitialCalibrationTable {
                    q_ci: unspanned(hamilton_xyzw(&init.guess.r_ci)),
                    p_ci: unspanned(init.guess.p_ci.into()),
                    t_d: unspanned(init.guess.t_d),
                    sigma_theta: unspanned(init.sigma_theta),
                    sigma_p: unspanned(init.sigma_p),
                    sigma_t_d: unspanned(init.sigma_t_d),
                },
            },
        }
    }
}
