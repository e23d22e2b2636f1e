//! The information monitor and the protection of the smoother (issue #8) on simulated data of the
//! paper setup (5 s): a one-axis rotation flags `p_CI` along the axis, random motion flags nothing
//! once the first window is full, and, started near the truth with a small sigma (as after a random segment),
//! protection holds the calibration along the flagged axis; the same with the directions of the
//! smoother's own motion classifier held (`hold = "motion"`), which holds nothing on random motion.

use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, Evaluation};
use vicalib_shared::monitor::information::{
    CalibrationBlock, Hold, InformationFlag, ReferenceSigmas,
};
use vicalib_shared::monitor::two_stage::{
    check_motion_hold, check_rewind, compare_protection, flags_along, last_flag, monitor_against,
    motion_held_times, rewinds, Comparison, RewindCheck,
};
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_shared::trajectory::Motion;
use vicalib_smoother::{run_smoother_detailed, SmootherConfig};

const DURATION: f64 = 5.0;
/// The motion-driven check: the class is held from its first full window (1.5 s) on.
const MOTION_DURATION: f64 = 12.0;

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
    run_with(data, &config(protect))
}

fn run_with(data: &Dataset, config: &SmootherConfig) -> (Evaluation, Vec<InformationFlag>) {
    let run = run_smoother_detailed(data, config).unwrap();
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

/// [`run`] with the monitor holding the motion's directions (`hold = "motion"`) when `protect`.
fn run_motion(data: &Dataset, protect: bool) -> (Evaluation, Vec<InformationFlag>) {
    let mut config = config(protect);
    config.monitor.hold = Hold::Motion;
    run_with(data, &config)
}

/// Measured (seed 0, 12 s, started near the truth): held from 1.56 s on (the first full window);
/// from there the error along the axis moves by 4.3e-9 m with motion-driven protection and by
/// 1.8e-7 m without (the smoother's prior keeps it from drifting far; at 8 s the same check gave
/// 1.3e-7 m and 5.9e-7 m: the held estimate moves only as the held direction `R_CI k` follows the
/// `R_CI` estimate and the classified axis).
#[test]
fn motion_driven_protection_holds_the_translation_along_the_rotation_axis() {
    let c = check_motion_hold(data(Motion::OneAxisRotation, MOTION_DURATION), run_motion).unwrap();
    println!("{c:?}");
    assert!(c.first_held < 1.7 && c.along_axis, "{c:?}");
    assert!(c.held_change < 2e-8, "{c:?}");
    assert!(c.free_change > 1e-7, "{c:?}");
}

/// Measured (seed 0, 5 s): no window is classified as a degenerate class, so nothing is held or
/// rewound at any time (none can be before the first full window).
#[test]
fn motion_driven_protection_holds_nothing_on_random_motion_after_the_first_window() {
    // With the rewind on: no class holds anything, so nothing is ever rewound either.
    let (_, flags) = run_rewind(&data(Motion::Random, DURATION), true);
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
/// at the window's start): held from 1.56 s on. Without the rewind the error ends 6.5e-7 m from
/// the window's start, with it 4.1e-8 m (one rewind, of 6.9e-7 m, at the first hold). On 5 s both
/// end 3.3e-7 m lower than on 12 s (the last solves of a short run), which hides the difference.
#[test]
fn the_rewind_takes_the_axis_back_to_the_change_point_of_the_first_hold() {
    let window = SmootherConfig::default().monitor.motion.window_s;
    let [with, without] = check_rewind(
        data(Motion::OneAxisRotation, MOTION_DURATION),
        window,
        run_rewind,
    )
    .unwrap();
    println!("with {with:?}\nwithout {without:?}");
    assert_eq!(without.rewinds, 0);
    assert_eq!(with.rewinds, 1, "{with:?}");
    assert_eq!(with.window_start, without.window_start);
    let moved = |c: &RewindCheck| (c.end - c.window_start).abs();
    assert!(moved(&without) > 3e-7, "the opening moved it: {without:?}");
    assert!(moved(&with) < 0.2 * moved(&without), "{with:?} {without:?}");
    assert!(with.largest > 0.5 * moved(&without), "{with:?}");
    assert!((with.end - with.start).abs() < 0.1 * with.start.abs());
}

/// Diagnostic, not a default test (issue #8, why the information detector does not flag the
/// one-axis rotation after a random segment): inside the chained scenario's one-axis rotation
/// (seed 1000, protection off), along `u = R_CI_hat y` of `p_CI`, the measurement-only Schur
/// complement `u^T M_p(H_meas) u` against the prior-conditioned gain
/// `u^T (M_p(H_prior + H_meas) - M_p(H_prior)) u` the detector uses, and the threshold
/// `0.1 / 0.05^2 = 40 m^-2`. Prints one line per second of the chain from 5 s to 21 s:
///
///     cargo test -p vicalib-smoother --release --test protection -- --ignored --nocapture
///
/// Measured (the default chain, one-axis rotation over [10.5, 20.5] s): from 12 s on, the
/// measurements alone give `1e-3`-`4e-3 m^-2` along the axis (the lemma's unobservable direction),
/// while the gain conditioned on the prior is 365-4257 m^-2, 9-106 times the threshold, and the
/// prior's own information along the axis grows from 4.7e4 to 7.6e4 m^-2 during the segment.
#[test]
#[ignore]
fn information_along_the_axis_inside_the_chained_one_axis_rotation() {
    use vicalib_shared::monitor::information::marginal_information;
    use vicalib_shared::sim::simulate_along;
    use vicalib_shared::trajectory::{ChainConfig, ChainedTrajectory};
    use vicalib_smoother::Smoother;
    let chain = ChainedTrajectory::new(&ChainConfig::default()).unwrap();
    println!("segments {:?}", chain.segments());
    let sim = SimConfig {
        seed: 1000,
        ..SimConfig::default()
    };
    let data = simulate_along(&sim, &chain).unwrap();
    let mut smoother = Smoother::new(&data, &SmootherConfig::default()).unwrap();
    let mut next = 5.0;
    for frame in &data.frames {
        if smoother.step(frame).unwrap().is_none() || frame.stamp < next {
            continue;
        }
        next += 1.0;
        if next > 22.0 {
            break;
        }
        let with = smoother.information(true).unwrap().unwrap();
        let meas = smoother.information(false).unwrap().unwrap();
        let prior = &with - &meas;
        let c = with.nrows() - 7;
        let p = c + 3..c + 6;
        let tol = 1e-10;
        let m =
            |h: &nalgebra::DMatrix<f64>| marginal_information(h, &with, p.clone(), tol).unwrap();
        let u = smoother.calibration().unwrap().r_ci * nalgebra::Vector3::y();
        let along = |m: nalgebra::DMatrix<f64>| (u.transpose() * m.fixed_view::<3, 3>(0, 0) * u)[0];
        let (m_meas, m_with, m_prior) = (along(m(&meas)), along(m(&with)), along(m(&prior)));
        let gain = m_with - m_prior;
        let label = chain.label(frame.stamp);
        println!(
            "t {:5.1} ({label:?}): M_p(H_meas) {m_meas:10.3}  gain {gain:10.3}  M_p(H_prior) {m_prior:12.1}",
            frame.stamp
        );
        if label == Some(Motion::OneAxisRotation) && frame.stamp >= 12.0 {
            assert!(m_meas < 0.01 && gain > 40.0, "{m_meas} {gain}");
        }
    }
}
