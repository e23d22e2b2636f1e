//! The second, independent route: the Jacobian of the whole nonlinear map
//! `initial error state -> stacked measurements` by central differences.
//!
//! The map applies an error `dx` (MODEL order, [`crate::state`] conventions) to the true state at
//! `t0`, the calibration and the landmarks, integrates the IMU from the perturbed initial state
//! through the same noise-free samples ([`integrate`], the shared propagation, of which only the
//! means are used), takes each
//! camera frame at IMU time `stamp - t_d` of the perturbed `t_d`, and predicts every measurement with
//! the shared models: [`crate::sensors::feature_measurement`]'s `z`, and for a global pose the pose relative to the
//! true one ([`global_pose_residual`], the MODEL.md chart of `R_IG` and `p_GI`). No Jacobian of the
//! models and no `Phi` enters: only function values.
//!
//! Steps: each block's step moves the predicted points by about [`DISPLACEMENT`] over the window
//! (e.g. an orientation error `d` displaces the IMU by `g T^2 d / 2` after `T` s), small enough for
//! the fourth-order stencil `(8 (f(h) - f(-h)) - (f(2h) - f(-2h))) / 12h` to be exact to round-off,
//! large enough for the integration's round-off to be negligible against the difference. The `t_d`
//! step is a fraction of the IMU period instead ([`TIME_STEP_FRACTION`]).
//!
//! Columns that do not touch the IMU (extrinsics, landmarks) reuse the unperturbed integration. Rows
//! are weighted as the analytic route's ([`super::matrix`]).

use faer::Mat;

use crate::imu::GRAVITY;
use crate::sensors::{global_pose_residual, ImuPose};
use crate::state::{index, Calibration};

use super::matrix::whiten;
use super::timeline::{integrate, Timeline};
use super::{ObservabilityError, Scenario};

/// Displacement (m) of the predicted points that each step aims at.
pub const DISPLACEMENT: f64 = 3e-3;

/// Landmark distance (m) that the steps assume: the primitives' landmarks are 5-7 m away.
const TYPICAL_DEPTH: f64 = 6.0;

/// The `t_d` step as a fraction of the IMU sample period. The rate the integration reads is
/// interpolated linearly between samples, so the predicted measurements have a kink in their second
/// time derivative at every sample time, where a stencil straddling it errs to first order in its
/// step. At 1/50 of the period that error stays below 1e-7 relative (at 1/5 it reached 9e-7).
const TIME_STEP_FRACTION: f64 = 1.0 / 50.0;

/// The central-difference step of error coordinate `i`: [`DISPLACEMENT`] over the lever (m per unit)
/// from its block to the predicted points over a window of `window` s; for `t_d`, a fraction of the
/// IMU period `imu_period`.
fn step(i: usize, window: f64, imu_period: f64) -> f64 {
    let g = GRAVITY.norm();
    let block = if i < index::BASE_DIM {
        i - i % 3
    } else {
        index::BASE_DIM
    };
    let lever = match block {
        index::THETA => g * window * window / 2.0 + TYPICAL_DEPTH,
        index::BG => g * window.powi(3) / 6.0 + TYPICAL_DEPTH * window,
        index::V => window,
        index::BA => window * window / 2.0,
        index::THETA_C => TYPICAL_DEPTH,
        index::TD => return TIME_STEP_FRACTION * imu_period,
        _ => 1.0, // p_GI, p_CI and landmarks are in metres
    };
    DISPLACEMENT / lever
}

/// The perturbed quantities of an error state `dx`.
struct Perturbed {
    calibration: Calibration,
    landmarks: Vec<crate::geometry::Vec3>,
}

fn perturb(scenario: &Scenario, dx: &[f64]) -> Perturbed {
    let landmarks = scenario
        .landmarks
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let o = index::feature(j);
            p + crate::geometry::Vec3::new(dx[o], dx[o + 1], dx[o + 2])
        })
        .collect();
    Perturbed {
        calibration: scenario
            .calibration
            .perturbed(&dx[index::THETA_C..index::BASE_DIM]),
        landmarks,
    }
}

