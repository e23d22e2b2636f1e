//! The one rule for what is an IMU gap: a sample interval longer than [`GAP_FACTOR`] sample
//! periods ([`is_gap`]). Every part that asks uses it: the dataset's gap warning
//! (`dataset::warnings`), the gap noise (`ImuChecks::gap_noise` through [`gaps_within`], the
//! filter's `propagate_across_gaps` and the smoother's `imu_gaps`), the filter's drop of a frame
//! inside a gap, the screen's gap count, and the interpolant's switch to the line over a gap
//! (`samples.rs`).
//!
//! [`gaps_within`]: super::gaps_within

/// A sample interval longer than this many periods is a gap ([`is_gap`]).
///
/// Why 1.5: one dropped sample leaves an interval of 2 periods, which must count (the gap noise's
/// Brownian bridge is derived for the line the interpolant takes over a gap, so whatever the
/// noise calls a gap the interpolant must read as a line, and the warning must name it), while
/// timestamp jitter of up to a quarter period either way (spacings of 0.5 to 1.5 periods) does not.
pub const GAP_FACTOR: f64 = 1.5;

/// Whether a sample interval of `interval` seconds is a gap: longer than [`GAP_FACTOR`] times
/// `period`.
///
/// `period` is the IMU's nominal sample period `1 / imu.rate_hz` wherever the caller knows it (the
/// dataset warning, the filter, the gap noise with the period its caller passes). Two callers do
/// not: the IMU screen takes the smallest spacing it has seen (its estimate of the nominal period,
/// for its count), and the interpolant, which reads a bare sample slice, takes the spacing just
/// before the interval. For the interpolant that reference is also the one its own reason needs:
/// the quadratic takes its curvature from the sample `h` before the interval, and across an
/// interval of length `T` it weighs that sample's noise by `T^2 / (6 h)`, so what matters is the
/// ratio `T / h`. On regular data the two references agree up to the jitter. A jitter of `j`
/// periods on each sample time makes spacings of `1 - 2 j` to `1 + 2 j` periods: against the
/// nominal period none is a gap up to `j = 0.25`, against the spacing before only up to `j = 0.1`
/// (`(1 + 2 j) / (1 - 2 j) <= 1.5`). Beyond that the interpolant reads the line over an interval the
/// other parts do not call a gap (one interval of linear readings, no added noise: harmless),
/// hence the test data's jitter of at most 0.1 period (`test_support::random_samples`).
pub fn is_gap(interval: f64, period: f64) -> bool {
    interval > GAP_FACTOR * period
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_dropped_sample_is_a_gap_and_a_quarter_period_of_jitter_is_not() {
        let period = 1.0 / 400.0;
        // Sample times as the simulator and a log write them: k / rate.
        let t = |k: u32| k as f64 / 400.0;
        assert!(is_gap(t(12) - t(10), period));
        assert!(!is_gap(t(11) - t(10), period));
        assert!(!is_gap(1.25 * period, period) && !is_gap(1.5 * period, period));
        assert!(is_gap(1.5001 * period, period));
        // A NaN interval is no gap (nothing to bridge is claimed).
        assert!(!is_gap(f64::NAN, period));
    }

    /// An interval of 1.8 periods (between the factor and one dropped sample) is a gap to every
    /// part: the interpolant reads the line over it, the gap noise and the screen count it, and the
    /// dataset warning names it. (Before the one rule the noise and the screen took 2 periods.)
    #[test]
    fn every_part_takes_the_same_interval_as_a_gap() {
        use crate::dataset::dataset_warnings;
        use crate::imu::{gaps_within, interpolate, screen_all, ImuChecks, ImuNoise};
        use crate::sim::{simulate, SimConfig};
        let config = SimConfig {
            duration: Some(0.5),
            ..SimConfig::default()
        };
        let mut data = simulate(&config).unwrap();
        let period = 1.0 / data.sensor.imu.rate_hz;
        let (before, moved) = (data.imu[40].t, &mut data.imu[41]);
        moved.t = before + 1.8 * period;
        data.imu.remove(42);
        let (start, end) = (data.imu[40], data.imu[41]);
        let mid = 0.5 * (start.t + end.t);
        let line = start.w.lerp(&end.w, 0.5);
        assert!((interpolate(&data.imu, mid).unwrap().w - line).norm() < 1e-12);
        let gaps: Vec<_> = gaps_within(&data.imu, period, start.t, end.t).collect();
        assert_eq!(gaps.len(), 1, "{gaps:?}");
        let noise = ImuNoise::default();
        let checks = ImuChecks::default();
        assert_ne!(
            checks.gap_noise(&noise, &data.imu, period, (start.t, end.t)),
            noise
        );
        assert_eq!(screen_all(&data.imu, checks).unwrap().1.gaps, 1);
        let warnings = dataset_warnings(std::path::Path::new("d"), &data);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        // The interval after it is 1.2 periods: no part takes it as a gap.
        let (next, after) = (data.imu[41], data.imu[42]);
        assert!(gaps_within(&data.imu, period, next.t, after.t)
            .next()
            .is_none());
    }
}
