//! Screening of IMU samples before an estimator uses them: saturated and frozen samples are dropped
//! (they are not measurements of the motion), gaps are measured, and a gap longer than the limit is
//! an error naming its times.
//!
//! - **Saturated**: a sample with a component at or beyond the configured range,
//!   `|w_i| >= gyro_range` or `|a_i| >= accel_range` (an IMU clips at its range, so a clipped
//!   reading sits at it), is dropped.
//! - **Frozen**: a real IMU's noise makes consecutive samples differ; a run of samples identical to
//!   the first of the run (`w` and `a` bit for bit) that lasts longer than `frozen_after` seconds is
//!   a frozen IMU repeating its last reading: its first sample is kept (a real reading), the repeats
//!   dropped. Shorter runs are kept whole. Repeats are held back until the run ends or reaches
//!   `frozen_after`, so at most `frozen_after` of samples wait; others pass at once.
//! - **Gaps**: what is left goes to the estimator, which integrates across a gap up to `max_gap`
//!   (the kernel's readings are interpolated over it); a longer gap is [`ImuGap`].
//!
//! Dropping leaves a gap in place of the bad stretch, so the estimator sees one kind of fault.

use super::ImuSample;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The IMU checks of an estimator (`imu_checks` of its configuration).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuChecks {
    /// Longest gap between kept samples (s) the estimator integrates across. Default 1 s.
    pub max_gap: f64,
    /// A run of identical samples longer than this (s) is a frozen IMU; `None`: not checked (for
    /// noise-free simulations, whose samples at rest are identical). Default 0.05 s.
    pub frozen_after: Option<f64>,
    /// Range of the gyroscope (rad/s, per axis); `None`: unknown, not checked. Default `None`.
    pub gyro_range: Option<f64>,
    /// Range of the accelerometer (m/s^2, per axis); `None`: not checked. Default `None`.
    pub accel_range: Option<f64>,
    /// Density of the unmeasured motion over a gap ([`ImuChecks::gap_noise`]): rad/s/sqrt(Hz)
    /// and m/s^2/sqrt(Hz). Defaults 0.3 and 1.0.
    pub gap_gyro_density: f64,
    pub gap_accel_density: f64,
}

impl Default for ImuChecks {
    fn default() -> Self {
        Self {
            max_gap: 1.0,
            frozen_after: Some(0.05),
            gyro_range: None,
            accel_range: None,
            gap_gyro_density: 0.3,
            gap_accel_density: 1.0,
        }
    }
}

impl ImuChecks {
    /// Checks the values: positive and finite where given.
    pub fn validate(&self) -> Result<(), String> {
        let values = [
            ("imu_checks.max_gap", Some(self.max_gap)),
            ("imu_checks.frozen_after", self.frozen_after),
            ("imu_checks.gyro_range", self.gyro_range),
            ("imu_checks.accel_range", self.accel_range),
            ("imu_checks.gap_gyro_density", Some(self.gap_gyro_density)),
            ("imu_checks.gap_accel_density", Some(self.gap_accel_density)),
        ];
        for (key, value) in values {
            if let Some(v) = value.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("{key} must be a positive number, got {v}"));
            }
        }
        Ok(())
    }

    /// The noise to integrate a gap with. Across a gap the readings are the interpolant of the
    /// samples around it, not measurements: the true rate and specific force differ from it by the
    /// unmeasured motion, modelled as white noise of densities `q_g`, `q_a` (the `gap_*` settings)
    /// added to the sensor's, `sigma'^2 = sigma^2 + q^2`. Over a gap of length `T` the kernel's
    /// continuous-model noise then grows the angle covariance by `(sigma_g^2 + q_g^2) T`, the
    /// velocity's by `(sigma_a^2 + q_a^2) T` and the position's by `(sigma_a^2 + q_a^2) T^3 / 3`;
    /// the defaults allow 0.3 rad and 1 m/s of unmodelled motion over a 1 s gap (1 sigma).
    pub fn gap_noise(&self, noise: &super::ImuNoise) -> super::ImuNoise {
        let add = |sigma: f64, q: f64| sigma.hypot(q);
        super::ImuNoise {
            gyro_noise_density: add(noise.gyro_noise_density, self.gap_gyro_density),
            accel_noise_density: add(noise.accel_noise_density, self.gap_accel_density),
            ..*noise
        }
    }

    fn saturated(&self, s: &ImuSample) -> bool {
        let beyond = |range: Option<f64>, v: &crate::geometry::Vec3| {
            range.is_some_and(|r| v.iter().any(|x| x.abs() >= r))
        };
        beyond(self.gyro_range, &s.w) || beyond(self.accel_range, &s.a)
    }
}

