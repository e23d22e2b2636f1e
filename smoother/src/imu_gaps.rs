//! The IMU noise of a keyframe interval that crosses a gap left by missing, saturated or frozen
//! samples (screened out by `run_smoother`, `vicalib_shared::imu::ImuScreen`).
//!
//! Across a gap the preintegrated readings are the line through the samples around it, not
//! measurements, so the interval is integrated with the densities raised by the unmeasured motion
//! ([`ImuChecks::gap_noise`], the same model as the filter's): over a gap of length `T` the
//! preintegrated rotation and velocity covariances grow by `q_g^2 T^3 / 12` and `q_a^2 T^3 / 12`
//! (a Brownian bridge). The whole keyframe interval (one camera period) takes one raised density,
//! which spreads the gap's variance over the interval. A gap is a sample spacing above 1.5 times the
//! IMU's nominal one (`vicalib_shared::imu::is_gap`; `1 / imu.rate_hz`, `Smoother`'s `imu_period`).

use vicalib_shared::imu::{gaps_within, ImuChecks, ImuNoise, ImuSample};

/// Whether the samples between `t0` and `t1` leave a gap, a spacing above `1.5 period` (module docs;
/// `period` the nominal `1 / imu.rate_hz`).
pub(crate) fn crosses_gap(samples: &[ImuSample], period: f64, t0: f64, t1: f64) -> bool {
    gaps_within(samples, period, t0, t1).next().is_some()
}

/// The noise of the keyframe interval `[t0, t1]` (module docs).
pub(crate) fn interval_noise(
    samples: &[ImuSample],
    period: f64,
    (t0, t1): (f64, f64),
    noise: &ImuNoise,
    checks: &ImuChecks,
) -> ImuNoise {
    checks.gap_noise(noise, samples, period, (t0, t1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::geometry::Vec3;

    #[test]
    fn only_intervals_across_a_gap_get_the_raised_noise() {
        let mut samples: Vec<ImuSample> = (0..100)
            .map(|k| ImuSample {
                t: k as f64 * 0.01,
                w: Vec3::zeros(),
                a: Vec3::zeros(),
            })
            .collect();
        samples.drain(40..60);
        let noise = ImuNoise::default();
        let checks = ImuChecks::default();
        let p = 0.01;
        assert_eq!(
            interval_noise(&samples, p, (0.1, 0.3), &noise, &checks),
            noise
        );
        assert_eq!(
            interval_noise(&samples, p, (0.7, 0.9), &noise, &checks),
            noise
        );
        let raised = interval_noise(&samples, p, (0.35, 0.65), &noise, &checks);
        // The gap (0.39 s to 0.6 s) adds its bridge variance q^2 T^3 / 12, spread over the 0.3 s.
        let added = (raised.gyro_noise_density.powi(2) - noise.gyro_noise_density.powi(2)) * 0.3;
        let bridge = checks.gap_gyro_walk.powi(2) * 0.21f64.powi(3) / 12.0;
        assert!((added / bridge - 1.0).abs() < 1e-9, "{added} vs {bridge}");
        assert!(raised.gyro_noise_density > noise.gyro_noise_density);
        // A keyframe inside the gap sees it too.
        assert!(crosses_gap(&samples, p, 0.45, 0.5));
        // The period is the recording's: a buffer that starts across the gap still sees it.
        assert!(crosses_gap(&samples[39..], p, 0.45, 0.5));
    }

    /// The gap rule's period is the nominal `1 / imu.rate_hz`, not the recording's first spacing:
    /// with timestamp jitter a short first spacing would make ordinary spacings gaps (and frames
    /// inside them are not added as keyframes). Here the first spacing is 0.6 periods and the
    /// next ones 1.2: against the first spacing every one of them would be a gap.
    #[test]
    fn the_gap_period_is_the_nominal_one_whatever_the_first_spacing() {
        let mut data =
            crate::test_data::random_with_faults(vicalib_shared::sim::FaultConfig::default());
        let period = 1.0 / data.sensor.imu.rate_hz;
        let t0 = data.imu[0].t;
        data.imu[1].t = t0 + 0.6 * period;
        data.imu[2].t = t0 + 1.8 * period;
        let smoother = crate::Smoother::new(&data, &crate::SmootherConfig::default()).unwrap();
        assert_eq!(smoother.base.imu_period, period);
        assert!(!crosses_gap(
            &data.imu,
            smoother.base.imu_period,
            t0,
            data.imu[3].t
        ));
        assert!(
            crosses_gap(&data.imu, 0.6 * period, t0, data.imu[3].t),
            "the old reference"
        );
    }
}
