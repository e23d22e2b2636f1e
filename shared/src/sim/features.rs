//! Feature tracks: a persistent landmark map observed frame after frame by the aiding sensor.
//!
//! Each frame is stamped `s` on the sensor clock and taken at IMU time `s - t_d`, from the true pose
//! and extrinsics. It first continues the tracks whose landmarks still project into the image with
//! positive depth, oldest first; then, while fewer than `per_frame` are tracked, it spawns landmarks at
//! uniformly random pixels and depths in `[min_depth, max_depth]`, back-projected through the
//! camera's undistortion and the true pose. So every frame sees `per_frame` features and the track
//! lengths follow from the motion (and `max_track_length`, when set).
//!
//! A track ends the first frame its landmark is not observed. The landmark stays in the map (and in
//! `landmarks.csv`) but is not observed again: each feature id is one unbroken run of frames, as a
//! frame-to-frame tracker without loop closure gives. Observations carry pixel noise `N(0,
//! pixel_sigma^2)` on `u` and `v`, and range noise `N(0, range_sigma^2)` when range is measured.

use super::clock::Period;
use super::config::{FeatureConfig, SimConfig};
use super::noise::gaussian;
use crate::dataset::{ns_to_seconds, CameraConfig, FeatureObservation, Frame, Landmark};
use crate::geometry::Vec3;
use crate::sensors::{feature_in_sensor, PinholeRadtan, PoseAtMeasurement};
use crate::state::Calibration;
use crate::trajectory::Trajectory;
use nalgebra::Vector2;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Random pixels tried for each landmark to spawn before a frame gives up (only a strongly
/// distorted lens, whose undistortion fails near the corners, needs more than one).
const SPAWN_ATTEMPTS: usize = 100;

/// The frames of a simulation and the landmark map they observe (ids are indices).
pub(super) struct FeatureRecord {
    pub frames: Vec<Frame>,
    pub landmarks: Vec<Landmark>,
}

/// The frames whose IMU time `stamp - t_d` lies in `[first, last]` (the IMU span), along
/// `trajectory`, drawing landmarks and noise from `rng`. Frames are not kept when nothing is in view
/// (a dataset cannot hold them).
pub(super) fn simulate_features(
    trajectory: &dyn Trajectory,
    config: &SimConfig,
    (first, last): (f64, f64),
    rng: &mut ChaCha8Rng,
) -> FeatureRecord {
    let t_d = config.calibration_truth.t_d;
    let mut tracker = Tracker {
        camera: &config.camera,
        calibration: &config.calibration_truth,
        settings: &config.features,
        landmarks: Vec::new(),
        tracks: Vec::new(),
    };
    let frames = Period::from_rate(config.camera.rate_hz)
        .ticks(first + t_d, last + t_d)
        .map(ns_to_seconds)
        .filter(|stamp| (first..=last).contains(&(stamp - t_d)))
        .map(|stamp| {
            let pose = PoseAtMeasurement::from_kinematics(&trajectory.kinematics(stamp - t_d));
            tracker.frame(stamp, &pose, rng)
        })
        .filter(|frame| !frame.observations.is_empty())
        .collect();
    FeatureRecord {
        frames,
        landmarks: tracker.landmarks,
    }
}

/// A landmark being tracked: its id and the frames that have observed it.
struct Track {
    id: u64,
    length: usize,
}

/// A landmark as the sensor sees it in one frame.
struct View {
    /// Noise-free pixel (inside the image).
    pixel: Vector2<f64>,
    /// The landmark in the sensor frame.
    p_cf: Vec3,
}

struct Tracker<'a> {
    camera: &'a CameraConfig,
    calibration: &'a Calibration,
    settings: &'a FeatureConfig,
    landmarks: Vec<Landmark>,
    /// The tracks observed in the last frame, oldest first.
    tracks: Vec<Track>,
}

impl Tracker<'_> {
    /// The observations of the frame stamped `stamp`, taken at `pose` (the module's rules).
    fn frame(&mut self, stamp: f64, pose: &PoseAtMeasurement, rng: &mut ChaCha8Rng) -> Frame {
        let max_length = self.settings.max_track_length.unwrap_or(usize::MAX);
        let mut views = Vec::with_capacity(self.settings.per_frame);
        let mut tracks = Vec::with_capacity(self.settings.per_frame);
        for track in self.tracks.drain(..) {
            let p_gf = &self.landmarks[track.id as usize].p_gf;
            let view = in_view(&self.camera.model, self.calibration, pose, p_gf);
            if let Some(view) = view.filter(|_| track.length < max_length) {
                views.push(view);
                tracks.push(Track {
                    id: track.id,
                    length: track.length + 1,
                });
            }
        }
        while tracks.len() < self.settings.per_frame {
            let Some((landmark, view)) = self.spawn(pose, rng) else {
                break;
            };
            tracks.push(Track {
                id: landmark.id,
                length: 1,
            });
            views.push(view);
            self.landmarks.push(landmark);
        }
        let observations = tracks
            .iter()
            .zip(&views)
            .map(|(track, view)| self.measure(track.id, view, rng))
            .collect();
        self.tracks = tracks;
        Frame {
            stamp,
            observations,
        }
    }

    /// A new landmark in view of `pose`, at a random pixel and depth; `None` if none was found in
    /// [`SPAWN_ATTEMPTS`] pixels.
    fn spawn(&self, pose: &PoseAtMeasurement, rng: &mut ChaCha8Rng) -> Option<(Landmark, View)> {
        let camera = &self.camera.model;
        let (width, height) = (f64::from(camera.width), f64::from(camera.height));
        let c = self.calibration;
        for _ in 0..SPAWN_ATTEMPTS {
            let pixel = Vector2::new(rng.random_range(0.0..width), rng.random_range(0.0..height));
            let depth = rng.random_range(self.settings.min_depth..=self.settings.max_depth);
            let Ok(m) = camera.undistort(&pixel) else {
                continue;
            };
            let p_cf = Vec3::new(m.x, m.y, 1.0) * depth;
            // p_Cf = R_CI R_IG (p_Gf - p_GI) + p_CI, solved for p_Gf.
            let p_if = c.r_ci.inverse() * (p_cf - c.p_ci);
            let p_gf = pose.r_ig.inverse() * p_if + pose.p_gi;
            if let Some(view) = in_view(camera, c, pose, &p_gf) {
                let id = self.landmarks.len() as u64;
                return Some((Landmark { id, p_gf }, view));
            }
        }
        None
    }

    /// The noisy measurement of landmark `id` seen as `view`.
    fn measure(&self, id: u64, view: &View, rng: &mut ChaCha8Rng) -> FeatureObservation {
        let sigma = self.camera.pixel_sigma;
        let uv = view.pixel + Vector2::new(gaussian(rng, sigma), gaussian(rng, sigma));
        let range = self
            .camera
            .measurement
            .measures_range()
            .then(|| view.p_cf.norm() + gaussian(rng, self.camera.range_sigma));
        FeatureObservation { id, uv, range }
    }
}

/// How the sensor sees `p_gf` from `pose`: `None` unless it projects into the image with positive
/// depth.
fn in_view(
    camera: &PinholeRadtan,
    calibration: &Calibration,
    pose: &PoseAtMeasurement,
    p_gf: &Vec3,
) -> Option<View> {
    let p_cf = feature_in_sensor(pose, calibration, p_gf).p_cf;
    let (pixel, _) = camera.project(&p_cf)?;
    camera.contains(&pixel).then_some(View { pixel, p_cf })
}
