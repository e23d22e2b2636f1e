//! Reading a sorted IMU sample slice at arbitrary times: the interpolant of the sample interval around
//! a time, and the cutting of an interval into pieces (rules in the [module docs](super)).

use super::gap::is_gap;
use super::interpolant::Interpolant;
use super::{ImuError, ImuSample};
use std::cmp::Ordering;

/// The readings at time `t` as the integration kernel models them: the quadratic through the two
/// samples around `t` and the one before them (linear between the first two samples of the slice);
/// the sample itself when `t` is a sample time.
///
/// The rate `w` is exactly the one [`propagate`](super::propagate) integrates (plus the gyroscope
/// bias). The kernel interpolates the specific force in the fixed frame of the interval's start;
/// `a` here is the same quadratic through the body-frame readings, which agrees with it to `O(h^3)`.
///
/// `samples` must be sorted by time; `t` must lie within `[samples[0].t, samples[last].t]`.
pub fn interpolate(samples: &[ImuSample], t: f64) -> Result<ImuSample, ImuError> {
    check_range(samples, t)?;
    // The last sample at or before t (one exists: t is within range).
    let k = samples.partition_point(|s| s.t <= t).saturating_sub(1);
    if samples[k].t == t {
        return Ok(samples[k]);
    }
    Ok(interpolant(samples, k)?.sample_at(t))
}

/// Calls `f(interpolant, t0, t1)` for each consecutive piece `[t0, t1]` of `[t_a, t_b]`, in time
/// order, with the interpolant of the sample interval holding the piece: the interval around `t_a`
/// from `t_a` (which need not be a sample time), every interval inside whole, and the interval
/// around `t_b` up to `t_b`. No call when `t_a == t_b`. Every piece has a positive length.
pub(crate) fn for_each_piece(
    samples: &[ImuSample],
    t_a: f64,
    t_b: f64,
    mut f: impl FnMut(&Interpolant, f64, f64),
) -> Result<(), ImuError> {
    if !(t_a.is_finite() && t_b.is_finite() && t_a <= t_b) {
        return Err(ImuError::InvalidInterval { t_a, t_b });
    }
    check_range(samples, t_a)?;
    check_range(samples, t_b)?;
    // The interval [samples[k].t, samples[k + 1].t] holding t_a (k >= 0: t_a is within range).
    let mut k = samples.partition_point(|s| s.t <= t_a).saturating_sub(1);
    let mut t0 = t_a;
    while t0 < t_b {
        let model = interpolant(samples, k)?;
        let t1 = t_b.min(samples[k + 1].t);
        if t1 <= t0 {
            return Err(ImuError::UnsortedSamples { index: k + 1 });
        }
        f(&model, t0, t1);
        (t0, k) = (t1, k + 1);
    }
    Ok(())
}

/// The interpolant of the interval `[samples[k].t, samples[k + 1].t]`, with `samples[k - 1]` when
/// the slice has it; an error unless these times increase strictly (or `k + 1` is past the end).
fn interpolant(samples: &[ImuSample], k: usize) -> Result<Interpolant, ImuError> {
    let (start, end) = match (samples.get(k), samples.get(k + 1)) {
        (Some(start), Some(end)) => (start, end),
        _ => return Err(ImuError::UnsortedSamples { index: k }),
    };
    if !is_later(end, start) {
        return Err(ImuError::UnsortedSamples { index: k + 1 });
    }
    let previous = match k.checked_sub(1).map(|i| &samples[i]) {
        Some(previous) if !is_later(start, previous) => {
            return Err(ImuError::UnsortedSamples { index: k })
        }
        Some(previous) if after_gap(previous, start, end) => None,
        previous => previous,
    };
    Ok(Interpolant::new(previous, start, end))
}

/// Whether the interval `[start, end]` is a gap ([`is_gap`], the spacing before it as the period):
/// its readings are then the line through its two samples. The quadratic takes its curvature from
/// the sample `h` before the interval: across an interval of length `T >> h` a noise `n` on the
/// interval's first sample enters the integral of the readings as `n T^2 / (6 h)` (2.7 s times `n`
/// over a 0.2 s gap at 400 Hz), while the line weighs each node's noise by `T / 2` (0.1 s).
fn after_gap(previous: &ImuSample, start: &ImuSample, end: &ImuSample) -> bool {
    is_gap(end.t - start.t, start.t - previous.t)
}

/// `Ok` when `t` lies within the samples' time span (false for NaN).
fn check_range(samples: &[ImuSample], t: f64) -> Result<(), ImuError> {
    let (first, last) = match (samples.first(), samples.last()) {
        (Some(f), Some(l)) => (f.t, l.t),
        _ => return Err(ImuError::NoSamples),
    };
    if first <= t && t <= last {
        Ok(())
    } else {
        Err(ImuError::OutOfRange { t, first, last })
    }
}

