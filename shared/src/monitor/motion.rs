//! The motion classifier: which primitive of INTERFACE.md the last `window_s` seconds of motion are.
//!
//! Inputs are the IMU samples of the window and the estimator's states in it (orientation, velocity,
//! biases; [`StateSample`]), so the classifier runs the same on truth and on estimates. With
//! `w = w_m - b_g` (the latest gyro bias estimate), `v_I = R_IG v_GI`, and per state interval the
//! global acceleration `a_G = R_GI(mid) (mean a_m - b_a) - g_G` (`R_GI(mid)`: halfway between the two
//! states' orientations), the window statistics are
//!
//! ```text
//!     S_w = mean(w w^T)          eigenvalues l_1 >= l_2 >= l_3:  rotation axes i with sqrt(l_i) > T_rot
//!     C_w = cov(w),  C_vI = cov(v_I),  C_vG = cov(v_GI),  C_aG = cov(a_G)   (largest eigenvalue each)
//!     S_vG = mean(v_GI v_GI^T)   one travel axis when sqrt(l_2(S_vG)) < T_v
//! ```
//!
//! Every threshold is the larger of `noise_multiple` times what the IMU noise alone gives the
//! statistic and a physical floor (densities `s_g`, `s_a` from the config, IMU period `dt`, state
//! period `dt_s`, window `W`):
//!
//! | threshold | noise term | floor (default) |
//! |---|---|---|
//! | `T_rot` (RMS rate per axis) | `s_g / sqrt(dt)` (white rate noise of one sample) | `rotation_floor` 0.05 rad/s |
//! | `T_dw` (rate variation) | `s_g / sqrt(dt)` | `rate_variation_floor` 0.01 rad/s |
//! | `T_v` (velocity variation, speed) | `s_a sqrt(W)` (velocity random walk over the window) | `velocity_floor` 0.05 m/s |
//! | `T_a` (acceleration variation) | `s_a / sqrt(dt_s)` (mean accelerometer noise over a state interval) | `acceleration_floor` 0.1 m/s^2 |
//!
//! The decision (first match):
//!
//! | rotation axes | condition | class |
//! |---|---|---|
//! | 0 | `sqrt(l_max(S_vG)) < T_v` | `static` |
//! | 0 | `sqrt(l_max(C_vG)) < T_v` | `straight-line` (direction of travel) |
//! | 0 | otherwise | `pure-translation` |
//! | 1 | `sqrt(l_max(C_w)) < T_dw` and `r_c = sqrt(l_max(C_vI)) / T_v < 1` | `circular-planar` (axis) |
//! | 1 | `sqrt(l_max(C_w)) < T_dw` and `r_a = sqrt(l_max(C_aG)) / T_a < 1` | `constant-rate-accel` (axis) |
//! | 1 | otherwise | `one-axis-rotation` (axis) |
//! | 2 | `sqrt(l_2(S_vG)) < T_v` | `one-axis-translation-two-axis-rotation` (normal of the rotation plane) |
//! | 2, 3 | otherwise | `random` |
//!
//! When both constant-rate rows hold, the one with the smaller residual (`r_c` or `r_a`, each in
//! units of its own threshold) is tried first: the window fits both within the thresholds (a
//! constant `v_I` nearly along the axis gives a nearly constant `a_G`), and the better fit, not the
//! row order, decides.
//!
//! A class is taken only when it also holds on every sub-window of the window and its rate on every
//! state interval at the gyro's noise level (the edge rule, [`super::edges`]); otherwise the next
//! row of the same rotation count is tried, and after `pure-translation` a `one-axis-rotation`
//! about the top eigenvector of `S_w` (a window whose rotation sits in one part of it, or is too
//! faint for `T_rot` but not for the noise level), before `random`.
//!
//! Eigen-decompositions are nalgebra's `symmetric_eigen`.

use serde::{Deserialize, Serialize};

use super::edges::{velocities, Fit};
use crate::geometry::{exp_so3, log_so3, Mat3, Rot3, Vec3};
use crate::imu::{ImuNoise, ImuSample, GRAVITY};
use crate::state::ImuState;
use crate::trajectory::Motion;

