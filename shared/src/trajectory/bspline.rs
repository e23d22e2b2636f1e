//! Uniform cumulative cubic B-spline on SO(3) x R^3, fitted to timed pose samples.
//!
//! Control poses `(R_k, p_k)` sit at uniform knots `tau_k` spaced `dt`; on the segment
//! `[tau_i, tau_i+1)`, with `u = (t - tau_i) / dt` in `[0, 1)` (Sommer, Demmel, Usenko, Cremers 2020,
//! "Efficient Derivative Computation for Cumulative B-Splines on Lie Groups"):
//!
//! ```text
//!     p(t)    = p_i-1 + sum_j lambda_j(u) (p_i-1+j - p_i-2+j)              j = 1, 2, 3
//!     R_GI(t) = R_i-1 prod_j Exp(lambda_j(u) d_j),   d_j = Log(R_i-2+j^T R_i-1+j)
//!     lambda_1 = (5 + 3u - 3u^2 + u^3) / 6,  lambda_2 = (1 + 3u + 3u^2 - 2u^3) / 6,  lambda_3 = u^3 / 6
//! ```
//!
//! Velocity and acceleration are the derivatives of the `lambda_j`; `w_I` and `alpha_I` follow from
//! the product rule for exponentials in [`RotationJet::then_exp`]. Position and orientation are C2,
//! `w_I` is C1 and `alpha_I` is continuous across knots.
//!
//! The control poses are the samples interpolated (linearly / by slerp) at the knots. The spline does
//! not interpolate its control points: at a knot it is `(p_k-1 + 4 p_k + p_k+1) / 6`, off the
//! samples by about `dt^2 / 6` times the acceleration (same for rotation), sub-millimetre for
//! hand-held motion at `dt = 0.05 s`.

use std::fmt;

use super::rotation::RotationJet;
use super::signal::Jet;
use super::tum::PoseSample;
use super::{Kinematics, Trajectory};
use crate::geometry::{exp_so3, log_so3, Rot3, Vec3};

/// A cumulative cubic B-spline trajectory, time re-based so that its domain is `[0, end()]`.
///
/// Time `t` of the spline is time `t + time_origin()` of the samples. The domain is the interior
/// where four control poses exist, from the second knot to the last but one: `dt` shorter than the
/// samples at each end. Queries outside it are clamped: the kinematics (and `t`) returned are those
/// at the nearest end of the domain. Each query is O(1) and allocates nothing.
#[derive(Clone, Debug)]
pub struct SplineTrajectory {
    /// Control orientations `R_GI` at the knots.
    rotations: Vec<Rot3>,
    /// `Log(R_k^T R_k+1)`, one fewer than the knots.
    increments: Vec<Vec3>,
    /// Control positions `p_GI` at the knots.
    positions: Vec<Vec3>,
    /// Knot spacing (s).
    dt: f64,
    /// Sample time of `t = 0`, the second knot.
    time_origin: f64,
}

/// Why pose samples cannot make a spline.
#[derive(Clone, Debug, PartialEq)]
pub enum SplineError {
    /// Fewer than two samples.
    TooFewSamples { found: usize },
    /// Sample `index` (0-based) has a non-finite time or one not after the previous sample.
    SampleTime { index: usize },
    /// The knot spacing is not a finite positive number.
    KnotSpacing { value: f64 },
    /// The samples span less than the three knot intervals of one segment.
    TooShort { span: f64, needed: f64 },
}

impl fmt::Display for SplineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewSamples { found } => write!(f, "expected at least 2 pose samples, found {found}"),
            Self::SampleTime { index } => {
                write!(f, "pose sample {index}: expected a finite time later than the previous sample")
            }
            Self::KnotSpacing { value } => write!(f, "expected a positive knot spacing, found {value}"),
            Self::TooShort { span, needed } => write!(
                f,
                "expected samples spanning at least {needed} s (three knot spacings), found {span} s"
            ),
        }
    }
}

impl std::error::Error for SplineError {}

