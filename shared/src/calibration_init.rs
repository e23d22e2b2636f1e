//! Re-initialization of the camera-IMU rotation `R_CI` and time offset `t_d` from angular rates,
//! for an estimator whose calibration the data contradict (`crate::rejection`).
//!
//! 1. **Camera rates.** Between consecutive frames `k`, `k + 1` (sensor stamps `s_k`, `s_k+1`) the
//!    rotation `R = R_{C_k C_k+1}` best mapping the current unit bearings onto the previous ones,
//!    `b_k ~ R b_k+1`, solves Wahba's problem (SVD of `sum w b_k b_k+1^T`, [`wahba`]), refitted with
//!    Cauchy weights on the residuals (outlier tracks). Translation adds a parallax that this fit
//!    takes for rotation, about `|v| / depth` (0.6 m/s at 6 m: 0.1 rad/s), so the rotation of the
//!    essential matrix replaces it when the baseline defines one (`epipolar_rotation`). With 1 px
//!    noise and 6 cm baselines at 5 to 7 m it does not (translation and rotation look alike in a
//!    narrow view of a scene at nearly one depth), and the rates keep about 0.11 rad/s of parallax:
//!    the tests state the accuracy that leaves. The camera's mean rate over the interval is
//!    `w_C = Log(R) / (s_k+1 - s_k)` in {C}.
//! 2. **Time offset.** `|w_C|` is independent of `R_CI` (`w_C = R_CI w_I`), so `t_d` is the shift that
//!    maximizes the correlation of `|w_C|` over the pairs with the norm of the IMU's mean
//!    bias-corrected rate over `[s_k - t_d, s_k+1 - t_d]`, searched on a grid of one IMU period
//!    over the given range and refined by the parabola through the peak and its neighbours.
//! 3. **Rotation.** With the pairs aligned at that `t_d`, `R_CI` minimizes
//!    `sum |w_C - R_CI w_I|^2` (Wahba again, the hand-eye rotation from rates).
//!
//! `p_CI` is not estimated here: with `R_CI` and `t_d` right the estimator converges it from a wide
//! covariance. The estimate fails ([`InitError`]) on too few pairs, too little rotation, a
//! correlation without a clear peak inside the range, or rates about one axis only.
//!
//! 4. **Guard** ([`compare_on_rates`]). A candidate replaces the estimator's calibration only when
//!    the rates contradict the current calibration and not the candidate: over the same pairs,
//!    the robust cost of the aligned residuals `e = w_C - R_CI w_I(t - t_d)` must be at least
//!    [`ACCEPT_FACTOR`] times lower at the candidate than at the current calibration (the rule and
//!    its reason are at [`RateComparison::accepts`]).

use crate::dataset::Frame;
use crate::geometry::{log_so3, Rot3, Vec3};
use crate::imu::ImuSample;
use crate::sensors::PinholeRadtan;
use crate::stats::median;
use nalgebra::Matrix3;
use std::collections::VecDeque;
use std::fmt;

/// Fewest camera rate pairs the estimate needs.
pub const MIN_PAIRS: usize = 15;
/// Fewest bearings two frames must share for a camera rate.
pub const MIN_MATCHES: usize = 8;
/// Spread (standard deviation) of `|w_C|` below which the rates carry no timing (rad/s).
pub const MIN_RATE_SPREAD: f64 = 0.02;
/// Correlation below which the peak is not trusted.
pub const MIN_CORRELATION: f64 = 0.8;
/// Ratio of the third smallest to the smallest eigenvalue of the eight-point system below which
/// the translation is taken as too small for an essential matrix (`epipolar_rotation`).
pub const MIN_EPIPOLAR_GAP: f64 = 10.0;
/// Factor by which the candidate's robust rate cost must be below the current calibration's for
/// the guard to accept it ([`RateComparison::accepts`]).
pub const ACCEPT_FACTOR: f64 = 2.0;
/// IMU samples a [`RateHistory`] keeps beyond its span (s): more than the reach of the filter's
/// default search (0.4 s), so that the earliest rates stay usable.
pub const IMU_MARGIN: f64 = 1.0;

/// The camera's mean angular rate between two consecutive frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraRate {
    /// Sensor stamps of the two frames (s).
    pub from: f64,
    pub to: f64,
    /// `Log(R_{C_from C_to}) / (to - from)` in {C} (rad/s).
    pub w: Vec3,
}

/// Why no calibration was estimated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InitError {
    /// Fewer than [`MIN_PAIRS`] camera rates (with the IMU covering their shifted intervals).
    TooFewPairs { pairs: usize },
    /// The camera rate's norm hardly varies: nothing to align in time.
    NoRotation { spread: f64 },
    /// The best correlation is too low or at an end of the search range.
    NoPeak { t_d: f64, correlation: f64 },
    /// The rates span less than two axes: the rotation about the remaining one is unknown.
    Degenerate,
    /// A rate, an IMU sample or a calibration compared by the guard is not finite.
    NonFinite,
}

impl fmt::Display for InitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewPairs { pairs } => {
                write!(f, "{pairs} camera rate pairs, at least {MIN_PAIRS} needed")
            }
            Self::NoRotation { spread } => write!(
                f,
                "the camera rate hardly varies ({spread:.3} rad/s, at least {MIN_RATE_SPREAD} needed)"
            ),
            Self::NoPeak { t_d, correlation } => write!(
                f,
                "no clear correlation peak (best {correlation:.3} at t_d = {t_d:.4} s)"
            ),
            Self::Degenerate => write!(f, "the rates span less than two axes"),
            Self::NonFinite => write!(f, "a rate or a calibration is not finite"),
        }
    }
}

