//! Tests of whole simulations: features, time offset, global pose, determinism, streams, errors.

use super::*;
use crate::dataset::{seconds_to_ns, MeasurementKind};
use crate::geometry::{hamilton_xyzw, rotation_error};
use crate::sensors::{feature_in_sensor, PoseAtMeasurement};
use crate::trajectory::{AnalyticTrajectory, Motion};
use std::collections::HashMap;

/// The default configuration (40 s of `random`) with `edit` applied, its dataset and trajectory.
fn simulated(edit: impl FnOnce(&mut SimConfig)) -> (SimConfig, Dataset, AnalyticTrajectory) {
    let mut config = SimConfig::default();
    edit(&mut config);
    let dataset = simulate(&config).expect("simulation");
    let trajectory =
        build_motion(config.motion, &config.motion_parameters, config.duration()).expect("motion");
    (config, dataset, trajectory)
}

/// RMS per axis of the pixel residuals of every observation, predicted from the landmarks at the
/// true pose at IMU time `stamp - shift`; and RMS of the range residuals when ranges are measured.
fn reprojection_rms(dataset: &Dataset, trajectory: &AnalyticTrajectory, shift: f64) -> (f64, f64) {
    let truth = dataset.sensor.calibration_truth.expect("truth");
    let camera = &dataset.sensor.camera.model;
    let (mut pixel, mut range, mut n_pixel, mut n_range) = (0.0, 0.0, 0usize, 0usize);
    for frame in &dataset.frames {
        let pose = PoseAtMeasurement::from_kinematics(&trajectory.kinematics(frame.stamp - shift));
        for o in &frame.observations {
            let p_gf = dataset.landmarks[o.id as usize].p_gf;
            let p_cf = feature_in_sensor(&pose, &truth, &p_gf).p_cf;
            let (predicted, _) = camera.project(&p_cf).expect("in front");
            pixel += (o.uv - predicted).norm_squared();
            n_pixel += 2;
            if let Some(r) = o.range {
                range += (r - p_cf.norm()).powi(2);
                n_range += 1;
            }
        }
    }
    (
        (pixel / n_pixel as f64).sqrt(),
        (range / n_range.max(1) as f64).sqrt(),
    )
}

/// Frame indices of each feature id, in order.
fn tracks(dataset: &Dataset) -> HashMap<u64, Vec<usize>> {
    let mut tracks: HashMap<u64, Vec<usize>> = HashMap::new();
    for (i, frame) in dataset.frames.iter().enumerate() {
        for o in &frame.observations {
            tracks.entry(o.id).or_default().push(i);
        }
    }
    tracks
}

#[test]
fn every_frame_sees_per_frame_features_in_unbroken_tracks_of_several_frames() {
    let (config, dataset, _) = simulated(|_| {});
    assert_eq!(dataset.frames.len(), 400, "stamps 0.1 .. 40.0 s");
    for frame in &dataset.frames {
        assert_eq!(frame.observations.len(), config.features.per_frame);
    }
    for (i, landmark) in dataset.landmarks.iter().enumerate() {
        assert_eq!(landmark.id, i as u64);
    }
    let tracks = tracks(&dataset);
    assert_eq!(
        tracks.len(),
        dataset.landmarks.len(),
        "every landmark is observed"
    );
    for frames in tracks.values() {
        assert!(
            frames.windows(2).all(|w| w[1] == w[0] + 1),
            "a gap in {frames:?}"
        );
    }
    // Realistic lengths: most tracks end within seconds, replaced by new landmarks.
    let mut lengths: Vec<usize> = tracks.values().map(Vec::len).collect();
    lengths.sort_unstable();
    let median = lengths[lengths.len() / 2];
    assert!(
        (5..50).contains(&median),
        "median track length {median} frames"
    );
    assert!(
        lengths.len() > 10 * config.features.per_frame,
        "{} tracks",
        lengths.len()
    );

    let (_, capped, _) = simulated(|c| c.features.max_track_length = Some(4));
    let capped_tracks = self::tracks(&capped);
    assert!(capped_tracks.values().all(|f| f.len() <= 4));
    assert!(capped_tracks.values().filter(|f| f.len() == 4).count() > 1000);
    assert!(capped.frames.iter().all(|f| f.observations.len() == 100));
}

