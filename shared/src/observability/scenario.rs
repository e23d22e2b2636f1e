//! The analysis window: a motion, its noise-free IMU samples, landmarks, and which landmark each
//! camera frame sees.
//!
//! Times (IMU clock, `t0` the start of the window, `dt = 1 / camera_rate`, `K = window * camera_rate`):
//!
//! - the state whose observability is analysed is the IMU state at `t0`;
//! - camera frame `k` (k = 0..K) is stamped `t0 + (k + 1/2) dt + t_d` by the sensor, so it was taken at
//!   IMU time `t0 + (k + 1/2) dt` (a shift of `t_d` moves that time, never before `t0`);
//! - global pose `k` (when used) is taken at IMU time `t0 + k dt` (stamped in the IMU clock, no offset).
//!
//! IMU samples are noise-free readings of the trajectory, `w_m = w_I`, `a_m = R_IG (a_G + g_G)`, zero
//! biases, at `imu_rate` from `t0` to past the window's end.
//!
//! Landmark `j` is placed in front of the camera at the true pose of IMU time
//! `t0 + (j + 1/2) window / features`, at a depth drawn in `depth` and within 30 deg of the optical
//! axis (seeded random). A frame sees a landmark when the landmark lies within [`VIEW_CONE_DEG`] of
//! the optical axis and at least [`MIN_VISIBLE_DEPTH`] deep at the frame's true pose; image bounds
//! are ignored (the analysis is about which directions the measurements constrain, not about a
//! particular field of view). The set of observations is fixed at the truth: the perturbations of
//! the analysis never change it.
//!
//! Rows are weighted by nominal measurement sigmas ([`AnalysisConfig::pixel_sigma`] and the others):
//! the nullspace does not depend on them, the conditioning of the SVD does.

use crate::geometry::{Rot3, Vec3};
use crate::imu::{ImuSample, GRAVITY};
use crate::sensors::{MeasurementKind, PinholeRadtan};
use crate::state::{Calibration, ImuState};
use crate::trajectory::{build_motion, AnalyticTrajectory, Motion, MotionConfig, Trajectory};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::ObservabilityError;

/// A frame sees a landmark within this angle (deg) of its optical axis...
pub const VIEW_CONE_DEG: f64 = 60.0;

/// ...and at least this deep (m): nearer points would make the bearing rows (and their central
/// differences) far more nonlinear than the rest, as a tracker would also lose them.
pub const MIN_VISIBLE_DEPTH: f64 = 1.5;

/// Landmarks are placed within this angle (deg) of the optical axis of the pose that places them.
const PLACEMENT_CONE_DEG: f64 = 30.0;

/// Samples generated before `t0` and after the last measurement time (s), so that interpolation and
/// the shifted measurement times of the finite differences stay inside the samples.
const SAMPLE_MARGIN: f64 = 0.05;

/// Settings of the analysis (defaults in [`Default`]).
#[derive(Clone, Debug, PartialEq)]
pub struct AnalysisConfig {
    /// Length of the analysis window (s).
    pub window: f64,
    /// Camera (and global pose) rate (Hz).
    pub camera_rate: f64,
    /// IMU rate (Hz) of the noise-free samples the propagation integrates.
    pub imu_rate: f64,
    /// Number of landmarks.
    pub features: usize,
    /// Range of landmark depths at placement (m).
    pub depth: (f64, f64),
    /// Seed of the landmark placement.
    pub seed: u64,
    /// True calibration (MODEL.md Table II: `R_CI = I`, `p_CI = [0.01, 0.02, 0.02]` m, `t_d = 0.04` s).
    pub calibration: Calibration,
    /// Camera model of the bearing rows.
    pub camera: PinholeRadtan,
    /// Parameters of the motion primitives.
    pub motion: MotionConfig,
    /// Nominal 1-sigma of the measurements, which weight the rows of `M` (module docs of
    /// [`super::matrix`]): pixels (px), ranges (m), global orientation (rad) and position (m).
    pub pixel_sigma: f64,
    pub range_sigma: f64,
    pub pose_sigma_theta: f64,
    pub pose_sigma_p: f64,
}

