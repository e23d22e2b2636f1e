//! Reading a sorted IMU sample slice at arbitrary times: linear interpolation between samples and
//! the cutting of an interval into sub-intervals (rules in the [module docs](super)).

use super::{ImuError, ImuSample};
use std::cmp::Ordering;

/// The sample at time `t`, linearly interpolated between the two samples around it (the sample itself
/// when `t` is a sample time).
///
/// `samples` must be sorted by time; `t` must lie within `[samples[0].t, samples[last].t]`.
pub fn interpolate(samples: &[ImuSample], t: f64) -> Result<ImuSample, ImuError> {
    let (first, last) = match (samples.first(), samples.last()) {
        (Some(f), Some(l)) => (f.t, l.t),
        _ => return Err(ImuError::NoSamples),
    };
    let out_of_range = ImuError::OutOfRange { t, first, last };
    // Number of samples at or before t (false for every sample when t is NaN).
    let after = samples.partition_point(|s| s.t <= t);
    if after == 0 {
        return Err(out_of_range);
    }
    let before = &samples[after - 1];
    if before.t == t {
        return Ok(*before);
    }
    let Some(next) = samples.get(after) else {
        return Err(out_of_range);
    };
    if !is_later(next, before) {
        return Err(ImuError::UnsortedSamples { index: after });
    }
    let lambda = (t - before.t) / (next.t - before.t);
    Ok(ImuSample {
        t,
        w: before.w.lerp(&next.w, lambda),
        a: before.a.lerp(&next.a, lambda),
    })
}

/// Calls `f(start, end)` for each consecutive sub-interval of `[t_a, t_b]`, in time order: from the
/// sample interpolated at `t_a`, through every sample strictly inside, to the sample interpolated at
/// `t_b`. No call when `t_a == t_b`. Every sub-interval has a positive length.
pub(crate) fn for_each_interval(
    samples: &[ImuSample],
    t_a: f64,
    t_b: f64,
    mut f: impl FnMut(&ImuSample, &ImuSample),
) -> Result<(), ImuError> {
    if !(t_a.is_finite() && t_b.is_finite() && t_a <= t_b) {
        return Err(ImuError::InvalidInterval { t_a, t_b });
    }
    let start = interpolate(samples, t_a)?;
    let end = interpolate(samples, t_b)?;
    let first_inside = samples.partition_point(|s| s.t <= t_a);
    let mut previous = start;
    for (offset, sample) in samples[first_inside..].iter().enumerate() {
        if sample.t >= t_b {
            break;
        }
        if !is_later(sample, &previous) {
            return Err(ImuError::UnsortedSamples {
                index: first_inside + offset,
            });
        }
        f(&previous, sample);
        previous = *sample;
    }
    if t_b > previous.t {
        f(&previous, &end);
    }
    Ok(())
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
        for_each_interval(samples, t_a, t_b, |s0, s1| out.push((s0.t, s1.t)))?;
        Ok(out)
    }

    #[test]
    fn interpolation_is_linear_and_exact_at_sample_times() {
        let s = [sample(0.0, 1.0), sample(0.5, 2.0), sample(1.0, 4.0)];
        let mid = interpolate(&s, 0.75).unwrap();
        assert_eq!(mid.t, 0.75);
        assert!((mid.w - Vec3::new(3.0, 6.0, -3.0)).norm() < 1e-15);
        assert!((mid.a - Vec3::new(1.0, 3.0, 9.0)).norm() < 1e-15);
        assert_eq!(interpolate(&s, 0.5).unwrap(), s[1]);
        assert_eq!(interpolate(&s, 1.0).unwrap(), s[2]);
        assert_eq!(interpolate(&s, 0.0).unwrap(), s[0]);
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
    fn intervals_cut_at_inner_samples_with_interpolated_ends() {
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
    }

    #[test]
    fn unsorted_samples_inside_the_interval_are_errors() {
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
    }
}
