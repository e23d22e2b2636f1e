//! The incremental filter: feed IMU samples, camera frames and global poses in any interleaving;
//! each measurement is processed once the IMU covers its IMU time.
//!
//! A frame stamped `t` (sensor clock) is processed at IMU time `t - t_d_hat` (the estimate when it
//! is processed): propagate, clone, add its observations to the tracks, update with the tracks that
//! ended and (when the window is full) with those reaching the oldest clone, marginalize the oldest
//! clone, and record an [`EstimateSample`]. A global pose is processed at its IMU time: propagate,
//! update. Events are taken in the order of their IMU times.
//!
//! # Faults
//!
//! - IMU samples pass the shared screen (`vicalib_shared::imu::ImuScreen`, `imu_checks`) on the
//!   way in: saturated and frozen samples are dropped (counted in [`Msckf::imu_report`]), which
//!   leaves a gap. A gap up to `imu_checks.max_gap` (1 s) is propagated across: the kernel
//!   takes the readings over it on the line through the samples around it, and its process noise
//!   adds the unmeasured motion's, a Brownian bridge of random-walk densities `q_g`, `q_a`
//!   (`ImuChecks::gap_noise`): the angle covariance grows by `sigma_g^2 T + q_g^2 T^3 / 12`, the
//!   velocity's by `sigma_a^2 T + q_a^2 T^3 / 12` over a gap of length `T`. A longer gap stops
//!   the filter with [`FilterError::ImuGap`] naming its times: a reset would need a new start
//!   (ground truth or a static spell), which the data need not have; the estimates before it stand.
//!   A frame whose IMU time falls inside a gap is dropped (counted): its clone would rest on
//!   interpolated readings only, and its `t_d` Jacobian on an interpolated rate.
//! - A frame whose IMU time `stamp - t_d_hat` the state has already passed by more than half an
//!   IMU period is dropped (counted in [`FilterStats::frames_behind_state`]): the state cannot go back, and a clone made at the
//!   current time instead would put the frame's pose where it was not. This follows a
//!   re-initialization that raises `t_d` by more than the time since the last frame: the frames
//!   stamped within that rise are lost, and the filter goes on with the next one.
//! - Dropped frames need nothing: tracks carry their ids across them.
//! - Outlier tracks are removed by the chi-squared gate of the feature update.
//! - A calibration prior the data contradict (or a state gone wrong) is detected from the gate's
//!   rejections (`vicalib_shared::rejection`) and reported in [`Msckf::inconsistencies`]. With
//!   `reinitialize_on_inconsistency` each report also re-initializes `R_CI` and `t_d` from the
//!   angular rates of the last seconds and restarts the calibration (`crate::reinit`), recorded
//!   in [`Msckf::reinitializations`]. With `reinitialization.restart_while_converging` the
//!   calibration then keeps restarting while it converges (`crate::reinit`), recorded in
//!   [`Msckf::calibration_restarts`]. From the first restart on, with
//!   `reinitialization.relinearize_updates` (the default), every feature update is iterated once
//!   (`crate::update_msckf`), as the calibration is then far from the optimum.
//! - After every frame the state must pass [`crate::health`]: a NaN, Inf or a covariance that is
//!   not symmetric positive definite stops the filter with [`FilterError::Unhealthy`].
//!
//! After an error the filter is stopped: every later call returns that error.

