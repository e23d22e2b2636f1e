//! The motion classifier online, inside an estimator (issue #8, protection driven by the motion):
//! a bounded buffer of the last `window_s` of IMU samples and of the estimator's states, fed as the
//! estimator runs, classified by [`classify_window`] at every state, and the directions the class
//! cannot support ([`unsupported_directions`]) as flags for protection to hold.
//!
//! At a state at time `t` the window is the one of [`super::motion::classify_stream`]: the IMU
//! samples in `(t - W, t]` and the states in `[t - W, t]`, and no classification while `t - W`
//! precedes the first IMU sample. When the class changes (or the first one is given), the monitor
//! also locates where the motion started satisfying it, the change point `tau`
//! ([`super::change_point`]) over a history of [`HISTORY_WINDOWS`] windows. The estimator
//! feeds IMU samples no later than its next state (its current time), so every sample at or
//! before `newest IMU time - 2 W` can go: memory is bounded by the history (`2 W x` IMU rate
//! samples, `2 W x` state rate states).
//!
//! The directions are rotated into {C} by the estimator's current `R_CI` at every state, and held
//! while the class lasts: when the class changes, the next state's directions replace them (none
//! for `random`), which releases the old ones. With `monitor.rewind` the hold also keeps the
//! estimator's calibration over the history and, when a class starts holding directions, gives
//! the rewind along them back to the change point ([`MotionHold::rewind`], [`super::rewind`]).

use std::collections::VecDeque;

use super::change_point::change_point;
use super::directions::unsupported_directions;
use super::information::held_basis;
use super::information::{FlagSource, InformationFlag, InformationMonitorConfig, ReferenceSigmas};
use super::motion::{classify_fit, Classification, StateSample, Thresholds};
use super::rewind::{rewind_correction, variance_release, CalibrationHistory, CalibrationSnapshot};
use crate::dataset::SensorConfig;
use crate::estimate::EstimatedBlocks;
use crate::geometry::Rot3;
use crate::imu::ImuSample;
use crate::state::Calibration;
use nalgebra::{DMatrix, DVector};

/// The history the change point is searched over, in windows: the 2 W the brief of issue #8 set,
/// twice the window because with the edge rule a class starts at least a window after the motion
/// started satisfying it (the classifier's latency is below 2 W on the chained scenario,
/// docs/MONITOR.md).
pub const HISTORY_WINDOWS: f64 = 2.0;

/// The classifier over a sliding window of what an estimator was fed (module docs).
#[derive(Clone, Debug)]
pub struct OnlineMotionMonitor {
    window_s: f64,
    thresholds: Thresholds,
    /// The IMU samples and states of the last `HISTORY_WINDOWS` windows.
    imu: VecDeque<ImuSample>,
    states: VecDeque<StateSample>,
    /// Time of the first IMU sample ever fed: no window before `first + W`.
    first_imu: Option<f64>,
    current: Option<Classification>,
    /// The change point of the current class (when it started, [`change_point`]).
    since: Option<f64>,
}

impl OnlineMotionMonitor {
    /// A monitor over windows of `window_s` seconds, classified with `thresholds`.
    pub fn new(window_s: f64, thresholds: Thresholds) -> Self {
        Self {
            window_s,
            thresholds,
            imu: VecDeque::new(),
            states: VecDeque::new(),
            first_imu: None,
            current: None,
            since: None,
        }
    }

    /// The span of the history kept (s).
    fn history_s(&self) -> f64 {
        HISTORY_WINDOWS * self.window_s
    }

    /// Adds an IMU sample (times increasing; a sample not after the newest is ignored), no later
    /// than the next state; drops the samples no window can hold any more.
    pub fn push_imu(&mut self, sample: ImuSample) {
        if self.imu.back().is_some_and(|last| sample.t <= last.t) {
            return;
        }
        self.first_imu.get_or_insert(sample.t);
        while self
            .imu
            .front()
            .is_some_and(|s| s.t <= sample.t - self.history_s())
        {
            self.imu.pop_front();
        }
        self.imu.push_back(sample);
    }