/// The classifier's settings (TOML table `[monitor]`; every field optional).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionMonitorConfig {
    /// Length of the sliding window (s).
    pub window_s: f64,
    /// Multiple of the IMU noise level every threshold is at least, and of the noise level (or
    /// the class's median deviation) an interval's mean rate must pass to contradict a class
    /// (the edge rule's rate test, edges.rs).
    pub noise_multiple: f64,
    /// Floor of the RMS angular rate about an axis that counts as a rotation (rad/s).
    pub rotation_floor: f64,
    /// Floor of the angular-rate standard deviation under which the rate is constant (rad/s).
    pub rate_variation_floor: f64,
    /// Floor of the velocity standard deviation under which a velocity is constant, and of the
    /// RMS speed under which the IMU is static (m/s).
    pub velocity_floor: f64,
    /// Floor of the standard deviation of `a_G` under which it is constant (m/s^2).
    pub acceleration_floor: f64,
}

impl Default for MotionMonitorConfig {
    fn default() -> Self {
        Self {
            window_s: 1.5,
            noise_multiple: 5.0,
            rotation_floor: 0.05,
            rate_variation_floor: 0.01,
            velocity_floor: 0.05,
            acceleration_floor: 0.1,
        }
    }
}

/// The estimator's state at one IMU time, as the classifier reads it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateSample {
    /// IMU time (s).
    pub t: f64,
    pub state: ImuState,
}

impl From<&crate::estimate::EstimateSample> for StateSample {
    /// An estimator's state after one update, at its IMU time.
    fn from(s: &crate::estimate::EstimateSample) -> Self {
        Self {
            t: s.t,
            state: s.imu,
        }
    }
}

impl From<&crate::dataset::GroundTruth> for StateSample {
    /// A true state as the classifier reads an estimate (tests, truth-fed classification).
    fn from(g: &crate::dataset::GroundTruth) -> Self {
        Self {
            t: g.t,
            state: g.state,
        }
    }
}

/// The motion of one window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Classification {
    pub motion: Motion,
    /// Unit vector in {I}: the rotation axis (`one-axis-rotation`, `circular-planar`,
    /// `constant-rate-accel`; signed along the mean rate), the direction of travel (`straight-line`),
    /// the normal of the plane of rotation (`one-axis-translation-two-axis-rotation`); `None` otherwise.
    pub axis: Option<Vec3>,
}

/// The thresholds of the module table, in their units, and the gyro's noise level for the edge
/// rule's rate test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    pub rotation: f64,
    pub rate_variation: f64,
    pub velocity: f64,
    pub acceleration: f64,
    /// The gyro's white noise per sample and axis, `s_g / sqrt(dt)` (rad/s): the noise of a mean
    /// rate over `n` samples is this over `sqrt(n)` (the edge rule's rate test,
    /// [`super::edges::Fit::holds_throughout`]).
    pub rate_noise: f64,
    /// `noise_multiple` of the config: how many noise levels a deviation must pass to count.
    pub noise_multiple: f64,
}

impl MotionMonitorConfig {
    /// Checks that every setting is a finite number above zero; the error names the key
    /// (`monitor.<field>`) and the value found.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("window_s", self.window_s),
            ("noise_multiple", self.noise_multiple),
            ("rotation_floor", self.rotation_floor),
            ("rate_variation_floor", self.rate_variation_floor),
            ("velocity_floor", self.velocity_floor),
            ("acceleration_floor", self.acceleration_floor),
        ];
        match fields.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            Some((key, value)) => Err(format!(
                "key 'monitor.{key}': expected a finite number above zero, found '{value}'"
            )),
            None => Ok(()),
        }
    }

    /// The thresholds for IMU `noise` sampled every `imu_dt` s and states every `state_dt` s.
    pub fn thresholds(&self, noise: &ImuNoise, imu_dt: f64, state_dt: f64) -> Thresholds {
        let k = self.noise_multiple;
        let rate_noise = noise.gyro_noise_density / imu_dt.sqrt();
        Thresholds {
            rotation: (k * rate_noise).max(self.rotation_floor),
            rate_variation: (k * rate_noise).max(self.rate_variation_floor),
            velocity: (k * noise.accel_noise_density * self.window_s.sqrt())
                .max(self.velocity_floor),
            acceleration: (k * noise.accel_noise_density / state_dt.sqrt())
                .max(self.acceleration_floor),
            rate_noise,
            noise_multiple: k,
        }
    }
}

