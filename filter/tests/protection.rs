//! The information monitor and the protection of the MSCKF (issue #8) on 12 s of simulated data of
//! the paper setup: a one-axis rotation flags `p_CI` along the axis, random motion flags nothing
//! after the first window, and, started near the truth with a small sigma (as after a random
//! segment), protection holds the calibration along the flagged axis; the same with the directions
//! of the filter's own motion classifier held (`hold = "motion"`), which holds nothing on random
//! motion.

mod common;

use common::dataset;
use vicalib_filter::{run_msckf_with_flags, MsckfConfig};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, Evaluation};
use vicalib_shared::monitor::information::{
    CalibrationBlock, Hold, InformationFlag, ReferenceSigmas,
};
use vicalib_shared::monitor::two_stage::{
    check_motion_hold, check_rewind, compare_protection, flags_along, last_flag, monitor_against,
    motion_held_times, rewinds, Comparison, RewindCheck,
};
use vicalib_shared::sim::SimConfig;
use vicalib_shared::trajectory::Motion;

const DURATION: f64 = 12.0;

/// The monitor on, relative to the simulator's default prior (the sigmas before any calibration).
fn config(protect: bool) -> MsckfConfig {
    let reference = ReferenceSigmas::of(&SimConfig::default().calibration_initial);
    MsckfConfig {
        monitor: monitor_against(reference, protect),
        ..MsckfConfig::default()
    }
}

fn run(data: &Dataset, protect: bool) -> (Evaluation, Vec<InformationFlag>) {
    run_with(data, &config(protect))
}

fn run_with(data: &Dataset, config: &MsckfConfig) -> (Evaluation, Vec<InformationFlag>) {
    let (run, flags) = run_msckf_with_flags(data, config, |_, _| {}).unwrap();
    let truth = data.sensor.calibration_truth.unwrap();
    let initial = &data.sensor.calibration_initial.guess;
    (
        evaluate(&run, &data.groundtruth, &truth, initial).unwrap(),
        flags,
    )
}

/// `motion` started near the truth, run without and with protection.
fn two_stage(motion: Motion, duration: f64) -> (Comparison, Vec<InformationFlag>) {
    compare_protection(dataset(motion, duration, 0), run).unwrap()
}

#[test]
fn one_axis_rotation_flags_the_translation_along_the_axis() {
    // The rotation axis is the IMU y axis; R_CI is the identity.
    let data = dataset(Motion::OneAxisRotation, DURATION, 0);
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
fn random_motion_flags_nothing_after_the_first_second() {
    let data = dataset(Motion::Random, DURATION, 0);
    let (_, flags) = run(&data, false);
    let last = last_flag(&flags).expect("the first window starts weak");
    assert!(last < data.groundtruth[0].t + 1.0, "flag at {last} s");
}

/// Measured (seed 0): translation error 2.062 mm at the start, 2.012 mm at the end without
/// protection, 2.004 mm with; along the axis it moves by 1.1e-5 m without, 8e-8 m with.
#[test]
fn protection_holds_the_translation_along_the_axis_of_a_one_axis_rotation() {
    let (c, flags) = two_stage(Motion::OneAxisRotation, DURATION);
    assert!(!flags.is_empty());
    let [start, free, held] = c.along;
    println!("{c:?}");
    assert!((held - start).abs() < 1e-5, "held: {start} -> {held}");
    assert!((free - start).abs() > 1e-5, "free: {start} -> {free}");
    assert!(c.held[1] <= 1.1 * c.start[1], "{c:?}");
}

/// [`run`] with the monitor holding the motion's directions (`hold = "motion"`) when `protect`.
fn run_motion(data: &Dataset, protect: bool) -> (Evaluation, Vec<InformationFlag>) {
    let mut config = config(protect);
    config.monitor.hold = Hold::Motion;
    run_with(data, &config)
}

/// Measured (seed 0, 12 s, started near the truth): held from 1.56 s on (the first full window);
/// from there the error along the axis moves by 7.0e-8 m with motion-driven protection and by
/// 9.2e-6 m without (the held estimate moves only as the held direction `R_CI k` follows the
/// `R_CI` estimate and the classified axis).
#[test]
fn motion_driven_protection_holds_the_translation_along_the_rotation_axis() {
    let c = check_motion_hold(dataset(Motion::OneAxisRotation, DURATION, 0), run_motion).unwrap();
    println!("{c:?}");
    assert!(c.first_held < 1.7 && c.along_axis, "{c:?}");
    assert!(c.held_change < 5e-7, "{c:?}");
    assert!(c.free_change > 5e-6, "{c:?}");
}

/// Measured (seed 0, 12 s): no window is classified as a degenerate class, so nothing is held or
/// rewound at any time (none can be before the first full window).
#[test]
fn motion_driven_protection_holds_nothing_on_random_motion_after_the_first_window() {
    // With the rewind on: no class holds anything, so nothing is ever rewound either.
    let (_, flags) = run_rewind(&dataset(Motion::Random, DURATION, 0), true);
    let held = motion_held_times(&flags);
    assert!(held.is_empty(), "{held:?}");
    assert_eq!(rewinds(&flags).count(), 0);
}

/// [`run_motion`] with protection and `monitor.rewind` as given.
fn run_rewind(data: &Dataset, rewind: bool) -> (Evaluation, Vec<InformationFlag>) {
    let mut config = config(true);
    config.monitor.hold = Hold::Motion;
    config.monitor.rewind = rewind;
    run_with(data, &config)
}

/// The rewind goes back to the class's change point: on this data, where the motion is the class
/// from the start, the first state, which is also the first hold's window start.
/// Measured (seed 0, 12 s, started near the truth, error along the axis 1.5 mm at the start and
/// at the window's start): held from 1.56 s on; by then the error has moved by 1.58e-6 m. Without
/// the rewind it ends 1.65e-6 m from the window's start, with it 1.05e-7 m (one rewind, of
/// 1.54e-6 m, at the first hold; the rest is the held direction following `R_CI`).
#[test]
fn the_rewind_takes_the_axis_back_to_the_change_point_of_the_first_hold() {
    let window = MsckfConfig::default().monitor.motion.window_s;
    let [with, without] = check_rewind(
        dataset(Motion::OneAxisRotation, DURATION, 0),
        window,
        run_rewind,
    )
    .unwrap();
    println!("with {with:?}\nwithout {without:?}");
    assert_eq!(without.rewinds, 0);
    assert_eq!(with.rewinds, 1, "{with:?}");
    // Both runs are the same until the first hold: the opening moved the axis.
    let opening = without.at_hold - without.window_start;
    assert_eq!(
        (with.window_start, with.at_hold),
        (without.window_start, without.at_hold)
    );
    assert!(opening.abs() > 1e-6, "{without:?}");
    assert!(
        (with.largest - opening.abs()).abs() < 0.1 * opening.abs(),
        "{with:?}"
    );
    let moved = |c: &RewindCheck| (c.end - c.window_start).abs();
    assert!(moved(&with) < 0.1 * moved(&without), "{with:?} {without:?}");
    assert!(moved(&with) < 2e-7 && (with.end - with.start).abs() < 0.1 * with.start.abs());
}