    /// [`OnlineMotionMonitor::push_imu`] of the samples of `imu` (ascending) after the newest one
    /// fed and at or before `t`.
    pub fn push_imu_until(&mut self, imu: &[ImuSample], t: f64) {
        let newest = self.imu.back().map_or(f64::NEG_INFINITY, |s| s.t);
        let from = imu.partition_point(|s| s.t <= newest);
        for sample in imu[from..].iter().take_while(|s| s.t <= t) {
            self.push_imu(*sample);
        }
    }

    /// Adds the estimator's state (times increasing) and classifies the window ending at it;
    /// returns the class (`None` before the first full window, or when [`classify_fit`] has
    /// too little data, in which case the previous class stands). When the class's motion differs
    /// from the previous one, its change point is located over the history.
    pub fn push_state(&mut self, sample: StateSample) -> Option<Classification> {
        let t = sample.t;
        let lo = t - self.window_s;
        let oldest = t - self.history_s();
        while self.states.front().is_some_and(|s| s.t < oldest) {
            self.states.pop_front();
        }
        self.states.push_back(sample);
        while self.imu.front().is_some_and(|s| s.t <= oldest) {
            self.imu.pop_front();
        }
        if self.first_imu.is_none_or(|first| lo < first) {
            return None;
        }
        let imu = self.imu.make_contiguous();
        let states = self.states.make_contiguous();
        let end = imu.partition_point(|s| s.t <= t);
        let from = imu.partition_point(|s| s.t <= lo);
        let first_state = states.partition_point(|s| s.t < lo);
        let imu = &imu[..end];
        let fit = classify_fit(&imu[from..], &states[first_state..], &self.thresholds)?;
        let class = Classification {
            motion: fit.motion,
            axis: fit.axis,
        };
        if self.current.map(|c| c.motion) != Some(class.motion) {
            self.since = change_point(&fit, imu, states, &self.thresholds);
        }
        self.current = Some(class);
        Some(class)
    }

    /// The latest classification.
    pub fn current(&self) -> Option<Classification> {
        self.current
    }

    /// The change point of the latest classification's class, located over the history when the
    /// class started, on its fit there: the earliest state from which every sub-window holds the
    /// class, moved past the newest state interval whose rate contradicts it at the noise level
    /// ([`change_point`]; `None` before a class or when none holds).
    pub fn change_point(&self) -> Option<f64> {
        self.current.and(self.since)
    }

    /// `(IMU samples, states)` held.
    pub fn buffered(&self) -> (usize, usize) {
        (self.imu.len(), self.states.len())
    }
}

/// The estimator's motion-driven hold: the online classifier and the flags of the directions its
/// current class cannot support, for the estimated blocks.
#[derive(Clone, Debug)]
pub struct MotionHold {
    monitor: OnlineMotionMonitor,
    global_pose: bool,
    estimated: EstimatedBlocks,
    reference: ReferenceSigmas,
    current: Vec<InformationFlag>,
    /// Whether the latest state changed the class (or gave the first one).
    changed: bool,
    /// The calibration over the classifier's history, when `monitor.rewind` is on.
    history: Option<CalibrationHistory>,
}

/// A rewind to the change point ([`MotionHold::rewind`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Rewind {
    /// `U U^T (c(tau) [-] c(t))` (7, calibration error coordinates), to inject into the estimate.
    pub delta: DVector<f64>,
    /// The variance to give back to `P_cc` (7 x 7 PSD), when the estimator keeps one.
    pub release: Option<DMatrix<f64>>,
    /// One record per held direction: source [`FlagSource::Rewound`], `information` the
    /// correction along the direction.
    pub flags: Vec<InformationFlag>,
}