impl SplineTrajectory {
    /// Fits the spline to `samples` (strictly increasing times), with knots every `knot_spacing`
    /// seconds from the first sample, or every median sample interval if `None`.
    pub fn fit(samples: &[PoseSample], knot_spacing: Option<f64>) -> Result<Self, SplineError> {
        if samples.len() < 2 {
            return Err(SplineError::TooFewSamples {
                found: samples.len(),
            });
        }
        if let Some(index) = (0..samples.len())
            .find(|&i| !samples[i].t.is_finite() || (i > 0 && samples[i].t <= samples[i - 1].t))
        {
            return Err(SplineError::SampleTime { index });
        }
        let dt = knot_spacing.unwrap_or_else(|| median_interval(samples));
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SplineError::KnotSpacing { value: dt });
        }
        let t_first = samples[0].t;
        let span = samples[samples.len() - 1].t - t_first;
        // Knots k dt for k = 0..n-1 within the span (a relative 1e-9 of slack for round-off).
        let intervals = (span / dt + 1e-9).floor();
        if intervals < 3.0 {
            return Err(SplineError::TooShort {
                span,
                needed: 3.0 * dt,
            });
        }
        let knots = intervals as usize + 1;
        let mut rotations = Vec::with_capacity(knots);
        let mut positions = Vec::with_capacity(knots);
        let mut j = 0;
        for k in 0..knots {
            let tau = t_first + k as f64 * dt;
            while j + 2 < samples.len() && samples[j + 1].t <= tau {
                j += 1;
            }
            let (a, b) = (&samples[j], &samples[j + 1]);
            let s = ((tau - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
            positions.push(a.p_gi + (b.p_gi - a.p_gi) * s);
            rotations.push(a.r_gi * exp_so3(&(log_so3(&(a.r_gi.inverse() * b.r_gi)) * s)));
        }
        let increments = rotations
            .windows(2)
            .map(|w| log_so3(&(w[0].inverse() * w[1])))
            .collect();
        Ok(Self {
            rotations,
            increments,
            positions,
            dt,
            time_origin: t_first + dt,
        })
    }

    /// Sample time (s, as in the source) of spline time `t = 0`.
    pub fn time_origin(&self) -> f64 {
        self.time_origin
    }

    /// Knot spacing (s).
    pub fn knot_spacing(&self) -> f64 {
        self.dt
    }
}

/// The median of the sample intervals (robust to the odd dropped or doubled sample).
fn median_interval(samples: &[PoseSample]) -> f64 {
    let mut intervals: Vec<f64> = samples.windows(2).map(|w| w[1].t - w[0].t).collect();
    intervals.sort_by(f64::total_cmp);
    intervals[intervals.len() / 2]
}

/// The cumulative basis `lambda_1..3` at `u` in `[0, 1]`, with derivatives in time for knot spacing `dt`.
fn cumulative_basis(u: f64, dt: f64) -> [Jet<f64>; 3] {
    let (u2, u3) = (u * u, u * u * u);
    let (r, a) = (1.0 / dt, 1.0 / (dt * dt));
    [
        Jet {
            value: (5.0 + 3.0 * u - 3.0 * u2 + u3) / 6.0,
            rate: 0.5 * (1.0 - u) * (1.0 - u) * r,
            accel: (u - 1.0) * a,
        },
        Jet {
            value: (1.0 + 3.0 * u + 3.0 * u2 - 2.0 * u3) / 6.0,
            rate: 0.5 * (1.0 + 2.0 * u - 2.0 * u2) * r,
            accel: (1.0 - 2.0 * u) * a,
        },
        Jet {
            value: u3 / 6.0,
            rate: 0.5 * u2 * r,
            accel: u * a,
        },
    ]
}

impl Trajectory for SplineTrajectory {
    fn kinematics(&self, t: f64) -> Kinematics {
        let t = t.clamp(0.0, self.end());
        let segments = self.positions.len() - 3;
        let s = t / self.dt;
        let i = (s.floor() as usize).min(segments - 1);
        let basis = cumulative_basis(s - i as f64, self.dt);
        let mut p = Jet {
            value: self.positions[i],
            rate: Vec3::zeros(),
            accel: Vec3::zeros(),
        };
        let mut rot = RotationJet::fixed(self.rotations[i]);
        for (j, lambda) in basis.iter().enumerate() {
            let dp = self.positions[i + j + 1] - self.positions[i + j];
            p.value += dp * lambda.value;
            p.rate += dp * lambda.rate;
            p.accel += dp * lambda.accel;
            rot = rot.then_exp(&self.increments[i + j], *lambda);
        }
        rot.with_position(t, &p)
    }

    fn start(&self) -> f64 {
        0.0
    }