/// Eigenvalues (descending) and unit eigenvectors of a symmetric 3x3 matrix.
fn eigen_descending(m: &Mat3) -> [(f64, Vec3); 3] {
    let eigen = m.symmetric_eigen();
    let mut pairs: Vec<(f64, Vec3)> = (0..3)
        .map(|i| {
            (
                eigen.eigenvalues[i],
                eigen.eigenvectors.column(i).into_owned(),
            )
        })
        .collect();
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    [pairs[0], pairs[1], pairs[2]]
}

/// How many of the RMS rates `sqrt(l_i)` of `axes` exceed `threshold`.
fn count_above(axes: &[(f64, Vec3); 3], threshold: f64) -> usize {
    axes.iter()
        .filter(|(l, _)| l.max(0.0).sqrt() > threshold)
        .count()
}

/// The number of rotation axes of `rates` (rad/s) at `t_rot` (module docs): the eigenvalues `l_i`
/// of `S_w = mean(w w^T)` with `sqrt(l_i) > t_rot`; `None` without a rate. Applied to a
/// noise-free rate it says which rows of the decision table the true motion of a window can reach
/// (the experiment's check of random segments, docs/MONITOR.md).
pub fn rotation_axes(rates: &[Vec3], t_rot: f64) -> Option<usize> {
    (!rates.is_empty()).then(|| count_above(&eigen_descending(&moments(rates).0), t_rot))
}

/// `mean(x x^T)` and the covariance of `vectors` (at least one).
pub(super) fn moments(vectors: &[Vec3]) -> (Mat3, Mat3) {
    let n = vectors.len() as f64;
    let mean = vectors.iter().sum::<Vec3>() / n;
    let second = vectors
        .iter()
        .fold(Mat3::zeros(), |m, v| m + v * v.transpose())
        / n;
    (second, second - mean * mean.transpose())
}

/// Square root of the largest eigenvalue (a standard deviation or RMS along the widest axis).
pub(super) fn spread(m: &Mat3) -> f64 {
    eigen_descending(m)[0].0.max(0.0).sqrt()
}

/// `a_G` over each interval between consecutive states, from the IMU samples inside it.
pub(super) fn global_accelerations(imu: &[ImuSample], states: &[StateSample]) -> Vec<Vec3> {
    states
        .windows(2)
        .filter_map(|pair| {
            let (a, b) = (&pair[0], &pair[1]);
            let inside: Vec<Vec3> = imu
                .iter()
                .filter(|s| s.t > a.t && s.t <= b.t)
                .map(|s| s.a - b.state.b_a)
                .collect();
            if inside.is_empty() {
                return None;
            }
            let mean = inside.iter().sum::<Vec3>() / inside.len() as f64;
            let (r_a, r_b) = (a.state.r_ig.inverse(), b.state.r_ig.inverse());
            let mid: Rot3 = r_a * exp_so3(&(0.5 * log_so3(&(r_a.inverse() * r_b))));
            Some(mid * mean - GRAVITY)
        })
        .collect()
}

/// Classifies one window: `imu` the IMU samples in it, `states` the states in it (at least two,
/// ascending in time; the last one's biases correct the IMU). `None` with fewer than two states or
/// no IMU sample. The class is the first of the module table (the two constant-rate rows in the
/// order of their residuals) whose whole-window rule holds and which passes the edge rule too
/// ([`super::edges`]; a class failing there gives way to the next one up the lattice, the last
/// resort `random`).
pub fn classify_window(
    imu: &[ImuSample],
    states: &[StateSample],
    thresholds: &Thresholds,
) -> Option<Classification> {
    classify_fit(imu, states, thresholds).map(|fit| Classification {
        motion: fit.motion,
        axis: fit.axis,
    })
}

