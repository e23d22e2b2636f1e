//! What the window holds: keyframes, the IMU factors between them, global pose measurements, the
//! features with their observations, the calibration and the marginalization prior.
//!
//! Layout of the window's error state (internal order, exported blocks keep MODEL order): keyframe
//! `i` (oldest first) at `15 i` in MODEL order `[theta, b_g, v, b_a, p]`, then the calibration
//! `[theta_c, p_CI, t_d]` at `15 K`.

use crate::prior::Prior;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use vicalib_shared::geometry::Vec3;
use vicalib_shared::imu::ImuFactor;
use vicalib_shared::sensors::{shifted_pose, ImuPose, ShiftedPose};
use vicalib_shared::state::{Calibration, ImuState};

/// Dimension of a keyframe's error state.
pub(crate) const KEYFRAME_DIM: usize = 15;
/// Dimension of the calibration error `[theta_c, p_CI, t_d]`.
pub(crate) const CALIBRATION_DIM: usize = 7;
/// Offset of `t_d` inside the calibration block.
pub(crate) const TD: usize = 6;

/// The state of one camera frame: the IMU state at the fixed IMU time `t = stamp - t_d_lin`.
///
/// The frame was taken at IMU time `stamp - t_d`; the keyframe does not move when `t_d` does (its IMU
/// factors keep their intervals): the pose at the measurement is the state extrapolated over the gap
/// `t_d - t_d_lin` ([`shifted_pose`]), so a change of `t_d` shifts the measurement in time.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Keyframe {
    pub id: u64,
    /// Sensor stamp of the frame (s, sensor clock).
    pub stamp: f64,
    /// IMU time of the state (s).
    pub t: f64,
    /// The `t_d` estimate the keyframe was created with.
    pub t_d_lin: f64,
    /// Gyroscope reading at `t`.
    pub w_m: Vec3,
    pub state: ImuState,
}

impl Keyframe {
    /// The pose at the frame's measurement time `stamp - t_d` and its Jacobians.
    pub(crate) fn at_measurement(&self, t_d: f64) -> ShiftedPose {
        shifted_pose(&self.state, &self.w_m, t_d - self.t_d_lin)
    }
}

/// A global pose measurement (at IMU time `t`) tied to the keyframe whose interval holds `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GlobalPoseLink {
    pub keyframe: u64,
    pub t: f64,
    pub measured: ImuPose,
}

/// One measurement `z` (rows of `MeasurementKind::stack`, zero-padded) of a feature by a keyframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Sighting {
    pub keyframe: u64,
    pub z: Vector3<f64>,
}

/// A feature: anchored inverse depth `[alpha, beta, rho]` in the camera of its first keyframe.
///
/// A track is cut into segments: a segment ends (is marginalized with all its sightings) when its
/// anchor leaves the window, and a later sighting of the same track starts a new segment, so each
/// measurement is used once and the prior never holds a feature.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Feature {
    /// The dataset's feature id.
    pub track: u64,
    pub anchor: u64,
    pub params: Vec3,
    pub sightings: Vec<Sighting>,
    /// Whether it has enough sightings and a refined depth, so it enters the solve.
    pub active: bool,
}

/// The estimates of a window, to restore after a rejected step.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Snapshot {
    keyframes: Vec<ImuState>,
    calibration: Calibration,
    features: Vec<Vec3>,
}

/// Everything the window holds.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Window {
    /// Oldest first, consecutive ids.
    pub keyframes: Vec<Keyframe>,
    /// `imu_factors[i]` links `keyframes[i]` and `keyframes[i + 1]`.
    pub imu_factors: Vec<ImuFactor>,
    pub global_poses: Vec<GlobalPoseLink>,
    /// By segment key (increasing with creation).
    pub features: BTreeMap<u64, Feature>,
    /// Live segment of each track.
    pub tracks: BTreeMap<u64, u64>,
    pub calibration: Calibration,
    pub prior: Prior,
    pub next_feature: u64,
}

impl Window {
    /// Position of keyframe `id` in the window (ids are consecutive); `None` when not in it.
    pub(crate) fn position(&self, id: u64) -> Option<usize> {
        let first = self.keyframes.first()?.id;
        let i = usize::try_from(id.checked_sub(first)?).ok()?;
        (i < self.keyframes.len()).then_some(i)
    }

    /// Dimension of the window's error state (features eliminated).
    pub(crate) fn dim(&self) -> usize {
        KEYFRAME_DIM * self.keyframes.len() + CALIBRATION_DIM
    }

    /// Offset of the calibration block.
    pub(crate) fn calibration_offset(&self) -> usize {
        KEYFRAME_DIM * self.keyframes.len()
    }

    pub(crate) fn snapshot(&self) -> Snapshot {
        Snapshot {
            keyframes: self.keyframes.iter().map(|k| k.state).collect(),
            calibration: self.calibration,
            features: self.features.values().map(|f| f.params).collect(),
        }
    }

    pub(crate) fn restore(&mut self, snapshot: &Snapshot) {
        for (k, s) in self.keyframes.iter_mut().zip(&snapshot.keyframes) {
            k.state = *s;
        }
        self.calibration = snapshot.calibration;
        for (f, p) in self.features.values_mut().zip(&snapshot.features) {
            f.params = *p;
        }
    }
}
