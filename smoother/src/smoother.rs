//! The smoother over a dataset, one camera frame at a time: add a keyframe, solve the window, report
//! the newest keyframe, marginalize the oldest when the window is full.

use crate::config::SmootherConfig;
use crate::factors::FeatureModel;
use crate::features::{activate, add_sightings, GateCount};
use crate::imu_gaps::{crosses_gap, interval_noise};
use crate::initial::initial_state;
use crate::inspection::{inspect, inspect_relative_to, HessianReport};
use crate::linear::Cholesky;
use crate::marginalization::marginalize_oldest;
use crate::normal_equations::{linearize, Context, FeatureSet, NormalEquations, Scope};
use crate::prior::{calibration_information, Prior};
use crate::protection::{window_flags, HeldBasis};
use crate::replay::Replay;
use crate::solver::{fixed_indices, hold_fixed, solve, SolveReport};
use crate::window::{GlobalPoseLink, Keyframe, Window, KEYFRAME_DIM};
use crate::SmootherError;
use nalgebra::{DMatrix, SMatrix};
use std::borrow::Cow;
use std::collections::BTreeMap;
use vicalib_shared::dataset::{
    CalibrationPrior, Dataset, Frame, GlobalPose, GroundTruth, SensorConfig,
};
use vicalib_shared::estimate::{
    CalibrationCovariance, EstimateSample, JointCovariance, PoseCovariance,
};
use vicalib_shared::imu::{interpolate, propagate, ImuFactor, ImuSample, Preintegrated};
use vicalib_shared::monitor::information::InformationFlag;
use vicalib_shared::monitor::online::{held_flags, MotionHold};
use vicalib_shared::monitor::StateSample;
use vicalib_shared::rejection::{Inconsistency, RejectionCheck};
use vicalib_shared::restart::{Recovery, RESTART_SIGMAS};
use vicalib_shared::sensors::ImuPose;
use vicalib_shared::state::{index, Calibration};

/// The IMU samples, global poses and ground truth a smoother reads (borrowed or owned).
pub(crate) type Measurements<'a> = (
    Cow<'a, [ImuSample]>,
    Cow<'a, [GlobalPose]>,
    Cow<'a, [GroundTruth]>,
);

/// The window, its newest keyframe and a block of the covariance ([`Smoother::newest_marginal`]).
type NewestMarginal<'w> = (&'w Window, &'w Keyframe, DMatrix<f64>);

/// Rows and columns `wanted` of `h^-1` (regularized Cholesky), symmetrized; zero on `fixed` entries,
/// which `h` holds fixed (identity rows).
fn marginal_covariance(
    h: &DMatrix<f64>,
    fixed: &[usize],
    wanted: &[usize],
) -> Result<DMatrix<f64>, SmootherError> {
    let mut h = h.clone();
    let mut b = nalgebra::DVector::zeros(h.nrows());
    hold_fixed(&mut h, &mut b, fixed);
    let chol = Cholesky::regularized(&h).ok_or(SmootherError::Singular)?;
    let mut columns = DMatrix::zeros(h.nrows(), wanted.len());
    for (j, &i) in wanted.iter().enumerate() {
        columns[(i, j)] = 1.0;
    }
    chol.solve_in_place(&mut columns);
    Ok(DMatrix::from_fn(wanted.len(), wanted.len(), |i, j| {
        if fixed.contains(&wanted[i]) || fixed.contains(&wanted[j]) {
            0.0
        } else {
            0.5 * (columns[(wanted[i], j)] + columns[(wanted[j], i)])
        }
    }))
}

/// `base` with the IMU samples `imu` (a function of the two fields, so that the window can be
/// borrowed mutably beside it).
fn with_imu<'s>(base: &Context<'static>, imu: &'s [ImuSample]) -> Context<'s> {
    Context { imu, ..*base }
}

/// Keyframes closer than this in IMU time (s) are not added (a frame too close to the last).
const MIN_KEYFRAME_GAP: f64 = 1e-4;

