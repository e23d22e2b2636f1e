//! Edge consistency (issue #8): a class holds on a window only when its defining statistics hold
//! on every sub-window too, judged against the whole window's fit with the same thresholds, and
//! its angular rate holds on every state interval at the gyro's noise level.
//!
//! Whole-window statistics dilute a short deviation: a window whose oldest part still holds the
//! tail of the previous motion (or whose newest part holds the start of the next) passes the
//! thresholds of [`super::motion`] although the motion over it is not the class. A sub-window is
//! [`SUB_WINDOW_INTERVALS`] consecutive state intervals (states `j .. j + 2`, the IMU samples in
//! `(t_j, t_{j+2}]`; the first one also those before its first state), sliding by one state. With `w = w_m - b_g` (the window's gyro bias), `P_k =
//! I - k k^T`, and `fit` the whole window's values (mean rate, mean `v_I`, `v_GI`, `a_G`; axis `k`,
//! plane normal `n`, travel direction `d`), a sub-window holds the class when
//!
//! | class | on every sub-window |
//! |---|---|
//! | `static` | no rotation; `sqrt(l_max(mean(v_GI v_GI^T))) < T_v` |
//! | `straight-line` | no rotation; `|mean v_GI - fit| < T_v` |
//! | `pure-translation` | no rotation: `sqrt(l_max(mean(w w^T))) < T_rot` |
//! | `one-axis-rotation` (`k`) | `sqrt(l_max(P_k mean(w w^T) P_k)) < T_rot` (no rate off the axis) |
//! | `circular-planar` (`k`) | as `one-axis-rotation`; `|mean w - fit| < T_dw`; `|mean v_I - fit| < T_v` |
//! | `constant-rate-accel` (`k`) | as `one-axis-rotation`; `|mean w - fit| < T_dw`; `|mean a_G - fit| < T_a` |
//! | `one-axis-translation-two-axis-rotation` (`n`) | `sqrt(n^T mean(w w^T) n) < T_rot`; `sqrt(l_max(P_d mean(v_GI v_GI^T) P_d)) < T_v` |
//! | `random` | (always) |
//!
//! The thresholds are those of the whole window, unchanged: `T_rot` and `T_dw` have a per-sample
//! noise term, `T_a` a per-state-interval one, and `T_v` the velocity random walk over the whole
//! window, so each is conservative for the mean over a shorter span. A sub-window without an IMU
//! sample holds every class (nothing contradicts it).
//!
//! **The rate at the gyro's noise level.** The thresholds have physical floors, set to tell the
//! classes apart (`T_rot` = 0.05 rad/s against a noise term of 0.017 rad/s by default), so the
//! fading tail of the previous motion, or the first of the next, passes them for a while. The
//! angular rate is the one statistic whose noise is known per sample: white, `sigma_w = s_g /
//! sqrt(dt)` per axis, so a mean rate over the `n` samples of a state interval is good to
//! `sigma_w / sqrt(n)` (0.0005 rad/s for the 40 samples of an interval at the defaults, a hundredth
//! of `T_rot`). So a class with a rate rule also needs every state interval of the window (and the
//! samples before its first state) to agree with the fit's mean rate at that level:
//!
//! ```text
//!     d_i = |P (mean_i(w) - fit)| <= m max(sigma_w / sqrt(n_i), L),
//!     P = I - k k^T   for one-axis-rotation about k (the rate along k may vary),
//!     P = I           for the classes of constant rate (circular-planar, constant-rate-accel;
//!                     zero rate: static, straight-line, pure-translation),
//! ```
//!
//! `m` the config's `noise_multiple` and `L` the median of the `d_i` over the span. The median is
//! the class's own level of deviation: the noise on an exact primitive, the motion's departure from
//! the primitive on a motion only close to it, so that such a motion is not refused; a tail covers
//! a minority of the span's intervals (one to three of the 15 of a window), so it does not lift the
//! median. With white noise `d_i` is itself a 2- or 3-axis norm whose median is 1.2-1.5 times
//! `sigma_w / sqrt(n)`, so on noisy data the bound is in effect `m L`, 6-8 noise levels. Velocity
//! and acceleration have no such test: they come from the estimator's states, whose errors are
//! neither white nor known per state.
//!
//! A cost: a window with almost no rotation (below `T_rot`) whose oldest or newest interval holds
//! a faint turn fails `static`, `straight-line` and `pure-translation` here, and the lattice below
//! then gives a one-axis rotation about the top rate eigenvector, an axis set by a rate below
//! `T_rot`: 0.11 rad off on a synthetic transition (edges_tests.rs), and one correctly classified
//! window per seed set more than 0.2 rad off on the chained scenario (docs/MONITOR.md).
//!
//! A window that fails is the next class up the lattice (window_truth.rs) whose whole-window rule
//! and sub-window rule both hold ([`super::motion::classify_window`]): `static` -> `straight-line`
//! -> `pure-translation` -> `one-axis-rotation` about the top rate eigenvector (a still or
//! translating part joined to a rotation about `k` is a rotation about `k`) -> `random`;
//! `circular-planar` / `constant-rate-accel` -> `one-axis-rotation` -> `random`;
//! `one-axis-translation-two-axis-rotation` -> `random`.
//!
//! The change point, where the motion started satisfying a class, is searched with the sub-window
//! test and then the rate test ([`super::change_point`]).

