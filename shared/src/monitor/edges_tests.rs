//! The edge rule and the change point on synthetic transitions: chains of two or three primitives
//! with the 0.5 s blend of the chained scenario, the noisy IMU and the true states at 10 Hz.

use super::motion::{Classification, MotionMonitorConfig, StateSample, Thresholds};
use super::online::OnlineMotionMonitor;
use crate::dataset::Dataset;
use crate::geometry::{Mat3, Vec3};
use crate::sim::{simulate_along, FeatureConfig, SimConfig};
use crate::trajectory::{ChainConfig, ChainSegment, ChainedTrajectory, Motion, Trajectory};

/// `motions` of `durations` s chained with the default 0.5 s blend, simulated (seed 3, noisy IMU).
fn chain(segments: &[(Motion, f64)]) -> (ChainedTrajectory, Dataset) {
    let config = ChainConfig {
        segments: segments
            .iter()
            .map(|&(motion, duration)| ChainSegment { motion, duration })
            .collect(),
        ..ChainConfig::default()
    };
    let chain = ChainedTrajectory::new(&config).unwrap();
    let sim = SimConfig {
        seed: 3,
        features: FeatureConfig {
            per_frame: 2,
            ..FeatureConfig::default()
        },
        ..SimConfig::default()
    };
    let data = simulate_along(&sim, &chain).unwrap();
    (chain, data)
}

fn thresholds(data: &Dataset, config: &MotionMonitorConfig) -> Thresholds {
    let imu = &data.sensor.imu;
    config.thresholds(&imu.noise, 1.0 / imu.rate_hz, 0.1)
}

/// The true states at 10 Hz (every 40th of the 400 Hz truth).
fn true_states(data: &Dataset) -> impl Iterator<Item = StateSample> + '_ {
    data.groundtruth.iter().step_by(40).map(StateSample::from)
}

/// Per state (truth at 10 Hz, fed as an estimator does): time, class, change point.
fn online(data: &Dataset, config: &MotionMonitorConfig) -> Vec<(f64, Classification, f64)> {
    let mut monitor = OnlineMotionMonitor::new(config.window_s, thresholds(data, config));
    let mut out = Vec::new();
    for state in true_states(data) {
        monitor.push_imu_until(&data.imu, state.t);
        if let Some(c) = monitor.push_state(state) {
            out.push((state.t, c, monitor.change_point().unwrap_or(f64::NAN)));
        }
    }
    out
}

/// The true rate off the unit axis `k` at `t`.
fn off_axis(chain: &ChainedTrajectory, k: &Vec3, t: f64) -> f64 {
    let w = chain.kinematics(t).w_i;
    ((Mat3::identity() - k * k.transpose()) * w).norm()
}

#[test]
fn a_rotation_after_random_motion_is_called_only_once_the_tail_has_faded_and_starts_there() {
    let (chain, data) = chain(&[
        (Motion::Random, 5.0),
        (Motion::OneAxisRotation, 6.0),
        (Motion::Random, 5.0),
    ]);
    let config = MotionMonitorConfig::default();
    let rotation = thresholds(&data, &config).rotation;
    let segments = chain.segments();
    let (_, start, end) = segments[1];
    let next = segments[2].1;
    let k = Vec3::from(chain.plan()[1].parameters.axis).normalize();
    // The last time the random motion's tail turns faster than T_rot off the axis (1 ms steps
    // back from the segment's start).
    let tail = (0..=1000)
        .map(|i| start - 1e-3 * f64::from(i))
        .find(|&t| off_axis(&chain, &k, t) > rotation)
        .unwrap();
    let line = online(&data, &config);
    let degenerate = |c: &Classification| c.motion != Motion::Random;
    let (first, class, tau) = *line.iter().find(|(_, c, _)| degenerate(c)).unwrap();
    // Measured (seed 3): tail 5.356 s, segment start 5.5 s, first call 7.0 s (window start 5.5 s;
    // 6.8 s with the thresholds alone, before the edge rule's rate test at the noise level), tau
    // 5.5 s (5.3 s within the thresholds alone, change_point.rs); the class leaves 0.1 s after the
    // segment's end (11.6 s against 11.5 s; 11.7 s with the thresholds alone).
    println!("tail {tail:.3}, start {start:.3}; first {first:.3} {class:?}, tau {tau:.3}");
    assert_eq!(class.motion, Motion::OneAxisRotation);
    assert!(class.axis.unwrap().angle(&k) < 0.01, "{class:?}");
    // Called only when the whole window lies after the tail, up to one sub-window (0.2 s, over
    // which the RMS may still pass) and one state (0.1 s).
    assert!(first - config.window_s >= tail - 0.3, "{first} {tail}");
    // With the rate test at the noise level: only once the window lies inside the segment.
    assert!(first - config.window_s >= start - 1e-6, "{first} {start}");
    assert!(first - start < 2.0, "latency {}", first - start);
    // The change point: within one state (0.1 s) of the segment's start, where the tail fades
    // to the gyro's noise level; not where it fell below T_rot (0.14 s before the start).
    assert!(
        (tau - start).abs() <= 0.1 + 1e-9,
        "tau {tau}, start {start}"
    );
    assert!(tau > tail + 0.01, "tau {tau}, tail {tail}");
    // Degenerate until the next random motion starts, and no longer than 0.4 s into its blend.
    let left = line
        .iter()
        .find(|(t, c, _)| *t > first && !degenerate(c))
        .unwrap()
        .0;
    println!("end {end:.3}, next {next:.3}, left {left:.3}");
    assert!(left > end && left <= end + 0.4, "left {left}, end {end}");
    assert!(line
        .iter()
        .filter(|(t, _, _)| *t >= first && *t < left)
        .all(|(_, c, _)| c.motion == Motion::OneAxisRotation));
}