use crate::config::{InitMode, MsckfConfig};
use crate::error::FilterError;
use crate::health::check_health;
use crate::init::{initial_state, static_imu_state};
use crate::propagator::propagate_across_gaps;
use crate::protection::{CalibrationChange, InformationMonitor};
use crate::reinit::{restart_calibration, Reinitialization};
use crate::state::FilterState;
use crate::state_helper::{add_clone, marginalize_oldest};
use crate::tracks::{TrackObservation, Tracks};
use crate::triangulation::Sensor;
use crate::update_global_pose::update_global_pose;
use crate::update_msckf::{MsckfUpdater, UpdateStats};
use nalgebra::Vector3;
use std::collections::VecDeque;
use vicalib_shared::calibration_init::{bearings, RateHistory};
use vicalib_shared::dataset::{CalibrationPrior, Frame, GlobalPose, SensorConfig};
use vicalib_shared::estimate::EstimateSample;
use vicalib_shared::imu::{interpolate, is_gap, ImuNoise, ImuSample, ImuScreen, ScreenReport};
use vicalib_shared::monitor::information::InformationFlag;
use vicalib_shared::rejection::{Inconsistency, RejectionCheck};
use vicalib_shared::restart::Recovery;
use vicalib_shared::sensors::MeasurementKind;
use vicalib_shared::state::{Calibration, ImuState};

/// How the filter's IMU state starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// A known IMU state at IMU time `t` (e.g. ground truth).
    Known { t: f64, imu: ImuState },
    /// At rest: from the mean IMU reading over the first `init.static_duration` seconds.
    Static,
}

/// Totals of what the filter did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FilterStats {
    pub frames: usize,
    /// Frames dropped because their IMU time precedes the start of the filter.
    pub frames_before_start: usize,
    /// Frames dropped because their IMU time falls in an IMU gap (no readings to clone them with).
    pub frames_in_imu_gap: usize,
    /// Frames dropped because their IMU time `stamp - t_d` is before the state's time, which has
    /// passed it (after `t_d` grew, as a re-initialization can make it).
    pub frames_behind_state: usize,
    pub global_poses: usize,
    pub features: UpdateStats,
}

/// What the filter holds, for checking that nothing grows with the run's length: everything but
/// `estimates` (the output, moved out by [`Msckf::take_estimates`]) is bounded by the window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct BufferSizes {
    pub imu: usize,
    pub frames: usize,
    pub global_poses: usize,
    pub tracks: usize,
    pub clones: usize,
    pub estimates: usize,
}

/// The MSCKF with online calibration (crate docs).
#[derive(Clone, Debug)]
pub struct Msckf {
    config: MsckfConfig,
    sensor: Sensor,
    noise: ImuNoise,
    /// Nominal IMU sample spacing (s), `1 / rate_hz`, the period of the gap rule (`is_gap`).
    imu_period: f64,
    global_pose_sigma: Option<(f64, f64)>,
    prior: CalibrationPrior,
    start: Start,
    state: Option<FilterState>,
    /// IMU time at which the state started (frames before it are dropped).
    start_time: f64,
    imu: Vec<ImuSample>,
    frames: VecDeque<Frame>,
    poses: VecDeque<GlobalPose>,
    tracks: Tracks,
    ended: Vec<(u64, Vec<TrackObservation>)>,
    updater: MsckfUpdater,
    next_frame: u64,
    estimates: Vec<EstimateSample>,
    stats: FilterStats,
    /// The information monitor, when `config.monitor` is active.
    monitor: Option<InformationMonitor>,
    screen: ImuScreen,
    /// Time of the last IMU sample fed (kept or not), for the ordering check.
    last_imu_t: Option<f64>,
    prior_check: RejectionCheck,
    /// Camera rates and IMU samples for a re-initialization (when the reaction is on).
    rates: Option<RateHistory>,
    reinitializations: Vec<Reinitialization>,
    /// The restarts while the calibration converges (`restart_while_converging`, `crate::reinit`).
    recovery: Recovery,
    /// IMU times of those restarts.
    restarts: Vec<f64>,
    /// Whether the MSCKF updates are iterated (`reinitialization.relinearize_updates`, from the
    /// first calibration restart on).
    relinearizing: bool,
    /// The error that stopped the filter.
    stopped: Option<FilterError>,
}

/// IMU samples kept before the current time once the buffer is pruned.
const IMU_KEEP_BEHIND: usize = 2;
/// The buffer is pruned when it holds this many samples before the current time.
const IMU_PRUNE_AT: usize = 4096;