/// Whether `a` comes strictly after `b` (false when either time is NaN).
fn is_later(a: &ImuSample, b: &ImuSample) -> bool {
    a.t.partial_cmp(&b.t) == Some(Ordering::Greater)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    fn sample(t: f64, x: f64) -> ImuSample {
        ImuSample {
            t,
            w: Vec3::new(x, 2.0 * x, -x),
            a: Vec3::new(1.0, x, 3.0 * x),
        }
    }

    fn intervals(samples: &[ImuSample], t_a: f64, t_b: f64) -> Result<Vec<(f64, f64)>, ImuError> {
        let mut out = Vec::new();
        for_each_piece(samples, t_a, t_b, |_, t0, t1| out.push((t0, t1)))?;
        Ok(out)
    }

    /// Readings on the quadratic `x(t) = 1 + 2 t - 3 t^2` per component (scaled).
    fn on_quadratic(t: f64) -> ImuSample {
        let x = 1.0 + 2.0 * t - 3.0 * t * t;
        ImuSample {
            t,
            w: Vec3::new(x, 2.0 * x, -x),
            a: Vec3::new(1.0, x, 3.0 * x),
        }
    }

    #[test]
    fn interpolation_is_quadratic_after_the_first_interval_and_exact_at_sample_times() {
        let s = [0.0, 0.3, 0.55, 0.85].map(on_quadratic);
        for t in [0.31, 0.45, 0.55, 0.77, 0.84] {
            let (got, want) = (interpolate(&s, t).unwrap(), on_quadratic(t));
            assert_eq!(got.t, t);
            assert!((got.w - want.w).norm() < 1e-14, "{t}");
            assert!((got.a - want.a).norm() < 1e-14, "{t}");
        }
        // The first interval has no sample before it: the line through its two samples.
        let mid = interpolate(&s, 0.2).unwrap();
        let line = s[0].w.lerp(&s[1].w, 0.2 / 0.3);
        assert!((mid.w - line).norm() < 1e-15);
        for sample in &s {
            assert_eq!(interpolate(&s, sample.t).unwrap(), *sample);
        }
    }

    #[test]
    fn across_a_gap_the_readings_are_the_line_through_its_samples() {
        // Spacings 0.1, 0.1, then 0.16 (above 1.5 times 0.1: a gap), then 0.1 after it.
        let s = [0.0, 0.1, 0.2, 0.36, 0.46].map(on_quadratic);
        let line = |t: f64| s[2].w.lerp(&s[3].w, (t - s[2].t) / (s[3].t - s[2].t));
        for t in [0.21, 0.3, 0.35] {
            assert!(
                (interpolate(&s, t).unwrap().w - line(t)).norm() < 1e-14,
                "{t}"
            );
        }
        // The intervals before and after it are quadratic (the one after uses the gap's start).
        for t in [0.15, 0.4] {
            assert!((interpolate(&s, t).unwrap().w - on_quadratic(t).w).norm() < 1e-14);
        }
        // 0.15 after 0.1 is not a gap.
        let s = [0.0, 0.1, 0.2, 0.35].map(on_quadratic);
        assert!((interpolate(&s, 0.3).unwrap().w - on_quadratic(0.3).w).norm() < 1e-14);
    }

    #[test]
    fn times_outside_the_samples_are_errors() {
        let s = [sample(0.0, 1.0), sample(0.5, 2.0)];
        let range = |t| ImuError::OutOfRange {
            t,
            first: 0.0,
            last: 0.5,
        };
        assert_eq!(interpolate(&s, -1e-9), Err(range(-1e-9)));
        assert_eq!(interpolate(&s, 0.5 + 1e-9), Err(range(0.5 + 1e-9)));
        assert!(matches!(
            interpolate(&s, f64::NAN),
            Err(ImuError::OutOfRange { .. })
        ));
        assert_eq!(interpolate(&[], 0.0), Err(ImuError::NoSamples));
        assert_eq!(intervals(&s, 0.1, 0.6), Err(range(0.6)));
        assert_eq!(
            intervals(&s, 0.3, 0.2),
            Err(ImuError::InvalidInterval { t_a: 0.3, t_b: 0.2 })
        );
    }

    #[test]
    fn pieces_cut_at_inner_samples_with_ends_anywhere() {
        let s: Vec<_> = (0..5).map(|k| sample(0.1 * k as f64, k as f64)).collect();
        let (t1, t2, t3) = (s[1].t, s[2].t, s[3].t);
        assert_eq!(
            intervals(&s, 0.15, 0.35).unwrap(),
            vec![(0.15, t2), (t2, t3), (t3, 0.35)]
        );
        // Ends on sample times: no zero-length pieces.
        assert_eq!(intervals(&s, t1, t3).unwrap(), vec![(t1, t2), (t2, t3)]);
        assert_eq!(intervals(&s, 0.12, 0.18).unwrap(), vec![(0.12, 0.18)]);
        assert_eq!(intervals(&s, 0.2, 0.2).unwrap(), vec![]);
        // Each piece gets its sample interval's nodes: the sample before it, when there is one.
        let mut nodes = Vec::new();
        for_each_piece(&s, 0.05, 0.35, |model, _, _| {
            nodes.push(model.nodes().iter().map(|n| n.t).collect::<Vec<_>>());
        })
        .unwrap();
        let expected = [
            vec![0.0, t1],
            vec![0.0, t1, t2],
            vec![t1, t2, t3],
            vec![t2, t3, s[4].t],
        ];
        assert_eq!(nodes, expected);
    }

    #[test]
    fn unsorted_samples_inside_the_interval_or_just_before_are_errors() {
        let s = [
            sample(0.0, 0.0),
            sample(0.2, 0.0),
            sample(0.1, 0.0),
            sample(0.3, 0.0),
        ];
        assert!(matches!(
            intervals(&s, 0.0, 0.3),
            Err(ImuError::UnsortedSamples { .. })
        ));
        let twice = [
            sample(0.0, 0.0),
            sample(0.1, 1.0),
            sample(0.1, 2.0),
            sample(0.3, 0.0),
        ];
        assert_eq!(
            intervals(&twice, 0.0, 0.3),
            Err(ImuError::UnsortedSamples { index: 2 })
        );
        // The sample before the interval is checked too.
        let behind = [
            sample(0.1, 0.0),
            sample(0.26, 0.0),
            sample(0.25, 0.0),
            sample(0.3, 0.0),
        ];
        assert_eq!(
            interpolate(&behind, 0.27),
            Err(ImuError::UnsortedSamples { index: 2 })
        );
    }
}
