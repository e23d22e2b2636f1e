//! Sensor faults laid onto a simulated dataset (`[faults]` of the configuration; all off by
//! default), to test how the estimators cope with messy data:
//!
//! ```toml
//! [faults]
//! imu_dropouts = [{ start = 10.0, length = 0.5 }]       # IMU samples removed
//! imu_frozen = [{ start = 20.0, length = 0.2 }]         # the last sample before repeated
//! imu_saturation = { start = 5.0, length = 1.0, gyro_range = 0.5, accel_range = 12.0 }
//! frame_drop_fraction = 0.2                             # each frame dropped with this probability
//! frame_drop_bursts = [{ start = 15.0, length = 1.0 }]  # every frame in the interval dropped
//! outlier_bursts = [{ start = 12.0, length = 5.0, fraction = 0.1 }]
//! initial_calibration_offset_sigma = 10.0              # the initial guess k sigma off the truth
//! ```
//!
//! Every interval is `[start, start + length)` in seconds after the first IMU sample (IMU time for
//! the IMU faults, the frame's IMU time `stamp - t_d` for the frame faults). The faults are applied
//! after the clean simulation, drawing from their own random stream, so a fault changes nothing
//! else and the same seed gives the same faulty data:
//!
//! - a *dropout* removes the IMU samples (the ground truth stays complete);
//! - a *frozen* IMU repeats the last sample before the interval (`w`, `a`) at every sample in it;
//! - a *saturated* IMU clips every component of `w` to `[-gyro_range, gyro_range]` and of `a` to
//!   `[-accel_range, accel_range]` inside the interval;
//! - dropped frames are removed (tracks keep their ids across them);
//! - an outlier burst picks each track (feature id) with probability `fraction`, and replaces the
//!   pixel of every observation of a picked track inside the interval by a uniform random pixel of
//!   the image: gross outlier tracks;
//! - the wrong initial calibration moves the initial guess to the truth offset by `k` sigmas of its
//!   prior on every component, signs alternating: `theta = k sigma_theta (1, -1, 1)` (rotation
//!   `R_CI_guess = Exp(theta) R_CI`), `p = p_CI + k sigma_p (1, -1, 1)`, `t_d + k sigma_t_d`; its
//!   Mahalanobis distance is `k sqrt(7)`. The sigmas stay as given (the prior claims to be good).

use super::noise::{stream, Stream};
use super::SimError;
use crate::dataset::{CalibrationPrior, Dataset};
use crate::geometry::{exp_so3, Vec3};
use crate::imu::ImuSample;
use crate::state::Calibration;
use nalgebra::Vector2;
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// The faults of a simulation (`[faults]`); [`Default`] has none.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultConfig {
    /// Intervals without IMU samples.
    pub imu_dropouts: Vec<Interval>,
    /// Intervals over which the IMU repeats its last sample.
    pub imu_frozen: Vec<Interval>,
    /// An interval over which the IMU saturates.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub imu_saturation: Option<Saturation>,
    /// Probability that any one frame is dropped, in `[0, 1)`.
    pub frame_drop_fraction: f64,
    /// Intervals without frames.
    pub frame_drop_bursts: Vec<Interval>,
    /// Intervals with gross outlier tracks.
    pub outlier_bursts: Vec<OutlierBurst>,
    /// `k`: the initial calibration guess is the truth offset by `k` prior sigmas (0: as given).
    pub initial_calibration_offset_sigma: f64,
}

/// `[start, start + length)`, seconds after the first IMU sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interval {
    pub start: f64,
    pub length: f64,
}

/// A saturated IMU: components clipped to `+-gyro_range` (rad/s) and `+-accel_range` (m/s^2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Saturation {
    pub start: f64,
    pub length: f64,
    pub gyro_range: f64,
    pub accel_range: f64,
}

impl Saturation {
    /// Clipping from `start` for `length` s at each sensor's range that one in `one_in` of the
    /// absolute reading components of `imu` reach or pass (`one_in = 500`: the 99.8th percentile);
    /// `None` without readings or with `one_in` zero.
    pub fn exceeded_by(
        imu: &[ImuSample],
        one_in: usize,
        (start, length): (f64, f64),
    ) -> Option<Self> {
        let range = |f: fn(&ImuSample) -> [f64; 3]| {
            let mut v: Vec<f64> = imu.iter().flat_map(f).map(f64::abs).collect();
            v.sort_by(f64::total_cmp);
            v.get(v.len().checked_sub(v.len().checked_div(one_in)?.max(1))?)
                .copied()
        };
        Some(Self {
            start,
            length,
            gyro_range: range(|s| s.w.into())?,
            accel_range: range(|s| s.a.into())?,
        })
    }
}