impl Msckf {
    /// A filter for the sensors of `sensor` (camera, noise, calibration prior, global pose sigmas).
    pub fn new(
        config: &MsckfConfig,
        sensor: &SensorConfig,
        start: Start,
    ) -> Result<Self, FilterError> {
        config.validate().map_err(FilterError::Config)?;
        let kind = sensor.camera.measurement;
        if kind == MeasurementKind::Range {
            return Err(FilterError::Input(
                "range-only measurements cannot be triangulated by the MSCKF".into(),
            ));
        }
        let camera = &sensor.camera;
        let sigma = kind.stack(
            camera.range_sigma,
            &nalgebra::Vector2::new(camera.pixel_sigma, camera.pixel_sigma),
        );
        let sigma = Vector3::from_fn(|i, _| if i < kind.dim() { sigma[i] } else { 1.0 });
        let (state, start_time) = match start {
            Start::Known { t, imu } => (
                Some(initial_state(t, imu, config, &sensor.calibration_initial)),
                t,
            ),
            Start::Static => (None, f64::INFINITY),
        };
        Ok(Self {
            config: config.clone(),
            sensor: Sensor {
                kind,
                camera: camera.model,
                sigma,
            },
            noise: sensor.imu.noise,
            imu_period: 1.0 / sensor.imu.rate_hz,
            global_pose_sigma: sensor
                .global_pose
                .filter(|_| config.global_pose_update)
                .map(|g| (g.sigma_theta, g.sigma_p)),
            prior: sensor.calibration_initial,
            start,
            state,
            start_time,
            imu: Vec::new(),
            frames: VecDeque::new(),
            poses: VecDeque::new(),
            tracks: Tracks::default(),
            ended: Vec::new(),
            updater: MsckfUpdater::new(
                config.chi2_confidence,
                config.window,
                config.min_track_length,
                config.triangulation,
                config.fej,
            ),
            next_frame: 0,
            estimates: Vec::new(),
            stats: FilterStats::default(),
            monitor: config.monitor.is_active().then(|| {
                InformationMonitor::for_sensor(
                    config.monitor,
                    config.estimated_blocks(),
                    sensor,
                    sensor.global_pose.is_some() && config.global_pose_update,
                )
            }),
            screen: ImuScreen::new(config.imu_checks),
            last_imu_t: None,
            prior_check: RejectionCheck::default(),
            rates: config
                .reinitialize_on_inconsistency
                .then(|| RateHistory::new(config.reinitialization.history)),
            reinitializations: Vec::new(),
            recovery: Recovery::Idle,
            restarts: Vec::new(),
            relinearizing: false,
            stopped: None,
        })
    }

    /// Adds an IMU sample (times strictly increasing) and processes what it makes ready.
    /// The sample passes the IMU screen first (module docs).
    pub fn feed_imu(&mut self, sample: ImuSample) -> Result<(), FilterError> {
        self.check_running()?;
        if let Some(last) = self.last_imu_t {
            if sample.t.partial_cmp(&last) != Some(std::cmp::Ordering::Greater) {
                return Err(FilterError::Input(format!(
                    "IMU sample at {} s does not follow the previous one at {} s",
                    sample.t, last
                )));
            }
        }
        self.last_imu_t = Some(sample.t);
        let kept = self.imu.len();
        let screened = self.screen.push(sample, &mut self.imu);
        if let Some(rates) = self.rates.as_mut() {
            self.imu[kept..].iter().for_each(|s| rates.push_imu(*s));
        }
        self.stop_on(screened.map_err(FilterError::ImuGap))?;
        if self.state.is_none() {
            self.try_static_start();
        }
        let result = self.process_ready();
        self.stop_on(result)
    }