/// A sliding-window smoother, over a borrowed dataset ([`Smoother::new`]) or over the samples it
/// is fed ([`crate::SmootherStream`], which owns and prunes them).
#[derive(Clone, Debug)]
pub struct Smoother<'a> {
    pub(crate) config: SmootherConfig,
    pub(crate) initial: CalibrationPrior,
    /// The IMU samples (all of a dataset's, or a stream's buffer).
    pub(crate) imu: Cow<'a, [ImuSample]>,
    pub(crate) global_poses: Cow<'a, [GlobalPose]>,
    /// Ground truth for the first keyframe's state ([`initial_state`]).
    pub(crate) truth: Cow<'a, [GroundTruth]>,
    /// The context without its IMU samples ([`Smoother::context`] adds them).
    pub(crate) base: Context<'static>,
    pub(crate) window: Option<Window>,
    /// Next global pose not yet tied to a keyframe.
    pub(crate) next_global: usize,
    next_keyframe: u64,
    /// Normal equations at the estimates of the last solve.
    last: Option<NormalEquations>,
    /// The monitor's latest verdict (held in the next solve when protection is on).
    current: Vec<InformationFlag>,
    /// Every flag raised, in time order (the motion's held directions among them).
    flags: Vec<InformationFlag>,
    /// The motion classifier, when protection holds the motion's directions (`monitor.hold`).
    motion: Option<MotionHold>,
    /// The covariance of the initial prior, set with the first keyframe.
    initial_covariance: Option<JointCovariance>,
    /// The joint covariance at the estimate of the last step.
    last_joint_covariance: Option<JointCovariance>,
    /// Features tested and rejected by the chi-squared gate (`features.rs`), over the run.
    gate_count: GateCount,
    rejections: RejectionCheck,
    /// IMU time at which the initial calibration prior was removed (`drop_prior_on_inconsistency`,
    /// or the first calibration restart).
    prior_dropped: Option<f64>,
    /// The calibration restarts (`restart_calibration_on_inconsistency`, [`crate::recovery`]).
    pub(crate) recovery: Recovery,
    /// IMU times of the restarts.
    restarts: Vec<f64>,
    /// Frames whose features the gate tested (those the rejection check counts).
    tested_frames: usize,
    /// The smoother as it started and the frames since, while within `restart_replay_horizon`
    /// of the start ([`crate::replay`]).
    pub(crate) replay: Option<Replay<'a>>,
    /// Whether a restart in the current step asked for a replay at its end.
    replay_requested: bool,
    /// Whether this is a replay's copy ([`crate::replay`]).
    pub(crate) replaying: bool,
}

impl<'a> Smoother<'a> {
    /// A smoother for `dataset`; fails on an invalid configuration.
    pub fn new(dataset: &'a Dataset, config: &SmootherConfig) -> Result<Self, SmootherError> {
        let data = (
            Cow::Borrowed(dataset.imu.as_slice()),
            Cow::Borrowed(dataset.global_poses.as_slice()),
            Cow::Borrowed(dataset.groundtruth.as_slice()),
        );
        Self::over(&dataset.sensor, config, data)
    }

    /// A smoother over `imu`, global poses and ground truth. The gap rule's period is the IMU's
    /// nominal one, `1 / imu.rate_hz` (as the filter's, `vicalib_shared::imu::is_gap`): a
    /// recording's own spacings carry its timestamp jitter.
    pub(crate) fn over(
        sensor: &SensorConfig,
        config: &SmootherConfig,
        (imu, global_poses, truth): Measurements<'a>,
    ) -> Result<Self, SmootherError> {
        config.validate().map_err(SmootherError::Config)?;
        let mut smoother = Self {
            config: config.clone(),
            initial: sensor.calibration_initial,
            imu,
            global_poses,
            truth,
            base: Context {
                imu: &[],
                imu_period: 1.0 / sensor.imu.rate_hz,
                noise: sensor.imu.noise,
                features: FeatureModel::new(sensor, config.huber),
                global_pose: sensor.global_pose,
            },
            window: None,
            next_global: 0,
            next_keyframe: 0,
            last: None,
            current: Vec::new(),
            flags: Vec::new(),
            motion: MotionHold::for_estimator(
                &config.monitor,
                sensor,
                sensor.global_pose.is_some(),
                config.estimate,
            ),
            initial_covariance: None,
            last_joint_covariance: None,
            gate_count: (0, 0),
            rejections: RejectionCheck::default(),
            prior_dropped: None,
            recovery: Recovery::Idle,
            restarts: Vec::new(),
            tested_frames: 0,
            replay: None,
            replay_requested: false,
            replaying: false,
        };
        if config.restart_replay_horizon > 0.0 {
            smoother.replay = Some(Replay::new(&smoother));
        }
        Ok(smoother)
    }

