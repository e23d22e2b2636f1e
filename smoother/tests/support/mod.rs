//! Small synthetic datasets for the smoother's tests and benchmark, until the shared simulator is
//! available: an analytic motion, exact IMU samples (optionally with white noise), landmarks on a
//! ring 5-7 m around the start, and pixel measurements at the time-shifted frame times.
#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use vicalib_shared::dataset::{
    CalibrationPrior, CameraConfig, Dataset, FeatureObservation, Frame, GroundTruth, ImuConfig,
    Landmark, MeasurementKind, SensorConfig,
};
use vicalib_shared::geometry::{rotation_from_jpl_xyzw, Rot3, Vec3};
use vicalib_shared::imu::{ImuNoise, ImuSample, GRAVITY};
use vicalib_shared::sensors::{observe, PinholeRadtan};
use vicalib_shared::state::{Calibration, ImuState};
use vicalib_shared::trajectory::{build_motion, Motion, MotionConfig, Trajectory};

/// What to simulate.
#[derive(Clone, Copy, Debug)]
pub struct Synthetic {
    pub motion: Motion,
    pub duration: f64,
    pub seed: u64,
    /// Features per frame, at most.
    pub features: usize,
    pub pixel_sigma: f64,
    pub imu_noise: bool,
}

impl Default for Synthetic {
    fn default() -> Self {
        Self {
            motion: Motion::Random,
            duration: 4.0,
            seed: 1,
            features: 100,
            pixel_sigma: 1.0,
            imu_noise: true,
        }
    }
}

/// MODEL.md's true calibration.
pub fn true_calibration() -> Calibration {
    Calibration {
        r_ci: Rot3::identity(),
        p_ci: Vec3::new(0.01, 0.02, 0.02),
        t_d: 0.04,
    }
}

/// MODEL.md's initial guess and sigmas.
pub fn initial_calibration() -> CalibrationPrior {
    CalibrationPrior {
        guess: Calibration {
            r_ci: rotation_from_jpl_xyzw([0.0099, 0.0198, -0.0099, 0.9997]).unwrap(),
            p_ci: Vec3::new(0.05, 0.06, -0.02),
            t_d: 0.02,
        },
        sigma_theta: 0.04,
        sigma_p: 0.05,
        sigma_t_d: 0.02,
    }
}

const IMU_RATE: f64 = 400.0;
const CAMERA_RATE: f64 = 10.0;

pub fn simulate(s: &Synthetic) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    let config = MotionConfig::default();
    let trajectory = build_motion(s.motion, &config, s.duration + 0.5).unwrap();
    let noise = ImuNoise::default();
    let dt = 1.0 / IMU_RATE;
    let gyro = Normal::new(0.0, noise.gyro_noise_density / dt.sqrt()).unwrap();
    let accel = Normal::new(0.0, noise.accel_noise_density / dt.sqrt()).unwrap();
    let n_imu = ((s.duration + 0.4) * IMU_RATE) as usize;
    let mut imu = Vec::with_capacity(n_imu);
    let mut groundtruth = Vec::with_capacity(n_imu);
    for i in 0..n_imu {
        let t = i as f64 * dt;
        let k = trajectory.kinematics(t);
        let mut w = k.w_i;
        let mut a = k.r_ig * (k.a_gi + GRAVITY);
        if s.imu_noise {
            w += Vec3::from_fn(|_, _| gyro.sample(&mut rng));
            a += Vec3::from_fn(|_, _| accel.sample(&mut rng));
        }
        imu.push(ImuSample { t, w, a });
        let mut state = ImuState::at_rest(k.r_ig, k.p_gi);
        state.v_gi = k.v_gi;
        groundtruth.push(GroundTruth { t, state });
    }
    let center = Vec3::from(config.start_position);
    let landmarks: Vec<Landmark> = (0..800)
        .map(|id| {
            let angle = rng.random_range(0.0..std::f64::consts::TAU);
            let radius = rng.random_range(5.0..7.0);
            let height = rng.random_range(-3.0..3.0);
            Landmark {
                id,
                p_gf: center + Vec3::new(radius * angle.cos(), radius * angle.sin(), height),
            }
        })
        .collect();
    let camera = PinholeRadtan::default();
    let truth = true_calibration();
    let pixel = Normal::new(0.0, s.pixel_sigma).unwrap();
    let n_frames = (s.duration * CAMERA_RATE) as usize;
    let frames = (0..n_frames)
        .map(|j| {
            let t = 0.1 + j as f64 / CAMERA_RATE;
            let k = trajectory.kinematics(t);
            let observations = landmarks
                .iter()
                .filter_map(|l| {
                    let p_cf = truth.r_ci * (k.r_ig * (l.p_gf - k.p_gi)) + truth.p_ci;
                    let o = observe(MeasurementKind::Bearing, &camera, &p_cf)?;
                    let uv = nalgebra::Vector2::new(o.z[0], o.z[1]);
                    camera.contains(&uv).then_some((l.id, uv))
                })
                .take(s.features)
                .map(|(id, uv)| FeatureObservation {
                    id,
                    uv: uv + nalgebra::Vector2::from_fn(|_, _| pixel.sample(&mut rng)),
                    range: None,
                })
                .collect();
            Frame {
                stamp: t + truth.t_d,
                observations,
            }
        })
        .collect();
    Dataset {
        sensor: SensorConfig {
            camera: CameraConfig {
                model: camera,
                rate_hz: CAMERA_RATE,
                pixel_sigma: s.pixel_sigma,
                range_sigma: 0.01,
                measurement: MeasurementKind::Bearing,
            },
            imu: ImuConfig {
                rate_hz: IMU_RATE,
                noise,
            },
            global_pose: None,
            calibration_truth: Some(truth),
            calibration_initial: initial_calibration(),
        },
        imu,
        frames,
        global_poses: Vec::new(),
        groundtruth,
        landmarks,
    }
}

/// The shared simulator's random motion of the accuracy tests (40 s, seed 1) with `faults`.
pub fn random_with_faults(faults: vicalib_shared::sim::FaultConfig) -> Dataset {
    let config = vicalib_shared::sim::SimConfig {
        duration: Some(40.0),
        seed: 1,
        faults,
        ..vicalib_shared::sim::SimConfig::default()
    };
    vicalib_shared::sim::simulate(&config).unwrap()
}