    /// Releases the IMU samples the screen still holds (a run of repeats at the end of the data)
    /// and processes what they make ready.
    pub fn finish_imu(&mut self) -> Result<(), FilterError> {
        self.check_running()?;
        let flushed = self.screen.finish(&mut self.imu);
        self.stop_on(flushed.map_err(FilterError::ImuGap))?;
        let result = self.process_ready();
        self.stop_on(result)
    }

    /// What the IMU screen dropped and bridged so far.
    pub fn imu_report(&self) -> &ScreenReport {
        self.screen.report()
    }

    /// Every detection of a calibration prior inconsistent with the data (`vicalib_shared::rejection`).
    pub fn inconsistencies(&self) -> &[Inconsistency] {
        &self.prior_check.detections
    }

    /// Every re-initialization of the calibration (`reinitialize_on_inconsistency`), in order.
    pub fn reinitializations(&self) -> &[Reinitialization] {
        &self.reinitializations
    }

    /// IMU times of the calibration's restarts while it converges after a re-initialization
    /// (`reinitialization.restart_while_converging`, `crate::reinit`), in order.
    pub fn calibration_restarts(&self) -> &[f64] {
        &self.restarts
    }

    /// The health check of the current state ([`crate::health`]); `Ok` before the start.
    pub fn health(&self) -> Result<(), FilterError> {
        self.state.as_ref().map_or(Ok(()), check_health)
    }

    /// The error that stopped the filter, if any.
    pub fn stopped(&self) -> Option<&FilterError> {
        self.stopped.as_ref()
    }

    fn check_running(&self) -> Result<(), FilterError> {
        self.stopped.clone().map_or(Ok(()), Err)
    }

    /// Records `result`'s error as the one that stops the filter.
    fn stop_on(&mut self, result: Result<(), FilterError>) -> Result<(), FilterError> {
        if let Err(error) = &result {
            self.stopped = Some(error.clone());
        }
        result
    }

    /// Queues a camera frame (stamps strictly increasing) and processes what is ready.
    pub fn feed_frame(&mut self, frame: Frame) -> Result<(), FilterError> {
        self.check_running()?;
        if let Some(last) = self.frames.back() {
            if frame.stamp.partial_cmp(&last.stamp) != Some(std::cmp::Ordering::Greater) {
                return Err(FilterError::Input(format!(
                    "frame at {} s does not follow the previous one at {} s",
                    frame.stamp, last.stamp
                )));
            }
        }
        self.frames.push_back(frame);
        let result = self.process_ready();
        self.stop_on(result)
    }

    /// Queues a global pose measurement (ignored when the config or the sensor has none).
    pub fn feed_global_pose(&mut self, pose: GlobalPose) -> Result<(), FilterError> {
        self.check_running()?;
        if self.global_pose_sigma.is_some() {
            self.poses.push_back(pose);
        }
        let result = self.process_ready();
        self.stop_on(result)
    }

    /// The current state (`None` before a static start has its data).
    pub fn state(&self) -> Option<&FilterState> {
        self.state.as_ref()
    }

    /// The estimate after each processed frame.
    pub fn estimates(&self) -> &[EstimateSample] {
        &self.estimates
    }

    /// Moves the recorded estimates out.
    pub fn take_estimates(&mut self) -> Vec<EstimateSample> {
        std::mem::take(&mut self.estimates)
    }

    /// The sizes of what the filter holds.
    pub fn buffer_sizes(&self) -> BufferSizes {
        BufferSizes {
            imu: self.imu.len(),
            frames: self.frames.len(),
            global_poses: self.poses.len(),
            tracks: self.tracks.len(),
            clones: self.state.as_ref().map_or(0, |s| s.clones.len()),
            estimates: self.estimates.len(),
        }
    }

    pub fn stats(&self) -> &FilterStats {
        &self.stats
    }

    /// Every weak-direction flag the monitor raised (one per direction per verdict; empty when the
    /// monitor is off).
    pub fn flags(&self) -> &[InformationFlag] {
        self.monitor.as_ref().map_or(&[], |m| m.flags())
    }