/// The stacked measurements (feature rows, then global pose rows, as [`super::matrix`]) predicted
/// along `timeline` with the perturbed calibration and landmarks; `truth` holds the unperturbed
/// timeline, the reference of the pose chart.
fn predict(
    scenario: &Scenario,
    timeline: &Timeline,
    truth: &Timeline,
    perturbed: &Perturbed,
) -> Result<Vec<f64>, ObservabilityError> {
    let dim = scenario.kind.dim();
    let mut z = Vec::with_capacity(scenario.camera_rows() + scenario.pose_rows());
    for item in
        timeline.feature_measurements(scenario, &perturbed.calibration, &perturbed.landmarks)
    {
        let (_, _, measured) = item?;
        z.extend(measured.observation.z.iter().take(dim));
    }
    for (at, reference) in timeline.poses.iter().zip(&truth.poses) {
        let pose = |s: &crate::state::ImuState| ImuPose {
            r_ig: s.r_ig,
            p_gi: s.p_gi,
        };
        let r = global_pose_residual(&pose(&at.state), &pose(&reference.state)).residual;
        z.extend(r.iter());
    }
    Ok(z)
}

/// The stacked measurements of the nonlinear map at the error state `dx` (module docs; length
/// [`Scenario::state_dim`]), in measurement units (not divided by the row sigmas).
pub fn measurements(scenario: &Scenario, dx: &[f64]) -> Result<Vec<f64>, ObservabilityError> {
    if dx.len() != scenario.state_dim() {
        return Err(ObservabilityError::Config(format!(
            "error state of length {} for a state of dimension {}",
            dx.len(),
            scenario.state_dim()
        )));
    }
    let truth = integrate(scenario, &scenario.initial, scenario.calibration.t_d)?;
    evaluate(scenario, &truth, dx)
}

/// [`measurements`] with the unperturbed timeline given (reused when `dx` leaves the IMU alone).
fn evaluate(
    scenario: &Scenario,
    truth: &Timeline,
    dx: &[f64],
) -> Result<Vec<f64>, ObservabilityError> {
    let perturbed = perturb(scenario, dx);
    let moves_imu = dx[..index::IMU_DIM].iter().any(|&d| d != 0.0) || dx[index::TD] != 0.0;
    if moves_imu {
        let initial = scenario.initial.perturbed(&dx[..index::IMU_DIM]);
        let timeline = integrate(scenario, &initial, perturbed.calibration.t_d)?;
        predict(scenario, &timeline, truth, &perturbed)
    } else {
        predict(scenario, truth, truth, &perturbed)
    }
}

/// The Jacobian of [`measurements`] at `dx = 0`, one fourth-order central difference per error
/// coordinate (module docs), rows as [`super::matrix::observability_matrix`], weighted as there.
/// Columns are shared out over the available threads.
pub fn numerical_jacobian(scenario: &Scenario) -> Result<Mat<f64>, ObservabilityError> {
    let truth = integrate(scenario, &scenario.initial, scenario.calibration.t_d)?;
    let n = scenario.state_dim();
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(n);
    // Worker `w` differentiates the columns w, w + threads, w + 2 threads, ...
    let worker = |first: usize| -> Result<Vec<Column>, ObservabilityError> {
        (first..n)
            .step_by(threads)
            .map(|i| Ok((i, derivative(scenario, &truth, i)?)))
            .collect()
    };
    let results: Vec<Result<Vec<Column>, ObservabilityError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|w| scope.spawn(move || worker(w)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or(Err(ObservabilityError::Worker)))
            .collect()
    });
    let mut jacobian = Mat::<f64>::zeros(scenario.row_sigmas.len(), n);
    for (i, column) in results
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
    {
        for (r, value) in column.iter().enumerate() {
            jacobian[(r, i)] = *value;
        }
    }
    whiten(&mut jacobian, &scenario.row_sigmas);
    Ok(jacobian)
}

/// One column of the Jacobian and its index.
type Column = (usize, Vec<f64>);