/// A gap between kept IMU samples longer than [`ImuChecks::max_gap`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuGap {
    /// The last sample before the gap and the first after it (s, IMU time).
    pub from: f64,
    pub to: f64,
    pub max_gap: f64,
}

impl fmt::Display for ImuGap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "no usable IMU sample from {} s to {} s ({:.3} s, longer than the {} s the estimator bridges)",
            self.from,
            self.to,
            self.to - self.from,
            self.max_gap
        )
    }
}

impl std::error::Error for ImuGap {}

/// What the screen dropped and bridged.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ScreenReport {
    pub saturated: usize,
    pub frozen: usize,
    /// Gaps between kept samples longer than twice the typical spacing, and the longest (s).
    pub gaps: usize,
    pub longest_gap: f64,
}

/// The streaming screen (module docs): push samples in time order, take the kept ones.
#[derive(Clone, Debug)]
pub struct ImuScreen {
    checks: ImuChecks,
    /// The first sample of the current run of identical samples (already kept).
    run_first: Option<ImuSample>,
    /// Its repeats held back while the run is shorter than `frozen_after`.
    held: Vec<ImuSample>,
    /// Whether the current run is frozen (its repeats are dropped).
    frozen: bool,
    last_kept: Option<f64>,
    /// The smallest spacing seen between kept samples (the nominal period, for counting gaps).
    period: f64,
    report: ScreenReport,
}

impl ImuScreen {
    pub fn new(checks: ImuChecks) -> Self {
        Self {
            checks,
            run_first: None,
            held: Vec::new(),
            frozen: false,
            last_kept: None,
            period: f64::INFINITY,
            report: ScreenReport::default(),
        }
    }

    pub fn report(&self) -> &ScreenReport {
        &self.report
    }

    /// Screens `sample`, appending the samples it releases to `out` (in order).
    pub fn push(&mut self, sample: ImuSample, out: &mut Vec<ImuSample>) -> Result<(), ImuGap> {
        if self.checks.saturated(&sample) {
            self.report.saturated += 1;
            return Ok(());
        }
        let repeat = self
            .run_first
            .is_some_and(|f| f.w == sample.w && f.a == sample.a);
        if let (true, Some(after), Some(first)) = (repeat, self.checks.frozen_after, self.run_first)
        {
            if self.frozen || sample.t - first.t > after {
                self.report.frozen += self.held.len() + 1;
                self.held.clear();
                self.frozen = true;
            } else {
                self.held.push(sample);
            }
            return Ok(());
        }
        for held in std::mem::take(&mut self.held) {
            self.keep(held, out)?;
        }
        self.frozen = false;
        self.run_first = Some(sample);
        self.keep(sample, out)
    }

    /// Releases the samples still held (end of the data).
    pub fn finish(&mut self, out: &mut Vec<ImuSample>) -> Result<(), ImuGap> {
        for held in std::mem::take(&mut self.held) {
            self.keep(held, out)?;
        }
        Ok(())
    }