impl MotionHold {
    /// Forgets the calibration history a rewind goes back to (the estimator restarted its
    /// calibration: a rewind must not return to the rejected values).
    pub fn forget_calibration_history(&mut self) {
        if let Some(history) = self.history.as_mut() {
            history.clear();
        }
    }

    /// The hold of the `estimated` blocks with `global_pose` measurements, the flags' prior
    /// information from `reference` (the information monitor's reference sigmas).
    pub fn new(
        monitor: OnlineMotionMonitor,
        global_pose: bool,
        estimated: EstimatedBlocks,
        reference: ReferenceSigmas,
    ) -> Self {
        Self {
            monitor,
            global_pose,
            estimated,
            reference,
            current: Vec::new(),
            changed: false,
            history: None,
        }
    }

    /// The hold an estimator of the `estimated` blocks on `sensor` (with its global poses when
    /// `global_pose`) runs under `config`, when
    /// protection holds the motion's directions (`None` otherwise): windows of
    /// `config.motion.window_s`, thresholds for the sensor's IMU noise and rate with states at the
    /// camera rate (the estimators' state samples), flags judged against `config`'s reference
    /// sigmas (else the sensor's calibration prior's).
    pub fn for_estimator(
        config: &InformationMonitorConfig,
        sensor: &SensorConfig,
        global_pose: bool,
        estimated: EstimatedBlocks,
    ) -> Option<Self> {
        if !(config.protect && config.hold.motion()) {
            return None;
        }
        let imu = &sensor.imu;
        let thresholds =
            config
                .motion
                .thresholds(&imu.noise, 1.0 / imu.rate_hz, 1.0 / sensor.camera.rate_hz);
        let hold = Self::new(
            OnlineMotionMonitor::new(config.motion.window_s, thresholds),
            global_pose,
            estimated,
            config.reference_sigmas(&sensor.calibration_initial),
        );
        Some(Self {
            history: config
                .rewind
                .then(|| CalibrationHistory::new(HISTORY_WINDOWS * config.motion.window_s)),
            ..hold
        })
    }

    /// [`OnlineMotionMonitor::push_imu_until`].
    pub fn push_imu_until(&mut self, imu: &[ImuSample], t: f64) {
        self.monitor.push_imu_until(imu, t);
    }

    /// Classifies the window ending at `state` and returns the directions now held, with
    /// `r_ci` the current `R_CI` estimate (one flag per direction, at the state's time, with
    /// `information` 0: the classifier measures none).
    pub fn push_state(&mut self, state: StateSample, r_ci: &Rot3) -> &[InformationFlag] {
        let t = state.t;
        let before = self.monitor.current().map(|c| c.motion);
        self.monitor.push_state(state);
        let after = self.monitor.current().map(|c| c.motion);
        self.changed = after.is_some() && after != before;
        self.current = match self.monitor.current() {
            None => Vec::new(),
            Some(class) => unsupported_directions(&class, self.global_pose, r_ci)
                .into_iter()
                .filter(|d| d.block.is_estimated(&self.estimated))
                .map(|d| {
                    let n = d.block.range().len();
                    let mut direction = [0.0; 3];
                    direction[..n].copy_from_slice(&d.direction.as_slice()[..n]);
                    let u = nalgebra::DVector::from_column_slice(&direction[..n]);
                    InformationFlag {
                        t,
                        block: d.block,
                        direction,
                        information: 0.0,
                        prior_information: u.dot(&(self.reference.information(d.block) * &u)),
                        source: FlagSource::Motion(class.motion),
                        rewound_to: None,
                    }
                })
                .collect(),
        };
        &self.current
    }