/// [`classify_window`] with the whole window's fit of the class ([`Fit`]).
pub fn classify_fit(
    imu: &[ImuSample],
    states: &[StateSample],
    thresholds: &Thresholds,
) -> Option<Fit> {
    let last = states.last()?;
    if states.len() < 2 || imu.is_empty() {
        return None;
    }
    let b_g = last.state.b_g;
    let rates: Vec<Vec3> = imu.iter().map(|s| s.w - b_g).collect();
    let (rate_second, rate_cov) = moments(&rates);
    let rate_axes = eigen_descending(&rate_second);
    let rotating = count_above(&rate_axes, thresholds.rotation);
    let (v_g, v_i) = velocities(states);
    let (v_g_second, v_g_cov) = moments(&v_g);
    let mean_rate = rates.iter().sum::<Vec3>();
    let signed = |axis: Vec3| {
        if axis.dot(&mean_rate) < 0.0 {
            -axis
        } else {
            axis
        }
    };
    let top_axis = Some(signed(rate_axes[0].1));
    let fit = |motion, axis, travel| Fit::of((motion, axis, travel), imu, states, b_g);
    let constant_rate = spread(&rate_cov) < thresholds.rate_variation;
    let mut candidates = Vec::new();
    match rotating {
        0 => {
            if spread(&v_g_second) < thresholds.velocity {
                candidates.push(fit(Motion::Static, None, None));
            }
            if spread(&v_g_cov) < thresholds.velocity {
                let mean = v_i.iter().sum::<Vec3>();
                candidates.push(fit(Motion::StraightLine, Some(mean.normalize()), None));
            }
            candidates.push(fit(Motion::PureTranslation, None, None));
            candidates.push(fit(Motion::OneAxisRotation, top_axis, None));
        }
        1 => {
            if constant_rate {
                // Residuals in units of their thresholds: below 1 the class's rule holds.
                let circle = spread(&moments(&v_i).1) / thresholds.velocity;
                let a_g = global_accelerations(imu, states);
                let accel = if a_g.is_empty() {
                    f64::INFINITY
                } else {
                    spread(&moments(&a_g).1) / thresholds.acceleration
                };
                let mut fitting: Vec<(f64, Motion)> = [
                    (circle, Motion::CircularPlanar),
                    (accel, Motion::ConstantRateAccel),
                ]
                .into_iter()
                .filter(|(residual, _)| *residual < 1.0)
                .collect();
                fitting.sort_by(|a, b| a.0.total_cmp(&b.0));
                candidates.extend(fitting.into_iter().map(|(_, m)| fit(m, top_axis, None)));
            }
            candidates.push(fit(Motion::OneAxisRotation, top_axis, None));
        }
        2 => {
            let travel = eigen_descending(&v_g_second);
            if travel[1].0.max(0.0).sqrt() < thresholds.velocity {
                let (normal, d) = (Some(rate_axes[2].1), Some(travel[0].1));
                candidates.push(fit(Motion::OneAxisTranslationTwoAxisRotation, normal, d));
            }
        }
        _ => {}
    }
    let passes_edge_rule = |f: &Fit| f.holds_throughout(imu, states, thresholds);
    Some(
        candidates
            .into_iter()
            .find(passes_edge_rule)
            .unwrap_or_else(|| fit(Motion::Random, None, None)),
    )
}

/// One classification per state time once a whole window lies behind it: the stream of windows
/// `(t - window_s, t]` over `imu` and `states` (both ascending in time). `thresholds` as from
/// [`MotionMonitorConfig::thresholds`].
pub fn classify_stream(
    imu: &[ImuSample],
    states: &[StateSample],
    window_s: f64,
    thresholds: &Thresholds,
) -> Vec<(f64, Classification)> {
    let Some(first) = imu.first().map(|s| s.t) else {
        return Vec::new();
    };
    let (mut imu_lo, mut imu_hi, mut state_lo) = (0, 0, 0);
    let mut out = Vec::new();
    for (i, now) in states.iter().enumerate() {
        let t = now.t;
        if t - window_s < first {
            continue;
        }
        while imu_hi < imu.len() && imu[imu_hi].t <= t {
            imu_hi += 1;
        }
        while imu_lo < imu_hi && imu[imu_lo].t <= t - window_s {
            imu_lo += 1;
        }
        while state_lo < i && states[state_lo].t < t - window_s {
            state_lo += 1;
        }
        if let Some(c) = classify_window(&imu[imu_lo..imu_hi], &states[state_lo..=i], thresholds) {
            out.push((t, c));
        }
    }
    out
}
