//! Sampling on the integer-nanosecond grid, so that every simulated time is a whole number of
//! nanoseconds and the dataset files (integer ns) hold it exactly.

use crate::dataset::ns_to_seconds;

/// A sampling period in whole nanoseconds: sample `k` is at `k * ns` nanoseconds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Period {
    ns: i64,
}

impl Period {
    /// The period nearest to `1 / rate_hz` in whole nanoseconds, at least 1 ns (so a rate is exact
    /// when it divides 1e9, e.g. 400 Hz is 2.5 ms; 30 Hz becomes 33 333 333 ns).
    pub(super) fn from_rate(rate_hz: f64) -> Self {
        Self {
            ns: ((1e9 / rate_hz).round() as i64).max(1),
        }
    }

    /// The period in seconds.
    pub(super) fn seconds(self) -> f64 {
        ns_to_seconds(self.ns)
    }

    /// The grid times (ns), increasing, whose value in seconds lies in `[from, to]`.
    pub(super) fn ticks(self, from: f64, to: f64) -> impl Iterator<Item = i64> {
        let step = self.ns as f64;
        // One tick of margin on each side; the filter decides on the exact seconds value.
        let first = (from * 1e9 / step).floor() as i64 - 1;
        let last = (to * 1e9 / step).ceil() as i64 + 1;
        (first..=last)
            .map(move |k| k * self.ns)
            .filter(move |&ns| (from..=to).contains(&ns_to_seconds(ns)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_whole_periods_inside_the_closed_interval() {
        let imu = Period::from_rate(400.0);
        assert_eq!(imu.seconds(), 0.0025);
        let ticks: Vec<i64> = imu.ticks(0.0, 1.0).collect();
        assert_eq!(ticks.len(), 401);
        assert_eq!((ticks[0], ticks[400]), (0, 1_000_000_000));
        assert!(ticks.windows(2).all(|w| w[1] - w[0] == 2_500_000));
        let camera: Vec<i64> = Period::from_rate(10.0).ticks(0.04, 0.5 + 0.04).collect();
        assert_eq!(
            camera,
            [
                100_000_000,
                200_000_000,
                300_000_000,
                400_000_000,
                500_000_000
            ]
        );
        let negative: Vec<i64> = Period::from_rate(10.0).ticks(-0.25, 0.0).collect();
        assert_eq!(negative, [-200_000_000, -100_000_000, 0]);
        assert_eq!(Period::from_rate(30.0).ns, 33_333_333);
    }
}