    /// Moves the flags out.
    pub fn take_flags(&mut self) -> Vec<InformationFlag> {
        self.monitor
            .as_mut()
            .map_or_else(Vec::new, InformationMonitor::take_flags)
    }

    /// The directions to hold fixed in the next update, when protection is on.
    fn held(&self) -> Option<nalgebra::DMatrix<f64>> {
        self.monitor.as_ref().and_then(InformationMonitor::held)
    }

    /// Gives the monitor the calibration covariance around an update at IMU time `t`.
    fn record(&mut self, t: f64, change: Option<&CalibrationChange>) {
        if let (Some(monitor), Some(change)) = (self.monitor.as_mut(), change) {
            monitor.record(t, change);
        }
    }

    /// The static start, once the IMU spans `init.static_duration`.
    fn try_static_start(&mut self) {
        let (Some(first), Some(last)) = (self.imu.first(), self.imu.last()) else {
            return;
        };
        if matches!(self.start, Start::Static)
            && last.t - first.t >= self.config.init.static_duration
        {
            if let Some(imu) = static_imu_state(&self.imu) {
                self.state = Some(initial_state(last.t, imu, &self.config, &self.prior));
                self.start_time = last.t;
            }
        }
    }

    /// Processes queued frames and global poses, earliest IMU time first, while the IMU covers them.
    fn process_ready(&mut self) -> Result<(), FilterError> {
        let Some(imu_end) = self.imu.last().map(|s| s.t) else {
            return Ok(());
        };
        while let Some(state) = &self.state {
            let t_d = state.calibration.t_d;
            let frame_t = self.frames.front().map(|f| f.stamp - t_d);
            let pose_t = self.poses.front().map(|p| p.t);
            let frame_first = match (frame_t, pose_t) {
                (Some(f), Some(p)) => f <= p,
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (None, None) => break,
            };
            let t = if frame_first { frame_t } else { pose_t }.unwrap_or(f64::INFINITY);
            if t > imu_end {
                break;
            }
            if frame_first {
                if let Some(frame) = self.frames.pop_front() {
                    self.process_frame(&frame, t)?;
                }
            } else if let Some(pose) = self.poses.pop_front() {
                self.process_global_pose(&pose)?;
            }
        }
        self.prune_imu();
        Ok(())
    }