impl std::error::Error for InitError {}

/// The re-initialized rotation and time offset, with the quality of the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateCalibration {
    pub r_ci: Rot3,
    pub t_d: f64,
    /// Correlation of the rate norms at `t_d`.
    pub correlation: f64,
    /// Camera rate pairs used.
    pub pairs: usize,
    /// RMS of `w_C - R_CI w_I` over the pairs (rad/s).
    pub residual: f64,
}

/// The rotation `R` minimizing `sum w |a - R b|^2` over `(a, b, w)` (Wahba's problem): from the SVD
/// `B = sum w a b^T = U S V^T`, `R = U diag(1, 1, det(U V^T)) V^T`. `None` when the vectors span
/// less than two directions (`s_2 <= 1e-9 s_1`).
pub fn wahba(pairs: impl IntoIterator<Item = (Vec3, Vec3, f64)>) -> Option<Rot3> {
    let b: Matrix3<f64> = pairs
        .into_iter()
        .map(|(a, b, w)| a * b.transpose() * w)
        .sum();
    let (u, s, v_t) = sorted_svd(&b)?;
    if s[1].is_nan() || s[1] <= 1e-9 * s[0] {
        return None;
    }
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vec3::new(1.0, 1.0, d)) * v_t;
    Some(Rot3::from_matrix_unchecked(r))
}

/// The SVD `m = U S V^T` with the singular values in decreasing order (whatever order the
/// decomposition gives them in).
fn sorted_svd(m: &Matrix3<f64>) -> Option<(Matrix3<f64>, Vec3, Matrix3<f64>)> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    Some((
        Matrix3::from_columns(&order.map(|i| u.column(i).into_owned())),
        Vec3::from(order.map(|i| svd.singular_values[i])),
        Matrix3::from_rows(&order.map(|i| v_t.row(i).into_owned())),
    ))
}

/// [`wahba`] refitted three times with Cauchy weights `1 / (1 + (r / (2.4 sigma))^2)` on the
/// residuals `r = |a - R b|`, `sigma` their median over 0.6745 (floored at `floor`): outliers lose
/// their pull while inliers keep weights near 1. The rotation and the last weights.
fn robust_wahba(pairs: &[(Vec3, Vec3)], floor: f64) -> Option<(Rot3, Vec<f64>)> {
    let mut r = wahba(pairs.iter().map(|(a, b)| (*a, *b, 1.0)))?;
    let mut weights = vec![1.0; pairs.len()];
    for _ in 0..3 {
        let residuals: Vec<f64> = pairs.iter().map(|(a, b)| (a - r * b).norm()).collect();
        weights = cauchy(&residuals, floor);
        r = wahba(pairs.iter().zip(&weights).map(|((a, b), w)| (*a, *b, *w)))?;
    }
    Some((r, weights))
}

/// Cauchy weights `1 / (1 + (r / (2.4 sigma))^2)`, `sigma` the median residual over 0.6745
/// (a robust standard deviation), floored at `floor`.
fn cauchy(residuals: &[f64], floor: f64) -> Vec<f64> {
    let sigma = (median(residuals) / 0.6745).max(floor);
    residuals
        .iter()
        .map(|e| 1.0 / (1.0 + (e / (2.4 * sigma)).powi(2)))
        .collect()
}

/// The rotation of the essential matrix of the bearing pairs `(a, b)` (`a^T E b = 0`,
/// `E = [t]x R`, `a ~ R b + t / depth`), free of the parallax that biases the rotation-only fit:
/// `E` is the eigenvector of the smallest eigenvalue of `sum w r r^T`, `r = vec(a b^T)` (the linear
/// eight-point algorithm on unit bearings), with the weights `weights` of the rotation-only fit
/// (which already tell outlier tracks) and then Cauchy weights on the residuals `|a^T E b|`, three
/// times; of the two rotations `U W V^T`, `U W^T V^T` of `E = U S V^T` the one nearer
/// `rotation_only`. `None` when the translation is too small to define `E`: then `sum w r r^T` has
/// three near-zero eigenvalues (any `t` fits a pure rotation), and the third smallest is below
/// [`MIN_EPIPOLAR_GAP`] times the smallest.
fn epipolar_rotation(
    pairs: &[(Vec3, Vec3)],
    (rotation_only, mut weights): (Rot3, Vec<f64>),
) -> Option<Rot3> {
    let row = |(a, b): &(Vec3, Vec3)| {
        nalgebra::SVector::<f64, 9>::from_iterator((0..9).map(|k| a[k / 3] * b[k % 3]))
    };
    let mut e = Matrix3::zeros();
    for iteration in 0..4 {
        let m: nalgebra::SMatrix<f64, 9, 9> = pairs
            .iter()
            .zip(&weights)
            .map(|(p, w)| row(p) * row(p).transpose() * *w)
            .sum();
        let eigen = m.symmetric_eigen();
        let mut order: Vec<usize> = (0..9).collect();
        order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
        let v = eigen.eigenvectors.column(order[0]);
        e = Matrix3::from_fn(|i, j| v[3 * i + j]);
        if iteration == 3 {
            let (smallest, third) = (eigen.eigenvalues[order[0]], eigen.eigenvalues[order[2]]);
            if third.is_nan() || third <= MIN_EPIPOLAR_GAP * smallest.max(0.0) {
                return None;
            }
            break;
        }
        let residuals: Vec<f64> = pairs
            .iter()
            .map(|(a, b)| (a.transpose() * e * b)[0].abs())
            .collect();
        weights = cauchy(&residuals, 1e-12);
    }
    // U and V proper rotations (E is defined up to sign).
    let (mut u, _, mut v_t) = sorted_svd(&e)?;
    if u.determinant() < 0.0 {
        u.column_mut(2).neg_mut();
    }
    if v_t.determinant() < 0.0 {
        v_t.row_mut(2).neg_mut();
    }
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    [u * w * v_t, u * w.transpose() * v_t]
        .map(Rot3::from_matrix_unchecked)
        .into_iter()
        .min_by(|x, y| {
            let angle = |r: &Rot3| log_so3(&(rotation_only.inverse() * r)).norm();
            angle(x).total_cmp(&angle(y))
        })
}

