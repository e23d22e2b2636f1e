//! The information monitor and the protection of the smoother (issue #8) on simulated data of the
//! paper setup (5 s): a one-axis rotation flags `p_CI` along the axis, random motion flags nothing
//! once the first window is full, and, started near the truth with a small sigma (as after a random segment),
//! protection holds the calibration along the flagged axis.

use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, Evaluation};
use vicalib_shared::monitor::information::{CalibrationBlock, InformationFlag, ReferenceSigmas};
use vicalib_shared::monitor::two_stage::{
    compare_protection, flags_along, last_flag, monitor_against, Comparison,
};
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_shared::trajectory::Motion;
use vicalib_smoother::{run_smoother_detailed, SmootherConfig};

const DURATION: f64 = 5.0;

fn data(motion: Motion, duration: f64) -> Dataset {
    simulate(&SimConfig {
        motion,
        duration: Some(duration),
        seed: 0,
        ..SimConfig::default()
    })
    .unwrap()
}

/// The monitor on, relative to the simulator's default prior.
fn config(protect: bool) -> SmootherConfig {
    let reference = ReferenceSigmas::of(&SimConfig::default().calibration_initial);
    SmootherConfig {
        monitor: monitor_against(reference, protect),
        ..SmootherConfig::default()
    }
}

fn run(data: &Dataset, protect: bool) -> (Evaluation, Vec<InformationFlag>) {
    let run = run_smoother_detailed(data, &config(protect)).unwrap();
    let (run, flags) = (run.history, run.flags);
    let truth = data.sensor.calibration_truth.unwrap();
    let initial = &data.sensor.calibration_initial.guess;
    (
        evaluate(&run, &data.groundtruth, &truth, initial).unwrap(),
        flags,
    )
}

/// `motion` started near the truth, run without and with protection.
fn two_stage(motion: Motion, duration: f64) -> (Comparison, Vec<InformationFlag>) {
    compare_protection(data(motion, duration), run).unwrap()
}

#[test]
fn one_axis_rotation_flags_the_translation_along_the_axis() {
    // The rotation axis is the IMU y axis; R_CI is the identity.
    let data = data(Motion::OneAxisRotation, DURATION);
    let (_, flags) = run(&data, false);
    let t0 = data.groundtruth[0].t;
    let (late, along) = flags_along(&flags, t0 + 2.0, CalibrationBlock::Translation, 1);
    let verdicts = data.frames.iter().filter(|f| f.stamp > t0 + 2.1).count();
    assert!(
        late + 2 >= verdicts && along,
        "{late} flags, {verdicts} frames"
    );
}

#[test]
fn random_motion_flags_nothing_once_the_first_window_is_full() {
    let data = data(Motion::Random, DURATION);
    let (_, flags) = run(&data, false);
    let last = last_flag(&flags).expect("the first, short windows are weak");
    // Measured (seed 0): the last flag at 1.156 s, p_CI with 36.9 against 40, the second solve of
    // a full window (the first frame is at 0.1 s, the window spans 11 frames).
    assert!(last < data.groundtruth[0].t + 1.5, "flag at {last} s");
}

/// Measured (seed 0, 5 s): translation error 2.062 mm at the start, 2.121 mm at the end with and
/// without protection; along the axis it moves by 0.03 um without, 0.45 um with (the prior keeps
/// the smoother from drifting there on this data; docs/MONITOR.md).
#[test]
fn protection_holds_the_translation_along_the_axis_of_a_one_axis_rotation() {
    let (c, flags) = two_stage(Motion::OneAxisRotation, DURATION);
    assert!(flags
        .iter()
        .any(|f| f.t > 2.0 && f.direction[1].abs() > 0.99));
    let [start, _, held] = c.along;
    println!("{c:?}");
    assert!((held - start).abs() < 2e-6, "held: {start} -> {held}");
    assert!(c.held[1] <= 1.1 * c.start[1], "{c:?}");
}