    fn end(&self) -> f64 {
        (self.positions.len() - 3) as f64 * self.dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation_error;
    use crate::trajectory::testing::{assert_derivatives, proptest_config};
    use crate::trajectory::{build_motion, Motion, MotionConfig};
    use proptest::prelude::*;

    /// Samples of `traj` every `interval` seconds over `[0, duration]`, stamped `t0 + t`.
    fn sample(traj: &dyn Trajectory, t0: f64, interval: f64, duration: f64) -> Vec<PoseSample> {
        let n = (duration / interval).round() as usize;
        (0..=n)
            .map(|i| {
                let k = traj.kinematics(i as f64 * interval);
                PoseSample {
                    t: t0 + k.t,
                    r_gi: k.r_ig.inverse(),
                    p_gi: k.p_gi,
                }
            })
            .collect()
    }

    fn random_motion() -> impl Trajectory {
        build_motion(Motion::Random, &MotionConfig::default(), 12.0).expect("default motion")
    }

    proptest! {
        #![proptest_config(proptest_config())]

        /// Inside a segment (away from the knots, where `alpha_I` has a kink) every analytic
        /// derivative matches central differences.
        #[test]
        fn derivatives_match_central_differences(segment in 0usize..230, u in 0.05..0.95f64) {
            let spline = SplineTrajectory::fit(&sample(&random_motion(), 0.0, 0.05, 12.0), None).unwrap();
            assert_derivatives(&spline, (segment as f64 + u) * spline.knot_spacing(), 1e-5, 1e-6, "spline");
        }

        /// Fitted to 20 Hz samples of the random motion, the spline stays within 1 mm and 0.05 deg
        /// of the true motion (measured on a fine grid: 0.6 mm, 0.032 deg), and its velocities,
        /// which drive the simulated IMU, within 0.3% of the true ones (measured: 0.09% for v_GI,
        /// 0.11% for w_I, relative to at least 0.5 m/s or rad/s).
        #[test]
        fn follows_the_sampled_motion(t in 0.0..11.9f64) {
            let truth = random_motion();
            let spline = SplineTrajectory::fit(&sample(&truth, 0.0, 0.05, 12.0), None).unwrap();
            let (s, k) = (spline.kinematics(t), truth.kinematics(t + spline.time_origin()));
            prop_assert!((s.p_gi - k.p_gi).norm() < 1e-3);
            prop_assert!(rotation_error(&s.r_ig, &k.r_ig).norm() < 0.05f64.to_radians());
            prop_assert!((s.v_gi - k.v_gi).norm() < 3e-3 * k.v_gi.norm().max(0.5));
            prop_assert!((s.w_i - k.w_i).norm() < 3e-3 * k.w_i.norm().max(0.5));
        }
    }

    #[test]
    fn reproduces_constant_velocity_and_rate_exactly() {
        let config = MotionConfig {
            direction: [0.6, -0.8, 0.0],
            ..MotionConfig::default()
        };
        let truth = build_motion(Motion::ConstantRateAccel, &config, 10.0).unwrap();
        // Constant-rate rotation with a straight line: drop the acceleration from the samples.
        let mut samples = sample(&truth, 100.0, 0.05, 10.0);
        for s in &mut samples {
            let t = s.t - 100.0;
            s.p_gi = Vec3::new(1.0, 2.0, 3.0) + Vec3::new(0.6, -0.8, 0.1) * t;
        }
        let spline = SplineTrajectory::fit(&samples, None).unwrap();
        for i in 0..=100 {
            let t = spline.end() * f64::from(i) / 100.0;
            let (s, k) = (
                spline.kinematics(t),
                truth.kinematics(t + spline.time_origin() - 100.0),
            );
            assert!(rotation_error(&s.r_ig, &k.r_ig).norm() < 1e-12);
            assert!((s.w_i - k.w_i).norm() < 1e-12 && s.alpha_i.norm() < 1e-11);
            assert!((s.v_gi - Vec3::new(0.6, -0.8, 0.1)).norm() < 1e-12 && s.a_gi.norm() < 1e-10);
        }
    }

    #[test]
    fn domain_is_rebased_and_clamped() {
        let samples = sample(&random_motion(), 1000.0, 0.05, 12.0);
        let spline = SplineTrajectory::fit(&samples, Some(0.1)).unwrap();
        assert!((spline.time_origin() - 1000.1).abs() < 1e-12);
        assert_eq!(spline.knot_spacing(), 0.1);
        // 121 knots from 1000 s to 1012 s; the domain runs from the second to the last but one.
        assert_eq!(spline.start(), 0.0);
        assert!((spline.end() - 11.8).abs() < 1e-9);
        assert_eq!(spline.kinematics(-5.0), spline.kinematics(0.0));
        let after = spline.kinematics(spline.end() + 1.0);
        assert_eq!(
            (after.t, after),
            (spline.end(), spline.kinematics(spline.end()))
        );
    }

    #[test]
    fn rejects_samples_that_cannot_make_a_spline() {
        let samples = sample(&random_motion(), 0.0, 0.05, 12.0);
        assert_eq!(
            SplineTrajectory::fit(&samples[..1], None).unwrap_err(),
            SplineError::TooFewSamples { found: 1 }
        );
        for bad in [0.0, -0.1, f64::NAN] {
            let err = SplineTrajectory::fit(&samples, Some(bad)).unwrap_err();
            assert!(matches!(err, SplineError::KnotSpacing { .. }), "{err}");
        }
        let err = SplineTrajectory::fit(&samples[..3], None).unwrap_err();
        assert!(matches!(err, SplineError::TooShort { .. }), "{err}");
        assert!(SplineTrajectory::fit(&samples[..4], None).is_ok());
        let mut shuffled = samples.clone();
        shuffled.swap(5, 6);
        assert_eq!(
            SplineTrajectory::fit(&shuffled, None).unwrap_err(),
            SplineError::SampleTime { index: 6 }
        );
    }
}
