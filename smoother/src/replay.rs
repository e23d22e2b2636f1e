//! Re-linearization by replay: a calibration restart early in the run re-runs the smoother from
//! its start, from the current calibration (`[smoother] restart_replay_horizon`).
//!
//! A restart ([`crate::recovery`]) replaces the prior's calibration information by a weak prior,
//! because that information was linearized at calibrations the data rejected: a marginalized
//! factor keeps its Jacobians, so only re-evaluating its measurements at a better calibration can
//! correct it. A fixed-lag smoother has dropped those measurements, so a restart alone loses them
//! too, and the final estimate rests on the data after the last restart only (on the fault test's
//! seed the last is at 12.3 s of 40, and it ends 7.4 mm off where the clean run ends 2.5 mm).
//!
//! So for the first `restart_replay_horizon` seconds of IMU time the smoother keeps a copy of
//! itself as it started, with every frame it has stepped (and, fed as a stream, every IMU sample
//! and global pose). A restart within that time re-runs the copy over those frames with its
//! initial calibration prior replaced by the current estimate at the restart sigmas
//! (`vicalib_shared::restart::RESTART_SIGMAS`), and the replayed window, prior and buffers replace
//! the smoother's. Every measurement so far is then linearized again from a calibration the
//! restarts have brought closer to the optimum, with the whole run's information: the replay is
//! the run the smoother would have made with that initial guess.
//!
//! Why from the start and not from the first restart: the keyframes a restart leaves in the window
//! and the prior's information on them were estimated at the rejected calibration. A replay from a
//! copy taken just after the first restart (tried first) kept them, and on the fault test's seed
//! its estimate stayed biased (35 mm and +5.9 ms off at 12 s, with an 11 mm `p_CI` sigma; 16.6 mm
//! off at the end); the run from the start at the estimate of 2.6 s, 5.1 s or 9.9 s ends 3.2, 2.6
//! and 2.4 mm off (docs/RELIABILITY.md, "Sensor faults").
//!
//! The replay steps the frames over the IMU samples the online step had (up to the first after
//! its keyframe's time), as a stream would. A frame the replay's `t_d` places after them (when the
//! replay lowers `t_d` by more than the IMU's lead) is skipped there and so is missing from the
//! adopted window: its observations are lost, and the next keyframe's IMU factor spans the gap.
//! At most the frames within that change of `t_d` before the restart are lost this way.
//!
//! A replay that fails (a singular window, say) leaves the plain restart in place. Only
//! [`Smoother::step`] replays.
//!
//! The replay makes no reaction of its own (no restart, no prior removal, no convergence test):
//! the online smoother's rule judges its result as it judges any restart's, from the next solve
//! on. What stays the online run's: the estimates already returned, the reports, gate counts,
//! flags and the motion classifier's history (what happened as the data came).
//!
//! Bound: once the newest keyframe is past the horizon the copy and its frames are dropped, and
//! later restarts are plain ones. So the data held and the work of one replay are bounded by the
//! horizon (20 s by default: 200 frames of 100 features at 10 Hz and 8000 IMU samples at 400 Hz,
//! about 1 MB, and a replay of at most 200 steps). A wrong initial calibration is reported on the
//! rejection check's first full window of frames, well within it.

use crate::{Smoother, SmootherError};
use std::borrow::Cow;
use vicalib_shared::dataset::{CalibrationPrior, Frame, GlobalPose};
use vicalib_shared::imu::ImuSample;
use vicalib_shared::restart::RESTART_SIGMAS;
use vicalib_shared::state::Calibration;

/// The smoother as it started and the frames stepped since (module docs).
#[derive(Clone, Debug)]
pub(crate) struct Replay<'a> {
    start: Box<Smoother<'a>>,
    frames: Vec<Frame>,
    /// Whether the copy's ground truth is reduced to the sample the online run started from.
    anchored: bool,
}

impl<'a> Replay<'a> {
    /// The copy of `smoother`, before its first frame, that replays with no reaction of its own.
    pub(crate) fn new(smoother: &Smoother<'a>) -> Self {
        let mut start = smoother.clone();
        start.replay = None;
        start.replaying = true;
        start.config.restart_calibration_on_inconsistency = false;
        start.config.drop_prior_on_inconsistency = false;
        start.config.restart_replay_horizon = 0.0;
        Self {
            start: Box::new(start),
            frames: Vec::new(),
            anchored: false,
        }
    }

    /// Once, at the online run's first keyframe (IMU time `t`): the copy keeps only the ground
    /// truth sample that keyframe's state came from (the last at or before `t`), so that the replay
    /// starts from the same state whatever its `t_d` (propagated forward from it; no keyframe
    /// before it), as a stream, which is given that one sample, does.
    pub(crate) fn anchor(&mut self, t: f64) {
        if std::mem::replace(&mut self.anchored, true) {
            return;
        }
        let before = self.start.truth.partition_point(|g| g.t <= t);
        if let Some(g) = before.checked_sub(1).map(|i| self.start.truth[i]) {
            self.start.truth = Cow::Owned(vec![g]);
        }
    }

    /// Whether IMU time `t` is within `horizon` of the first IMU sample (the frames' IMU times are
    /// tested, so that the copy is dropped whether or not keyframes form).
    pub(crate) fn reaches(&self, t: f64, horizon: f64) -> bool {
        self.start.imu.first().is_none_or(|s| t - s.t <= horizon)
    }

    /// The frames and IMU samples held.
    pub(crate) fn sizes(&self) -> (usize, usize) {
        (self.frames.len(), self.start.imu.len())
    }

    /// Records a frame the online smoother stepped (or skipped).
    pub(crate) fn push_frame(&mut self, frame: &Frame) {
        self.frames.push(frame.clone());
    }

    /// Adds IMU samples fed to a stream (a dataset's smoother borrows all of them from the start).
    pub(crate) fn extend_imu(&mut self, samples: &[ImuSample]) {
        self.start.imu.to_mut().extend_from_slice(samples);
    }

    /// Adds a global pose fed to a stream.
    pub(crate) fn push_global_pose(&mut self, pose: GlobalPose) {
        self.start.global_poses.to_mut().push(pose);
    }

    /// The IMU samples held (a stream's, from its start; a dataset's, all).
    pub(crate) fn imu(&self) -> Cow<'a, [ImuSample]> {
        self.start.imu.clone()
    }

    /// The copy re-run over the frames with the initial calibration prior at `current` and the
    /// restart sigmas (module docs), over the IMU samples up to the first after IMU time `until`
    /// (the online step's keyframe): those a stream has when it steps that frame, so that a batch
    /// run and a stream replay over the same samples.
    pub(crate) fn run(
        &self,
        current: Calibration,
        until: f64,
    ) -> Result<Smoother<'a>, SmootherError> {
        let mut replayed = (*self.start).clone();
        let available =
            (replayed.imu.partition_point(|s| s.t <= until) + 1).min(replayed.imu.len());
        match &mut replayed.imu {
            Cow::Borrowed(all) => *all = &all[..available],
            Cow::Owned(held) => held.truncate(available),
        }
        let (theta, p, t_d) = RESTART_SIGMAS;
        replayed.initial = CalibrationPrior {
            guess: current,
            sigma_theta: theta,
            sigma_p: p,
            sigma_t_d: t_d,
        };
        for frame in &self.frames {
            replayed.step(frame)?;
        }
        Ok(replayed)
    }
}
