//! The change point of a class (issue #8, where the rewind goes back to): when a class starts at
//! `t`, since when the motion has satisfied it. Two steps over a bounded history of IMU samples
//! and states (ascending, ending at the current state):
//!
//! 1. **Within the class's thresholds** ([`within_thresholds`]): the earliest state `tau_0` such
//!    that every sub-window from `tau_0` on holds the class as fitted on the current window, by the
//!    test of the edge rule ([`super::edges`]). Those thresholds have physical floors, set to tell
//!    the classes apart (`T_rot` = 0.05 rad/s against a noise term of 0.017 rad/s by default), so
//!    the fading tail of the previous motion passes them for a while: on the chained scenario
//!    `tau_0` lay 0.02-0.29 s before the segment's start (docs/MONITOR.md).
//! 2. **At the gyro's noise level** ([`sharpen`]): the rate test of the edge rule
//!    ([`super::edges`], "The rate at the gyro's noise level": each state interval's mean rate
//!    against the fit, within `noise_multiple` times the larger of its noise `sigma_w / sqrt(n)`
//!    and the span's median deviation), over the state intervals from `tau_0` on. `tau` is the
//!    state that ends the newest contradicting interval (the estimate there is the last one that
//!    took in motion outside the class), `tau_0` when none contradicts.
//!
//! Velocity and acceleration keep step 1 only (no noise-level test, edges.rs), and so do classes
//! without a rate rule (`random`, `one-axis-translation-two-axis-rotation`).

use super::edges::{Fit, SUB_WINDOW_INTERVALS};
use super::motion::{StateSample, Thresholds};
use crate::imu::ImuSample;

/// The change point of `fit` over the history `imu`, `states` (module docs): a state time. `None`
/// when the newest sub-window fails the class or without states.
pub fn change_point(
    fit: &Fit,
    imu: &[ImuSample],
    states: &[StateSample],
    th: &Thresholds,
) -> Option<f64> {
    let first = within_thresholds(fit, imu, states, th)?;
    Some(states[sharpen(fit, imu, states, first, th)].t)
}

/// Step 1: the index of the earliest state such that every sub-window from it to the last state
/// holds the class; the first state when all do, or with too few states for one sub-window.
/// `None` when the newest sub-window fails or without states.
pub fn within_thresholds(
    fit: &Fit,
    imu: &[ImuSample],
    states: &[StateSample],
    th: &Thresholds,
) -> Option<usize> {
    let Some(last) = states.len().checked_sub(SUB_WINDOW_INTERVALS + 1) else {
        return (!states.is_empty()).then_some(0);
    };
    (0..=last)
        .rev()
        .take_while(|&j| fit.holds_on_sub_window(imu, states, j, th))
        .last()
}

/// Step 2: the index of the state that ends the newest state interval from `first` on whose mean
/// rate contradicts the class at the gyro's noise level (module docs); `first` when none does.
pub fn sharpen(
    fit: &Fit,
    imu: &[ImuSample],
    states: &[StateSample],
    first: usize,
    th: &Thresholds,
) -> usize {
    let span = &states[first..];
    let from = imu.partition_point(|s| s.t <= span[0].t);
    fit.newest_rate_contradiction(&imu[from..], span, th)
        .map_or(first, |j| first + j)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Rot3, Vec3};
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

    /// Noise-free samples of the rate `w(t)` every 2.5 ms over `[0, t_end]`, states every 0.1 s.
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

    /// The one-axis-rotation fit about z of the last 1.5 s of `imu`.
    fn fit_about_z(imu: &[ImuSample], states: &[StateSample]) -> Fit {
        let t = states.last().unwrap().t;
        let from = imu.partition_point(|s| s.t <= t - 1.5);
        let first_state = states.partition_point(|s| s.t < t - 1.5 - 1e-9);
        Fit::of(
            (Motion::OneAxisRotation, Some(Vec3::z()), None),
            &imu[from..],
            &states[first_state..],
            Vec3::zeros(),
        )
    }

    /// A rate about z with a tail off the axis `0.04 (1 - t / 1.2)^3` rad/s until 1.2 s: below
    /// `T_rot` (0.05 rad/s) from the start, so step 1 accepts the whole history, but far above the
    /// noise level until about 1 s.
    fn tail(t: f64) -> Vec3 {
        let off = 0.04 * (1.0 - t / 1.2).max(0.0).powi(3);
        Vec3::new(off, 0.0, 0.5 + 0.1 * t.sin())
    }

    #[test]
    fn the_sharpened_change_point_is_where_a_tail_below_the_thresholds_ends() {
        let (imu, states) = stream(tail, 4.0);
        let fit = fit_about_z(&imu, &states);
        let th = thresholds();
        assert_eq!(within_thresholds(&fit, &imu, &states, &th), Some(0));
        let tau = change_point(&fit, &imu, &states, &th).unwrap();
        // The interval mean of the tail passes m sigma_w / sqrt(40) = 0.0027 rad/s until the
        // interval (0.6, 0.7] (0.0033 rad/s at 0.6 s, 0.0017 at 0.7 s; the level L is 0 here).
        assert!((tau - 0.7).abs() < 1e-9, "tau {tau}");
    }

    #[test]
    fn a_motion_only_close_to_the_class_keeps_the_change_point_of_the_thresholds() {
        // The same tail on a rotation that wobbles off its axis by 0.02 rad/s (period 1 s): the
        // class's own deviation level is then the wobble's, and the tail does not stand out.
        let wobble =
            |t: f64| tail(t) + Vec3::new(0.0, 0.02 * (std::f64::consts::TAU * t).sin(), 0.0);
        let (imu, states) = stream(wobble, 4.0);
        let fit = fit_about_z(&imu, &states);
        let th = thresholds();
        assert_eq!(within_thresholds(&fit, &imu, &states, &th), Some(0));
        assert_eq!(change_point(&fit, &imu, &states, &th), Some(0.0));
    }

    #[test]
    fn classes_without_a_rate_rule_keep_the_change_point_of_the_thresholds() {
        let (imu, states) = stream(tail, 4.0);
        let mut fit = fit_about_z(&imu, &states);
        fit.motion = Motion::Random;
        assert_eq!(sharpen(&fit, &imu, &states, 3, &thresholds()), 3);
    }
}