    /// After [`MotionHold::push_state`] at the state's time `t`: records the estimator's
    /// `calibration` there (with its `P_cc` when it keeps one) and, when that state's class just
    /// started holding directions and the classifier located its change point `tau`, returns the
    /// rewind along them to the snapshot at or before `tau` ([`super::rewind`]; the snapshot
    /// recorded is then the rewound estimate). `None` without `monitor.rewind` or without a rewind
    /// to make.
    pub fn rewind(
        &mut self,
        t: f64,
        calibration: &Calibration,
        covariance: Option<&DMatrix<f64>>,
    ) -> Option<Rewind> {
        let history = self.history.as_mut()?;
        let class = self.monitor.current().map(|c| c.motion);
        let start = self
            .monitor
            .change_point()
            .filter(|_| self.changed && !self.current.is_empty())
            .and_then(|tau| history.at_or_before(tau));
        let rewind = start.zip(class).and_then(|(then, class)| {
            let u = held_basis(&self.current);
            let delta = rewind_correction(&u, calibration, &then.calibration);
            let release = match (covariance, &then.covariance) {
                (Some(now), Some(then)) => Some(variance_release(&u, now, then)?),
                _ => None,
            };
            let flags = self
                .current
                .iter()
                .map(|f| {
                    let r = f.block.range();
                    let along = (r.clone().zip(f.direction))
                        .map(|(i, d)| d * delta[i])
                        .sum();
                    InformationFlag {
                        information: along,
                        source: FlagSource::Rewound(class),
                        rewound_to: Some(then.t),
                        ..*f
                    }
                })
                .collect();
            Some(Rewind {
                delta,
                release,
                flags,
            })
        });
        let mut snapshot = CalibrationSnapshot {
            t,
            calibration: *calibration,
            covariance: covariance.cloned(),
        };
        if let Some(r) = &rewind {
            snapshot.calibration = calibration.perturbed(r.delta.as_slice());
            if let (Some(p), Some(release)) = (snapshot.covariance.as_mut(), &r.release) {
                *p += release;
            }
        }
        history.push(snapshot);
        rewind
    }

    /// The directions held now.
    pub fn current(&self) -> &[InformationFlag] {
        &self.current
    }

    pub fn classifier(&self) -> &OnlineMotionMonitor {
        &self.monitor
    }
}

