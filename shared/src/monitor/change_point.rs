//! The change point of a class (issue #8, where the rewind goes back to): when a class starts at
//! `t`, since when the motion has satisfied it. Two steps over a bounded history of IMU samples
//! and states (ascending, ending at the current state):
//!
//! 1. **Within the class's thresholds** ([`earliest_within_thresholds`]): the earliest state
//!    `tau_0` such that every sub-window from `tau_0` on holds the class as fitted on the current
//!    window, by the sub-window test of the edge rule ([`super::edges`], the thresholds only).
//!    Those thresholds have physical floors, set to tell the classes apart (`T_rot` = 0.05 rad/s
//!    against a noise term of 0.017 rad/s by default), so the fading tail of the previous motion
//!    passes them for a while: on the chained scenario `tau_0` lay up to 0.29 s before the
//!    segment's start in the cells it failed, and up to 0.53 s before it over all segments
//!    (docs/MONITOR.md, session 6).
//! 2. **At the gyro's noise level** ([`past_the_newest_contradiction`]): the rate test of the
//!    edge rule ([`super::edges`], "The rate at the gyro's noise level": each state interval's
//!    mean rate against the fit, within `noise_multiple` times the larger of its noise
//!    `sigma_w / sqrt(n)` and the span's median deviation), over the state intervals from `tau_0`
//!    on. `tau` is the state that ends the newest contradicting interval (the estimate there is
//!    the last one that took in motion outside the class), `tau_0` when none contradicts.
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
    let first = earliest_within_thresholds(fit, imu, states, th)?;
    Some(states[past_the_newest_contradiction(fit, imu, states, first, th)].t)
}

/// Step 1: the index of the earliest state such that every sub-window from it to the last state
/// holds the class; the first state when all do, or with too few states for one sub-window.
/// `None` when the newest sub-window fails or without states.
pub(super) fn earliest_within_thresholds(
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
/// rate contradicts the class at the gyro's noise level (module docs); `first` when none does, or
/// when `first` is past the last state.
pub(super) fn past_the_newest_contradiction(
    fit: &Fit,
    imu: &[ImuSample],
    states: &[StateSample],
    first: usize,
    th: &Thresholds,
) -> usize {
    let Some(start) = states.get(first) else {
        return first;
    };
    let from = imu.partition_point(|s| s.t <= start.t);
    fit.newest_rate_contradiction(&imu[from..], &states[first..], th)
        .map_or(first, |j| first + j)
}