/// Column `i`: `(8 (f(h) - f(-h)) - (f(2h) - f(-2h))) / 12h` along error coordinate `i`.
fn derivative(
    scenario: &Scenario,
    truth: &Timeline,
    i: usize,
) -> Result<Vec<f64>, ObservabilityError> {
    let h = step(i, scenario.window, scenario.imu_period);
    let mut dx = vec![0.0; scenario.state_dim()];
    let mut at = |multiple: f64| {
        dx[i] = multiple * h;
        evaluate(scenario, truth, &dx)
    };
    let (p1, m1, p2, m2) = (at(1.0)?, at(-1.0)?, at(2.0)?, at(-2.0)?);
    Ok((0..p1.len())
        .map(|r| (8.0 * (p1[r] - m1[r]) - (p2[r] - m2[r])) / (12.0 * h))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observability::{observability_matrix, AnalysisConfig};
    use crate::sensors::MeasurementKind;
    use crate::trajectory::{Motion, MotionConfig};
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed};

    /// A short window with few landmarks, so that a case takes a fraction of a second.
    fn small(seed: u64, angular_rate: f64) -> AnalysisConfig {
        AnalysisConfig {
            window: 2.0,
            features: 6,
            seed,
            motion: MotionConfig {
                angular_rate,
                ..MotionConfig::default()
            },
            ..AnalysisConfig::default()
        }
    }

    proptest! {
        #![proptest_config(Config {
            cases: 8,
            rng_seed: RngSeed::Fixed(0x0b5e_7ab1),
            failure_persistence: None,
            ..Config::default()
        })]

        /// The analytic `M` (Phi from the propagation, the sensor models' Jacobians) is the Jacobian
        /// of the nonlinear map, column by column, feature and global pose rows alike.
        #[test]
        fn analytic_matrix_matches_central_differences_of_the_nonlinear_map(
            motion in prop::sample::select(vec![
                Motion::Random,
                Motion::OneAxisRotation,
                Motion::ConstantRateAccel,
                Motion::OneAxisTranslationTwoAxisRotation,
            ]),
            kind in prop::sample::select(vec![
                MeasurementKind::Bearing,
                MeasurementKind::Range,
                MeasurementKind::RangeBearing,
            ]),
            seed in any::<u64>(),
            angular_rate in 0.3..0.8f64,
        ) {
            let scenario = Scenario::new(motion, kind, &small(seed, angular_rate)).unwrap();
            let (analytic, _) = observability_matrix(&scenario).unwrap();
            let numeric = numerical_jacobian(&scenario).unwrap();
            let m = analytic.matrix.as_ref();
            let largest = (0..m.ncols()).map(|j| m.col(j).norm_l2()).fold(0.0, f64::max);
            for j in 0..m.ncols() {
                let scale = m.col(j).norm_l2().max(1e-12 * largest);
                let error = (numeric.col(j) - m.col(j)).norm_l2() / scale;
                prop_assert!(error < 1e-6, "{motion} {kind:?}: column {j}, relative error {error:e}");
            }
        }
    }

    #[test]
    fn the_map_is_the_truth_at_zero_and_moves_with_the_time_offset() {
        let scenario =
            Scenario::new(Motion::Random, MeasurementKind::Bearing, &small(3, 0.5)).unwrap();
        let n = scenario.state_dim();
        let z0 = measurements(&scenario, &vec![0.0; n]).unwrap();
        assert_eq!(z0.len(), scenario.row_sigmas.len());
        // The global pose rows are the pose relative to the truth: zero at the truth.
        let poses = &z0[scenario.camera_rows()..];
        assert!(poses.iter().all(|x| x.abs() < 1e-12));
        // A time offset moves every feature measurement of a moving camera.
        let mut dx = vec![0.0; n];
        dx[index::TD] = 1e-3;
        let shifted = measurements(&scenario, &dx).unwrap();
        let moved = (0..scenario.camera_rows())
            .filter(|&r| (shifted[r] - z0[r]).abs() > 1e-6)
            .count();
        assert_eq!(moved, scenario.camera_rows());
    }
}