    fn process_frame(&mut self, frame: &Frame, t: f64) -> Result<(), FilterError> {
        let held = self.held();
        let Some(state) = self.state.as_mut() else {
            return Ok(());
        };
        if t < self.start_time {
            self.stats.frames_before_start += 1;
            return Ok(());
        }
        // The state cannot go back: a frame whose IMU time it has passed is dropped, not cloned
        // at a time that is not its own. That happens after `t_d` grew (a re-initialization that
        // raises it by more than the time since the last event). Less than half an IMU period
        // behind (a global pose update's `t_d` correction, round-off) is below the IMU's time
        // resolution: the frame is cloned at the state's time.
        if state.t - t > 0.5 * self.imu_period {
            self.stats.frames_behind_state += 1;
            return Ok(());
        }
        let t = t.max(state.t);
        let after = self
            .imu
            .partition_point(|s| s.t <= t)
            .min(self.imu.len() - 1);
        if after > 0 && is_gap(self.imu[after].t - self.imu[after - 1].t, self.imu_period) {
            self.stats.frames_in_imu_gap += 1;
            return Ok(());
        }
        let gaps = (&self.config.imu_checks, self.imu_period);
        propagate_across_gaps(state, &self.imu, t, &self.noise, gaps, self.config.fej)?;
        let w_m = interpolate(&self.imu, t)?.w;
        let id = self.next_frame;
        self.next_frame += 1;
        add_clone(state, id, frame.stamp, &(w_m - state.imu.b_g));
        self.tracks
            .add_frame(id, &frame.observations, self.sensor.kind, &mut self.ended);
        if let Some(rates) = self.rates.as_mut() {
            rates.push_frame(frame.stamp, bearings(&self.sensor.camera, frame));
        }
        let full = state.clones.len() >= self.config.window;
        let oldest = state.clones.front().map(|c| c.frame);
        let reaching = match oldest {
            Some(f) if full => self.tracks.take_observed_in(f),
            _ => Vec::new(),
        };
        let used = self
            .ended
            .iter()
            .chain(reaching.iter())
            .map(|(_, track)| track.as_slice());
        let iterate = self.relinearizing;
        let (stats, change) =
            self.updater
                .update(state, used, &self.sensor, held.as_ref(), iterate)?;
        let total = &mut self.stats.features;
        total.used += stats.used;
        total.too_short += stats.too_short;
        total.not_triangulated += stats.not_triangulated;
        total.gated += stats.gated;
        total.rows += stats.rows;
        let check = &self.config.prior_check;
        let reported = self.prior_check.detections.len();
        self.prior_check
            .record(check, state.t, (stats.used + stats.gated, stats.gated));
        if full {
            marginalize_oldest(state);
        }
        if self.prior_check.detections.len() > reported {
            self.reinitialize();
        } else if full && change.is_some() {
            self.restart_if_far();
        }
        let Some(state) = self.state.as_mut() else {
            return Ok(());
        };
        check_health(state)?;
        self.stats.frames += 1;
        self.estimates.push(state.sample(frame.stamp));
        if let Some(monitor) = self.monitor.as_mut() {
            monitor.record_state(&self.imu, state)?;
        }
        self.record(t, change.as_ref());
        Ok(())
    }

    /// The reaction to a report of the prior check (module docs): re-estimate `R_CI` and `t_d`
    /// from the rates, restart the calibration there if the guard accepts the candidate
    /// (`RateComparison::accepts`), else at its current values, and record the attempt. Blocks held fixed
    /// keep their values; with neither `R_CI` nor `t_d` estimated there is nothing to do.
    fn reinitialize(&mut self) {
        let (Some(rates), Some(state)) = (self.rates.as_mut(), self.state.as_mut()) else {
            return;
        };
        let blocks = self.config.estimated_blocks();
        if !(blocks.rotation || blocks.time_offset) {
            return;
        }
        let settings = &self.config.reinitialization;
        let old = state.calibration;
        let reach = settings.search_sigmas * self.prior.sigma_t_d;
        let range = (old.t_d - reach, old.t_d + reach);
        // Blocks held fixed keep their values; the guard compares what would be restarted.
        let b_g = state.imu.b_g;
        // The rates computed once for the estimate and the guard. With `t_d` held fixed the
        // rotation is fitted at the held value, the one the filter will use with it.
        let snapshot = rates.snapshot();
        let fitted = if blocks.time_offset {
            snapshot.estimate(&b_g, range)
        } else {
            snapshot.rotation_at(&b_g, old.t_d)
        };
        let outcome = fitted.and_then(|estimate| {
            let new = Calibration {
                r_ci: if blocks.rotation {
                    estimate.r_ci
                } else {
                    old.r_ci
                },
                t_d: if blocks.time_offset {
                    estimate.t_d
                } else {
                    old.t_d
                },
                ..old
            };
            let comparison = snapshot.compare(&b_g, (&old.r_ci, old.t_d), (&new.r_ci, new.t_d))?;
            Ok((new, estimate, comparison))
        });
        // A rejected candidate: the report still says the covariance is wrong, so the
        // calibration restarts at its current values (`crate::reinit`).
        let t = state.t;
        if let Ok((candidate, _, comparison)) = outcome {
            rates.clear();
            self.restart(if comparison.accepts() { candidate } else { old });
            if self.config.reinitialization.restart_while_converging {
                self.recovery = Recovery::Restarted;
            }
        }
        self.reinitializations
            .push(Reinitialization { t, old, outcome });
    }