/// A fraction of the tracks turned into gross outliers over an interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutlierBurst {
    pub start: f64,
    pub length: f64,
    /// Probability that a track is an outlier, in `[0, 1]`.
    pub fraction: f64,
}

impl Interval {
    fn contains(&self, t: f64) -> bool {
        (self.start..self.start + self.length).contains(&t)
    }
}

impl FaultConfig {
    /// Whether any fault is configured.
    pub fn any(&self) -> bool {
        *self != Self::default()
    }

    /// Checks the settings; keys are named as in the TOML file.
    pub fn validate(&self) -> Result<(), SimError> {
        let interval = |key: &str, start: f64, length: f64| {
            let ok = start.is_finite() && start >= 0.0 && length.is_finite() && length > 0.0;
            setting(
                key,
                ok,
                "start >= 0 and length > 0 (s)",
                format!("start = {start}, length = {length}"),
            )
        };
        let lists = [
            ("faults.imu_dropouts", &self.imu_dropouts),
            ("faults.imu_frozen", &self.imu_frozen),
            ("faults.frame_drop_bursts", &self.frame_drop_bursts),
        ];
        for (key, list) in lists {
            for i in list {
                interval(key, i.start, i.length)?;
            }
        }
        if let Some(s) = &self.imu_saturation {
            interval("faults.imu_saturation", s.start, s.length)?;
            let ok = [s.gyro_range, s.accel_range]
                .iter()
                .all(|r| r.is_finite() && *r > 0.0);
            let found = format!("{} and {}", s.gyro_range, s.accel_range);
            setting("faults.imu_saturation", ok, "ranges above zero", found)?;
        }
        for b in &self.outlier_bursts {
            interval("faults.outlier_bursts", b.start, b.length)?;
            let ok = (0.0..=1.0).contains(&b.fraction);
            setting(
                "faults.outlier_bursts.fraction",
                ok,
                "in [0, 1]",
                b.fraction,
            )?;
        }
        let f = self.frame_drop_fraction;
        setting(
            "faults.frame_drop_fraction",
            (0.0..1.0).contains(&f),
            "in [0, 1)",
            f,
        )?;
        let k = self.initial_calibration_offset_sigma;
        setting(
            "faults.initial_calibration_offset_sigma",
            k.is_finite() && k >= 0.0,
            "a finite number at least zero",
            k,
        )
    }

    /// Lays the faults onto the clean `dataset` simulated with `seed` and true calibration `truth`
    /// (the module's rules).
    pub fn apply(&self, dataset: &mut Dataset, truth: &Calibration, seed: u64) {
        let Some(t0) = dataset.imu.first().map(|s| s.t) else {
            return;
        };
        let rng = &mut stream(seed, Stream::Faults);
        self.apply_imu(dataset, t0);
        let t_d = truth.t_d;
        let keep = |rng: &mut rand_chacha::ChaCha8Rng, stamp: f64| {
            let t = stamp - t_d - t0;
            let dropped = self.frame_drop_bursts.iter().any(|i| i.contains(t))
                || (self.frame_drop_fraction > 0.0
                    && rng.random_range(0.0..1.0) < self.frame_drop_fraction);
            !dropped
        };
        dataset.frames.retain(|frame| keep(rng, frame.stamp));
        let camera = dataset.sensor.camera.model;
        let (width, height) = (f64::from(camera.width), f64::from(camera.height));
        for burst in &self.outlier_bursts {
            let interval = Interval {
                start: burst.start,
                length: burst.length,
            };
            // One draw per track, in the order tracks first appear in the burst.
            let mut picked = std::collections::BTreeMap::new();
            for frame in &mut dataset.frames {
                if !interval.contains(frame.stamp - t_d - t0) {
                    continue;
                }
                for obs in &mut frame.observations {
                    let outlier = *picked
                        .entry(obs.id)
                        .or_insert_with(|| rng.random_range(0.0..1.0) < burst.fraction);
                    if outlier {
                        obs.uv = Vector2::new(
                            rng.random_range(0.0..width),
                            rng.random_range(0.0..height),
                        );
                    }
                }
            }
        }
        let k = self.initial_calibration_offset_sigma;
        if k > 0.0 {
            let prior = &mut dataset.sensor.calibration_initial;
            prior.guess = offset_guess(truth, prior, k);
        }
    }