/// The flags protection holds under `config` (none unless `protect`): the information detector's
/// `information` flags and the motion's `motion` flags as `config.hold` says. Directions of one
/// block from both are made an orthonormal basis of their span by the estimators' basis
/// ([`super::information::held_basis`]).
pub fn held_flags(
    config: &InformationMonitorConfig,
    information: &[InformationFlag],
    motion: &[InformationFlag],
) -> Vec<InformationFlag> {
    if !config.protect {
        return Vec::new();
    }
    let mut out = Vec::new();
    if config.hold.information() {
        out.extend_from_slice(information);
    }
    if config.hold.motion() {
        out.extend_from_slice(motion);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{exp_so3, Vec3};
    use crate::monitor::information::{CalibrationBlock, Hold};
    use crate::monitor::motion::{classify_stream, MotionMonitorConfig};
    use crate::sim::{simulate, FeatureConfig, SimConfig};
    use crate::trajectory::Motion;

    fn data(motion: Motion) -> crate::dataset::Dataset {
        simulate(&SimConfig {
            seed: 5,
            motion,
            duration: Some(6.0),
            features: FeatureConfig {
                per_frame: 2,
                ..FeatureConfig::default()
            },
            ..SimConfig::default()
        })
        .unwrap()
    }

    /// Ground-truth states at 10 Hz (every 40th of the 400 Hz truth).
    fn states(data: &crate::dataset::Dataset) -> Vec<StateSample> {
        data.groundtruth
            .iter()
            .step_by(40)
            .map(StateSample::from)
            .collect()
    }

    /// Feeds `monitor` as an estimator does: the IMU up to each state, then the state.
    fn feed(
        monitor: &mut OnlineMotionMonitor,
        data: &crate::dataset::Dataset,
    ) -> Vec<(f64, Classification)> {
        let mut imu = data.imu.iter().peekable();
        let mut out = Vec::new();
        let (mut most_imu, mut most_states) = (0, 0);
        for s in states(data) {
            while let Some(sample) = imu.next_if(|i| i.t <= s.t) {
                monitor.push_imu(*sample);
            }
            if let Some(c) = monitor.push_state(s) {
                out.push((s.t, c));
            }
            let (n_imu, n_states) = monitor.buffered();
            (most_imu, most_states) = (most_imu.max(n_imu), most_states.max(n_states));
        }
        // The history of 2 x 1.5 s at 400 Hz and 10 Hz, and the sample or state on its edge.
        assert!(
            most_imu <= 1201 && most_states <= 31,
            "{most_imu} {most_states}"
        );
        out
    }

    #[test]
    fn the_online_classes_are_those_of_the_offline_stream_with_a_bounded_buffer() {
        let config = MotionMonitorConfig::default();
        for motion in [
            Motion::OneAxisRotation,
            Motion::Random,
            Motion::CircularPlanar,
        ] {
            let data = data(motion);
            let imu = &data.sensor.imu;
            let thresholds = config.thresholds(&imu.noise, 1.0 / imu.rate_hz, 0.1);
            let offline = classify_stream(&data.imu, &states(&data), config.window_s, &thresholds);
            let mut monitor = OnlineMotionMonitor::new(config.window_s, thresholds);
            let online = feed(&mut monitor, &data);
            assert_eq!(online, offline, "{motion}");
            // 6 s of states at 10 Hz, the first 1.5 s without a full window.
            assert!(online.len() >= 44, "{motion}: {}", online.len());
            assert!(online.iter().all(|(_, c)| c.motion == motion), "{motion}");
        }
    }

    #[test]
    fn the_hold_is_the_class_directions_in_the_camera_frame_and_the_union_with_information() {
        let data = data(Motion::OneAxisRotation);
        let config = InformationMonitorConfig {
            protect: true,
            hold: Hold::Motion,
            ..InformationMonitorConfig::default()
        };
        let estimated = EstimatedBlocks::default();
        let mut hold = MotionHold::for_estimator(&config, &data.sensor, false, estimated).unwrap();
        let r_ci = exp_so3(&Vec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let mut held = Vec::new();
        for s in states(&data) {
            hold.push_imu_until(&data.imu, s.t);
            held = hold.push_state(s, &r_ci).to_vec();
        }
        // p_CI along R_CI y = -x of {C}, with the prior information 1 / 0.05^2.
        assert_eq!(held.len(), 1);
        let f = held[0];
        assert_eq!(f.block, CalibrationBlock::Translation);
        assert!((Vec3::from(f.direction) + Vec3::x()).norm() < 0.01, "{f:?}");
        assert!((f.prior_information - 400.0).abs() < 1e-9);
        assert_eq!(f.source, FlagSource::Motion(Motion::OneAxisRotation));
        assert_eq!(f.source.reason(), "motion-held:one-axis-rotation");
        // What each setting holds of an information flag and the motion's.
        let information = InformationFlag {
            source: FlagSource::Information,
            rewound_to: None,
            ..f
        };
        let count = |hold: Hold, protect: bool| {
            let c = InformationMonitorConfig {
                hold,
                protect,
                ..config
            };
            held_flags(&c, &[information], &held).len()
        };
        assert_eq!(
            [Hold::Information, Hold::Motion, Hold::Both].map(|h| count(h, true)),
            [1, 1, 2]
        );
        assert_eq!(count(Hold::Both, false), 0);
        let no_motion = InformationMonitorConfig {
            hold: Hold::Information,
            ..config
        };
        assert!(MotionHold::for_estimator(&no_motion, &data.sensor, false, estimated).is_none());
    }

    #[test]
    fn the_rewind_is_made_once_when_the_class_starts_holding_and_undoes_the_window() {
        let data = data(Motion::OneAxisRotation);
        let config = InformationMonitorConfig {
            protect: true,
            hold: Hold::Motion,
            rewind: true,
            ..InformationMonitorConfig::default()
        };
        let estimated = EstimatedBlocks::default();
        let mut hold = MotionHold::for_estimator(&config, &data.sensor, false, estimated).unwrap();
        // An estimate drifting along p_CI x and y, with the variance of p_CI y shrinking.
        let estimate = |t: f64| {
            let calibration = Calibration {
                r_ci: Rot3::identity(),
                p_ci: Vec3::new(0.002 * t, 0.001 * t, 0.0),
                t_d: 0.0,
            };
            let mut p = DMatrix::identity(7, 7) * 1e-4;
            p[(4, 4)] = 1e-4 / (1.0 + t);
            (calibration, p)
        };
        let mut rewinds = Vec::new();
        for s in states(&data) {
            hold.push_imu_until(&data.imu, s.t);
            hold.push_state(s, &Rot3::identity());
            let (calibration, p) = estimate(s.t);
            if let Some(r) = hold.rewind(s.t, &calibration, Some(&p)) {
                rewinds.push((s.t, calibration, p, r));
            }
        }
        assert_eq!(rewinds.len(), 1);
        let (t, calibration, p, r) = &rewinds[0];
        // The motion is the class from the start: the change point is the first state, here the
        // window's start.
        let then = hold.classifier().change_point().unwrap();
        assert_eq!(then, states(&data)[0].t);
        assert!(
            (then - (t - config.motion.window_s)).abs() < 1e-9,
            "{then} at {t}"
        );
        let (then_calibration, then_p) = estimate(then);
        let back = calibration.perturbed(r.delta.as_slice());
        // y goes back to the window's start (1.5 mm), x stays (up to the classified axis's
        // tilt off y, measured 1.8e-7 m); the variance of y is given back.
        assert!(
            (back.p_ci.y - then_calibration.p_ci.y).abs() < 1e-6,
            "{back:?} at {t}"
        );
        assert!((back.p_ci.x - calibration.p_ci.x).abs() < 1e-6, "{back:?}");
        let release = r.release.as_ref().unwrap();
        let lost = then_p[(4, 4)] - p[(4, 4)];
        assert!((release[(4, 4)] - lost).abs() < 1e-3 * lost, "{release}");
        assert!(
            (release.norm() - release[(4, 4)]).abs() < 1e-3 * lost,
            "{release}"
        );
        let record = r.flags[0];
        assert_eq!(r.flags.len(), 1);
        assert_eq!(record.source.reason(), "motion-rewound:one-axis-rotation");
        assert_eq!(record.rewound_to, Some(then));
        let expected = then_calibration.p_ci.y - calibration.p_ci.y;
        assert!((record.information - expected).abs() < 1e-5, "{record:?}");
        // An estimator whose first estimate comes after the change point: the rewind goes to
        // that first estimate, and says so.
        let mut late = MotionHold::for_estimator(&config, &data.sensor, false, estimated).unwrap();
        let mut first = None;
        let mut went_to = Vec::new();
        for s in states(&data) {
            late.push_imu_until(&data.imu, s.t);
            late.push_state(s, &Rot3::identity());
            if s.t < 0.5 {
                continue;
            }
            first.get_or_insert(s.t);
            let (calibration, p) = estimate(s.t);
            if let Some(r) = late.rewind(s.t, &calibration, Some(&p)) {
                went_to.extend(r.flags.iter().map(|f| f.rewound_to));
            }
        }
        assert!(first.unwrap() > then);
        assert_eq!(went_to, [first]);
        // Without the option, no history and no rewind.
        let plain = InformationMonitorConfig {
            rewind: false,
            ..config
        };
        let mut hold = MotionHold::for_estimator(&plain, &data.sensor, false, estimated).unwrap();
        let (calibration, _) = estimate(2.0);
        assert!(hold.rewind(2.0, &calibration, None).is_none());
    }
}
