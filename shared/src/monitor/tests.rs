//! The classifier on every motion of the simulator, on truth and with a noisy IMU.

use super::motion::{classify_stream, Classification, MotionMonitorConfig, StateSample};
use crate::dataset::Dataset;
use crate::geometry::Vec3;
use crate::sim::{simulate, FeatureConfig, SimConfig};
use crate::trajectory::Motion;

const DURATION: f64 = 12.0;
/// Ground truth is at every IMU sample (400 Hz); the classifier gets states at the camera's 10 Hz.
const STATE_STRIDE: usize = 40;

fn dataset(motion: Motion, noisy: bool, seed: u64) -> Dataset {
    let config = SimConfig {
        seed,
        motion,
        duration: Some(DURATION),
        features: FeatureConfig {
            per_frame: 2,
            ..FeatureConfig::default()
        },
        ..SimConfig::default()
    };
    let config = if noisy { config } else { config.noise_free() };
    simulate(&config).expect("simulates")
}

/// Classifications of every window of `data`, from its ground truth states at 10 Hz.
fn timeline(data: &Dataset, config: &MotionMonitorConfig) -> Vec<(f64, Classification)> {
    let states: Vec<StateSample> = data
        .groundtruth
        .iter()
        .step_by(STATE_STRIDE)
        .map(StateSample::from)
        .collect();
    let imu = &data.sensor.imu;
    let thresholds = config.thresholds(&imu.noise, 1.0 / imu.rate_hz, 0.1);
    classify_stream(&data.imu, &states, config.window_s, &thresholds)
}

/// Fraction of windows classified as `expected`, and the largest angle (rad) of their axes from `axis`.
fn score(timeline: &[(f64, Classification)], expected: Motion, axis: Option<Vec3>) -> (f64, f64) {
    let hits: Vec<&Classification> = timeline
        .iter()
        .map(|(_, c)| c)
        .filter(|c| c.motion == expected)
        .collect();
    let angle = hits
        .iter()
        .filter_map(|c| Some(c.axis?.angle(&axis?)))
        // A plane's normal has no sign.
        .map(|a| {
            if expected == Motion::OneAxisTranslationTwoAxisRotation {
                a.min(std::f64::consts::PI - a)
            } else {
                a
            }
        })
        .fold(0.0, f64::max);
    (hits.len() as f64 / timeline.len() as f64, angle)
}

#[test]
fn every_motion_is_recognized_with_its_axis_on_truth_and_noisy_imu() {
    let y = Some(Vec3::y());
    // (motion, axis in {I}, window (s), least fraction of windows recognized)
    let cases = [
        (Motion::Random, None, 1.5, 1.0),
        (Motion::Static, None, 1.5, 1.0),
        (Motion::PureTranslation, None, 1.5, 1.0),
        (Motion::OneAxisRotation, y, 1.5, 1.0),
        (Motion::CircularPlanar, y, 1.5, 1.0),
        (Motion::ConstantRateAccel, y, 1.5, 1.0),
        (Motion::StraightLine, None, 1.5, 1.0),
        // The nods alternate every pi s: a window must hold both to see two axes.
        (
            Motion::OneAxisTranslationTwoAxisRotation,
            Some(Vec3::z()),
            4.0,
            0.9,
        ),
    ];
    for noisy in [false, true] {
        for (motion, axis, window_s, least) in cases {
            let config = MotionMonitorConfig {
                window_s,
                ..MotionMonitorConfig::default()
            };
            let line = timeline(&dataset(motion, noisy, 3), &config);
            let (fraction, angle) = score(&line, motion, axis);
            assert!(
                fraction >= least && angle < 0.01,
                "{motion} (noisy IMU: {noisy}): {fraction:.3} of windows, axis off by {angle:.4} rad"
            );
        }
    }
}