#[test]
fn a_straight_line_after_a_circle_starts_once_the_turn_has_faded_and_the_velocity_settled() {
    let (chain, data) = chain(&[(Motion::CircularPlanar, 5.0), (Motion::StraightLine, 6.0)]);
    let config = MotionMonitorConfig::default();
    let th = thresholds(&data, &config);
    let (_, start, _) = chain.segments()[1];
    let v_line = chain.kinematics(start).v_gi;
    // The last time (1 ms steps back from the segment's start) the circle still shows: a turn
    // faster than T_rot or a velocity off the line's by T_v.
    let shows = |t: f64| {
        let k = chain.kinematics(t);
        k.w_i.norm() > th.rotation || (k.v_gi - v_line).norm() > th.velocity
    };
    let tail = (0..=1000)
        .map(|i| start - 1e-3 * f64::from(i))
        .find(|&t| shows(t))
        .unwrap();
    let line = online(&data, &config);
    let (first, class, tau) = *line
        .iter()
        .find(|(t, c, _)| *t > start && c.motion == Motion::StraightLine)
        .unwrap();
    // Measured (seed 3): tail 5.425 s, segment start 5.5 s, first call 7.0 s (6.9 s with the
    // thresholds alone), tau 5.5 s (5.4 s within the thresholds alone: the turn's last 0.1 s
    // passes T_rot, not the noise level).
    println!("tail {tail:.3}, start {start:.3}; first {first:.3} {class:?}, tau {tau:.3}");
    assert!(first - config.window_s >= start - 1e-6, "{first} {start}");
    assert!(
        tau >= start - 1e-9 && tau <= start + 0.1 + 1e-9,
        "tau {tau}, start {start}"
    );
    // Nothing but a rotation about the circle's axis or the line between the circle and the line.
    // The axis within 0.2 rad, the experiment's tolerance: at 6.9 s the window (5.4, 6.9] holds
    // only the last 0.1 s of the turn, below T_rot (measured: 0.11 rad off the circle's axis).
    let k = Vec3::from(chain.plan()[0].parameters.axis).normalize();
    let about_k = |c: &Classification| c.axis.is_some_and(|a| a.angle(&k) < 0.2);
    for (t, c, _) in line.iter().filter(|(t, _, _)| *t > 2.0 && *t < first) {
        let rotating = matches!(c.motion, Motion::CircularPlanar | Motion::OneAxisRotation);
        assert!(rotating && about_k(c), "{t}: {c:?}");
    }
}

/// An estimate drifting along `p_CI` y (R_CI the identity), 1 mm/s.
fn drifting(t: f64) -> crate::state::Calibration {
    crate::state::Calibration {
        r_ci: crate::geometry::Rot3::identity(),
        p_ci: Vec3::new(0.0, 0.001 * t, 0.0),
        t_d: 0.0,
    }
}