/// The camera rate between two frames from their unit bearings `(id, b)` in {C} (module docs,
/// step 1); `None` with fewer than [`MIN_MATCHES`] shared ids or degenerate bearings.
pub fn camera_rate(
    (from, previous): (f64, &[(u64, Vec3)]),
    (to, current): (f64, &[(u64, Vec3)]),
) -> Option<CameraRate> {
    let pairs: Vec<(Vec3, Vec3)> = current
        .iter()
        .filter_map(|(id, b)| {
            previous
                .iter()
                .find(|(p, _)| p == id)
                .map(|(_, a)| (*a, *b))
        })
        .collect();
    if pairs.len() < MIN_MATCHES || to.partial_cmp(&from) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    // The residual floor: about a pixel's angle for any ordinary lens.
    let rotation_only = robust_wahba(&pairs, 1e-3)?;
    let r = epipolar_rotation(&pairs, rotation_only.clone()).unwrap_or(rotation_only.0);
    Some(CameraRate {
        from,
        to,
        w: log_so3(&r) / (to - from),
    })
}

/// The unit bearings `(id, b)` in {C} of a frame's features (those whose pixel undistorts).
pub fn bearings(camera: &PinholeRadtan, frame: &Frame) -> Vec<(u64, Vec3)> {
    frame
        .observations
        .iter()
        .filter_map(|o| {
            let m = camera.undistort(&o.uv).ok()?;
            Some((o.id, Vec3::new(m.x, m.y, 1.0).normalize()))
        })
        .collect()
}

/// Running integral of the IMU's bias-corrected rate, for mean rates over arbitrary intervals.
struct RateIntegral<'a> {
    samples: &'a [ImuSample],
    /// `int w dt` from the first sample to each sample (trapezoids), minus `b_g t`.
    integral: Vec<Vec3>,
}

impl<'a> RateIntegral<'a> {
    fn new(samples: &'a [ImuSample], b_g: &Vec3) -> Self {
        let mut integral = Vec::with_capacity(samples.len());
        let mut sum = Vec3::zeros();
        integral.push(sum);
        for w in samples.windows(2) {
            sum += ((w[0].w + w[1].w) * 0.5 - b_g) * (w[1].t - w[0].t);
            integral.push(sum);
        }
        Self { samples, integral }
    }

    /// The integral up to `t` (linear between samples); `None` outside the samples.
    fn at(&self, t: f64) -> Option<Vec3> {
        let (first, last) = (self.samples.first()?.t, self.samples.last()?.t);
        if !(first <= t && t <= last) {
            return None;
        }
        let k = self.samples.partition_point(|s| s.t <= t).max(1) - 1;
        let Some(next) = self.samples.get(k + 1) else {
            return Some(self.integral[k]);
        };
        let u = (t - self.samples[k].t) / (next.t - self.samples[k].t);
        Some(self.integral[k].lerp(&self.integral[k + 1], u))
    }

    /// The mean rate over `[t0, t1]`.
    fn mean(&self, t0: f64, t1: f64) -> Option<Vec3> {
        Some((self.at(t1)? - self.at(t0)?) / (t1 - t0))
    }
}

/// Pearson correlation of two equally long series (0 when either is constant).
fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx > 0.0 && syy > 0.0 {
        sxy / (sxx * syy).sqrt()
    } else {
        0.0
    }
}