impl Default for AnalysisConfig {
    /// A 10 s window, camera and global pose at 10 Hz, IMU at 600 Hz, 20 landmarks 5-7 m deep, the
    /// paper's true calibration, the EuRoC pinhole, the default motion parameters; 1 px, 1 cm,
    /// 0.01 rad and 1 cm measurement sigmas.
    fn default() -> Self {
        Self {
            window: 10.0,
            camera_rate: 10.0,
            imu_rate: 600.0,
            features: 20,
            depth: (5.0, 7.0),
            seed: 1,
            calibration: Calibration {
                r_ci: Rot3::identity(),
                p_ci: Vec3::new(0.01, 0.02, 0.02),
                t_d: 0.04,
            },
            camera: PinholeRadtan::default(),
            motion: MotionConfig::default(),
            pixel_sigma: 1.0,
            range_sigma: 0.01,
            pose_sigma_theta: 0.01,
            pose_sigma_p: 0.01,
        }
    }
}

/// The landmarks one camera frame observes.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Sensor stamp (camera clock, s): the IMU time of the frame is `stamp - t_d`.
    pub stamp: f64,
    /// Indices of the observed landmarks, ascending.
    pub features: Vec<usize>,
}

/// Everything the two routes of the analysis linearize or evaluate (module docs).
#[derive(Clone, Debug)]
pub struct Scenario {
    pub motion: Motion,
    /// Unit rotation axis `k` of the motion primitives, in {I}.
    pub axis: Vec3,
    pub trajectory: AnalyticTrajectory,
    /// Noise-free IMU samples, sorted, every `imu_period` s.
    pub samples: Vec<ImuSample>,
    pub imu_period: f64,
    /// Start of the window (IMU clock): the time of the analysed state.
    pub t0: f64,
    /// Length of the window (s).
    pub window: f64,
    /// True IMU state at `t0` (zero biases).
    pub initial: ImuState,
    pub calibration: Calibration,
    /// True landmark positions `p_Gf`.
    pub landmarks: Vec<Vec3>,
    pub frames: Vec<Frame>,
    /// IMU times of the global pose measurements.
    pub pose_times: Vec<f64>,
    pub kind: MeasurementKind,
    pub camera: PinholeRadtan,
    /// 1-sigma of every row of `M`, in its order (feature rows, then global pose rows).
    pub row_sigmas: Vec<f64>,
}

impl Scenario {
    /// Builds the window of `motion` (module docs) with measurements of `kind`.
    pub fn new(
        motion: Motion,
        kind: MeasurementKind,
        config: &AnalysisConfig,
    ) -> Result<Self, ObservabilityError> {
        check_config(config)?;
        let trajectory = build_motion(motion, &config.motion, config.window)
            .map_err(|e| ObservabilityError::Config(e.to_string()))?;
        let t0 = trajectory.start();
        let frame_count = (config.window * config.camera_rate).round() as usize;
        let dt = 1.0 / config.camera_rate;
        let calibration = config.calibration;
        let frame_times: Vec<f64> = (0..frame_count)
            .map(|k| t0 + (k as f64 + 0.5) * dt)
            .collect();
        let pose_times: Vec<f64> = (0..frame_count).map(|k| t0 + k as f64 * dt).collect();
        let landmarks = place_landmarks(&trajectory, config);
        let frames: Vec<Frame> = frame_times
            .iter()
            .map(|&t| Frame {
                stamp: t + calibration.t_d,
                features: visible(&trajectory.kinematics(t), &calibration, &landmarks),
            })
            .collect();
        let row_sigmas = row_sigmas(&frames, pose_times.len(), kind, config);
        let last = frame_times.last().copied().unwrap_or(t0);
        let k0 = trajectory.kinematics(t0);
        Ok(Self {
            motion,
            axis: Vec3::from(config.motion.axis).normalize(),
            samples: noise_free_samples(
                &trajectory,
                t0 - SAMPLE_MARGIN,
                last + SAMPLE_MARGIN,
                config.imu_rate,
            ),
            imu_period: 1.0 / config.imu_rate,
            trajectory,
            t0,
            window: config.window,
            initial: ImuState {
                r_ig: k0.r_ig,
                b_g: Vec3::zeros(),
                v_gi: k0.v_gi,
                b_a: Vec3::zeros(),
                p_gi: k0.p_gi,
            },
            calibration,
            landmarks,
            frames,
            pose_times,
            kind,
            camera: config.camera,
            row_sigmas,
        })
    }