    /// After an update that is not a report's: the restart rule while the calibration converges
    /// (`crate::reinit`), a restart at the current values when the estimate has left the
    /// reference's region.
    fn restart_if_far(&mut self) {
        let Some(state) = self.state.as_ref() else {
            return;
        };
        if self.recovery == Recovery::Idle {
            return;
        }
        let (c, covariance) = (state.calibration, state.calibration_covariance());
        let estimated = self.config.estimated_blocks();
        if self.recovery.must_restart(&c, &covariance, &estimated) {
            self.restarts.push(state.t);
            self.restart(c);
        }
    }

    /// Restarts the calibration at `calibration` (`crate::reinit::restart_calibration`, the
    /// re-initialization's sigmas), with the tracks and the monitor's history made with the old one.
    fn restart(&mut self, calibration: Calibration) {
        let Some(state) = self.state.as_mut() else {
            return;
        };
        let settings = &self.config.reinitialization;
        let sigmas = (
            settings.sigma_theta.unwrap_or(self.prior.sigma_theta),
            settings.sigma_p.unwrap_or(self.prior.sigma_p),
            settings.sigma_t_d.unwrap_or(self.prior.sigma_t_d),
        );
        let blocks = self.config.estimated_blocks();
        let on = [blocks.rotation, blocks.translation, blocks.time_offset];
        restart_calibration(state, calibration, sigmas, on);
        self.relinearizing |= settings.relinearize_updates;
        if let Some(monitor) = self.monitor.as_mut() {
            monitor.forget_calibration_history();
        }
        self.tracks = Tracks::default();
        self.ended.clear();
    }

    fn process_global_pose(&mut self, pose: &GlobalPose) -> Result<(), FilterError> {
        let held = self.held();
        let (Some(state), Some((sigma_theta, sigma_p))) =
            (self.state.as_mut(), self.global_pose_sigma)
        else {
            return Ok(());
        };
        if pose.t < state.t {
            return Ok(());
        }
        let gaps = (&self.config.imu_checks, self.imu_period);
        propagate_across_gaps(state, &self.imu, pose.t, &self.noise, gaps, self.config.fej)?;
        let change = update_global_pose(state, pose, sigma_theta, sigma_p, held.as_ref())?;
        check_health(state)?;
        self.stats.global_poses += 1;
        self.record(pose.t, Some(&change));
        Ok(())
    }

    /// Drops IMU samples well before the current time (keeping the ones interpolation needs).
    fn prune_imu(&mut self) {
        let Some(state) = &self.state else { return };
        let behind = self.imu.partition_point(|s| s.t <= state.t);
        if behind > IMU_PRUNE_AT {
            // The motion classifier takes its samples before they go.
            if let Some(monitor) = self.monitor.as_mut() {
                monitor.feed_imu(&self.imu, state.t);
            }
            self.imu.drain(..behind - IMU_KEEP_BEHIND);
        }
    }
}

/// The start the config asks for on `dataset`-like inputs: ground truth at its first time covered
/// by the IMU, or a static start.
pub fn start_for(
    mode: InitMode,
    imu: &[ImuSample],
    groundtruth: &[vicalib_shared::dataset::GroundTruth],
) -> Result<Start, FilterError> {
    match mode {
        InitMode::Static => Ok(Start::Static),
        InitMode::GroundTruth => {
            let first = imu
                .first()
                .ok_or_else(|| FilterError::Input("no IMU samples".into()))?
                .t;
            groundtruth
                .iter()
                .find(|g| g.t >= first)
                .map(|g| Start::Known { t: g.t, imu: g.state })
                .ok_or_else(|| {
                    FilterError::Input(
                        "a ground-truth start needs ground truth within the IMU span (or set init.mode = \"static\")".into(),
                    )
                })
        }
    }
}