fn spread(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// `R_CI` and `t_d` from the camera rates and the IMU samples (module docs, steps 2 and 3): `t_d`
/// searched over `range` (s), the IMU rates corrected by the gyroscope bias `b_g`.
pub fn estimate_from_rates(
    camera: &[CameraRate],
    imu: &[ImuSample],
    b_g: &Vec3,
    range: (f64, f64),
) -> Result<RateCalibration, InitError> {
    let integral = RateIntegral::new(imu, b_g);
    let covered = covered_pairs(camera, &integral, range)?;
    let norms: Vec<f64> = covered.iter().map(|c| c.w.norm()).collect();
    let spread = spread(&norms);
    if spread.is_nan() || spread < MIN_RATE_SPREAD {
        return Err(InitError::NoRotation { spread });
    }
    let score = |t_d: f64| {
        let imu_norms: Vec<f64> = imu_rates(&covered, &integral, t_d)
            .iter()
            .map(|w| w.norm())
            .collect();
        correlation(&norms, &imu_norms)
    };
    let step = imu
        .windows(2)
        .map(|w| w[1].t - w[0].t)
        .fold(f64::INFINITY, f64::min)
        .max(1e-4);
    let count = ((range.1 - range.0) / step).floor() as usize;
    // Clamped: `range.0 + count * step` may pass `range.1` by rounding.
    let shift = |k: usize| (range.0 + k as f64 * step).min(range.1);
    let scores: Vec<f64> = (0..=count).map(|k| score(shift(k))).collect();
    let (best, &peak) = scores
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("at least one shift");
    let at = shift(best);
    // A NaN correlation (constant rates) is no peak.
    if peak.is_nan() || peak < MIN_CORRELATION || best == 0 || best == count {
        return Err(InitError::NoPeak {
            t_d: at,
            correlation: peak,
        });
    }
    // The vertex of the parabola through the peak and its neighbours.
    let (l, c, r) = (scores[best - 1], peak, scores[best + 1]);
    let curvature = l - 2.0 * c + r;
    let offset = if curvature < 0.0 {
        0.5 * (l - r) / curvature
    } else {
        0.0
    };
    fit_rotation(&covered, &integral, at + offset.clamp(-0.5, 0.5) * step)
}

/// `R_CI` alone from the camera rates and the IMU samples aligned at a given `t_d` (module docs,
/// step 3, no search): for an estimator that holds `t_d` fixed, whose rotation must fit the rates
/// at the `t_d` it keeps, not at one it does not use. The same failures as
/// [`estimate_from_rates`] but those of the time search (the rate norms' spread, which only the
/// alignment in time needs, and the peak): a rotation at a constant speed about changing axes
/// fits; rates all about one axis are refused by the Wahba fit. The correlation reported is the
/// one at `t_d`.
pub fn rotation_from_rates(
    camera: &[CameraRate],
    imu: &[ImuSample],
    b_g: &Vec3,
    t_d: f64,
) -> Result<RateCalibration, InitError> {
    let integral = RateIntegral::new(imu, b_g);
    let covered = covered_pairs(camera, &integral, (t_d, t_d))?;
    fit_rotation(&covered, &integral, t_d)
}

/// The camera rates whose interval the IMU covers at every shift of `range`; an error with fewer
/// than [`MIN_PAIRS`] of them.
fn covered_pairs<'a>(
    camera: &'a [CameraRate],
    integral: &RateIntegral,
    range: (f64, f64),
) -> Result<Vec<&'a CameraRate>, InitError> {
    let covered: Vec<&CameraRate> = camera
        .iter()
        .filter(|c| {
            integral.at(c.from - range.1).is_some() && integral.at(c.to - range.0).is_some()
        })
        .collect();
    if covered.len() < MIN_PAIRS {
        return Err(InitError::TooFewPairs {
            pairs: covered.len(),
        });
    }
    Ok(covered)
}

/// The IMU's mean rate over each of `covered`'s intervals shifted by `t_d` (covered, so present).
fn imu_rates(covered: &[&CameraRate], integral: &RateIntegral, t_d: f64) -> Vec<Vec3> {
    covered
        .iter()
        .map(|c| {
            integral
                .mean(c.from - t_d, c.to - t_d)
                .expect("covered at every shift of the range")
        })
        .collect()
}

/// Step 3 at `t_d`: the Wahba fit of the pairs aligned there, with its correlation and residual.
fn fit_rotation(
    covered: &[&CameraRate],
    integral: &RateIntegral,
    t_d: f64,
) -> Result<RateCalibration, InitError> {
    let aligned = imu_rates(covered, integral, t_d);
    let pairs = || covered.iter().zip(&aligned).map(|(c, w)| (c.w, *w, 1.0));
    let r_ci = wahba(pairs()).ok_or(InitError::Degenerate)?;
    let residual = (pairs()
        .map(|(a, b, _)| (a - r_ci * b).norm_squared())
        .sum::<f64>()
        / covered.len() as f64)
        .sqrt();
    let norms: Vec<f64> = covered.iter().map(|c| c.w.norm()).collect();
    let imu_norms: Vec<f64> = aligned.iter().map(|w| w.norm()).collect();
    Ok(RateCalibration {
        r_ci,
        t_d,
        correlation: correlation(&norms, &imu_norms),
        pairs: covered.len(),
        residual,
    })
}

/// The guard's comparison of two calibrations `(R_CI, t_d)` on the same camera rate pairs
/// ([`compare_on_rates`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateComparison {
    /// Mean robust cost of the aligned residuals at the current calibration and at the
    /// candidate, `mean rho(|e|)` with the Cauchy loss of [`compare_on_rates`] (rad^2/s^2).
    pub current: f64,
    pub candidate: f64,
    /// The rates' noise scale both costs use (rad/s): the robust spread of the better residuals.
    pub sigma: f64,
    /// Pairs compared (those the IMU covers at both time offsets).
    pub pairs: usize,
}

impl RateComparison {
    /// The guard's rule: accept the candidate only when its cost is at most the current's over
    /// [`ACCEPT_FACTOR`] (2).
    ///
    /// Reason. The candidate is fitted to these very pairs (`t_d` from them, `R_CI` by Wahba on
    /// them), so even when the current calibration is the truth the candidate's cost comes out
    /// somewhat lower: four parameters fitted to `3 n` residual components (`n >= 15` pairs)
    /// remove about `4 / (3 n)` of a white residual, and the parallax that dominates the rates'
    /// error is smooth along the motion (velocity and depth change little over a second), which
    /// leaves fewer independent components, some 20 over a 6 s history, so up to about 20%. A
    /// lower cost alone is therefore no evidence; half the cost is well beyond what fitting
    /// explains. A calibration far off (the 10-sigma prior: 40 deg on rates of about 0.5 rad/s
    /// gives 0.35 rad/s, against the 0.11 rad/s the rates' parallax leaves) costs many times the
    /// truth, so the factor still accepts the candidates the re-initialization exists for. When
    /// the rates do not tell the two apart (the current calibration wrong in `p_CI`, which rates
    /// do not see, or the candidate as poor as the current), they give no reason to move the
    /// estimator's `R_CI` and `t_d`, and the current values are kept. The rule needs no cap on
    /// repeated re-initializations: after one, the candidate it accepted is the current
    /// calibration the next must beat by the same factor on new rates.
    ///
    /// Measured after the rule was written (`tests::the_guard_keeps_a_right_calibration_and_replaces_a_wrong_one`,
    /// 8 s, 1 px): the initializer's own candidate (10.5 deg, 52 ms off) costs 1.54 times less
    /// than the truth, more than the white-noise count above gives (the parallax is systematic
    /// and the fitted rotation absorbs part of it), still inside the factor; the 10-sigma prior
    /// costs 7.8 to 10.4 times the truth or that candidate. The factor was not changed.
    pub fn accepts(&self) -> bool {
        self.candidate * ACCEPT_FACTOR <= self.current
    }
}