    /// Dimension of the error state: `22 + 3 * landmarks`.
    pub fn state_dim(&self) -> usize {
        crate::state::index::feature(self.landmarks.len())
    }

    /// Rows of the feature measurements (all frames).
    pub fn camera_rows(&self) -> usize {
        self.frames.iter().map(|f| f.features.len()).sum::<usize>() * self.kind.dim()
    }

    /// Rows of the global pose measurements (6 each).
    pub fn pose_rows(&self) -> usize {
        6 * self.pose_times.len()
    }
}

/// Per-row sigmas: each feature measurement's rows ([`MeasurementKind::stack`]), then `[theta; p]`
/// of each global pose.
fn row_sigmas(
    frames: &[Frame],
    poses: usize,
    kind: MeasurementKind,
    config: &AnalysisConfig,
) -> Vec<f64> {
    let feature = kind.stack(
        config.range_sigma,
        &nalgebra::Vector2::repeat(config.pixel_sigma),
    );
    let pose = [[config.pose_sigma_theta; 3], [config.pose_sigma_p; 3]].concat();
    frames
        .iter()
        .flat_map(|f| f.features.iter())
        .flat_map(|_| feature.iter().take(kind.dim()).copied())
        .chain((0..poses).flat_map(|_| pose.iter().copied()))
        .collect()
}

fn check_config(config: &AnalysisConfig) -> Result<(), ObservabilityError> {
    let positive = [
        ("window", config.window),
        ("camera_rate", config.camera_rate),
        ("imu_rate", config.imu_rate),
        ("depth.0", config.depth.0),
        ("pixel_sigma", config.pixel_sigma),
        ("range_sigma", config.range_sigma),
        ("pose_sigma_theta", config.pose_sigma_theta),
        ("pose_sigma_p", config.pose_sigma_p),
    ];
    if let Some((name, value)) = positive.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        return Err(ObservabilityError::Config(format!(
            "`{name}` must be positive and finite, got {value}"
        )));
    }
    if !(config.depth.1 >= config.depth.0 && config.depth.1.is_finite()) {
        return Err(ObservabilityError::Config(
            "`depth` must be an increasing range".into(),
        ));
    }
    if config.imu_rate < 2.0 * config.camera_rate || config.window * config.camera_rate < 2.0 {
        return Err(ObservabilityError::Config(
            "the window needs at least two frames and an IMU faster than the camera".into(),
        ));
    }
    Ok(())
}

/// Noise-free readings `w_m = w_I`, `a_m = R_IG (a_G + g_G)` on `[start, end]` at `rate`.
fn noise_free_samples(
    trajectory: &AnalyticTrajectory,
    start: f64,
    end: f64,
    rate: f64,
) -> Vec<ImuSample> {
    let count = ((end - start) * rate).ceil() as usize + 1;
    (0..=count)
        .map(|i| {
            let k = trajectory.kinematics(start + i as f64 / rate);
            ImuSample {
                t: k.t,
                w: k.w_i,
                a: k.r_ig * (k.a_gi + GRAVITY),
            }
        })
        .collect()
}