use super::motion::{global_accelerations, moments, spread, StateSample, Thresholds};
use crate::geometry::{Mat3, Vec3};
use crate::imu::ImuSample;
use crate::stats::median;
use crate::trajectory::Motion;

/// State intervals per sub-window: 2, the shortest span that holds two state intervals at the
/// camera rate (0.2 s at 10 Hz; fixed before any evaluation). One interval is the resolution of
/// the estimator's states (`a_G` has one value per interval); two give every velocity statistic
/// three states and every `a_G` statistic two intervals, so no sub-window rests on one estimate,
/// while the span stays short against the 0.5 s transitions of the chained scenario.
pub const SUB_WINDOW_INTERVALS: usize = 2;

/// The noise floor of the rate test (rad/s) for a gyro without white noise (a noise-free
/// simulation): far below any real gyro's noise, far above the round-off of a mean rate.
const ROUND_OFF_RATE: f64 = 1e-9;

/// A class and the whole window's values its sub-windows are judged against (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    pub motion: Motion,
    /// The class's axis ([`super::motion::Classification::axis`]).
    pub axis: Option<Vec3>,
    /// The direction of travel of `one-axis-translation-two-axis-rotation` (top eigenvector of
    /// `mean(v_GI v_GI^T)`).
    pub travel: Option<Vec3>,
    /// The gyro bias correcting the IMU (the window's newest estimate).
    pub b_g: Vec3,
    pub mean_rate: Vec3,
    pub mean_v_i: Vec3,
    pub mean_v_g: Vec3,
    /// Mean of `a_G` over the state intervals (`None` without an interval holding IMU samples).
    pub mean_a_g: Option<Vec3>,
}

/// The projection `P` of the rate deviation (module docs); `None` for a class without a rate rule.
fn rate_projection(fit: &Fit) -> Option<Mat3> {
    match fit.motion {
        Motion::OneAxisRotation => fit.axis.map(|k| Mat3::identity() - k * k.transpose()),
        Motion::CircularPlanar
        | Motion::ConstantRateAccel
        | Motion::Static
        | Motion::StraightLine
        | Motion::PureTranslation => Some(Mat3::identity()),
        Motion::Random | Motion::OneAxisTranslationTwoAxisRotation => None,
    }
}

/// One interval's mean rate against the fit ([`Fit::rate_deviations`]).
struct IntervalDeviation {
    /// The index of the state that ends the interval.
    end_state: usize,
    /// `d_i` (rad/s, module docs).
    deviation: f64,
    samples: usize,
}