#[test]
fn landmarks_stay_in_view_of_a_static_sensor_for_the_whole_run() {
    let (_, dataset, _) = simulated(|c| c.motion = Motion::Static);
    assert_eq!(dataset.landmarks.len(), 100);
    assert!(tracks(&dataset)
        .values()
        .all(|f| f.len() == dataset.frames.len()));
    let truth = dataset.sensor.calibration_truth.expect("truth");
    let pose = dataset.groundtruth[0].state;
    for landmark in &dataset.landmarks {
        let depth = (truth.r_ci * (pose.r_ig * (landmark.p_gf - pose.p_gi)) + truth.p_ci).z;
        assert!((5.0 - 1e-9..=7.0 + 1e-9).contains(&depth), "depth {depth}");
    }
}

#[test]
fn features_are_taken_at_imu_time_stamp_minus_t_d() {
    let (config, dataset, trajectory) =
        simulated(|c| c.camera.measurement = MeasurementKind::RangeBearing);
    let t_d = config.calibration_truth.t_d;
    let (pixel, range) = reprojection_rms(&dataset, &trajectory, t_d);
    assert!(
        (pixel / config.camera.pixel_sigma - 1.0).abs() < 0.05,
        "pixel RMS {pixel}"
    );
    assert!(
        (range / config.camera.range_sigma - 1.0).abs() < 0.05,
        "range RMS {range}"
    );
    let (wrong_sign, _) = reprojection_rms(&dataset, &trajectory, -t_d);
    assert!(
        wrong_sign > 5.0 * config.camera.pixel_sigma,
        "RMS at stamp + t_d: {wrong_sign}"
    );
    let first = dataset.frames[0].stamp - t_d;
    let last = dataset.frames[dataset.frames.len() - 1].stamp - t_d;
    assert!(first >= dataset.imu[0].t && last <= dataset.imu[dataset.imu.len() - 1].t);
    assert!(
        first - dataset.imu[0].t < 0.1,
        "a frame is missing at the start"
    );
}

#[test]
fn global_pose_noise_has_the_configured_statistics() {
    let (config, dataset, trajectory) = simulated(|c| {
        c.measure_global_pose = true;
        c.global_pose.rate_hz = 100.0;
    });
    assert_eq!(dataset.sensor.global_pose, Some(config.global_pose));
    assert_eq!(dataset.global_poses.len(), 4001);
    let (mut theta, mut p) = (0.0, 0.0);
    assert!(!dataset.global_poses.is_empty());
    for pose in &dataset.global_poses {
        let k = trajectory.kinematics(pose.t);
        theta += rotation_error(&pose.r_ig, &k.r_ig).norm_squared();
        p += (pose.p_gi - k.p_gi).norm_squared();
    }
    let n = 3.0 * dataset.global_poses.len() as f64;
    let (theta, p) = ((theta / n).sqrt(), (p / n).sqrt());
    assert!(
        (theta / config.global_pose.sigma_theta - 1.0).abs() < 0.05,
        "{theta}"
    );
    assert!((p / config.global_pose.sigma_p - 1.0).abs() < 0.05, "{p}");
}

#[test]
fn the_seed_decides_everything_and_each_sensor_draws_from_its_own_stream() {
    let (_, a, _) = simulated(|_| {});
    let (_, b, _) = simulated(|_| {});
    assert_eq!(a, b);
    let (_, other, _) = simulated(|c| c.seed = 1);
    assert_ne!(a.imu, other.imu);
    assert_ne!(a.frames, other.frames);

    let (_, with_pose, _) = simulated(|c| c.measure_global_pose = true);
    assert!(!with_pose.global_poses.is_empty());
    assert_eq!((&with_pose.imu, &with_pose.frames), (&a.imu, &a.frames));
    let (_, ranged, _) = simulated(|c| c.camera.measurement = MeasurementKind::RangeBearing);
    assert_eq!(ranged.imu, a.imu);
    let (_, faster, _) = simulated(|c| c.camera.rate_hz = 20.0);
    assert_eq!((&faster.imu, &faster.groundtruth), (&a.imu, &a.groundtruth));
}

