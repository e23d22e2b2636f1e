//! The initial state: the IMU from ground truth or a static start, the calibration prior of
//! sensor.toml, and the initial covariance.

use crate::config::{ImuSigmas, MsckfConfig};
use crate::state::{FilterState, CLONES};
use nalgebra::{DMatrix, DVector};
use vicalib_shared::dataset::CalibrationPrior;
use vicalib_shared::geometry::{Rot3, Vec3};
use vicalib_shared::imu::{ImuSample, GRAVITY};
use vicalib_shared::state::{index, ImuState};

/// The initial covariance: diagonal, the IMU sigmas of the config, the calibration sigmas of the
/// prior on the estimated blocks and zero on the blocks held fixed.
pub fn initial_covariance(
    config: &MsckfConfig,
    sigma: &ImuSigmas,
    prior: &CalibrationPrior,
) -> DMatrix<f64> {
    let blocks = config.estimated_blocks();
    let on = |estimated: bool, s: f64| if estimated { s * s } else { 0.0 };
    let mut d = DVector::zeros(CLONES);
    let entries = [
        (index::THETA, 3, sigma.theta * sigma.theta),
        (index::BG, 3, sigma.b_g * sigma.b_g),
        (index::V, 3, sigma.v * sigma.v),
        (index::BA, 3, sigma.b_a * sigma.b_a),
        (index::P, 3, sigma.p * sigma.p),
        (index::THETA_C, 3, on(blocks.rotation, prior.sigma_theta)),
        (index::P_CI, 3, on(blocks.translation, prior.sigma_p)),
        (index::TD, 1, on(blocks.time_offset, prior.sigma_t_d)),
    ];
    for (offset, len, variance) in entries {
        d.rows_mut(offset, len).fill(variance);
    }
    DMatrix::from_diagonal(&d)
}

/// A filter state at IMU time `t` with the IMU state `imu` and the prior calibration guess.
pub fn initial_state(
    t: f64,
    imu: ImuState,
    config: &MsckfConfig,
    prior: &CalibrationPrior,
) -> FilterState {
    let p = initial_covariance(config, &config.init.sigma, prior);
    FilterState::new(t, imu, prior.guess, p)
}

/// The IMU state at rest from the mean of `samples`: `R_IG` the smallest rotation with
/// `R_IG g_hat = a_mean / |a_mean|` (the accelerometer reads `R_IG g` at rest; yaw is set to zero),
/// `b_g` the mean rate, zero velocity, position and accelerometer bias. `None` without samples.
pub fn static_imu_state(samples: &[ImuSample]) -> Option<ImuState> {
    if samples.is_empty() {
        return None;
    }
    let n = samples.len() as f64;
    let w = samples.iter().fold(Vec3::zeros(), |s, x| s + x.w) / n;
    let a = samples.iter().fold(Vec3::zeros(), |s, x| s + x.a) / n;
    let r_ig = Rot3::rotation_between(&GRAVITY, &a).unwrap_or_else(|| {
        // Antiparallel: turn about x by pi.
        Rot3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI)
    });
    let mut state = ImuState::at_rest(r_ig, Vec3::zeros());
    state.b_g = w;
    Some(state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::geometry::exp_so3;
    use vicalib_shared::state::Calibration;

    #[test]
    fn static_start_aligns_gravity_and_takes_the_mean_rate_as_gyro_bias() {
        let r_ig = exp_so3(&Vec3::new(0.2, -0.4, 0.0));
        let b_g = Vec3::new(0.01, -0.02, 0.005);
        let samples: Vec<ImuSample> = (0..100)
            .map(|k| ImuSample {
                t: k as f64 * 0.0025,
                w: b_g + Vec3::new(1e-4, 0.0, -1e-4) * (k as f64 * 0.7).sin(),
                a: r_ig * GRAVITY,
            })
            .collect();
        let s = static_imu_state(&samples).unwrap();
        assert!((s.r_ig * GRAVITY - r_ig * GRAVITY).norm() < 1e-12);
        assert!((s.b_g - b_g).norm() < 1e-5);
        assert!(static_imu_state(&[]).is_none());
    }

    #[test]
    fn fixed_blocks_start_with_zero_variance() {
        let prior = CalibrationPrior {
            guess: Calibration {
                r_ci: Rot3::identity(),
                p_ci: Vec3::zeros(),
                t_d: 0.0,
            },
            sigma_theta: 0.04,
            sigma_p: 0.05,
            sigma_t_d: 0.02,
        };
        let mut config = MsckfConfig::default();
        config.estimate.time_offset = false;
        let p = initial_covariance(&config, &config.init.sigma, &prior);
        assert_eq!(p[(index::TD, index::TD)], 0.0);
        assert!((p[(index::P_CI, index::P_CI)] - 0.0025).abs() < 1e-15);
        assert!((p[(index::THETA_C + 2, index::THETA_C + 2)] - 0.0016).abs() < 1e-15);
        config.calibrate = false;
        let p = initial_covariance(&config, &config.init.sigma, &prior);
        assert_eq!(p.view((15, 15), (7, 7)).norm(), 0.0);
    }
}
