//! The one place where times change representation: seconds (`f64`, in memory) and integer
//! nanoseconds (`i64`, in files).
//!
//! `seconds_to_ns(ns_to_seconds(n)) == Some(n)` for `|n| < 2^51` ns (about 26 days): `n / 1e9` is
//! correctly rounded, so multiplying back errs by less than half a nanosecond.

/// Nanoseconds per second.
const NS_PER_S: f64 = 1e9;

/// The time `t` (s) rounded to the nearest integer nanosecond; `None` when `t` is not finite or
/// beyond the `i64` range (about ±292 years).
pub fn seconds_to_ns(t: f64) -> Option<i64> {
    let ns = (t * NS_PER_S).round();
    // -2^63 and 2^63 are exact in f64; the cast is exact inside [-2^63, 2^63).
    let in_range = ns >= i64::MIN as f64 && ns < i64::MAX as f64;
    in_range.then_some(ns as i64)
}

/// The time in seconds of `ns` nanoseconds (correctly rounded for `|ns| <= 2^53`).
pub fn ns_to_seconds(ns: i64) -> f64 {
    ns as f64 / NS_PER_S
}

/// `ns` written as exact decimal seconds with nine fractional digits (`-0.000000001` for -1 ns), the
/// time format of TUM trajectory files.
pub(super) fn decimal_seconds(ns: i64) -> String {
    let sign = if ns < 0 { "-" } else { "" };
    let magnitude = ns.unsigned_abs();
    format!(
        "{sign}{}.{:09}",
        magnitude / 1_000_000_000,
        magnitude % 1_000_000_000
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn rounds_to_the_nearest_nanosecond_and_rejects_the_unrepresentable() {
        assert_eq!(seconds_to_ns(1.4e-9), Some(1));
        assert_eq!(seconds_to_ns(1.6e-9), Some(2));
        assert_eq!(seconds_to_ns(-1.6e-9), Some(-2));
        assert_eq!(seconds_to_ns(0.1), Some(100_000_000));
        assert_eq!(seconds_to_ns(f64::NAN), None);
        assert_eq!(seconds_to_ns(f64::INFINITY), None);
        assert_eq!(seconds_to_ns(1e10), None);
        assert_eq!(seconds_to_ns(-9.3e9), None);
    }

    #[test]
    fn decimal_seconds_are_exact() {
        assert_eq!(decimal_seconds(0), "0.000000000");
        assert_eq!(decimal_seconds(-1), "-0.000000001");
        assert_eq!(decimal_seconds(12_345_678_901), "12.345678901");
        assert_eq!(decimal_seconds(i64::MIN), "-9223372036.854775808");
    }

    proptest! {
        #[test]
        fn nanoseconds_survive_the_trip_through_seconds(ns in -(1i64 << 51)..(1i64 << 51)) {
            prop_assert_eq!(seconds_to_ns(ns_to_seconds(ns)), Some(ns));
        }
    }
}