/// Compares the `current` and `candidate` calibrations `(R_CI, t_d)` on the camera rates
/// (module docs, step 4): over the pairs the IMU covers at both `t_d`, the residuals
/// `e = w_C - R_CI w_I` with `w_I` the IMU's mean bias-corrected rate over `[s_k - t_d,
/// s_k+1 - t_d]`; both scored by the mean Cauchy loss `rho(e) = c^2 / 2 ln(1 + (e / c)^2)`,
/// `c = 2.4 sigma` (the initializer's weights `1 / (1 + (e / c)^2)` are this loss's), with one
/// `sigma` for both: the median residual over 0.6745 of the one with the smaller median, the
/// rates' noise as seen through the better calibration (floored at 1e-6 rad/s). Outlier rates
/// then count for little in either cost, and a calibration far off still costs far more than
/// one near the truth. Fails with fewer than [`MIN_PAIRS`] pairs, or with a value not finite.
pub fn compare_on_rates(
    camera: &[CameraRate],
    imu: &[ImuSample],
    b_g: &Vec3,
    current: (&Rot3, f64),
    candidate: (&Rot3, f64),
) -> Result<RateComparison, InitError> {
    let integral = RateIntegral::new(imu, b_g);
    let residual = |c: &CameraRate, (r, t_d): (&Rot3, f64)| {
        integral
            .mean(c.from - t_d, c.to - t_d)
            .map(|w| (c.w - r * w).norm())
    };
    let (now, new): (Vec<f64>, Vec<f64>) = camera
        .iter()
        .filter_map(|c| Some((residual(c, current)?, residual(c, candidate)?)))
        .unzip();
    if now.len() < MIN_PAIRS {
        return Err(InitError::TooFewPairs { pairs: now.len() });
    }
    if !now.iter().chain(&new).all(|e| e.is_finite()) {
        return Err(InitError::NonFinite);
    }
    let sigma = (median(&now).min(median(&new)) / 0.6745).max(1e-6);
    let c = 2.4 * sigma;
    let cost = |residuals: &[f64]| {
        residuals
            .iter()
            .map(|e| 0.5 * c * c * (e / c).powi(2).ln_1p())
            .sum::<f64>()
            / residuals.len() as f64
    };
    Ok(RateComparison {
        current: cost(&now),
        candidate: cost(&new),
        sigma,
        pairs: now.len(),
    })
}

/// The recent frames (their bearings) and IMU samples an estimator keeps for a
/// re-initialization: at most `span` seconds of frames (bounded memory). The camera rates are
/// computed only when asked for ([`RateHistory::snapshot`]), not with every frame.
#[derive(Clone, Debug)]
pub struct RateHistory {
    span: f64,
    frames: VecDeque<(f64, Vec<(u64, Vec3)>)>,
    imu: VecDeque<ImuSample>,
}

impl RateHistory {
    pub fn new(span: f64) -> Self {
        Self {
            span,
            frames: VecDeque::new(),
            imu: VecDeque::new(),
        }
    }

    /// Adds a frame's unit bearings `(id, b)` in {C} (stamps increasing).
    pub fn push_frame(&mut self, stamp: f64, bearings: Vec<(u64, Vec3)>) {
        self.frames.push_back((stamp, bearings));
        while self.frames.front().is_some_and(|f| f.0 < stamp - self.span) {
            self.frames.pop_front();
        }
    }

    /// Adds an IMU sample (times increasing); kept for [`IMU_MARGIN`] longer than the frames, so
    /// that the earliest rates find their IMU interval at every shift of the search.
    pub fn push_imu(&mut self, sample: ImuSample) {
        self.imu.push_back(sample);
        while self
            .imu
            .front()
            .is_some_and(|s| s.t < sample.t - self.span - IMU_MARGIN)
        {
            self.imu.pop_front();
        }
    }

    /// The camera rates between consecutive kept frames that share enough features.
    pub fn camera_rates(&self) -> Vec<CameraRate> {
        let frames: Vec<_> = self.frames.iter().collect();
        frames
            .windows(2)
            .filter_map(|w| camera_rate((w[0].0, &w[0].1), (w[1].0, &w[1].1)))
            .collect()
    }

    /// The camera rates and IMU samples the history holds now, the rates computed once for every
    /// estimate and comparison made on them (a re-initialization makes both).
    pub fn snapshot(&self) -> RateSnapshot {
        RateSnapshot {
            camera: self.camera_rates(),
            imu: self.imu.iter().copied().collect(),
        }
    }

    /// [`estimate_from_rates`] on what the history holds.
    pub fn estimate(&self, b_g: &Vec3, range: (f64, f64)) -> Result<RateCalibration, InitError> {
        self.snapshot().estimate(b_g, range)
    }

