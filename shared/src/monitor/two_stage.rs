//! The two-stage setup of the estimators' default protection tests (filter/tests/protection.rs,
//! smoother/tests/protection.rs): a single-primitive dataset restarted as after a calibrating
//! segment. The protection evaluation itself runs on the chained scenario
//! (`vicalib experiment monitor`, experiments/src/monitor_protection.rs, docs/MONITOR.md); this
//! setup is kept because it is the fastest check that a flagged direction is held (5-12 s of one
//! primitive, against a 10 s random segment before any degenerate one in the chain), and because
//! its tight restart prior isolates the held direction from the correlations a real first segment
//! leaves.

use crate::dataset::Dataset;
use crate::estimate::{Evaluation, FinalCalibrationError};
use crate::geometry::{perturb, Vec3};
use crate::monitor::information::{
    CalibrationBlock, FlagSource, InformationFlag, InformationMonitorConfig, ReferenceSigmas,
};
use crate::trajectory::Motion;

/// Sets the calibration guess of a simulated `data` about one sigma of a converged filter from the
/// truth (0.06 deg, 2 mm, 0.1 ms) with sigmas to match (1 mrad, 2 mm, 0.2 ms); `None` without a
/// known truth.
pub fn start_near_truth(data: &mut Dataset) -> Option<()> {
    let truth = data.sensor.calibration_truth?;
    let prior = &mut data.sensor.calibration_initial;
    prior.guess.r_ci = perturb(&truth.r_ci, &Vec3::new(0.0006, -0.0008, 0.0004));
    prior.guess.p_ci = truth.p_ci + Vec3::new(0.001, -0.0015, 0.001);
    prior.guess.t_d = truth.t_d + 0.1e-3;
    (prior.sigma_theta, prior.sigma_p, prior.sigma_t_d) = (0.001, 0.002, 2e-4);
    Some(())
}

/// The monitor on (`protect` or detection only), judging the information against `reference`
/// (the sigmas before any calibration) rather than the tight restart prior.
pub fn monitor_against(reference: ReferenceSigmas, protect: bool) -> InformationMonitorConfig {
    InformationMonitorConfig {
        detect: true,
        protect,
        reference: Some(reference),
        ..InformationMonitorConfig::default()
    }
}

/// Restarts `data` near the truth ([`start_near_truth`]) and compares the runs of `run(data,
/// protect)` without and with protection, along the IMU y axis; also returns the protected run's
/// flags. `None` without a known truth.
pub fn compare_protection(
    mut data: Dataset,
    run: impl Fn(&Dataset, bool) -> (Evaluation, Vec<InformationFlag>),
) -> Option<(Comparison, Vec<InformationFlag>)> {
    start_near_truth(&mut data)?;
    let (free, _) = run(&data, false);
    let (held, flags) = run(&data, true);
    Some((Comparison::new(&free, &held, 1), flags))
}

/// The flags after IMU time `after`: how many there are, and whether every one is of `block` with
/// a direction within 8 deg (`|cos| > 0.99`) of the axis `axis` of the block.
pub fn flags_along(
    flags: &[InformationFlag],
    after: f64,
    block: CalibrationBlock,
    axis: usize,
) -> (usize, bool) {
    let late = flags.iter().filter(|f| f.t > after);
    let along = |f: &InformationFlag| f.block == block && f.direction[axis].abs() > 0.99;
    (late.clone().count(), late.into_iter().all(along))
}

/// The IMU time of the last flag (`None` without flags).
pub fn last_flag(flags: &[InformationFlag]) -> Option<f64> {
    flags.iter().map(|f| f.t).reduce(f64::max)
}

/// The times of the directions held from the motion (`monitor.hold`), in flag order.
pub fn motion_held_times(flags: &[InformationFlag]) -> Vec<f64> {
    flags
        .iter()
        .filter(|f| matches!(f.source, FlagSource::Motion(_)))
        .map(|f| f.t)
        .collect()
}