#[test]
fn ground_truth_is_the_trajectory_at_every_imu_sample_on_the_nanosecond_grid() {
    let (_, dataset, trajectory) = simulated(|c| c.duration = Some(2.0));
    assert_eq!(dataset.imu.len(), 801);
    assert_eq!(dataset.groundtruth.len(), 801);
    for (k, (sample, truth)) in dataset.imu.iter().zip(&dataset.groundtruth).enumerate() {
        assert_eq!(sample.t, k as f64 * 2_500_000.0 / 1e9);
        let kin = trajectory.kinematics(sample.t);
        assert_eq!(truth.t, sample.t);
        assert_eq!(
            (truth.state.r_ig, truth.state.p_gi, truth.state.v_gi),
            (kin.r_ig, kin.p_gi, kin.v_gi)
        );
    }
    for frame in &dataset.frames {
        let ns = seconds_to_ns(frame.stamp).expect("finite");
        assert_eq!((ns % 100_000_000, ns_to_seconds(ns)), (0, frame.stamp));
    }
}

#[test]
fn a_trajectory_file_is_followed_over_its_whole_span_by_default() {
    // A TUM file of `random` sampled at 20 Hz, starting at an arbitrary time.
    let motion = build_motion(Motion::Random, &Default::default(), 12.0).expect("motion");
    let lines: Vec<String> = (0..=240)
        .map(|i| {
            let k = motion.kinematics(0.05 * f64::from(i));
            let [x, y, z, w] = hamilton_xyzw(&k.r_ig.inverse());
            let p = k.p_gi;
            let t = 1e9 + 0.05 * f64::from(i);
            format!("{t} {} {} {} {x} {y} {z} {w}", p.x, p.y, p.z)
        })
        .collect();
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join("tum.txt");
    std::fs::write(&path, lines.join("\n")).expect("written");
    let spline = load_tum_trajectory(&path, None).expect("trajectory");
    let config = SimConfig {
        trajectory: Some(path),
        ..SimConfig::default()
    };
    let dataset = simulate(&config).expect("simulation");
    let last = dataset.imu[dataset.imu.len() - 1].t;
    assert_eq!(dataset.imu[0].t, 0.0);
    let span = spline.end();
    assert!(
        (11.8..=12.0).contains(&span) && (0.0..0.0025).contains(&(span - last)),
        "{last} of {span}"
    );
    let truth = dataset.groundtruth[dataset.imu.len() - 1].state;
    assert_eq!(truth.p_gi, spline.kinematics(last).p_gi);
    // The spline follows the samples (rebased by one knot, 0.05 s) to sub-millimetre.
    assert!((truth.p_gi - motion.kinematics(last + 0.05).p_gi).norm() < 1e-3);
    assert!(dataset.frames.iter().all(|f| f.observations.len() == 100));

    let too_long = SimConfig {
        duration: Some(100.0),
        ..config
    };
    assert!(matches!(
        simulate(&too_long),
        Err(SimError::DurationBeyondTrajectory { duration, .. }) if duration == 100.0
    ));
}

