//! The IMU states at the measurement times of the window, integrated from a state at `t0` by the
//! shared propagation ([`crate::imu::propagate`]), with the transitions `Phi(t, t0)`.
//!
//! Both routes of the analysis go through [`integrate`]: the analytic route takes the transitions at
//! the true initial state, the finite-difference route only the states, at perturbed initial states
//! and perturbed time offsets.

use crate::geometry::Vec3;
use crate::imu::{interpolate, propagate, ImuNoise, Matrix15};
use crate::sensors::{feature_measurement, FeatureMeasurement, PoseAtMeasurement};
use crate::state::{Calibration, ImuState};

use super::{ObservabilityError, Scenario};

/// The IMU at one measurement time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateAt {
    /// Integrated state.
    pub state: ImuState,
    /// `Phi(t, t0)`, MODEL order.
    pub phi: Matrix15,
    /// The pose for the feature model: the state with the bias-corrected rate `w_m(t) - b_g`
    /// (samples interpolated at `t`).
    pub pose: PoseAtMeasurement,
}

/// The integrated states at the IMU times of the camera frames and of the global poses.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// One per [`Scenario::frames`], at IMU time `stamp - t_d`.
    pub frames: Vec<StateAt>,
    /// One per [`Scenario::pose_times`].
    pub poses: Vec<StateAt>,
}

impl Timeline {
    /// Every feature measurement of the window in the analysis' row order (frames in order, landmarks
    /// ascending), predicted by the shared model with `calibration` and `landmarks` at this timeline's
    /// frame states, with the landmark index. A landmark the sensor cannot measure there (behind the
    /// camera, off the image) is an error: the analysis window must see every landmark it lists.
    pub fn feature_measurements<'a>(
        &'a self,
        scenario: &'a Scenario,
        calibration: &'a Calibration,
        landmarks: &'a [Vec3],
    ) -> impl Iterator<Item = Result<(&'a StateAt, usize, FeatureMeasurement), ObservabilityError>> + 'a
    {
        scenario
            .frames
            .iter()
            .zip(&self.frames)
            .flat_map(move |(frame, at)| {
                frame.features.iter().map(move |&j| {
                    feature_measurement(
                        scenario.kind,
                        &scenario.camera,
                        &at.pose,
                        calibration,
                        &landmarks[j],
                    )
                    .map(|measured| (at, j, measured))
                    .ok_or(ObservabilityError::Unmeasurable {
                        stamp: frame.stamp,
                        feature: j,
                    })
                })
            })
    }
}

/// Integrates `initial` (at `scenario.t0`) through the scenario's samples to every measurement time,
/// with the camera frames taken at IMU times `stamp - t_d`.
pub fn integrate(
    scenario: &Scenario,
    initial: &ImuState,
    t_d: f64,
) -> Result<Timeline, ObservabilityError> {
    enum Slot {
        Frame(usize),
        Pose(usize),
    }
    let mut events: Vec<(f64, Slot)> = scenario
        .frames
        .iter()
        .enumerate()
        .map(|(k, f)| (f.stamp - t_d, Slot::Frame(k)))
        .chain(
            scenario
                .pose_times
                .iter()
                .enumerate()
                .map(|(k, &t)| (t, Slot::Pose(k))),
        )
        .collect();
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Noise densities only shape Q_d, which the analysis does not use.
    let noise = ImuNoise::default();
    let mut current = StateAt {
        state: *initial,
        phi: Matrix15::identity(),
        pose: PoseAtMeasurement::from_imu_state(
            initial,
            &interpolate(&scenario.samples, scenario.t0)?.w,
        ),
    };
    let mut t = scenario.t0;
    // Every slot is overwritten below: there is one event per slot.
    let mut frames = vec![current; scenario.frames.len()];
    let mut poses = vec![current; scenario.pose_times.len()];
    for (time, slot) in events {
        if time < scenario.t0 {
            return Err(ObservabilityError::Config(format!(
                "measurement at IMU time {time} s precedes the window start {} s",
                scenario.t0
            )));
        }
        let step = propagate(&current.state, &scenario.samples, t, time, &noise)?;
        let w_m = interpolate(&scenario.samples, time)?.w;
        current = StateAt {
            state: step.state,
            phi: step.phi * current.phi,
            pose: PoseAtMeasurement::from_imu_state(&step.state, &w_m),
        };
        t = time;
        match slot {
            Slot::Frame(k) => frames[k] = current,
            Slot::Pose(k) => poses[k] = current,
        }
    }
    Ok(Timeline { frames, poses })
}

/// Largest position (m) and orientation (rad) differences between the integrated states at the
/// global pose times and the analytic trajectory: the integration error of the linearization point.
pub fn integration_error(scenario: &Scenario, timeline: &Timeline) -> (f64, f64) {
    use crate::trajectory::Trajectory;
    scenario
        .pose_times
        .iter()
        .zip(&timeline.poses)
        .map(|(&t, at)| {
            let truth = scenario.trajectory.kinematics(t);
            let angle = crate::geometry::rotation_error(&at.state.r_ig, &truth.r_ig).norm();
            ((at.state.p_gi - truth.p_gi).norm(), angle)
        })
        .fold((0.0, 0.0), |(p, r), (dp, dr)| (p.max(dp), r.max(dr)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observability::AnalysisConfig;
    use crate::sensors::MeasurementKind;
    use crate::trajectory::Motion;

    #[test]
    fn integration_follows_the_trajectory_and_chains_the_transitions() {
        let s = Scenario::new(
            Motion::Random,
            MeasurementKind::Bearing,
            &AnalysisConfig::default(),
        )
        .unwrap();
        let timeline = integrate(&s, &s.initial, s.calibration.t_d).unwrap();
        let (position, angle) = integration_error(&s, &timeline);
        assert!(
            position < 1e-3 && angle < 1e-4,
            "{position:e} m, {angle:e} rad"
        );
        // The first global pose is at t0: identity transition, the initial state itself.
        assert_eq!(timeline.poses[0].phi, Matrix15::identity());
        // (up to the round-off of the rotation's renormalization).
        let first = timeline.poses[0].state;
        assert!(crate::geometry::rotation_error(&first.r_ig, &s.initial.r_ig).norm() < 1e-15);
        assert_eq!((first.p_gi, first.v_gi), (s.initial.p_gi, s.initial.v_gi));
        // Phi(t, t0) is the chained product: compare with one propagation over the whole span.
        let last = timeline.frames.last().unwrap();
        let t_last = s.frames.last().unwrap().stamp - s.calibration.t_d;
        let whole = propagate(&s.initial, &s.samples, s.t0, t_last, &ImuNoise::default()).unwrap();
        assert!((whole.phi - last.phi).norm() < 1e-9 * whole.phi.norm());
    }
}