    /// Dropouts, frozen stretches and saturation of the IMU samples (`t0`: the first sample).
    fn apply_imu(&self, dataset: &mut Dataset, t0: f64) {
        for interval in &self.imu_frozen {
            let mut held = None;
            for sample in &mut dataset.imu {
                if interval.contains(sample.t - t0) {
                    let (w, a) = *held.get_or_insert((sample.w, sample.a));
                    (sample.w, sample.a) = (w, a);
                } else if sample.t - t0 < interval.start {
                    held = Some((sample.w, sample.a));
                }
            }
        }
        if let Some(s) = &self.imu_saturation {
            let interval = Interval {
                start: s.start,
                length: s.length,
            };
            let clip = |v: &Vec3, range: f64| v.map(|x| x.clamp(-range, range));
            for sample in &mut dataset.imu {
                if interval.contains(sample.t - t0) {
                    sample.w = clip(&sample.w, s.gyro_range);
                    sample.a = clip(&sample.a, s.accel_range);
                }
            }
        }
        dataset
            .imu
            .retain(|s| !self.imu_dropouts.iter().any(|i| i.contains(s.t - t0)));
    }
}

/// The truth offset by `k` sigmas of `prior` on every component, signs alternating (module docs).
fn offset_guess(truth: &Calibration, prior: &CalibrationPrior, k: f64) -> Calibration {
    let signs = Vec3::new(1.0, -1.0, 1.0);
    Calibration {
        r_ci: exp_so3(&(signs * (k * prior.sigma_theta))) * truth.r_ci,
        p_ci: truth.p_ci + signs * (k * prior.sigma_p),
        t_d: truth.t_d + k * prior.sigma_t_d,
    }
}

