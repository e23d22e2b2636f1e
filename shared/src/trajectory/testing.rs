//! Test support: analytic kinematics against central differences.

use proptest::test_runner::{Config, RngSeed};

use super::Trajectory;
use crate::geometry::{log_so3, Vec3};

/// Proptest settings of the trajectory tests: 64 cases from a fixed seed (reproducible runs).
pub(crate) fn proptest_config() -> Config {
    Config {
        cases: 64,
        rng_seed: RngSeed::Fixed(0x7261_6a65),
        ..Config::default()
    }
}

/// Relative errors below this magnitude of the analytic value are measured against it instead, so
/// that quantities that are exactly zero are held to an absolute `1e-3 * tolerance`.
const MAGNITUDE_FLOOR: f64 = 1e-3;

/// Relative errors of the analytic `[v_GI, a_GI, w_I, alpha_I]` at `t` against central differences
/// with step `h` of position, velocity, orientation (`Log(R_GI(t-h)^T R_GI(t+h)) / 2h`, from
/// `R_GI(t+h) ~= R_GI(t) Exp(w_I h)`) and angular velocity.
pub(crate) fn derivative_errors(traj: &dyn Trajectory, t: f64, h: f64) -> [f64; 4] {
    let (before, now, after) = (
        traj.kinematics(t - h),
        traj.kinematics(t),
        traj.kinematics(t + h),
    );
    let central = |a: Vec3, b: Vec3| (b - a) / (2.0 * h);
    let relative = |numeric: Vec3, analytic: Vec3| {
        (numeric - analytic).norm() / analytic.norm().max(MAGNITUDE_FLOOR)
    };
    let w_numeric = log_so3(&(before.r_ig * after.r_ig.inverse())) / (2.0 * h);
    [
        relative(central(before.p_gi, after.p_gi), now.v_gi),
        relative(central(before.v_gi, after.v_gi), now.a_gi),
        relative(w_numeric, now.w_i),
        relative(central(before.w_i, after.w_i), now.alpha_i),
    ]
}

/// Panics unless every error of [`derivative_errors`] is below `tolerance`.
pub(crate) fn assert_derivatives(
    traj: &dyn Trajectory,
    t: f64,
    h: f64,
    tolerance: f64,
    what: &str,
) {
    let errors = derivative_errors(traj, t, h);
    let names = ["v_GI", "a_GI", "w_I", "alpha_I"];
    for (name, error) in names.iter().zip(errors) {
        assert!(
            error < tolerance,
            "{what} at t = {t}: {name} relative error {error:e} >= {tolerance:e}"
        );
    }
}
