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

use super::{is_gap, ImuSample};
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
    /// Random-walk densities of the motion the IMU did not measure over a gap
    /// ([`ImuChecks::gap_noise`]): of the angular rate (rad/s^2/sqrt(Hz)) and of the specific force
    /// (m/s^3/sqrt(Hz)). Defaults 1 and 3: over 1 s a hand-held or vehicle-mounted sensor's rate
    /// changes by about 1 rad/s and its specific force by about 3 m/s^2 (1 sigma); the bridge over a
    /// 1 s gap then leaves 0.29 rad and 0.87 m/s (1 sigma), what the white model this replaces
    /// allowed there (0.3 rad, 1 m/s), and far less over short gaps.
    pub gap_gyro_walk: f64,
    pub gap_accel_walk: f64,
}

impl Default for ImuChecks {
    fn default() -> Self {
        Self {
            max_gap: 1.0,
            frozen_after: Some(0.05),
            gyro_range: None,
            accel_range: None,
            gap_gyro_walk: 1.0,
            gap_accel_walk: 3.0,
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
            ("imu_checks.gap_gyro_walk", Some(self.gap_gyro_walk)),
            ("imu_checks.gap_accel_walk", Some(self.gap_accel_walk)),
        ];
        for (key, value) in values {
            if let Some(v) = value.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("{key} must be a positive number, got {v}"));
            }
        }
        Ok(())
    }

    /// The white-noise densities to integrate `[t0, t1]` with, given the gaps of `samples` (sample
    /// intervals longer than 1.5 `period`, [`gaps_within`]) that overlap it; `noise` itself when there
    /// are none.
    ///
    /// Across a gap of length `T` the readings are the line through the samples around it
    /// (`interpolate`), not measurements. The true rate `w` differs from that line by the motion the
    /// IMU did not measure; for a rate with random-walk density `q_g` (`gap_gyro_walk`), pinned to the
    /// samples at both ends, the difference is a Brownian bridge `b(t)`, `E[b(s) b(t)] =
    /// q^2 (min(s, t) - s t / T)`, and the angle error it leaves, `int_0^T b`, has variance
    /// `q^2 int int (min(s, t) - s t / T) = q^2 (T^3 / 3 - T^3 / 4) = q^2 T^3 / 12`. The specific force
    /// likewise (`q_a`, `gap_accel_walk`): the velocity error has variance `q_a^2 T^3 / 12`, the
    /// position error `int_0^T (T - s) b(s) ds` has `q_a^2 T^5 / 45`, their covariance `q_a^2 T^4 / 24`.
    ///
    /// Both estimators integrate white densities (`kernel::white_noise_covariance`), so the bridge
    /// enters as the white density of the same angle and velocity variance over the gap,
    /// `sigma'^2 = sigma^2 + q^2 T^2 / 12`. The kernel holds the white noise constant over a sample
    /// interval (a gap is one), so over `T` it adds `q^2 T^3 / 12` to the angle and velocity
    /// variances and `q^2 T^4 / 24` to the velocity-position covariance, as the bridge does, and
    /// `q^2 T^5 / 48` to the position variance (the bridge's `T^5 / 45`, 6% less). A gap that
    /// `[t0, t1]` covers only in part contributes its share, so chained pieces of a gap add up to the
    /// whole, and an interval holding a gap and good samples spreads the gap's variance over its
    /// length: `sigma'^2 = sigma^2 + q^2 sum_gaps T^2 overlap / (12 (t1 - t0))`.
    pub fn gap_noise(
        &self,
        noise: &super::ImuNoise,
        samples: &[ImuSample],
        period: f64,
        (t0, t1): (f64, f64),
    ) -> super::ImuNoise {
        let moment: f64 = gaps_within(samples, period, t0, t1)
            .map(|(length, overlap)| length * length * overlap)
            .sum();
        if moment == 0.0 {
            return *noise;
        }
        let scale = moment / (12.0 * (t1 - t0));
        let add = |sigma: f64, q: f64| sigma.hypot(q * scale.sqrt());
        super::ImuNoise {
            gyro_noise_density: add(noise.gyro_noise_density, self.gap_gyro_walk),
            accel_noise_density: add(noise.accel_noise_density, self.gap_accel_walk),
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

/// The gaps of `samples` (sorted) that meet `[t0, t1]`: the sample intervals holding a point of it
/// that are gaps ([`is_gap`]) for the nominal sample period `period` (`1 / imu.rate_hz`), each as
/// its length and its overlap with `[t0, t1]` (zero when `[t0, t1]` is a point inside the gap).
pub fn gaps_within(
    samples: &[ImuSample],
    period: f64,
    t0: f64,
    t1: f64,
) -> impl Iterator<Item = (f64, f64)> + '_ {
    let from = samples.partition_point(|s| s.t <= t0).saturating_sub(1);
    let to = (samples.partition_point(|s| s.t < t1) + 1).min(samples.len());
    samples[from..to.max(from)]
        .windows(2)
        .map(|w| (w[0].t, w[1].t))
        .filter(move |(s0, s1)| is_gap(s1 - s0, period) && *s0 <= t1 && *s1 >= t0)
        .map(move |(s0, s1)| (s1 - s0, (s1.min(t1) - s0.max(t0)).max(0.0)))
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
    /// Gaps between kept samples ([`is_gap`] against the smallest spacing seen), and the longest (s).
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
    /// The smallest spacing seen between kept samples: the screen's estimate of the nominal period
    /// (it is not told `imu.rate_hz`), for counting gaps.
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
            if is_gap(gap, self.period) {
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
    use crate::imu::ImuNoise;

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

    /// Samples every `h` seconds on `[0, 2]` with the interval from 0.4 s to `0.4 + gap` removed.
    fn with_gap(h: f64, gap: f64) -> Vec<ImuSample> {
        let n = (2.0 / h).round() as usize;
        (0..=n)
            .map(|k| ImuSample {
                t: k as f64 * h,
                w: Vec3::zeros(),
                a: Vec3::zeros(),
            })
            .filter(|s| s.t <= 0.4 + 1e-9 || s.t >= 0.4 + gap - 1e-9)
            .collect()
    }

    #[test]
    fn gaps_within_gives_each_gap_with_its_overlap() {
        let s = with_gap(0.01, 0.2);
        let gaps = |t0, t1| gaps_within(&s, 0.01, t0, t1).collect::<Vec<_>>();
        let close = |got: Vec<(f64, f64)>, want: (f64, f64)| {
            assert_eq!(got.len(), 1, "{got:?}");
            assert!((got[0].0 - want.0).abs() < 1e-12 && (got[0].1 - want.1).abs() < 1e-12);
        };
        close(gaps(0.3, 0.7), (0.2, 0.2));
        close(gaps(0.45, 0.7), (0.2, 0.15));
        close(gaps(0.45, 0.5), (0.2, 0.05));
        // A point inside the gap meets it with no overlap.
        close(gaps(0.5, 0.5), (0.2, 0.0));
        assert!(gaps(0.0, 0.4).is_empty() && gaps(0.6, 0.9).is_empty());
    }

    #[test]
    fn the_gap_noise_adds_the_bridge_variance_and_its_pieces_add_up() {
        let noise = ImuNoise::default();
        let checks = ImuChecks::default();
        let (q_g, q_a) = (checks.gap_gyro_walk, checks.gap_accel_walk);
        for gap in [0.01, 0.2, 0.9] {
            let s = with_gap(0.0025, gap);
            let added = |(t0, t1): (f64, f64)| {
                let n = checks.gap_noise(&noise, &s, 0.0025, (t0, t1));
                let g =
                    (n.gyro_noise_density.powi(2) - noise.gyro_noise_density.powi(2)) * (t1 - t0);
                let a =
                    (n.accel_noise_density.powi(2) - noise.accel_noise_density.powi(2)) * (t1 - t0);
                assert_eq!(
                    (n.gyro_random_walk, n.accel_random_walk),
                    (noise.gyro_random_walk, noise.accel_random_walk)
                );
                (g, a)
            };
            // Over the gap: q^2 T^3 / 12.
            let (g, a) = added((0.4, 0.4 + gap));
            let bridge = gap.powi(3) / 12.0;
            assert!((g / (q_g * q_g * bridge) - 1.0).abs() < 1e-9, "{gap}: {g}");
            assert!((a / (q_a * q_a * bridge) - 1.0).abs() < 1e-9, "{gap}: {a}");
            // Spread over a longer interval, and split at any time: the same total.
            let (whole, _) = added((0.3, 0.5 + gap));
            let cut = 0.4 + 0.3 * gap;
            let (first, _) = added((0.3, cut));
            let (second, _) = added((cut, 0.5 + gap));
            assert!((whole / g - 1.0).abs() < 1e-9);
            assert!(((first + second) / g - 1.0).abs() < 1e-9);
        }
        // No gap: the noise itself.
        let s = with_gap(0.0025, 0.0025);
        assert_eq!(checks.gap_noise(&noise, &s, 0.0025, (0.1, 0.9)), noise);
    }

    /// Propagating across a gap (one sample interval, its noise held constant) adds the raised
    /// densities' covariance: at rest in free fall (no rotation, no specific force, zero biases)
    /// exactly `sigma'^2 T` (angle, velocity), `sigma'^2 T^2 / 2` (velocity-position) and
    /// `sigma'^2 T^3 / 4` (position), so the bridge's `q^2 T^3 / 12` and `q^2 T^4 / 24`, and the
    /// stated `q^2 T^5 / 48` for the position.
    #[test]
    fn propagation_across_a_gap_adds_the_bridge_covariance() {
        use crate::state::{index, ImuState};
        let noise = ImuNoise {
            gyro_random_walk: 0.0,
            accel_random_walk: 0.0,
            ..ImuNoise::default()
        };
        let checks = ImuChecks::default();
        let gap = 0.2;
        let s = with_gap(0.0025, gap);
        let span = (0.4, 0.4 + gap);
        let raised = checks.gap_noise(&noise, &s, 0.0025, span);
        // Free fall: the specific force is zero, so gravity does not couple the angle.
        let state = ImuState::at_rest(crate::geometry::Rot3::identity(), Vec3::zeros());
        let q = super::super::propagate(&state, &s, span.0, span.1, &raised)
            .unwrap()
            .q_d;
        let block = |r: usize, c: usize| q.fixed_view::<3, 3>(r, c).clone_owned();
        let (sg, sa) = (
            noise.gyro_noise_density.powi(2),
            noise.accel_noise_density.powi(2),
        );
        let (qg, qa) = (checks.gap_gyro_walk.powi(2), checks.gap_accel_walk.powi(2));
        let t = gap;
        let expected = [
            (index::THETA, index::THETA, sg * t + qg * t.powi(3) / 12.0),
            (index::V, index::V, sa * t + qa * t.powi(3) / 12.0),
            (index::V, index::P, sa * t * t / 2.0 + qa * t.powi(4) / 24.0),
            (
                index::P,
                index::P,
                sa * t.powi(3) / 4.0 + qa * t.powi(5) / 48.0,
            ),
        ];
        for (r, c, want) in expected {
            let got = block(r, c);
            let diff = (got - nalgebra::Matrix3::identity() * want).abs().max();
            assert!(diff < 1e-9 * want, "block ({r}, {c}): {got} vs {want}");
        }
    }

    /// Monte Carlo check of the bridge's moments: a rate of random-walk density `q` on a fine grid,
    /// minus the line through its ends, integrated once (angle, velocity) and twice (position) over
    /// `T`: variances `q^2 T^3 / 12` and `q^2 T^5 / 45`, covariance `q^2 T^4 / 24`.
    #[test]
    fn the_bridge_moments_match_a_monte_carlo_simulation() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (q, t, steps, runs) = (2.0, 0.5, 200, 20_000);
        let dt = t / steps as f64;
        let (mut vv, mut pp, mut vp) = (0.0, 0.0, 0.0);
        let mut walk = vec![0.0; steps + 1];
        for _ in 0..runs {
            for k in 1..=steps {
                let step: f64 = StandardNormal.sample(&mut rng);
                walk[k] = walk[k - 1] + q * dt.sqrt() * step;
            }
            let end = walk[steps];
            // Trapezoid rules for int b and int (T - s) b(s) ds, b = walk - line.
            let (mut v, mut p) = (0.0, 0.0);
            for k in 0..steps {
                let b = |k: usize| walk[k] - end * k as f64 / steps as f64;
                let (s0, s1) = (k as f64 * dt, (k + 1) as f64 * dt);
                v += 0.5 * (b(k) + b(k + 1)) * dt;
                p += 0.5 * ((t - s0) * b(k) + (t - s1) * b(k + 1)) * dt;
            }
            (vv, pp, vp) = (vv + v * v, pp + p * p, vp + v * p);
        }
        let n = runs as f64;
        let ratios = [
            vv / n / (q * q * t.powi(3) / 12.0),
            pp / n / (q * q * t.powi(5) / 45.0),
            vp / n / (q * q * t.powi(4) / 24.0),
        ];
        // 20000 runs: a variance to about 1% (1 sigma), so 4% is 4 sigma.
        for r in ratios {
            assert!((r - 1.0).abs() < 0.04, "{ratios:?}");
        }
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
