//! The smoother fed one measurement at a time, like the filter's `Msckf::feed_*`, holding only what
//! the window needs (and, for the first `restart_replay_horizon` seconds, the replay's copy of the
//! data, `replay.rs`), so that a run of any length takes bounded memory.
//!
//! - IMU samples pass the shared screen (`vicalib_shared::imu::ImuScreen`, the streaming form of
//!   the `screen_all` of `run_smoother`), then enter the smoother's own buffer. The period of
//!   the gap check (`imu_gaps.rs`) is the nominal `1 / imu.rate_hz`, as in a batch run.
//!   A gap longer than `imu_checks.max_gap` is returned as [`SmootherError::ImuGap`] when the
//!   sample after it arrives (a batch run refuses the recording before it starts); the estimates
//!   taken before it are valid, and the stream is not to be fed further.
//! - Frames wait in a queue until the IMU has passed their IMU time `stamp - t_d_hat` (at the
//!   `t_d` estimate of the moment, after the frames before them), then take a [`Smoother::step`].
//!   So each frame is stepped with the same samples around it and the same `t_d` as in
//!   `run_smoother`, and the estimates are the same, bit for bit.
//! - After every step the buffers are pruned: every factor of the window, its re-preintegration
//!   and its marginalization start at a keyframe, so the IMU samples the window can use start at
//!   the sample interval `[s_k, s_k+1]` holding the oldest keyframe's time, with `s_k-1`, which its
//!   interpolant also uses (`vicalib_shared::imu`); the samples before `s_k-1` are dropped, and so
//!   are the global poses already tied to a keyframe. Before the first keyframe
//!   nothing is pruned (its state comes from the start, or from the first 0.2 s at rest).
//! - [`SmootherStream::finish`] releases what the screen holds and steps the frames still waiting
//!   (those past the last IMU sample are skipped, as in a batch run).

use crate::{Smoother, SmootherConfig, SmootherError};
use serde::Serialize;
use std::borrow::Cow;
use std::collections::VecDeque;
use vicalib_shared::dataset::{Frame, GlobalPose, GroundTruth, SensorConfig};
use vicalib_shared::estimate::EstimateSample;
use vicalib_shared::imu::{ImuSample, ImuScreen, ScreenReport};

/// How much a [`SmootherStream`] holds (what bounds its memory).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct StreamSizes {
    /// IMU samples in the buffer.
    pub imu: usize,
    /// Frames waiting for the IMU.
    pub frames: usize,
    /// Global poses not yet tied to a keyframe.
    pub global_poses: usize,
    pub keyframes: usize,
    /// Feature segments in the window.
    pub features: usize,
    /// Estimates not yet taken ([`SmootherStream::take_estimates`]).
    pub estimates: usize,
    /// Frames and IMU samples held for a replay after a restart, during the first
    /// `restart_replay_horizon` seconds (`replay.rs`); zero after it.
    pub replay_frames: usize,
    pub replay_imu: usize,
}

/// A [`Smoother`] over the measurements it is fed (module docs).
#[derive(Clone, Debug)]
pub struct SmootherStream {
    smoother: Smoother<'static>,
    screen: ImuScreen,
    /// The samples the screen released at the last push.
    released: Vec<ImuSample>,
    frames: VecDeque<Frame>,
    estimates: Vec<EstimateSample>,
}

impl SmootherStream {
    /// A stream for `sensor`; the first keyframe's state is propagated from `start` when given
    /// (ground truth, at or before the first frame), else aligned at rest. Fails on an invalid
    /// configuration.
    pub fn new(
        sensor: &SensorConfig,
        config: &SmootherConfig,
        start: Option<GroundTruth>,
    ) -> Result<Self, SmootherError> {
        let data = (
            Cow::Owned(Vec::new()),
            Cow::Owned(Vec::new()),
            Cow::Owned(start.into_iter().collect()),
        );
        Ok(Self {
            smoother: Smoother::over(sensor, config, data)?,
            screen: ImuScreen::new(config.imu_checks),
            released: Vec::new(),
            frames: VecDeque::new(),
            estimates: Vec::new(),
        })
    }

