//! The global pose sensor (e.g. motion capture): the IMU pose at IMU time, at its own rate, with
//! `R_IG_meas = Exp(-n_theta) R_IG` ([`perturb`], the error convention of MODEL.md) and
//! `p_meas = p_GI + n_p`, `n_theta ~ N(0, sigma_theta^2 I3)`, `n_p ~ N(0, sigma_p^2 I3)`.

use super::clock::Period;
use super::noise::gaussian_vec3;
use crate::dataset::{ns_to_seconds, GlobalPose, GlobalPoseConfig};
use crate::geometry::perturb;
use crate::trajectory::Trajectory;
use rand_chacha::ChaCha8Rng;

/// The measurements on the grid of the sensor's rate inside `[first, last]` (the IMU span).
pub(super) fn simulate_global_poses(
    trajectory: &dyn Trajectory,
    settings: &GlobalPoseConfig,
    (first, last): (f64, f64),
    rng: &mut ChaCha8Rng,
) -> Vec<GlobalPose> {
    Period::from_rate(settings.rate_hz)
        .ticks(first, last)
        .map(|ns| {
            let t = ns_to_seconds(ns);
            let k = trajectory.kinematics(t);
            GlobalPose {
                t,
                r_ig: perturb(&k.r_ig, &gaussian_vec3(rng, settings.sigma_theta)),
                p_gi: k.p_gi + gaussian_vec3(rng, settings.sigma_p),
            }
        })
        .collect()
}