fn setting(key: &str, ok: bool, expected: &str, found: impl ToString) -> Result<(), SimError> {
    if ok {
        return Ok(());
    }
    Err(SimError::Setting {
        key: key.to_owned(),
        expected: expected.to_owned(),
        found: found.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{simulate, SimConfig};

    #[test]
    fn the_saturation_range_is_reached_by_one_reading_component_in_n() {
        // Components 1, 1, 1, 2, 2, 2, ..., 500 (gyro) and twice that (accelerometer): one in
        // 500 of the 1500 is the top 3, all at 500.
        let imu: Vec<ImuSample> = (1..=500)
            .map(|k| ImuSample {
                t: k as f64,
                w: Vec3::repeat(k as f64),
                a: Vec3::new(-2.0, 2.0, 2.0) * k as f64,
            })
            .collect();
        let s = Saturation::exceeded_by(&imu, 500, (1.0, 2.0)).unwrap();
        assert_eq!(
            (s.gyro_range, s.accel_range, s.start, s.length),
            (500.0, 1000.0, 1.0, 2.0)
        );
        let s = Saturation::exceeded_by(&imu, 5, (1.0, 2.0)).unwrap();
        assert_eq!((s.gyro_range, s.accel_range), (401.0, 802.0));
        assert_eq!(Saturation::exceeded_by(&[], 500, (1.0, 2.0)), None);
        assert_eq!(Saturation::exceeded_by(&imu, 0, (1.0, 2.0)), None);
    }

    fn config(faults: FaultConfig) -> SimConfig {
        SimConfig {
            duration: Some(6.0),
            faults,
            ..SimConfig::default()
        }
    }

    #[test]
    fn no_faults_leave_the_simulation_unchanged_and_faults_are_deterministic() {
        let clean = simulate(&config(FaultConfig::default())).unwrap();
        let mut again = clean.clone();
        FaultConfig::default().apply(&mut again, &SimConfig::default().calibration_truth, 0);
        assert_eq!(again, clean);
        let faults = FaultConfig {
            frame_drop_fraction: 0.3,
            outlier_bursts: vec![OutlierBurst {
                start: 1.0,
                length: 3.0,
                fraction: 0.1,
            }],
            ..FaultConfig::default()
        };
        let a = simulate(&config(faults.clone())).unwrap();
        assert_eq!(a, simulate(&config(faults)).unwrap());
        assert_ne!(a, clean);
        assert_eq!(a.imu, clean.imu);
    }

    #[test]
    fn imu_faults_remove_repeat_and_clip_samples_inside_their_intervals_only() {
        let clean = simulate(&config(FaultConfig::default())).unwrap();
        let t0 = clean.imu[0].t;
        let faults = FaultConfig {
            imu_dropouts: vec![Interval {
                start: 1.0,
                length: 0.5,
            }],
            imu_frozen: vec![Interval {
                start: 2.0,
                length: 0.25,
            }],
            imu_saturation: Some(Saturation {
                start: 3.0,
                length: 1.0,
                gyro_range: 0.1,
                accel_range: 9.0,
            }),
            ..FaultConfig::default()
        };
        let faulty = simulate(&config(faults)).unwrap();
        // 0.5 s at 400 Hz removed.
        assert_eq!(clean.imu.len() - faulty.imu.len(), 200);
        assert_eq!(faulty.groundtruth, clean.groundtruth);
        let gap = faulty.imu.windows(2).map(|w| w[1].t - w[0].t);
        let longest = gap.fold(0.0, f64::max);
        assert!((longest - 0.5025).abs() < 1e-6, "longest gap {longest}");
        let held = clean.imu.iter().rfind(|s| s.t - t0 < 2.0).unwrap();
        let mut frozen = 0;
        for (s, c) in faulty.imu.iter().zip(clean.imu.iter().filter(|c| {
            let dt = c.t - t0;
            !(1.0..1.5).contains(&dt)
        })) {
            assert_eq!(s.t, c.t);
            let dt = s.t - t0;
            if (2.0..2.25).contains(&dt) {
                frozen += 1;
                assert_eq!((s.w, s.a), (held.w, held.a));
            } else if (3.0..4.0).contains(&dt) {
                assert!(s.w.amax() <= 0.1 && s.a.amax() <= 9.0);
                assert_eq!(s.w, c.w.map(|x| x.clamp(-0.1, 0.1)));
            } else {
                assert_eq!((s.w, s.a), (c.w, c.a));
            }
        }
        assert_eq!(frozen, 100);
    }

    #[test]
    fn frame_faults_drop_frames_and_replace_a_fraction_of_tracks() {
        let clean = simulate(&config(FaultConfig::default())).unwrap();
        let faults = FaultConfig {
            frame_drop_bursts: vec![Interval {
                start: 1.0,
                length: 1.0,
            }],
            outlier_bursts: vec![OutlierBurst {
                start: 3.0,
                length: 2.0,
                fraction: 0.1,
            }],
            ..FaultConfig::default()
        };
        let faulty = simulate(&config(faults)).unwrap();
        // 10 Hz frames: a 1 s burst removes 10 of them.
        assert_eq!(clean.frames.len() - faulty.frames.len(), 10);
        let (mut changed, mut total) = (0usize, 0usize);
        let mut ids = std::collections::BTreeSet::new();
        for frame in &faulty.frames {
            let clean_frame = clean
                .frames
                .iter()
                .find(|f| f.stamp == frame.stamp)
                .unwrap();
            for (o, c) in frame.observations.iter().zip(&clean_frame.observations) {
                total += 1;
                if o.uv != c.uv {
                    changed += 1;
                    ids.insert(o.id);
                    // Only inside the burst, and far from the truth for most.
                    let t = frame.stamp - 0.04 - clean.imu[0].t;
                    assert!((3.0..5.0).contains(&t));
                }
            }
        }
        let in_burst = total as f64 * 0.2 / 0.6;
        let share = changed as f64 / in_burst;
        assert!((0.04..0.2).contains(&share), "outlier share {share}");
        assert!(ids.len() > 5);
    }

    #[test]
    fn wrong_initial_calibration_is_k_sigma_off_the_truth() {
        let faults = FaultConfig {
            initial_calibration_offset_sigma: 10.0,
            ..FaultConfig::default()
        };
        let data = simulate(&config(faults)).unwrap();
        let prior = data.sensor.calibration_initial;
        let truth = SimConfig::default().calibration_truth;
        let d = prior.guess.p_ci - truth.p_ci;
        assert!((d - Vec3::new(0.5, -0.5, 0.5)).norm() < 1e-12);
        assert!((prior.guess.t_d - truth.t_d - 0.2).abs() < 1e-12);
        let angle = (prior.guess.r_ci * truth.r_ci.inverse()).angle();
        assert!((angle - 0.4 * 3f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn faults_are_read_from_toml_and_bad_values_name_their_key() {
        let text =
            "[faults]\nframe_drop_fraction = 0.2\nimu_dropouts = [{ start = 1.0, length = 0.5 }]\n";
        let config = SimConfig::from_toml_str(text, std::path::Path::new("c.toml")).unwrap();
        assert_eq!(config.faults.frame_drop_fraction, 0.2);
        assert_eq!(config.faults.imu_dropouts.len(), 1);
        let back = SimConfig::from_toml_str(&config.to_toml(), std::path::Path::new("c.toml"));
        assert_eq!(back.unwrap(), config);
        let unknown = SimConfig::from_toml_str("[faults]\nimu_gap = 1\n", "c.toml".as_ref());
        assert!(unknown.unwrap_err().to_string().contains("imu_gap"));
        let bad =
            SimConfig::from_toml_str("[faults]\nframe_drop_fraction = 1.5\n", "c.toml".as_ref());
        let message = bad.unwrap_err().to_string();
        assert!(message.contains("faults.frame_drop_fraction"), "{message}");
    }
}
