//! The filter on the paper setup of MODEL.md (1 px, 100 features, 11 clones, 40 s): calibration
//! converges under general motion, and stays unconverged exactly along the directions the paper's
//! degenerate motions leave unobservable.

mod common;

use common::dataset;
use vicalib_filter::{run_msckf, MsckfConfig};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, Evaluation, RunHistory};
use vicalib_shared::trajectory::Motion;

fn run(data: &Dataset) -> (RunHistory, Evaluation) {
    let run = run_msckf(data, &MsckfConfig::default()).expect("the filter runs");
    let truth = data.sensor.calibration_truth.expect("simulated truth");
    let evaluation = evaluate(
        &run,
        &data.groundtruth,
        &truth,
        &data.sensor.calibration_initial.guess,
    )
    .expect("estimates within the ground truth");
    (run, evaluation)
}

#[test]
fn random_motion_calibrates_to_the_paper_accuracy_within_three_sigma() {
    // Seed 0 is the simulator's default seed.
    let data = dataset(Motion::Random, 40.0, 0);
    let (run, e) = run(&data);
    assert_eq!(run.samples.len(), data.frames.len());
    let f = e.final_calibration_error;
    assert!(
        f.rotation_deg < 0.1,
        "rotation error {} deg",
        f.rotation_deg
    );
    assert!(
        f.translation_norm_m < 5e-3,
        "translation error {} m",
        f.translation_norm_m
    );
    assert!(
        f.time_offset_s.abs() < 0.5e-3,
        "time offset error {} s",
        f.time_offset_s
    );
    // The 3-sigma bounds hold every calibration component at the end...
    let last = e.samples.last().expect("samples");
    let sigma = run.samples.last().expect("samples").calibration_sigma();
    let errors = last
        .calib_rotation
        .iter()
        .chain(last.calib_translation.iter())
        .copied()
        .chain([last.time_offset]);
    for (k, error) in errors.enumerate() {
        assert!(
            error.abs() < 3.0 * sigma[k],
            "component {k}: error {error:e}, sigma {:e}",
            sigma[k]
        );
    }
    // ...and the IMU pose NEES stays near its dof on average over the run.
    let nees = e.mean_nees;
    for (name, value) in [
        ("orientation", nees.orientation),
        ("position", nees.position),
    ] {
        let value = value.expect("defined");
        assert!(value < 6.0, "{name} mean NEES {value}");
    }
}

#[test]
fn one_axis_rotation_leaves_the_translation_along_the_axis_unconverged() {
    // The rotation axis is the IMU y axis (MODEL.md); R_CI is the identity, so it is also C's y.
    let data = dataset(Motion::OneAxisRotation, 40.0, 0);
    let (_, e) = run(&data);
    let initial = e.initial_calibration_error.translation_m;
    let last = e.final_calibration_error.translation_m;
    assert!(
        last[1].abs() > 0.5 * initial[1].abs(),
        "along the axis: {} of {}",
        last[1],
        initial[1]
    );
    for axis in [0, 2] {
        assert!(last[axis].abs() < 0.01, "axis {axis}: {} m", last[axis]);
    }
    // The rotation and the time offset are observable here.
    assert!(e.final_calibration_error.rotation_deg < 0.2);
    assert!(e.final_calibration_error.time_offset_s.abs() < 2e-3);
}

#[test]
fn circular_planar_motion_leaves_the_time_offset_unconverged() {
    let data = dataset(Motion::CircularPlanar, 40.0, 0);
    let (_, e) = run(&data);
    let initial = e.initial_calibration_error.time_offset_s;
    let last = e.final_calibration_error.time_offset_s;
    assert!(
        last.abs() > 0.25 * initial.abs(),
        "time offset error {last} s of {initial} s"
    );
}