/// The translation error along the IMU axis `axis` at the first sample at or after `t` and at the
/// last sample of `e` (`None` without a sample after `t`).
fn along_from(e: &Evaluation, t: f64, axis: usize) -> Option<[f64; 2]> {
    let first = e.samples.iter().find(|s| s.t >= t)?;
    let last = e.samples.last()?;
    Some([first.calib_translation[axis], last.calib_translation[axis]])
}

/// What motion-driven protection did on a restarted one-axis rotation about IMU y
/// ([`check_motion_hold`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionHoldCheck {
    /// Time from the data's start to the first direction held for the rotation (s).
    pub first_held: f64,
    /// Whether every direction held for the rotation is `p_CI` within 8 deg of {C} y (`R_CI` the
    /// identity, as in the simulator's default).
    pub along_axis: bool,
    /// `|change|` of the translation error along y from the first held time to the end, with and
    /// without protection (m).
    pub held_change: f64,
    pub free_change: f64,
}

/// Restarts the one-axis rotation `data` near the truth ([`start_near_truth`]) and runs
/// `run(data, protect)` (an estimator holding the motion's directions when `protect`) with and
/// without protection. `None` without a known truth, a held direction or a sample after it.
pub fn check_motion_hold(
    mut data: Dataset,
    run: impl Fn(&Dataset, bool) -> (Evaluation, Vec<InformationFlag>),
) -> Option<MotionHoldCheck> {
    start_near_truth(&mut data)?;
    let (held, flags) = run(&data, true);
    let (free, _) = run(&data, false);
    let class = FlagSource::Motion(Motion::OneAxisRotation);
    let mine = || flags.iter().filter(|f| f.source == class);
    let first = mine().map(|f| f.t).reduce(f64::min)?;
    let along_axis =
        mine().all(|f| f.block == CalibrationBlock::Translation && f.direction[1].abs() > 0.99);
    let [h0, h1] = along_from(&held, first, 1)?;
    let [f0, f1] = along_from(&free, first, 1)?;
    Some(MotionHoldCheck {
        first_held: first - data.groundtruth.first()?.t,
        along_axis,
        held_change: (h1 - h0).abs(),
        free_change: (f1 - f0).abs(),
    })
}

/// What the rewind (`monitor.rewind`) did on a restarted one-axis rotation about IMU y
/// ([`check_rewind`]): the translation error along y (m) at the data's start, at the start of the
/// window of the first hold (`first held - window_s`, the first sample at or after it), at the
/// first hold and at the end. The rewind goes back to the class's change point
/// ([`crate::monitor::change_point`]); the motion being the class from the data's first
/// sample, that is the first state, which is also the first hold's window start (the change
/// point itself: `online.rs`, test `the_rewind_is_made_once_when_the_class_starts_holding_and_undoes_the_window`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewindCheck {
    pub first_held: f64,
    pub start: f64,
    pub window_start: f64,
    pub at_hold: f64,
    pub end: f64,
    /// The `motion-rewound` records and the largest `|correction|` among them.
    pub rewinds: usize,
    pub largest: f64,
}

/// The rewinds recorded among `flags` (`motion-rewound` rows).
pub fn rewinds(flags: &[InformationFlag]) -> impl Iterator<Item = &InformationFlag> {
    flags
        .iter()
        .filter(|f| matches!(f.source, FlagSource::Rewound(_)))
}

/// Restarts the one-axis rotation `data` near the truth ([`start_near_truth`]) and runs
/// `run(data, rewind)` (an estimator holding the motion's directions) with and without the
/// rewind; `window_s` the classifier's window. `None` without a known truth, a held direction or
/// samples.
pub fn check_rewind(
    mut data: Dataset,
    window_s: f64,
    run: impl Fn(&Dataset, bool) -> (Evaluation, Vec<InformationFlag>),
) -> Option<[RewindCheck; 2]> {
    start_near_truth(&mut data)?;
    Some([
        rewind_check(&data, window_s, run(&data, true))?,
        rewind_check(&data, window_s, run(&data, false))?,
    ])
}