    /// Screens `sample` (in time order) into the buffer and steps the frames it makes ready.
    pub fn feed_imu(&mut self, sample: ImuSample) -> Result<(), SmootherError> {
        let pushed = self.screen.push(sample, &mut self.released);
        self.keep_released();
        pushed.map_err(SmootherError::ImuGap)?;
        self.step_ready(false)
    }

    /// Queues `frame` (in stamp order) and steps it once the IMU has passed it.
    pub fn feed_frame(&mut self, frame: Frame) -> Result<(), SmootherError> {
        self.frames.push_back(frame);
        self.step_ready(false)
    }

    /// Adds a global pose (in time order, before the frames after it are stepped).
    pub fn feed_global_pose(&mut self, pose: GlobalPose) {
        self.smoother.push_global_pose(pose);
    }

    /// The end of the data: the screen's held samples are released and every waiting frame is
    /// stepped.
    pub fn finish(&mut self) -> Result<(), SmootherError> {
        let flushed = self.screen.finish(&mut self.released);
        self.keep_released();
        flushed.map_err(SmootherError::ImuGap)?;
        self.step_ready(true)
    }

    /// Moves out the estimates made so far (the newest keyframe's after each step, as in
    /// `run_smoother`'s history).
    pub fn take_estimates(&mut self) -> Vec<EstimateSample> {
        std::mem::take(&mut self.estimates)
    }

    /// The smoother (its calibration, covariances, flags and reports).
    pub fn smoother(&self) -> &Smoother<'static> {
        &self.smoother
    }

    /// What the IMU screen dropped and bridged so far.
    pub fn screen_report(&self) -> &ScreenReport {
        self.screen.report()
    }

    /// How much the stream holds.
    pub fn sizes(&self) -> StreamSizes {
        let window = self.smoother.window.as_ref();
        let replay = self.smoother.replay.as_ref().map(|r| r.sizes());
        StreamSizes {
            imu: self.smoother.imu.len(),
            frames: self.frames.len(),
            global_poses: self.smoother.global_poses.len() - self.smoother.next_global,
            keyframes: window.map_or(0, |w| w.keyframes.len()),
            features: window.map_or(0, |w| w.features.len()),
            estimates: self.estimates.len(),
            replay_frames: replay.map_or(0, |(frames, _)| frames),
            replay_imu: replay.map_or(0, |(_, imu)| imu),
        }
    }

    /// Moves the released samples into the smoother's buffer.
    fn keep_released(&mut self) {
        self.smoother.extend_imu(&mut self.released);
    }

    /// Steps the waiting frames whose IMU time the buffer has passed (all of them at the `end`).
    fn step_ready(&mut self, end: bool) -> Result<(), SmootherError> {
        while let Some(frame) = self.frames.front() {
            let last = self.smoother.imu.last().map_or(f64::NEG_INFINITY, |s| s.t);
            if !end && last <= self.smoother.imu_time(frame) {
                break;
            }
            let Some(frame) = self.frames.pop_front() else {
                break;
            };
            if let Some(sample) = self.smoother.step(&frame)? {
                self.estimates.push(sample);
            }
            self.prune();
        }
        Ok(())
    }

    /// Drops what no factor of the window can use again (module docs).
    fn prune(&mut self) {
        let smoother = &mut self.smoother;
        let Some(oldest) = smoother.window.as_ref().and_then(|w| w.keyframes.first()) else {
            return;
        };
        let keep_from = smoother
            .imu
            .partition_point(|s| s.t <= oldest.t)
            .saturating_sub(2);
        smoother.imu.to_mut().drain(..keep_from);
        let tied = std::mem::take(&mut smoother.next_global);
        smoother.global_poses.to_mut().drain(..tied);
    }
}
