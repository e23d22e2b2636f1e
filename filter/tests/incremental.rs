//! The incremental API and the options of the filter, on short simulated runs.

mod common;

use common::{dataset, dataset_with_global_pose};
use vicalib_filter::msckf::start_for;
use vicalib_filter::{run_msckf, FilterError, InitMode, Msckf, MsckfConfig, Start};
use vicalib_shared::estimate::evaluate;
use vicalib_shared::imu::GRAVITY;
use vicalib_shared::sensors::MeasurementKind;
use vicalib_shared::trajectory::Motion;

#[test]
fn feeding_all_frames_first_gives_the_same_estimates_as_a_run() {
    let data = dataset(Motion::Random, 6.0, 3);
    let config = MsckfConfig::default();
    let run = run_msckf(&data, &config).unwrap();
    let start = start_for(InitMode::GroundTruth, &data.imu, &data.groundtruth).unwrap();
    let mut filter = Msckf::new(&config, &data.sensor, start).unwrap();
    for frame in &data.frames {
        filter.feed_frame(frame.clone()).unwrap();
    }
    for sample in &data.imu {
        filter.feed_imu(*sample).unwrap();
    }
    assert_eq!(filter.estimates(), run.samples.as_slice());
    assert!(filter.stats().features.used > 0);
}

#[test]
fn global_pose_updates_bound_the_position_error() {
    let data = dataset_with_global_pose(Motion::Random, 20.0, 4);
    let truth = data.sensor.calibration_truth.unwrap();
    let guess = data.sensor.calibration_initial.guess;
    let rmse = |config: &MsckfConfig| {
        let run = run_msckf(&data, config).unwrap();
        evaluate(&run, &data.groundtruth, &truth, &guess)
            .unwrap()
            .position_rmse_m
    };
    let with = rmse(&MsckfConfig::default());
    let without = rmse(&MsckfConfig {
        global_pose_update: false,
        ..MsckfConfig::default()
    });
    // 1 cm global position noise at 10 Hz against an unobservable, drifting position.
    assert!(
        with < 0.02 && with < without,
        "with {with} m, without {without} m"
    );
}

#[test]
fn held_fixed_blocks_keep_their_guess() {
    let data = dataset(Motion::Random, 5.0, 5);
    let guess = data.sensor.calibration_initial.guess;
    let mut config = MsckfConfig::default();
    config.estimate.time_offset = false;
    let run = run_msckf(&data, &config).unwrap();
    let last = run.samples.last().unwrap();
    assert_eq!(last.calibration.t_d, guess.t_d);
    assert_eq!(last.calibration_sigma()[6], 0.0);
    assert!((last.calibration.p_ci - guess.p_ci).norm() > 1e-3);
    let fixed = MsckfConfig {
        calibrate: false,
        ..MsckfConfig::default()
    };
    let last = *run_msckf(&data, &fixed).unwrap().samples.last().unwrap();
    assert_eq!(last.calibration, guess);
}

#[test]
fn static_start_levels_the_filter() {
    let data = dataset(Motion::Static, 3.0, 6);
    let mut config = MsckfConfig::default();
    config.init.mode = InitMode::Static;
    let run = run_msckf(&data, &config).unwrap();
    // Frames in the averaging second are dropped; the others are processed.
    assert!(!run.samples.is_empty() && run.samples.len() < data.frames.len());
    let truth = data.groundtruth[0].state;
    let first = run.samples[0];
    // Gravity is where it truly is (roll and pitch); yaw and position are the filter's own frame.
    let tilt = (first.imu.r_ig * GRAVITY - truth.r_ig * GRAVITY).norm() / GRAVITY.norm();
    assert!(tilt < 1e-3, "tilt {tilt}");
    assert!(
        (first.imu.b_g - truth.b_g).norm() < 1e-3,
        "{:?}",
        first.imu.b_g
    );
    assert!(first.imu.v_gi.norm() < 0.01, "{:?}", first.imu.v_gi);
}

#[test]
fn bad_inputs_are_errors() {
    let mut data = dataset(Motion::Random, 1.0, 7);
    let config = MsckfConfig::default();
    let start = start_for(InitMode::GroundTruth, &data.imu, &data.groundtruth).unwrap();
    let mut filter = Msckf::new(&config, &data.sensor, start).unwrap();
    filter.feed_imu(data.imu[1]).unwrap();
    assert!(matches!(
        filter.feed_imu(data.imu[0]),
        Err(FilterError::Input(_))
    ));
    assert!(matches!(
        start_for(InitMode::GroundTruth, &data.imu, &[]),
        Err(FilterError::Input(_))
    ));
    let bad = MsckfConfig {
        window: 1,
        ..MsckfConfig::default()
    };
    assert!(matches!(
        Msckf::new(&bad, &data.sensor, start),
        Err(FilterError::Config(_))
    ));
    data.sensor.camera.measurement = MeasurementKind::Range;
    assert!(matches!(
        Msckf::new(&config, &data.sensor, Start::Static),
        Err(FilterError::Input(_))
    ));
}