fn rewind_check(
    data: &Dataset,
    window_s: f64,
    (e, flags): (Evaluation, Vec<InformationFlag>),
) -> Option<RewindCheck> {
    let t0 = data.groundtruth.first()?.t;
    let first = motion_held_times(&flags).into_iter().reduce(f64::min)?;
    let [start, end] = along_from(&e, t0, 1)?;
    let [window_start, _] = along_from(&e, first - window_s, 1)?;
    let [at_hold, _] = along_from(&e, first, 1)?;
    let rewound: Vec<f64> = rewinds(&flags).map(|f| f.information.abs()).collect();
    Some(RewindCheck {
        first_held: first - t0,
        start,
        window_start,
        at_hold,
        end,
        rewinds: rewound.len(),
        largest: rewound.into_iter().fold(0.0, f64::max),
    })
}

/// Error norms of each block, `[rotation (deg), translation (m), |t_d| (s)]`.
pub fn block_errors(e: &FinalCalibrationError) -> [f64; 3] {
    CalibrationBlock::ALL.map(|b| e.of(b))
}

/// The start and end errors of a pair of runs on the same data, without and with protection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// [`block_errors`] at the start (the same for both runs).
    pub start: [f64; 3],
    pub free: [f64; 3],
    pub held: [f64; 3],
    /// The translation error along the IMU axis `axis` of [`Comparison::new`]: start, free, held.
    pub along: [f64; 3],
}

impl Comparison {
    pub fn new(free: &Evaluation, held: &Evaluation, axis: usize) -> Self {
        let along = |e: &FinalCalibrationError| e.translation_m[axis];
        Self {
            start: block_errors(&held.initial_calibration_error),
            free: block_errors(&free.final_calibration_error),
            held: block_errors(&held.final_calibration_error),
            along: [
                along(&held.initial_calibration_error),
                along(&free.final_calibration_error),
                along(&held.final_calibration_error),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation_error;
    use crate::sim::{simulate, SimConfig};

    #[test]
    fn the_restart_is_near_the_truth_with_tight_sigmas() {
        let config = SimConfig {
            duration: Some(1.0),
            ..SimConfig::default()
        };
        let mut data = simulate(&config).unwrap();
        start_near_truth(&mut data).unwrap();
        let truth = data.sensor.calibration_truth.unwrap();
        let prior = &data.sensor.calibration_initial;
        let angle = rotation_error(&prior.guess.r_ci, &truth.r_ci).norm();
        assert!((angle - 0.0010770).abs() < 1e-6, "{angle}");
        assert!(((prior.guess.p_ci - truth.p_ci).norm() - 0.0020616).abs() < 1e-6);
        assert!(prior.sigma_p < 0.003);
        let reference = ReferenceSigmas::of(&config.calibration_initial);
        let monitor = monitor_against(reference, true);
        assert_eq!(monitor.reference_sigmas(prior), reference);
    }

    #[test]
    fn flags_along_an_axis_and_the_last_flag() {
        let flag = |t, direction| InformationFlag {
            t,
            block: CalibrationBlock::Translation,
            direction,
            information: 0.0,
            prior_information: 1.0,
            source: Default::default(),
            rewound_to: None,
        };
        let flags = [flag(0.5, [1.0, 0.0, 0.0]), flag(2.5, [0.0, -1.0, 0.0])];
        let translation = CalibrationBlock::Translation;
        assert_eq!(flags_along(&flags, 1.0, translation, 1), (1, true));
        assert_eq!(flags_along(&flags, 0.0, translation, 1), (2, false));
        assert_eq!(last_flag(&flags), Some(2.5));
    }
}