/// Feeds the true states of `data` to a motion hold with the rewind (the estimate [`drifting`]):
/// per rewind, its time, the change point it went back to and the rewound estimate.
fn rewinds(data: &Dataset) -> Vec<(f64, f64, crate::state::Calibration)> {
    use super::information::{Hold, InformationMonitorConfig};
    use super::online::MotionHold;
    use crate::estimate::EstimatedBlocks;
    use crate::geometry::Rot3;
    let config = InformationMonitorConfig {
        protect: true,
        hold: Hold::Motion,
        rewind: true,
        ..InformationMonitorConfig::default()
    };
    let mut hold =
        MotionHold::for_estimator(&config, &data.sensor, false, EstimatedBlocks::default())
            .unwrap();
    let mut out = Vec::new();
    for state in true_states(data) {
        let t = state.t;
        hold.push_imu_until(&data.imu, t);
        hold.push_state(state, &Rot3::identity());
        if let Some(r) = hold.rewind(t, &drifting(t), None) {
            let tau = hold.classifier().change_point().unwrap();
            // The snapshots are at the states, so the rewind goes to the change point itself.
            assert!(r.flags.iter().all(|f| f.rewound_to == Some(tau)), "{r:?}");
            out.push((t, tau, drifting(t).perturbed(r.delta.as_slice())));
        }
    }
    out
}

#[test]
fn the_rewind_goes_back_to_the_change_point_of_a_rotation_after_random_motion() {
    let (chain, data) = chain(&[(Motion::Random, 5.0), (Motion::OneAxisRotation, 6.0)]);
    let rewinds = rewinds(&data);
    // One rewind, at the rotation's first hold (7.0 s, test above), to its change point (5.5 s,
    // the segment's start, where the random motion's tail faded to the noise level), not to the
    // oldest snapshot of the 3 s history (4.0 s).
    assert_eq!(rewinds.len(), 1, "{rewinds:?}");
    let (t, tau, back) = rewinds[0];
    let start = chain.segments()[1].1;
    assert!(
        tau > t - 2.0 && (tau - start).abs() <= 0.1 + 1e-9,
        "tau {tau} at {t}"
    );
    assert!(
        (back.p_ci.y - drifting(tau).p_ci.y).abs() < 1e-6,
        "{back:?} {tau}"
    );
    assert!(
        (back.p_ci.y - drifting(t - 3.0).p_ci.y).abs() > 1e-4,
        "{back:?}"
    );
}

#[test]
fn a_rotation_after_pure_translation_starts_in_the_blend_and_its_change_point_reaches_past_the_window(
) {
    // Translation and then a rotation about k is a rotation about k over the whole span (the
    // window truth's lattice), so the class starts as soon as the rate about k passes T_rot, and
    // every sub-window of the history holds it: the change point is the history's start, 2 W
    // back, not t - W.
    let (chain, data) = chain(&[
        (Motion::PureTranslation, 5.0),
        (Motion::OneAxisRotation, 6.0),
    ]);
    let config = MotionMonitorConfig::default();
    let w = config.window_s;
    let start = chain.segments()[1].1;
    let k = Vec3::from(chain.plan()[1].parameters.axis).normalize();
    let line = online(&data, &config);
    let (first, class, tau) = *line
        .iter()
        .find(|(_, c, _)| c.motion != Motion::PureTranslation)
        .unwrap();
    // Measured (seed 3): first call 5.1 s (the blend runs from 5.0 s; 5.2 s with the thresholds
    // alone: the translation's zero rate is refused at the noise level as soon as the rate ramps
    // up), tau 2.1 s; the axis 0.027 rad off k, from the 0.1 s of the ramp in the window.
    println!("start {start:.3}; first {first:.3} {class:?}, tau {tau:.3}");
    assert_eq!(class.motion, Motion::OneAxisRotation);
    assert!(class.axis.unwrap().angle(&k) < 0.05, "{class:?}");
    // Within the 0.5 s blend that ramps the rate up.
    assert!(
        first > start - 0.5 && first <= start,
        "first {first}, start {start}"
    );
    assert!(
        (tau - (first - 2.0 * w)).abs() < 0.11,
        "tau {tau} at {first}"
    );
    // The rewind goes there: to the estimate at tau, not at t - W. (Two rewinds: the
    // translation's at the first full window, to the data's start, and the rotation's.)
    let rewinds = rewinds(&data);
    assert_eq!(rewinds.len(), 2, "{rewinds:?}");
    assert!((rewinds[0].0 - w).abs() < 1e-9, "{rewinds:?}");
    let (t, tau, back) = rewinds[1];
    assert_eq!(t, first);
    assert!(tau < t - w - 1.0, "tau {tau} at {t}");
    // Along the held direction, the class's axis (R_CI the identity): p(t) + u u^T (p(tau) - p(t)).
    let u = class.axis.unwrap();
    let (now, then) = (drifting(t).p_ci, drifting(tau).p_ci);
    let expected = now + u * u.dot(&(then - now));
    assert!((back.p_ci - expected).norm() < 1e-9, "{back:?} {tau}");
    assert!(
        (back.p_ci.y - drifting(t - w).p_ci.y).abs() > 1e-3,
        "{back:?}"
    );
}