/// The statistics of one span (a sub-window).
struct Span {
    rate_second: Mat3,
    mean_rate: Vec3,
    v_g_second: Mat3,
    mean_v_g: Vec3,
    mean_v_i: Vec3,
    mean_a_g: Option<Vec3>,
}

fn mean(vectors: &[Vec3]) -> Option<Vec3> {
    (!vectors.is_empty()).then(|| vectors.iter().sum::<Vec3>() / vectors.len() as f64)
}

/// `v_GI` and `v_I = R_IG v_GI` of the states.
pub(super) fn velocities(states: &[StateSample]) -> (Vec<Vec3>, Vec<Vec3>) {
    states
        .iter()
        .map(|s| (s.state.v_gi, s.state.r_ig * s.state.v_gi))
        .unzip()
}

impl Fit {
    /// The fit of `motion` (with `axis`, `travel`) to the window `imu`, `states` (at least one
    /// state), the IMU corrected by `b_g`.
    pub fn of(
        (motion, axis, travel): (Motion, Option<Vec3>, Option<Vec3>),
        imu: &[ImuSample],
        states: &[StateSample],
        b_g: Vec3,
    ) -> Self {
        let rates: Vec<Vec3> = imu.iter().map(|s| s.w - b_g).collect();
        let (v_g, v_i) = velocities(states);
        Self {
            motion,
            axis,
            travel,
            b_g,
            mean_rate: mean(&rates).unwrap_or_else(Vec3::zeros),
            mean_v_i: mean(&v_i).unwrap_or_else(Vec3::zeros),
            mean_v_g: mean(&v_g).unwrap_or_else(Vec3::zeros),
            mean_a_g: mean(&global_accelerations(imu, states)),
        }
    }

    fn span(&self, imu: &[ImuSample], states: &[StateSample]) -> Option<Span> {
        let rates: Vec<Vec3> = imu.iter().map(|s| s.w - self.b_g).collect();
        let (v_g, v_i) = velocities(states);
        Some(Span {
            rate_second: moments(&rates).0,
            mean_rate: mean(&rates)?,
            v_g_second: moments(&v_g).0,
            mean_v_g: mean(&v_g)?,
            mean_v_i: mean(&v_i)?,
            mean_a_g: mean(&global_accelerations(imu, states)),
        })
    }

    /// Whether the span of `imu` and `states` holds the class (module table).
    fn holds_on(&self, imu: &[ImuSample], states: &[StateSample], th: &Thresholds) -> bool {
        let Some(s) = self.span(imu, states) else {
            return true;
        };
        let off_axis = |k: Vec3| {
            let p = Mat3::identity() - k * k.transpose();
            spread(&(p * s.rate_second * p))
        };
        let still = || spread(&s.rate_second) < th.rotation;
        let about_axis = || self.axis.is_none_or(|k| off_axis(k) < th.rotation);
        let constant_rate = || (s.mean_rate - self.mean_rate).norm() < th.rate_variation;
        match self.motion {
            Motion::Random => true,
            Motion::Static => still() && spread(&s.v_g_second) < th.velocity,
            Motion::StraightLine => still() && (s.mean_v_g - self.mean_v_g).norm() < th.velocity,
            Motion::PureTranslation => still(),
            Motion::OneAxisRotation => about_axis(),
            Motion::CircularPlanar => {
                about_axis() && constant_rate() && (s.mean_v_i - self.mean_v_i).norm() < th.velocity
            }
            Motion::ConstantRateAccel => {
                let a_g = match (s.mean_a_g, self.mean_a_g) {
                    (Some(a), Some(fit)) => (a - fit).norm() < th.acceleration,
                    _ => true,
                };
                about_axis() && constant_rate() && a_g
            }
            Motion::OneAxisTranslationTwoAxisRotation => {
                let normal = self
                    .axis
                    .is_none_or(|n| n.dot(&(s.rate_second * n)).max(0.0).sqrt() < th.rotation);
                let line = self.travel.is_none_or(|d| {
                    let p = Mat3::identity() - d * d.transpose();
                    spread(&(p * s.v_g_second * p)) < th.velocity
                });
                normal && line
            }
        }
    }