    /// Forgets the frames (after a re-initialization, the next one needs new data).
    pub fn clear(&mut self) {
        self.frames.clear();
    }
}

/// What a [`RateHistory`] held at one moment ([`RateHistory::snapshot`]): its camera rates and IMU
/// samples, for the estimate and the guard's comparison on the same rates.
#[derive(Clone, Debug, PartialEq)]
pub struct RateSnapshot {
    pub camera: Vec<CameraRate>,
    pub imu: Vec<ImuSample>,
}

impl RateSnapshot {
    /// [`estimate_from_rates`] on these rates.
    pub fn estimate(&self, b_g: &Vec3, range: (f64, f64)) -> Result<RateCalibration, InitError> {
        estimate_from_rates(&self.camera, &self.imu, b_g, range)
    }

    /// [`rotation_from_rates`] on these rates.
    pub fn rotation_at(&self, b_g: &Vec3, t_d: f64) -> Result<RateCalibration, InitError> {
        rotation_from_rates(&self.camera, &self.imu, b_g, t_d)
    }

    /// [`compare_on_rates`] on these rates.
    pub fn compare(
        &self,
        b_g: &Vec3,
        current: (&Rot3, f64),
        candidate: (&Rot3, f64),
    ) -> Result<RateComparison, InitError> {
        compare_on_rates(&self.camera, &self.imu, b_g, current, candidate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Dataset;
    use crate::geometry::{exp_so3, rotation_error};
    use crate::sim::{simulate, SimConfig};
    use crate::state::Calibration;

    /// `seconds` of the default random motion with a rotated camera (`R_CI` far from identity, to
    /// check the convention), noisy or noise-free.
    fn data(seconds: f64, noise_free: bool) -> Dataset {
        let mut config = SimConfig {
            duration: Some(seconds),
            ..SimConfig::default()
        };
        config.calibration_truth.r_ci = exp_so3(&Vec3::new(0.4, -1.1, 0.7));
        if noise_free {
            config = config.noise_free();
        }
        simulate(&config).unwrap()
    }

    fn history(data: &Dataset) -> RateHistory {
        let mut history = RateHistory::new(f64::INFINITY);
        for s in &data.imu {
            history.push_imu(*s);
        }
        for f in &data.frames {
            history.push_frame(f.stamp, bearings(&data.sensor.camera.model, f));
        }
        history
    }

    /// The estimate from a guess 10 prior sigmas off (`t_d` + 0.2 s) searched over +-0.4 s, and its
    /// errors: rotation (deg), time offset (s).
    fn errors(data: &Dataset) -> (RateCalibration, f64, f64) {
        let truth = data.sensor.calibration_truth.unwrap();
        let b_g = data.groundtruth[0].state.b_g;
        let guess = truth.t_d + 0.2;
        let e = history(data)
            .estimate(&b_g, (guess - 0.4, guess + 0.4))
            .unwrap();
        let rotation = rotation_error(&truth.r_ci, &e.r_ci).norm().to_degrees();
        (e, rotation, (e.t_d - truth.t_d).abs())
    }

    /// The RMS error of the camera rates against the truth (`R_CI` times the IMU's mean rate over
    /// the interval at the true `t_d`), and the RMS rate.
    fn rate_error(data: &Dataset) -> (f64, f64) {
        let truth = data.sensor.calibration_truth.unwrap();
        let b_g = data.groundtruth[0].state.b_g;
        let integral = RateIntegral::new(&data.imu, &b_g);
        let (mut error, mut rate, mut n) = (0.0, 0.0, 0.0);
        for c in history(data).camera_rates() {
            if let Some(w) = integral.mean(c.from - truth.t_d, c.to - truth.t_d) {
                error += (c.w - truth.r_ci * w).norm_squared();
                rate += w.norm_squared();
                n += 1.0;
            }
        }
        ((error / n).sqrt(), (rate / n).sqrt())
    }

    /// At a constant rate norm about a turning axis the rates carry no timing, so the search
    /// refuses them (`NoRotation`), but with `t_d` held the rotation fits: noise-free rates give
    /// it back to round-off.
    #[test]
    fn with_t_d_given_a_constant_speed_about_turning_axes_fits_the_rotation() {
        let r_ci = exp_so3(&Vec3::new(0.4, -1.1, 0.7));
        let t_d = 0.013;
        let rate = |t: f64| 0.5 * Vec3::new((0.7 * t).cos(), (0.7 * t).sin(), 0.0);
        let imu: Vec<ImuSample> = (0..=2400)
            .map(|k| {
                let t = k as f64 / 400.0;
                ImuSample {
                    t,
                    w: rate(t),
                    a: Vec3::zeros(),
                }
            })
            .collect();
        let integral = RateIntegral::new(&imu, &Vec3::zeros());
        let camera: Vec<CameraRate> = (10..50)
            .map(|k| {
                let (from, to) = (k as f64 / 10.0, (k + 1) as f64 / 10.0);
                let w = r_ci * integral.mean(from - t_d, to - t_d).unwrap();
                CameraRate { from, to, w }
            })
            .collect();
        assert!(matches!(
            estimate_from_rates(&camera, &imu, &Vec3::zeros(), (t_d - 0.05, t_d + 0.05)),
            Err(InitError::NoRotation { .. })
        ));
        let fitted = rotation_from_rates(&camera, &imu, &Vec3::zeros(), t_d).unwrap();
        assert!(rotation_error(&r_ci, &fitted.r_ci).norm() < 1e-9);
        assert_eq!(fitted.t_d, t_d);
    }

    #[test]
    fn wahba_recovers_a_rotation_and_refuses_one_direction() {
        let r = exp_so3(&Vec3::new(0.3, -2.0, 1.0));
        let b = [Vec3::x(), Vec3::y(), Vec3::new(1.0, 1.0, 1.0)];
        let got = wahba(b.iter().map(|b| (r * b, *b, 1.0))).unwrap();
        assert!(rotation_error(&r, &got).norm() < 1e-12);
        // All along one axis: the rotation about it is unknown.
        assert!(wahba([
            (r * Vec3::x(), Vec3::x(), 1.0),
            (r * Vec3::x() * 2.0, Vec3::x() * 2.0, 1.0)
        ])
        .is_none());
        assert!(wahba([]).is_none());
    }

    /// Noise-free: the eight-point rotation removes the translation's parallax, so the camera rates
    /// match the truth (`R_CI` times the IMU's mean rate over the interval at the true `t_d`) to
    /// 3e-4 rad/s RMS of 0.5 rad/s (the rotation-only fit leaves 0.10 rad/s there), and the
    /// estimate is exact to 0.03 deg and 0.5 us.
    #[test]
    fn noise_free_rates_recover_the_rotation_and_the_time_offset() {
        let data = data(8.0, true);
        let (error, rms) = rate_error(&data);
        eprintln!("camera rate error {error:.4} rad/s RMS, rate {rms:.3} rad/s RMS");
        assert!(error < 0.01 * rms, "{error} vs {rms}");
        let (e, rotation, t_d) = errors(&data);
        eprintln!("noise-free: {e:?}, rotation error {rotation:.3} deg, t_d error {t_d:.2e} s");
        assert!(rotation < 1.0 && t_d < 2e-3, "{rotation} deg, {t_d} s");
    }

    /// With 1 px noise the eight-point system cannot tell the 10 Hz baselines (about 6 cm at 5 to
    /// 7 m) from rotation, so the rates keep the parallax (about 0.11 rad/s RMS): the estimate
    /// from a guess 40 deg and 0.2 s off lands within 14 deg and 52 ms on this seed, the accuracy
    /// the filter's restart sigmas (`reinit.rs`) are sized for. The bounds assert that, not better.
    #[test]
    fn noisy_rates_with_outlier_tracks_bring_the_rotation_and_the_time_offset_near() {
        let mut data = data(8.0, false);
        // One track in ten jumps to a random pixel in every frame (gross outliers).
        for (k, frame) in data.frames.iter_mut().enumerate() {
            for o in frame
                .observations
                .iter_mut()
                .filter(|o| std::env::var("NOOUT").is_err() && o.id % 10 == 0)
            {
                o.uv = nalgebra::Vector2::new((k * 37 % 640) as f64, (o.id * 13 % 480) as f64);
            }
        }
        eprintln!("noisy camera rate error {:?}", rate_error(&data));
        let (e, rotation, t_d) = errors(&data);
        eprintln!("noisy: {e:?}, rotation error {rotation:.3} deg, t_d error {t_d:.2e} s");
        assert!(rotation < 15.0 && t_d < 0.06, "{rotation} deg, {t_d} s");
    }

    /// The 10-sigma prior of the fault tests on `truth`: 40 deg about a fixed axis, `t_d` + 0.2 s.
    fn ten_sigma_off(truth: &Calibration) -> (Rot3, f64) {
        let axis = Vec3::new(1.0, -2.0, 0.5).normalize();
        (
            exp_so3(&(axis * 40f64.to_radians())) * truth.r_ci,
            truth.t_d + 0.2,
        )
    }

    /// The guard on 8 s of noisy rates: with the truth as the current calibration it rejects a
    /// candidate perturbed by the initializer's accuracy (10 deg, 40 ms) and the initializer's own
    /// estimate (searched from the 10-sigma guess); with the 10-sigma prior as the current one it
    /// accepts both the truth and that estimate. The costs printed are the margins.
    #[test]
    fn the_guard_keeps_a_right_calibration_and_replaces_a_wrong_one() {
        let data = data(8.0, false);
        let truth = data.sensor.calibration_truth.unwrap();
        let b_g = data.groundtruth[0].state.b_g;
        let history = history(&data);
        let right = (truth.r_ci, truth.t_d);
        let perturbed = (
            exp_so3(&(Vec3::new(0.0, 1.0, 1.0).normalize() * 10f64.to_radians())) * truth.r_ci,
            truth.t_d - 0.04,
        );
        let wrong = ten_sigma_off(&truth);
        let (estimate, _, _) = errors(&data);
        let estimated = (estimate.r_ci, estimate.t_d);
        let compare = |current: &(Rot3, f64), candidate: &(Rot3, f64)| {
            let c = history
                .snapshot()
                .compare(&b_g, (&current.0, current.1), (&candidate.0, candidate.1))
                .unwrap();
            eprintln!("{c:?}, ratio {:.2}", c.current / c.candidate);
            c
        };
        for candidate in [&perturbed, &estimated] {
            let c = compare(&right, candidate);
            assert!(!c.accepts() && c.pairs >= MIN_PAIRS, "{c:?}");
        }
        for candidate in [&right, &estimated] {
            let c = compare(&wrong, candidate);
            assert!(c.accepts(), "{c:?}");
        }
        // The same calibration on both sides is never "clearly better".
        assert!(!compare(&right, &right).accepts());
    }

    /// A snapshot computes the camera rates once and gives what the history's own calls give;
    /// the rotation at a held `t_d` is fitted there: at the true `t_d` as near as the search's, at
    /// one 60 ms off another rotation, and `t_d` comes back as held.
    #[test]
    fn a_snapshot_serves_the_estimate_the_guard_and_a_rotation_at_a_held_time_offset() {
        let data = data(8.0, false);
        let truth = data.sensor.calibration_truth.unwrap();
        let b_g = data.groundtruth[0].state.b_g;
        let history = history(&data);
        let snapshot = history.snapshot();
        assert_eq!(snapshot.camera, history.camera_rates());
        let range = (truth.t_d - 0.2, truth.t_d + 0.2);
        let searched = snapshot.estimate(&b_g, range).unwrap();
        assert_eq!(Ok(searched), history.estimate(&b_g, range));
        let right = (&truth.r_ci, truth.t_d);
        let other = (&searched.r_ci, searched.t_d);
        assert_eq!(
            snapshot.compare(&b_g, right, other),
            compare_on_rates(&history.camera_rates(), &snapshot.imu, &b_g, right, other)
        );
        let degrees = |r: &Rot3| rotation_error(&truth.r_ci, r).norm().to_degrees();
        let at_truth = snapshot.rotation_at(&b_g, truth.t_d).unwrap();
        assert_eq!(at_truth.t_d, truth.t_d);
        assert!(degrees(&at_truth.r_ci) < 15.0, "{at_truth:?}");
        let held = truth.t_d + 0.06;
        let at_held = snapshot.rotation_at(&b_g, held).unwrap();
        assert_eq!(at_held.t_d, held);
        assert!(at_held.correlation < searched.correlation, "{at_held:?}");
        assert!(rotation_error(&at_held.r_ci, &searched.r_ci).norm() > 1e-3);
        assert!(matches!(
            snapshot.rotation_at(&b_g, 1e3),
            Err(InitError::TooFewPairs { pairs: 0 })
        ));
    }

    #[test]
    fn the_guard_gives_an_error_on_too_few_pairs_or_values_not_finite() {
        let data = data(8.0, false);
        let truth = data.sensor.calibration_truth.unwrap();
        let b_g = data.groundtruth[0].state.b_g;
        let right = (&truth.r_ci, truth.t_d);
        let rates = history(&data).camera_rates();
        assert_eq!(
            compare_on_rates(&rates[..5], &data.imu, &b_g, right, right),
            Err(InitError::TooFewPairs { pairs: 5 })
        );
        assert_eq!(
            compare_on_rates(&rates, &[], &b_g, right, right),
            Err(InitError::TooFewPairs { pairs: 0 })
        );
        // A time offset not finite covers no pair; a rate not finite is named as such.
        assert!(matches!(
            compare_on_rates(&rates, &data.imu, &b_g, right, (&truth.r_ci, f64::NAN)),
            Err(InitError::TooFewPairs { pairs: 0 })
        ));
        let mut bad = rates.clone();
        bad[3].w.x = f64::NAN;
        let result = compare_on_rates(&bad, &data.imu, &b_g, right, right);
        assert_eq!(result, Err(InitError::NonFinite));
        assert!(result.unwrap_err().to_string().contains("not finite"));
    }

    #[test]
    fn too_few_frames_or_no_rotation_give_an_error() {
        let data = data(8.0, false);
        let b_g = data.groundtruth[0].state.b_g;
        let mut short = RateHistory::new(f64::INFINITY);
        for s in &data.imu {
            short.push_imu(*s);
        }
        for f in &data.frames[..8] {
            short.push_frame(f.stamp, bearings(&data.sensor.camera.model, f));
        }
        assert!(matches!(
            short.estimate(&b_g, (-0.2, 0.2)),
            Err(InitError::TooFewPairs { .. })
        ));
        assert!(matches!(
            RateHistory::new(1.0).estimate(&b_g, (-0.2, 0.2)),
            Err(InitError::TooFewPairs { pairs: 0 })
        ));
        // A camera at rest: the same bearings in every frame, the IMU reading only its bias.
        let at_rest: Vec<CameraRate> = (0..40)
            .map(|k| CameraRate {
                from: 1.0 + 0.1 * k as f64,
                to: 1.1 + 0.1 * k as f64,
                w: Vec3::zeros(),
            })
            .collect();
        let still: Vec<ImuSample> = (0..3000)
            .map(|k| ImuSample {
                t: k as f64 * 0.0025,
                w: b_g,
                a: Vec3::new(0.0, 0.0, 9.81),
            })
            .collect();
        assert!(matches!(
            estimate_from_rates(&at_rest, &still, &b_g, (-0.2, 0.2)),
            Err(InitError::NoRotation { .. })
        ));
        // Rates about one axis only: the correlation peaks, the rotation is degenerate.
        let one_axis: Vec<CameraRate> = at_rest
            .iter()
            .map(|c| CameraRate {
                w: Vec3::z() * (3.0 * c.from).sin(),
                ..*c
            })
            .collect();
        let turning: Vec<ImuSample> = still
            .iter()
            .map(|s| ImuSample {
                w: b_g + Vec3::z() * (3.0 * s.t).sin(),
                ..*s
            })
            .collect();
        let result = estimate_from_rates(&one_axis, &turning, &b_g, (-0.2, 0.2));
        assert!(matches!(result, Err(InitError::Degenerate)), "{result:?}");
        // Bad bearings: too few matches give no rate; an empty frame is no panic.
        assert!(camera_rate((0.0, &[]), (0.1, &[])).is_none());
        for error in [InitError::TooFewPairs { pairs: 3 }, InitError::Degenerate] {
            assert!(!error.to_string().is_empty());
        }
    }
}