    /// The context of the factors: the IMU samples with [`Smoother::base`].
    pub(crate) fn context(&self) -> Context<'_> {
        with_imu(&self.base, &self.imu)
    }

    /// The IMU time of `frame` at the current `t_d` estimate, `stamp - t_d_hat`.
    pub(crate) fn imu_time(&self, frame: &Frame) -> f64 {
        let t_d = self
            .window
            .as_ref()
            .map_or(self.initial.guess.t_d, |w| w.calibration.t_d);
        frame.stamp - t_d
    }

    /// Adds the keyframe of `frame` (at IMU time `stamp - t_d_hat`) with its IMU factor, global poses
    /// and feature sightings. Returns `false` (and adds nothing) when that time is outside the IMU
    /// samples or not after the newest keyframe.
    pub fn add_frame(&mut self, frame: &Frame) -> Result<bool, SmootherError> {
        let imu: &[ImuSample] = &self.imu;
        let period = self.base.imu_period;
        let t = self.imu_time(frame);
        let Ok(sample) = interpolate(imu, t) else {
            return Ok(false);
        };
        // No keyframe inside an IMU gap: its pose would rest on interpolated readings only.
        if crosses_gap(imu, period, t, t) {
            return Ok(false);
        }
        let id = self.next_keyframe;
        match &mut self.window {
            None => {
                // A replay starts from the ground truth the online run started from: no keyframe
                // before it (at a larger `t_d` the first frames come earlier, `replay.rs`).
                if self.replaying && self.truth.first().is_some_and(|g| t < g.t) {
                    return Ok(false);
                }
                let state = initial_state(&self.truth, imu, &self.base.noise, t)?;
                let initial = &self.initial;
                self.window = Some(Window {
                    keyframes: Vec::new(),
                    imu_factors: Vec::new(),
                    global_poses: Vec::new(),
                    features: BTreeMap::new(),
                    tracks: BTreeMap::new(),
                    calibration: initial.guess,
                    prior: Prior::initial(id, &state, &self.config.initial_state_sigma, initial),
                    next_feature: 0,
                });
                self.push_keyframe(frame, t, sample.w, state);
                self.next_global = self.global_poses.partition_point(|g| g.t < t);
                self.initial_covariance = self.prior_covariance(t)?;
            }
            Some(window) => {
                let Some(newest) = window.keyframes.last() else {
                    return Ok(false);
                };
                if t < newest.t + MIN_KEYFRAME_GAP {
                    return Ok(false);
                }
                let span = (newest.t, t);
                let checks = &self.config.imu_checks;
                let noise = &interval_noise(imu, period, span, &self.base.noise, checks);
                let s = &newest.state;
                let state = propagate(s, imu, newest.t, t, noise)?.state;
                let pre = Preintegrated::new(imu, newest.t, t, &s.b_g, &s.b_a, noise)?;
                window.imu_factors.push(ImuFactor::new(pre, noise)?);
                let from = newest.id;
                let globals = &self.global_poses;
                while self.next_global < globals.len() && globals[self.next_global].t < t {
                    let g = &globals[self.next_global];
                    window.global_poses.push(GlobalPoseLink {
                        keyframe: from,
                        t: g.t,
                        measured: ImuPose {
                            r_ig: g.r_ig,
                            p_gi: g.p_gi,
                        },
                    });
                    self.next_global += 1;
                }
                self.push_keyframe(frame, t, sample.w, state);
            }
        }
        Ok(true)
    }

    fn push_keyframe(
        &mut self,
        frame: &Frame,
        t: f64,
        w_m: vicalib_shared::geometry::Vec3,
        state: vicalib_shared::state::ImuState,
    ) {
        let id = self.next_keyframe;
        self.next_keyframe += 1;
        let Some(window) = self.window.as_mut() else {
            return;
        };
        window.keyframes.push(Keyframe {
            id,
            stamp: frame.stamp,
            t,
            t_d_lin: window.calibration.t_d,
            w_m,
            state,
        });
        let context = with_imu(&self.base, &self.imu);
        add_sightings(
            &context,
            window,
            id,
            &frame.observations,
            self.config.initial_depth,
        );
        let (tested, rejected) = activate(
            &context,
            window,
            self.config.min_observations,
            self.config.feature_gate,
        );
        self.gate_count.0 += tested;
        self.gate_count.1 += rejected;
        let check = &self.config.prior_check;
        let reported = self.rejections.detections.len();
        self.rejections.record(check, t, (tested, rejected));
        if tested > 0 {
            self.tested_frames += 1;
        }
        if self.rejections.detections.len() > reported {
            // A first report on the check's first full window of frames: the initial estimate
            // was rejected from the start (`recovery.rs`); later ones restart only after that.
            let initial = reported == 0 && self.tested_frames == check.frames;
            let restart = self.config.restart_calibration_on_inconsistency
                && (initial || !self.restarts.is_empty());
            if restart {
                self.restart_calibration(t);
            } else {
                self.drop_calibration_prior(t);
            }
        }
    }

    /// On a report that the data contradict the estimate, removes the initial calibration prior
    /// from the marginalization prior, once (`drop_prior_on_inconsistency`): centred on a guess
    /// the data reject, it would otherwise keep pulling the calibration toward it.
    fn drop_calibration_prior(&mut self, t: f64) {
        let Some(window) = self.window.as_mut() else {
            return;
        };
        if self.config.drop_prior_on_inconsistency && self.prior_dropped.is_none() {
            window.prior.remove_initial_calibration(&self.initial);
            self.prior_dropped = Some(t);
        }
    }

    /// Restarts the calibration at IMU time `t` ([`crate::recovery`]): the prior's calibration
    /// restarted at the current estimate with the restart sigmas ([`Prior::restart_calibration`],
    /// `vicalib_shared::restart::RESTART_SIGMAS`), which removes the initial calibration prior too.
    fn restart_calibration(&mut self, t: f64) {
        if self.window.is_none() {
            return;
        }
        self.recovery = Recovery::Restarted;
        self.restarts.push(t);
        self.prior_dropped.get_or_insert(t);
        self.restart_prior();
        let horizon = self.config.restart_replay_horizon;
        self.replay_requested = self.replay.as_ref().is_some_and(|r| r.reaches(t, horizon));
        // A rewind must not return to a calibration from before the restart (the rejected one),
        // as in the filter's re-initialization.
        if let Some(monitor) = self.motion.as_mut() {
            monitor.forget_calibration_history();
        }
    }

    /// The prior's part of [`Smoother::restart_calibration`].
    pub(crate) fn restart_prior(&mut self) {
        let Some(window) = self.window.as_mut() else {
            return;
        };
        let (theta, p, t_d) = RESTART_SIGMAS;
        let sigmas = CalibrationPrior {
            guess: window.calibration,
            sigma_theta: theta,
            sigma_p: p,
            sigma_t_d: t_d,
        };
        window
            .prior
            .restart_calibration(window.calibration, &calibration_information(&sigmas));
    }

    /// Solves the window (Levenberg-Marquardt, [`crate::solver`]), holding the directions of the
    /// monitor's latest verdict and of the motion's class as `monitor.hold` says when protection
    /// is on, then gives the monitor's verdict on the solved window when it is active and the
    /// newest keyframe to the motion classifier ([`crate::protection`]).
    pub fn solve(&mut self) -> Result<SolveReport, SmootherError> {
        let context = with_imu(&self.base, &self.imu);
        let window = self.window.as_mut().ok_or(SmootherError::NoFrames)?;
        let monitor = self.config.monitor;
        let motion = self.motion.as_ref().map_or(&[][..], MotionHold::current);
        let held = held_flags(&monitor, &self.current, motion);
        let held = HeldBasis::new(&held, window.calibration_offset());
        let (report, system) = solve(&context, window, &self.config, held.as_ref())?;
        let reference = system.h.clone();
        self.last = Some(system);
        if monitor.is_active() {
            self.monitor(&reference)?;
        }
        self.classify_motion();
        Ok(report)
    }

    /// Gives the motion classifier the IMU up to the newest keyframe and its solved state, and
    /// records the directions its class now holds; when the class starts holding them and
    /// `monitor.rewind` is on, rewinds the window's calibration along them before the next, held,
    /// solve (`vicalib_shared::monitor::rewind`; no covariance to touch: the next solve
    /// relinearizes). No-op without the classifier.
    fn classify_motion(&mut self) {
        let (Some(motion), Some(window)) = (self.motion.as_mut(), self.window.as_mut()) else {
            return;
        };
        let Some(newest) = window.keyframes.last() else {
            return;
        };
        motion.push_imu_until(&self.imu, newest.t);
        let sample = StateSample {
            t: newest.t,
            state: newest.state,
        };
        let held = motion.push_state(sample, &window.calibration.r_ci);
        self.flags.extend_from_slice(held);
        if let Some(rewind) = motion.rewind(newest.t, &window.calibration, None) {
            window.calibration = window.calibration.perturbed(rewind.delta.as_slice());
            self.flags.extend(rewind.flags);
        }
    }

    /// The verdict on the window's measurement information, `reference` its information with the
    /// prior at the same estimates.
    fn monitor(&mut self, reference: &DMatrix<f64>) -> Result<(), SmootherError> {
        let (Some(window), Some(h)) = (&self.window, self.information(false)?) else {
            return Ok(());
        };
        let t = window.keyframes.last().map_or(0.0, |k| k.t);
        let monitor = &self.config.monitor;
        let sigmas = monitor.reference_sigmas(&self.initial);
        let offset = window.calibration_offset();
        let estimated = &self.config.estimate;
        self.current = window_flags(t, reference, &h, offset, estimated, &sigmas, monitor.ratio)
            .ok_or(SmootherError::Singular)?;
        self.flags.extend_from_slice(&self.current);
        Ok(())
    }

    /// Every weak-direction flag the monitor raised (one per direction per solve; empty when the
    /// monitor is off).
    pub fn flags(&self) -> &[InformationFlag] {
        &self.flags
    }

    /// Moves the flags out.
    pub fn take_flags(&mut self) -> Vec<InformationFlag> {
        std::mem::take(&mut self.flags)
    }

    /// Marginalizes the oldest keyframe once the window holds `config.window` keyframes.
    pub fn marginalize_if_full(&mut self) -> Result<(), SmootherError> {
        let context = with_imu(&self.base, &self.imu);
        if let Some(window) = self.window.as_mut() {
            if window.keyframes.len() >= self.config.window {
                marginalize_oldest(&context, window)?;
                self.last = None;
            }
        }
        Ok(())
    }

    /// One frame: add it, solve, take the estimate, marginalize. `None` for a skipped frame.
    pub fn step(&mut self, frame: &Frame) -> Result<Option<EstimateSample>, SmootherError> {
        if !self.add_frame(frame)? {
            self.finish_replay(frame);
            return Ok(None);
        }
        self.solve()?;
        self.check_finite()?;
        let estimate = self.estimate_and_joint()?;
        self.last_joint_covariance = estimate.as_ref().map(|(_, joint)| *joint);
        if let Some((sample, _)) = &estimate {
            let (c, covariance) = (&sample.calibration, &sample.calibration_covariance);
            if self
                .recovery
                .must_restart(c, covariance, &self.config.estimate)
            {
                self.restart_calibration(sample.t);
            }
        }
        self.marginalize_if_full()?;
        self.finish_replay(frame);
        Ok(estimate.map(|(sample, _)| sample))
    }

    /// At the end of a step (only [`Smoother::step`] replays; a caller of `add_frame` and `solve`
    /// does not): records the frame for a replay, and replays when a restart asked for it; drops
    /// the replay's data once the frame's IMU time is past the horizon ([`crate::replay`]). The
    /// step's estimate stays the one the online run computed. A replay that fails (a singular
    /// window, say) leaves the plain restart in place.
    fn finish_replay(&mut self, frame: &Frame) {
        let current = self.calibration();
        let t = self.imu_time(frame);
        let newest = self.window.as_ref().and_then(|w| w.keyframes.last());
        let until = newest.map(|k| k.t);
        let first = self.window.as_ref().and_then(|w| w.keyframes.first());
        let Some(replay) = self.replay.as_mut() else {
            return;
        };
        if let Some(first) = first {
            replay.anchor(first.t);
        }
        replay.push_frame(frame);
        let requested = std::mem::take(&mut self.replay_requested);
        if let (true, Some(current), Some(until)) = (requested, current, until) {
            if let Ok(replayed) = replay.run(current, until) {
                self.imu = replay.imu();
                self.adopt(replayed);
            }
        }
        let horizon = self.config.restart_replay_horizon;
        if self.replay.as_ref().is_some_and(|r| !r.reaches(t, horizon)) {
            self.replay = None;
        }
    }

    /// Takes the estimation state of a replay ([`crate::replay`]): the window with its prior, the
    /// global poses it was replayed over, and the last solve (the IMU samples are the replay's
    /// whole buffer, which covers the replayed window). The reports, counts, flags, the
    /// information monitor's verdict (judged against the user's prior sigmas, the replay's
    /// against the restart's) and the motion classifier stay the online run's; the convergence
    /// rule takes its next reference from the next solve (a reference taken in this step, from
    /// the window the replay replaced, is discarded).
    fn adopt(&mut self, replayed: Smoother<'a>) {
        self.window = replayed.window;
        self.global_poses = replayed.global_poses;
        self.next_global = replayed.next_global;
        self.next_keyframe = replayed.next_keyframe;
        self.last = replayed.last;
        self.last_joint_covariance = replayed.last_joint_covariance;
        self.recovery = Recovery::Restarted;
    }

    /// Appends IMU samples fed to a stream, to the replay copy's buffer too.
    pub(crate) fn extend_imu(&mut self, samples: &mut Vec<ImuSample>) {
        if let Some(replay) = self.replay.as_mut() {
            replay.extend_imu(samples);
        }
        self.imu.to_mut().append(samples);
    }

    /// Adds a global pose fed to a stream, to the replay copy's too.
    pub(crate) fn push_global_pose(&mut self, pose: GlobalPose) {
        if let Some(replay) = self.replay.as_mut() {
            replay.push_global_pose(pose);
        }
        self.global_poses.to_mut().push(pose);
    }

    /// The current calibration estimate (`None` before the first keyframe).
    pub fn calibration(&self) -> Option<Calibration> {
        self.window.as_ref().map(|w| w.calibration)
    }

    /// `(tested, rejected)` features of the chi-squared gate over the run (`features.rs`).
    pub fn gate_count(&self) -> GateCount {
        self.gate_count
    }

    /// Every detection of an estimate the data contradict (`vicalib_shared::rejection`).
    pub fn inconsistencies(&self) -> &[Inconsistency] {
        &self.rejections.detections
    }

    /// IMU time at which the initial calibration prior was removed, if it was
    /// (`drop_prior_on_inconsistency`).
    pub fn prior_dropped(&self) -> Option<f64> {
        self.prior_dropped
    }

    /// IMU times of the calibration restarts (`restart_calibration_on_inconsistency`,
    /// [`crate::recovery`]): at the reports that restart and while the calibration converges after
    /// one.
    pub fn calibration_restarts(&self) -> &[f64] {
        &self.restarts
    }

    /// Keyframes in the window.
    pub fn window_len(&self) -> usize {
        self.window.as_ref().map_or(0, |w| w.keyframes.len())
    }

    /// The window, its newest keyframe, and the rows and columns `wanted(k, c)` of the inverse of
    /// the reduced Hessian of the last solve (prior included; fixed calibration blocks have zero
    /// covariance), `k` the newest keyframe's offset and `c` the calibration's. `None` before a
    /// solve.
    fn newest_marginal(
        &self,
        wanted: impl Fn(usize, usize) -> Vec<usize>,
    ) -> Result<Option<NewestMarginal<'_>>, SmootherError> {
        let (Some(window), Some(system)) = (&self.window, &self.last) else {
            return Ok(None);
        };
        let Some(newest) = window.keyframes.last() else {
            return Ok(None);
        };
        let k = KEYFRAME_DIM * (window.keyframes.len() - 1);
        let wanted = wanted(k, window.calibration_offset());
        let fixed = fixed_indices(window, &self.config);
        let block = marginal_covariance(&system.h, &fixed, &wanted)?;
        Ok(Some((window, newest, block)))
    }

    /// The newest keyframe with its pose and calibration covariance ([`Smoother::newest_marginal`]).
    /// `None` before a solve.
    pub fn estimate(&self) -> Result<Option<EstimateSample>, SmootherError> {
        Ok(self.estimate_and_joint()?.map(|(sample, _)| sample))
    }

    /// The joint covariance of the newest keyframe's IMU state and the calibration (MODEL order),
    /// like [`Smoother::estimate`]. `None` before a solve and after a marginalization
    /// ([`Smoother::last_joint_covariance`] keeps the one of the last step).
    pub fn joint_covariance(&self) -> Result<Option<JointCovariance>, SmootherError> {
        Ok(self.estimate_and_joint()?.map(|(_, joint)| joint))
    }

    /// [`Smoother::estimate`] and [`Smoother::joint_covariance`] from one factorization: the
    /// estimate's pose and calibration blocks are sub-blocks of the joint covariance.
    fn estimate_and_joint(
        &self,
    ) -> Result<Option<(EstimateSample, JointCovariance)>, SmootherError> {
        let imu_and_calibration =
            |k: usize, c: usize| (k..k + KEYFRAME_DIM).chain(c..c + 7).collect();
        let Some((window, newest, block)) = self.newest_marginal(imu_and_calibration)? else {
            return Ok(None);
        };
        let joint = JointCovariance {
            t: newest.t,
            covariance: SMatrix::from_fn(|i, j| block[(i, j)]),
        };
        // `[theta, p_GI]` of the keyframe, then the calibration.
        let pose = |i: usize| {
            if i < 3 {
                index::THETA + i
            } else {
                index::P + i - 3
            }
        };
        let sample = EstimateSample {
            stamp: newest.stamp,
            t: newest.t,
            imu: newest.state,
            pose_covariance: PoseCovariance::from_fn(|i, j| block[(pose(i), pose(j))]),
            calibration: window.calibration,
            calibration_covariance: CalibrationCovariance::from_fn(|i, j| {
                block[(KEYFRAME_DIM + i, KEYFRAME_DIM + j)]
            }),
        };
        Ok(Some((sample, joint)))
    }

    /// The joint covariance of the run's start: the inverse of the initial prior (first keyframe
    /// and calibration). `None` before the first keyframe.
    pub fn initial_covariance(&self) -> Option<JointCovariance> {
        self.initial_covariance
    }

    /// [`Smoother::joint_covariance`] as it was at the estimate of the last [`Smoother::step`].
    pub fn last_joint_covariance(&self) -> Option<JointCovariance> {
        self.last_joint_covariance
    }

    /// The covariance of a one-keyframe window's prior, at IMU time `t`.
    fn prior_covariance(&self, t: f64) -> Result<Option<JointCovariance>, SmootherError> {
        let Some(window) = &self.window else {
            return Ok(None);
        };
        let wanted: Vec<usize> = (0..KEYFRAME_DIM + 7).collect();
        let fixed = fixed_indices(window, &self.config);
        let block = marginal_covariance(&window.prior.h, &fixed, &wanted)?;
        Ok(Some(JointCovariance {
            t,
            covariance: SMatrix::from_fn(|i, j| block[(i, j)]),
        }))
    }

    /// The window's information matrix (features eliminated), window layout: keyframes oldest first
    /// in MODEL order, then `[theta_c, p_CI, t_d]`; with or without the marginalization prior.
    pub fn information(&self, prior: bool) -> Result<Option<DMatrix<f64>>, SmootherError> {
        let Some(window) = &self.window else {
            return Ok(None);
        };
        let system = linearize(
            &self.context(),
            window,
            Scope::Window { prior },
            FeatureSet::Conditioned,
        )?;
        Ok(Some(system.h))
    }

    /// The gradient `J^T W r` of the window's cost at the current estimates (features eliminated).
    pub fn gradient(&self) -> Result<Option<nalgebra::DVector<f64>>, SmootherError> {
        let Some(window) = &self.window else {
            return Ok(None);
        };
        let scope = Scope::Window { prior: true };
        Ok(Some(
            linearize(&self.context(), window, scope, FeatureSet::Conditioned)?.b,
        ))
    }

    /// The inspection of the window's information with and without the prior
    /// ([`crate::inspection`]). `None` before the first keyframe.
    pub fn inspect(&self) -> Result<Option<HessianReport>, SmootherError> {
        let (Some(with), Some(without)) = (self.information(true)?, self.information(false)?)
        else {
            return Ok(None);
        };
        let Some(window) = &self.window else {
            return Ok(None);
        };
        let (c, Some(newest)) = (window.calibration_offset(), window.keyframes.last()) else {
            return Ok(None);
        };
        let (Some(with_prior), Some(measurements_only)) =
            (inspect(&with, c), inspect_relative_to(&without, &with, c))
        else {
            return Err(SmootherError::Singular);
        };
        Ok(Some(HessianReport {
            end_time: newest.stamp,
            keyframes: window.keyframes.len(),
            with_prior,
            measurements_only,
        }))
    }
}