#[test]
fn settings_out_of_range_are_named() {
    type Edit = fn(&mut SimConfig);
    let cases: [(&str, Edit); 5] = [
        ("features.per_frame", |c| c.features.per_frame = 0),
        ("features.max_depth", |c| c.features.max_depth = 4.0),
        ("imu.rate_hz", |c| c.imu.rate_hz = 0.0),
        ("camera.pixel_sigma", |c| c.camera.pixel_sigma = -1.0),
        ("duration", |c| c.duration = Some(f64::NAN)),
    ];
    for (key, edit) in cases {
        let mut config = SimConfig::default();
        edit(&mut config);
        match simulate(&config) {
            Err(SimError::Setting { key: named, .. }) => assert_eq!(named, key),
            other => panic!("{key}: {other:?}"),
        }
    }
    let short = SimConfig {
        duration: Some(0.001),
        ..SimConfig::default()
    };
    assert_eq!(
        simulate(&short).unwrap_err().to_string(),
        "duration 0.001 s holds fewer than two IMU samples 0.0025 s apart"
    );
    let circle = SimConfig {
        motion: Motion::CircularPlanar,
        motion_parameters: crate::trajectory::MotionConfig {
            angular_rate: 0.0,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    assert!(matches!(simulate(&circle), Err(SimError::Motion(_))));
}

#[test]
fn noise_free_data_has_no_noise() {
    let (_, dataset, trajectory) = simulated(|c| {
        *c = SimConfig {
            duration: Some(5.0),
            measure_global_pose: true,
            ..c.clone()
        }
        .noise_free();
    });
    let (pixel, _) = reprojection_rms(&dataset, &trajectory, 0.04);
    assert!(pixel < 1e-9, "{pixel}");
    // No bias random walk, and global poses equal to the truth.
    let first = dataset.groundtruth.first().unwrap().state;
    let last = dataset.groundtruth.last().unwrap().state;
    assert_eq!((first.b_g, first.b_a), (last.b_g, last.b_a));
    for pose in &dataset.global_poses {
        let k = trajectory.kinematics(pose.t);
        assert!((pose.p_gi - k.p_gi).norm() < 1e-12);
    }
}

/// Largest position (m) and orientation (deg) errors, against ground truth at every second, of
/// integrating the noise-free IMU at `rate_hz` with the shared propagation over 60 s of `random`,
/// from the true initial state (constant non-zero biases, known).
fn dead_reckoning_errors(rate_hz: f64) -> (f64, f64) {
    let (_, dataset, _) = simulated(|c| {
        c.duration = Some(60.0);
        c.imu.rate_hz = rate_hz;
        c.imu.noise = crate::imu::ImuNoise {
            gyro_noise_density: 0.0,
            gyro_random_walk: 0.0,
            accel_noise_density: 0.0,
            accel_random_walk: 0.0,
        };
        c.initial_bias = ImuBias {
            gyro: [0.002, -0.001, 0.003],
            accel: [0.05, -0.02, 0.04],
        };
    });
    let truth = &dataset.groundtruth;
    assert_eq!(truth[truth.len() - 1].t, 60.0);
    let seconds: Vec<_> = truth.iter().step_by(rate_hz as usize).collect();
    let mut state = truth[0].state;
    let (mut position, mut orientation) = (0.0f64, 0.0f64);
    for pair in seconds.windows(2) {
        let noise = &dataset.sensor.imu.noise;
        state = crate::imu::propagate(&state, &dataset.imu, pair[0].t, pair[1].t, noise)
            .expect("propagation")
            .state;
        position = position.max((state.p_gi - pair[1].state.p_gi).norm());
        orientation = orientation.max(rotation_error(&state.r_ig, &pair[1].state.r_ig).norm());
    }
    (position, orientation.to_degrees())
}

#[test]
fn noise_free_imu_integrates_back_onto_the_ground_truth() {
    // Ties trajectory, simulator and IMU kernel together, at the requirement: 60 s of `random` at the
    // default 400 Hz within 1 mm and 0.01 deg. What remains is the kernel's third-order truncation
    // (imu/kernel.rs), about 14 um and 1e-7 deg: it shrinks as h^3, which an error of the simulated
    // data (a sign, a time shift) would not.
    let (p_400, theta_400) = dead_reckoning_errors(400.0);
    assert!(p_400 < 1e-3, "position off by {p_400} m at 400 Hz");
    assert!(
        theta_400 < 0.01,
        "orientation off by {theta_400} deg at 400 Hz"
    );
    let (p_200, _) = dead_reckoning_errors(200.0);
    let order = (p_200 / p_400).log2();
    assert!(
        (order - 3.0).abs() < 0.05,
        "convergence order {order} ({p_200} m at 200 Hz, {p_400} m at 400 Hz)"
    );
}