    /// Whether the sub-window of `states[j ..= j + SUB_WINDOW_INTERVALS]` holds the class.
    pub(super) fn holds_on_sub_window(
        &self,
        imu: &[ImuSample],
        states: &[StateSample],
        j: usize,
        th: &Thresholds,
    ) -> bool {
        let sub = &states[j..=j + SUB_WINDOW_INTERVALS];
        let (lo, hi) = (sub[0].t, sub[SUB_WINDOW_INTERVALS].t);
        // The first sub-window also takes the samples before the first state, so that the
        // sub-windows cover every sample of the window (its first state may lie after `t - W`).
        let from = if j == 0 {
            0
        } else {
            imu.partition_point(|s| s.t <= lo)
        };
        let to = imu.partition_point(|s| s.t <= hi);
        self.holds_on(&imu[from..to.max(from)], sub, th)
    }

    /// The rate deviation of every interval of `imu` split at `states` (module docs): the samples
    /// up to the first state, then those of each `(t_{i-1}, t_i]`; intervals without a sample are
    /// left out. Empty for a class without a rate rule.
    fn rate_deviations(&self, imu: &[ImuSample], states: &[StateSample]) -> Vec<IntervalDeviation> {
        let Some(project) = rate_projection(self) else {
            return Vec::new();
        };
        let ends = states.iter().map(|s| imu.partition_point(|x| x.t <= s.t));
        let mut from = 0;
        let mut out = Vec::new();
        for (end_state, to) in ends.enumerate() {
            let inside = &imu[from..to.max(from)];
            from = to.max(from);
            if inside.is_empty() {
                continue;
            }
            let samples = inside.len();
            let mean_rate = inside.iter().map(|s| s.w - self.b_g).sum::<Vec3>() / samples as f64;
            out.push(IntervalDeviation {
                end_state,
                deviation: (project * (mean_rate - self.mean_rate)).norm(),
                samples,
            });
        }
        out
    }

    /// The index of the state ending the newest interval of `imu`, `states` whose mean rate
    /// contradicts the class at the gyro's noise level (module docs); `None` when none does or
    /// the class has no rate rule. Samples after the last state are not looked at.
    pub(super) fn newest_rate_contradiction(
        &self,
        imu: &[ImuSample],
        states: &[StateSample],
        th: &Thresholds,
    ) -> Option<usize> {
        let deviations = self.rate_deviations(imu, states);
        let level = median(&deviations.iter().map(|d| d.deviation).collect::<Vec<_>>());
        let noise = |n: usize| (th.rate_noise / (n as f64).sqrt()).max(ROUND_OFF_RATE);
        let bound = |n: usize| th.noise_multiple * noise(n).max(level);
        deviations
            .iter()
            .rev()
            .find(|d| d.deviation > bound(d.samples))
            .map(|d| d.end_state)
    }

    /// The edge rule (module docs): whether every sub-window of `imu`, `states` (ascending) holds
    /// the class and no state interval contradicts its rate at the noise level. With too few
    /// states for one sub-window only the rate test applies (and with two intervals or fewer it
    /// passes, the median being the larger deviation).
    pub fn holds_throughout(
        &self,
        imu: &[ImuSample],
        states: &[StateSample],
        th: &Thresholds,
    ) -> bool {
        let n = (states.len() + 1).saturating_sub(SUB_WINDOW_INTERVALS + 1);
        (0..n).all(|j| self.holds_on_sub_window(imu, states, j, th))
            && self.newest_rate_contradiction(imu, states, th).is_none()
    }
}
