//! The edge rule's rate test ([`super::edges`]) and the change point's second step
//! ([`super::change_point`]) on noise-free synthetic rates: 400 Hz samples, states every 0.1 s,
//! the noise level `sigma_w` of the default gyro (0.0034 rad/s per sample) in the thresholds, so
//! the bound on a full interval is `5 sigma_w / sqrt(40)` = 0.0027 rad/s where the median
//! deviation is below it.

use super::change_point::{
    change_point, earliest_within_thresholds, past_the_newest_contradiction,
};
use super::edges::Fit;
use super::motion::{classify_fit, StateSample, Thresholds};
use crate::geometry::{Rot3, Vec3};
use crate::imu::ImuSample;
use crate::state::ImuState;
use crate::trajectory::Motion;

const DT: f64 = 0.0025;

fn thresholds() -> Thresholds {
    Thresholds {
        rotation: 0.05,
        rate_variation: 0.017,
        velocity: 0.05,
        acceleration: 0.1,
        rate_noise: 0.0034,
        noise_multiple: 5.0,
    }
}

/// Noise-free samples of the rate `w(t)` every 2.5 ms over `[0, t_end]`, states at rest every 0.1 s.
fn stream(w: impl Fn(f64) -> Vec3, t_end: f64) -> (Vec<ImuSample>, Vec<StateSample>) {
    let n = (t_end / DT).round() as usize;
    let imu = (0..=n)
        .map(|i| {
            let t = i as f64 * DT;
            ImuSample {
                t,
                w: w(t),
                a: Vec3::zeros(),
            }
        })
        .collect();
    let states = (0..=(t_end / 0.1).round() as usize)
        .map(|i| StateSample {
            t: i as f64 * 0.1,
            state: ImuState::at_rest(Rot3::identity(), Vec3::zeros()),
        })
        .collect();
    (imu, states)
}

/// The window `(t - 1.5, t]` of `imu`, `states` ending at their last state.
fn last_window<'a>(
    imu: &'a [ImuSample],
    states: &'a [StateSample],
) -> (&'a [ImuSample], &'a [StateSample]) {
    let t = states.last().unwrap().t;
    let from = imu.partition_point(|s| s.t <= t - 1.5);
    let first_state = states.partition_point(|s| s.t < t - 1.5 - 1e-9);
    (&imu[from..], &states[first_state..])
}

/// The one-axis-rotation fit about z of the last 1.5 s.
fn fit_about_z(imu: &[ImuSample], states: &[StateSample]) -> Fit {
    let (imu, states) = last_window(imu, states);
    Fit::of(
        (Motion::OneAxisRotation, Some(Vec3::z()), None),
        imu,
        states,
        Vec3::zeros(),
    )
}

/// A varying rate about z with a tail off the axis, `0.04 (1 - t / 1.2)^3` rad/s until 1.2 s:
/// below `T_rot` (0.05 rad/s) throughout, so the thresholds accept the whole stream, but its
/// interval means pass the noise-level bound (0.0027 rad/s) up to the interval (0.6, 0.7] (0.0064,
/// 0.0039 rad/s on (0.5, 0.6], (0.6, 0.7]; 0.0021 on (0.7, 0.8]).
fn tail(t: f64) -> Vec3 {
    let off = 0.04 * (1.0 - t / 1.2).max(0.0).powi(3);
    Vec3::new(off, 0.0, 0.5 + 0.1 * t.sin())
}

#[test]
fn the_change_point_moves_past_a_tail_below_the_thresholds() {
    let (imu, states) = stream(tail, 4.0);
    let fit = fit_about_z(&imu, &states);
    let th = thresholds();
    assert_eq!(
        earliest_within_thresholds(&fit, &imu, &states, &th),
        Some(0)
    );
    // The state that ends (0.6, 0.7], the newest interval to contradict.
    assert_eq!(change_point(&fit, &imu, &states, &th), Some(states[7].t));
    assert!((states[7].t - 0.7).abs() < 1e-12);
    // From a later first state the same interval ends at the same state (index 7); from past it,
    // nothing contradicts; from past the last state, the index comes back unchanged.
    let step = |first| past_the_newest_contradiction(&fit, &imu, &states, first, &th);
    assert_eq!((step(3), step(7), step(8)), (7, 7, 8));
    assert_eq!(step(states.len() + 2), states.len() + 2);
}

#[test]
fn a_motion_only_close_to_the_class_keeps_the_change_point_of_the_thresholds() {
    // The same tail on a rotation that wobbles off its axis by 0.02 rad/s (period 1 s): the
    // class's own deviation level is then the wobble's, and the tail does not stand out.
    let wobble = |t: f64| tail(t) + Vec3::new(0.0, 0.02 * (std::f64::consts::TAU * t).sin(), 0.0);
    let (imu, states) = stream(wobble, 4.0);
    let fit = fit_about_z(&imu, &states);
    let th = thresholds();
    assert_eq!(
        earliest_within_thresholds(&fit, &imu, &states, &th),
        Some(0)
    );
    assert_eq!(change_point(&fit, &imu, &states, &th), Some(states[0].t));
}

#[test]
fn classes_without_a_rate_rule_keep_the_change_point_of_the_thresholds() {
    let (imu, states) = stream(tail, 4.0);
    let mut fit = fit_about_z(&imu, &states);
    fit.motion = Motion::Random;
    assert_eq!(
        past_the_newest_contradiction(&fit, &imu, &states, 3, &thresholds()),
        3
    );
}

#[test]
fn the_edge_rule_refuses_a_window_whose_oldest_interval_holds_a_tail_below_the_thresholds() {
    // The window (0.6, 2.1] of the tail: its oldest interval still turns off the axis by 0.0039
    // rad/s on average, a tenth of T_rot, so every sub-window passes the thresholds; the rate test
    // refuses the rotation about z, and the lattice's last resort is random. The window (0.7, 2.2]
    // holds it.
    let th = thresholds();
    let class = |t_end: f64| {
        let (imu, states) = stream(tail, t_end);
        let (imu, states) = last_window(&imu, &states);
        let fit = classify_fit(imu, states, &th).unwrap();
        let about_z = Fit::of(
            (Motion::OneAxisRotation, Some(Vec3::z()), None),
            imu,
            states,
            Vec3::zeros(),
        );
        let sub_windows =
            (0..states.len() - 2).all(|j| about_z.holds_on_sub_window(imu, states, j, &th));
        (
            fit.motion,
            sub_windows,
            about_z.holds_throughout(imu, states, &th),
        )
    };
    assert_eq!(class(2.1), (Motion::Random, true, false));
    let (motion, sub_windows, throughout) = class(2.2);
    assert_eq!(
        (motion, sub_windows, throughout),
        (Motion::OneAxisRotation, true, true)
    );
}
