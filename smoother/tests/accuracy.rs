//! The filter's accuracy tests, on the smoother, with the shared simulator: 40 s, 1 px, 100
//! features a frame, the paper's calibration truth and initial guess.

use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, Evaluation, RunHistory};
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_shared::trajectory::Motion;
use vicalib_smoother::{run_smoother, SmootherConfig};

fn data(motion: Motion) -> Dataset {
    simulate(&SimConfig {
        motion,
        duration: Some(40.0),
        seed: 1,
        ..SimConfig::default()
    })
    .unwrap()
}

fn run(data: &Dataset) -> (RunHistory, Evaluation) {
    let run = run_smoother(data, &SmootherConfig::default()).unwrap();
    let truth = data.sensor.calibration_truth.unwrap();
    let evaluation = evaluate(
        &run,
        &data.groundtruth,
        &truth,
        &data.sensor.calibration_initial.guess,
    )
    .unwrap();
    (run, evaluation)
}

#[test]
fn random_motion_calibrates_within_the_bounds_and_three_sigma() {
    let (run, evaluation) = run(&data(Motion::Random));
    let e = &evaluation.final_calibration_error;
    assert!(e.rotation_deg < 0.1, "rotation {} deg", e.rotation_deg);
    assert!(
        e.translation_norm_m < 5e-3,
        "translation {} m",
        e.translation_norm_m
    );
    assert!(
        e.time_offset_s.abs() < 5e-4,
        "time offset {} s",
        e.time_offset_s
    );
    let last = evaluation.samples.last().unwrap();
    let sigma = run.samples.last().unwrap().calibration_sigma();
    let errors = last
        .calib_rotation
        .iter()
        .chain(last.calib_translation.iter())
        .chain(std::iter::once(&last.time_offset));
    for (k, (error, sigma)) in errors.zip(sigma.iter()).enumerate() {
        assert!(
            error.abs() < 3.0 * sigma,
            "entry {k}: error {error:e} vs 3 sigma {sigma:e}"
        );
    }
}

#[test]
fn one_axis_rotation_leaves_the_translation_along_the_axis_unobservable() {
    let (_, evaluation) = run(&data(Motion::OneAxisRotation));
    let initial = evaluation.initial_calibration_error.translation_m;
    let last = evaluation.final_calibration_error.translation_m;
    // The axis is IMU y; R_CI = I, so it is also the sensor's y.
    assert!(
        last[1].abs() > 0.5 * initial[1].abs(),
        "along the axis: {} of {}",
        last[1],
        initial[1]
    );
    for axis in [0, 2] {
        assert!(last[axis].abs() < 0.01, "axis {axis}: {}", last[axis]);
    }
}

#[test]
fn circular_planar_motion_leaves_the_time_offset_unconverged() {
    let (_, evaluation) = run(&data(Motion::CircularPlanar));
    let initial = evaluation.initial_calibration_error.time_offset_s.abs();
    let e = evaluation.final_calibration_error.time_offset_s.abs();
    assert!(
        e > 0.1 * initial && e.is_finite(),
        "time offset error {e} s of {initial} s"
    );
}
