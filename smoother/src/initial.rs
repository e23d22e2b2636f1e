//! The first keyframe's state: the ground truth when the dataset has it (simulation), else a
//! gravity-aligned state at rest from the mean specific force of the first 0.2 s of IMU samples.

use crate::SmootherError;
use vicalib_shared::dataset::GroundTruth;
use vicalib_shared::geometry::{Rot3, Vec3};
use vicalib_shared::imu::{propagate, ImuNoise, ImuSample, GRAVITY};
use vicalib_shared::state::ImuState;

/// Span of IMU samples averaged for the static alignment (s).
const ALIGNMENT_SPAN: f64 = 0.2;

/// The IMU state at IMU time `t`, from the ground truth `truth` or the samples `imu` at rest.
pub(crate) fn initial_state(
    truth: &[GroundTruth],
    imu: &[ImuSample],
    noise: &ImuNoise,
    t: f64,
) -> Result<ImuState, SmootherError> {
    let before = truth.partition_point(|g| g.t <= t);
    if before > 0 {
        let g = &truth[before - 1];
        // Propagate over the (sub-sample) gap from the ground-truth sample to t.
        return Ok(propagate(&g.state, imu, g.t, t, noise)?.state);
    }
    Ok(at_rest(imu))
}

/// `R_IG` with `R_IG g_G` along the mean specific force (at rest `a_m = R_IG g_G`), zero velocity,
/// biases and position.
fn at_rest(imu: &[ImuSample]) -> ImuState {
    let start = imu.first().map_or(0.0, |s| s.t);
    let mean = imu
        .iter()
        .take_while(|s| s.t <= start + ALIGNMENT_SPAN)
        .fold(Vec3::zeros(), |sum, s| sum + s.a);
    let r_ig = Rot3::rotation_between(&GRAVITY, &mean).unwrap_or_else(Rot3::identity);
    ImuState::at_rest(r_ig, Vec3::zeros())
}
