use crate::geometry::Vec3;
use serde::{Deserialize, Serialize};

/// Gravity in {G}, z up: `g_G = [0, 0, 9.81]` (the accelerometer measures `R_IG (a_G + g_G)`).
pub const GRAVITY: Vec3 = Vec3::new(0.0, 0.0, 9.81);

/// One IMU reading at IMU time `t` (s): angular rate (rad/s) and specific force (m/s^2), in {I}.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    pub t: f64,
    pub w: Vec3,
    pub a: Vec3,
}

/// Continuous-time noise densities of the IMU.
///
/// A sample at period `dt` carries white noise of standard deviation `density / sqrt(dt)`; the bias
/// random walk steps by `random_walk * sqrt(dt)` per sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuNoise {
    /// rad/s/sqrt(Hz)
    pub gyro_noise_density: f64,
    /// rad/s^2/sqrt(Hz)
    pub gyro_random_walk: f64,
    /// m/s^2/sqrt(Hz)
    pub accel_noise_density: f64,
    /// m/s^3/sqrt(Hz)
    pub accel_random_walk: f64,
}

impl Default for ImuNoise {
    /// OpenVINS's published simulation settings (MODEL.md).
    fn default() -> Self {
        Self {
            gyro_noise_density: 1.6968e-4,
            gyro_random_walk: 1.9393e-5,
            accel_noise_density: 2.0e-3,
            accel_random_walk: 3.0e-3,
        }
    }
}