    fn keep(&mut self, sample: ImuSample, out: &mut Vec<ImuSample>) -> Result<(), ImuGap> {
        if let Some(last) = self.last_kept {
            let gap = sample.t - last;
            if gap > self.checks.max_gap {
                return Err(ImuGap {
                    from: last,
                    to: sample.t,
                    max_gap: self.checks.max_gap,
                });
            }
            if gap > 2.0 * self.period {
                self.report.gaps += 1;
                self.report.longest_gap = self.report.longest_gap.max(gap);
            }
            self.period = self.period.min(gap);
        }
        self.last_kept = Some(sample.t);
        out.push(sample);
        Ok(())
    }
}

/// Screens a whole recording: the kept samples and the report.
pub fn screen_all(
    samples: &[ImuSample],
    checks: ImuChecks,
) -> Result<(Vec<ImuSample>, ScreenReport), ImuGap> {
    let mut screen = ImuScreen::new(checks);
    let mut out = Vec::with_capacity(samples.len());
    for s in samples {
        screen.push(*s, &mut out)?;
    }
    screen.finish(&mut out)?;
    Ok((out, screen.report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    fn samples(n: usize) -> Vec<ImuSample> {
        (0..n)
            .map(|k| ImuSample {
                t: k as f64 * 0.01,
                w: Vec3::new(k as f64 * 1e-3, 0.2, 0.0),
                a: Vec3::new(0.0, 0.0, 9.8 + k as f64 * 1e-3),
            })
            .collect()
    }

    #[test]
    fn clean_samples_pass_unchanged() {
        let s = samples(300);
        let (kept, report) = screen_all(&s, ImuChecks::default()).unwrap();
        assert_eq!(kept, s);
        assert_eq!(report, ScreenReport::default());
    }

    #[test]
    fn saturated_samples_are_dropped_and_leave_a_gap() {
        let mut s = samples(300);
        for x in &mut s[100..150] {
            x.w.x = 0.5;
        }
        let checks = ImuChecks {
            gyro_range: Some(0.5),
            ..ImuChecks::default()
        };
        let (kept, report) = screen_all(&s, checks).unwrap();
        assert_eq!(report.saturated, 50);
        assert_eq!(kept.len(), 250);
        assert_eq!(report.gaps, 1);
        assert!((report.longest_gap - 0.51).abs() < 1e-9);
        // Without a range nothing is dropped.
        assert_eq!(screen_all(&s, ImuChecks::default()).unwrap().0.len(), 300);
    }

    #[test]
    fn frozen_runs_longer_than_the_threshold_keep_only_their_first_sample() {
        let mut s = samples(300);
        for k in 101..131 {
            (s[k].w, s[k].a) = (s[100].w, s[100].a);
        }
        // A short repeat (2 samples, 0.01 s) is kept.
        (s[201].w, s[201].a) = (s[200].w, s[200].a);
        let (kept, report) = screen_all(&s, ImuChecks::default()).unwrap();
        assert_eq!(report.frozen, 30);
        assert_eq!(kept.len(), 270);
        assert!(kept.iter().any(|k| k.t == s[100].t) && kept.iter().any(|k| k.t == s[201].t));
        let off = ImuChecks {
            frozen_after: None,
            ..ImuChecks::default()
        };
        assert_eq!(screen_all(&s, off).unwrap().0.len(), 300);
    }

    #[test]
    fn a_gap_beyond_the_limit_is_an_error_naming_its_times() {
        let mut s = samples(300);
        s.drain(100..220);
        let err = screen_all(&s, ImuChecks::default()).unwrap_err();
        assert_eq!((err.from, err.to), (s[99].t, s[100].t));
        assert!(err.to_string().contains("from 0.99 s to 2.2 s"), "{err}");
        let lenient = ImuChecks {
            max_gap: 1.5,
            ..ImuChecks::default()
        };
        let (_, report) = screen_all(&s, lenient).unwrap();
        assert_eq!(report.gaps, 1);
    }
}