/// The camera orientation `R_CG` and centre in {G} of the IMU kinematics `k`.
fn camera_pose(k: &crate::trajectory::Kinematics, calibration: &Calibration) -> (Rot3, Vec3) {
    let r_cg = calibration.r_ci * k.r_ig;
    // p_Cf = R_CG (p_f - p_GI) + p_CI vanishes at the centre p_f = p_GI - R_CG^T p_CI.
    (r_cg, k.p_gi - r_cg.inverse() * calibration.p_ci)
}

/// Landmarks in front of the poses along the window (module docs).
fn place_landmarks(trajectory: &AnalyticTrajectory, config: &AnalysisConfig) -> Vec<Vec3> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let spread = PLACEMENT_CONE_DEG.to_radians().tan() / std::f64::consts::SQRT_2;
    (0..config.features)
        .map(|j| {
            let t = trajectory.start() + (j as f64 + 0.5) * config.window / config.features as f64;
            let (r_cg, centre) = camera_pose(&trajectory.kinematics(t), &config.calibration);
            let depth = if config.depth.1 > config.depth.0 {
                rng.random_range(config.depth.0..config.depth.1)
            } else {
                config.depth.0
            };
            let lateral = Vec3::new(
                rng.random_range(-spread..spread),
                rng.random_range(-spread..spread),
                1.0,
            );
            centre + r_cg.inverse() * (lateral * depth)
        })
        .collect()
}

/// The landmarks within [`VIEW_CONE_DEG`] of the optical axis (camera z) and at least
/// [`MIN_VISIBLE_DEPTH`] deep at the IMU kinematics `k`.
fn visible(
    k: &crate::trajectory::Kinematics,
    calibration: &Calibration,
    landmarks: &[Vec3],
) -> Vec<usize> {
    let (r_cg, centre) = camera_pose(k, calibration);
    let cos_cone = VIEW_CONE_DEG.to_radians().cos();
    landmarks
        .iter()
        .enumerate()
        .filter(|(_, p)| {
            let p_c = r_cg * (*p - centre);
            p_c.z > cos_cone * p_c.norm() && p_c.z >= MIN_VISIBLE_DEPTH
        })
        .map(|(j, _)| j)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_see_landmarks_in_front_and_the_samples_cover_the_window() {
        let config = AnalysisConfig::default();
        for motion in Motion::ALL {
            let s = Scenario::new(motion, MeasurementKind::Bearing, &config).unwrap();
            assert_eq!(s.frames.len(), 100);
            assert!(s.samples[0].t < s.t0);
            let last = s.frames.last().unwrap().stamp - s.calibration.t_d;
            assert!(s.samples.last().unwrap().t > last + 0.01);
            // Every landmark is seen by several frames, and every frame sees some landmark.
            for j in 0..s.landmarks.len() {
                let seen = s.frames.iter().filter(|f| f.features.contains(&j)).count();
                assert!(seen >= 3, "{motion}: landmark {j} seen {seen} times");
            }
            assert!(s.frames.iter().all(|f| !f.features.is_empty()), "{motion}");
        }
    }

    #[test]
    fn samples_are_the_noise_free_readings_of_the_trajectory() {
        let s = Scenario::new(
            Motion::Random,
            MeasurementKind::Bearing,
            &AnalysisConfig::default(),
        )
        .unwrap();
        let sample = s.samples[123];
        let k = s.trajectory.kinematics(sample.t);
        assert!((sample.w - k.w_i).norm() < 1e-15);
        // The accelerometer reads gravity's reaction on top of the kinematic acceleration.
        assert!((k.r_ig.inverse() * sample.a - k.a_gi - GRAVITY).norm() < 1e-12);
    }

    #[test]
    fn bad_settings_are_errors() {
        let config = AnalysisConfig {
            window: 0.0,
            ..AnalysisConfig::default()
        };
        assert!(Scenario::new(Motion::Random, MeasurementKind::Bearing, &config).is_err());
    }
}
