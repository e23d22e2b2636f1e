//! Test helpers of the sensor models: random states and central-difference Jacobians.

use crate::geometry::{exp_so3, Rot3, Vec3};
use crate::sensors::{PinholeRadtan, PoseAtMeasurement};
use crate::state::Calibration;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// Step of the central differences (rad, m, s or inverse metres). The fourth-order stencil's truncation
/// (`~(h/scale)^4`, with scales of 1e-2 at worst: a feature 1 m deep moves 1e-2 m per 1e-4 of `rho`
/// near `rho = 0.1`) and its round-off (`~eps |f| / h`, below 1e-9 for pixels of ~1e3) both stay far
/// below the tolerances of these tests.
const STEP: f64 = 1e-4;

/// Blocks smaller than this (in the test's units, e.g. px/rad) are compared absolutely, to
/// `1e-6 * BLOCK_FLOOR`: central differences cannot resolve a relative error of a block that is
/// (nearly) zero, as some are at special states (e.g. a range sensor's `theta` block when `p_CI = 0`).
const BLOCK_FLOOR: f64 = 1e-2;

/// 64 cases from a fixed seed, no regression files: deterministic and fast.
pub fn config() -> Config {
    Config {
        cases: 64,
        rng_seed: RngSeed::Fixed(0x5e45_0125),
        failure_persistence: None,
        ..Config::default()
    }
}

/// A vector with components uniform in `(-max, max)`.
pub fn vec3(max: f64) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(-max..max).prop_map(|a| Vec3::new(a[0], a[1], a[2]))
}

/// A rotation `Exp(phi)` with `phi` in the cube of half-side 3 rad.
pub fn rotation() -> impl Strategy<Value = Rot3> {
    vec3(3.0).prop_map(|phi| exp_so3(&phi))
}

/// `d f / d delta` at `delta = 0` by fourth-order central differences:
/// `(f(-2h) - 8 f(-h) + 8 f(h) - f(2h)) / (12 h)` along each axis.
pub fn central_difference<const R: usize, const C: usize>(
    f: impl Fn(&SVector<f64, C>) -> SVector<f64, R>,
) -> SMatrix<f64, R, C> {
    let mut jacobian = SMatrix::<f64, R, C>::zeros();
    for i in 0..C {
        let mut e = SVector::<f64, C>::zeros();
        e[i] = STEP;
        let difference = 8.0 * (f(&e) - f(&-e)) - (f(&(2.0 * e)) - f(&(-2.0 * e)));
        jacobian.set_column(i, &(difference / (12.0 * STEP)));
    }
    jacobian
}

/// `|numeric - analytic| / max(|analytic|, BLOCK_FLOOR)` (Frobenius norms).
pub fn relative_error<const R: usize, const C: usize>(
    numeric: &SMatrix<f64, R, C>,
    analytic: &SMatrix<f64, R, C>,
) -> f64 {
    (numeric - analytic).norm() / analytic.norm().max(BLOCK_FLOOR)
}

/// EuRoC cam0 with its radtan distortion.
pub fn euroc_cam0() -> PinholeRadtan {
    PinholeRadtan {
        distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05],
        ..PinholeRadtan::default()
    }
}

/// A random IMU pose at a measurement, a calibration, and a feature in front of the camera.
#[derive(Clone, Copy, Debug)]
pub struct Scene {
    pub pose: PoseAtMeasurement,
    pub calibration: Calibration,
    pub p_gf: Vec3,
}

/// Random [`Scene`]s: the feature 1-10 m deep, within about 30 degrees of the optical axis.
pub fn scene() -> impl Strategy<Value = Scene> {
    let pose = (rotation(), vec3(5.0), vec3(3.0), vec3(2.0)).prop_map(|(r_ig, p_gi, v_gi, w_i)| {
        PoseAtMeasurement {
            r_ig,
            p_gi,
            v_gi,
            w_i,
        }
    });
    let calibration = (rotation(), vec3(0.2), -0.1..0.1f64)
        .prop_map(|(r_ci, p_ci, t_d)| Calibration { r_ci, p_ci, t_d });
    (pose, calibration, point_in_front()).prop_map(|(pose, calibration, p_cf)| Scene {
        pose,
        calibration,
        p_gf: place_feature(&pose.r_ig, &pose.p_gi, &calibration, &p_cf),
    })
}

/// A point of the sensor frame 1-10 m deep, within about 30 degrees of the optical axis.
pub fn point_in_front() -> impl Strategy<Value = Vec3> {
    (vec3(0.6), 1.0..10.0f64).prop_map(|(m, z)| Vec3::new(m.x * z, m.y * z, z))
}

/// The global point seen at `p_cf` in the sensor frame from the IMU pose `(r_ig, p_gi)`: the inverse
/// of `p_Cf = R_CI R_IG (p_Gf - p_GI) + p_CI`.
pub fn place_feature(r_ig: &Rot3, p_gi: &Vec3, calibration: &Calibration, p_cf: &Vec3) -> Vec3 {
    p_gi + r_ig.inverse() * (calibration.r_ci.inverse() * (p_cf - calibration.p_ci))
}

/// An analytic trajectory: constant body rate, `R_GI(t) = Exp(phi0) Exp(w t)` (so `d/dt R_IG =
/// -[w]x R_IG`), and `p_GI(t) = p0 + v0 t + a t^2 / 2 + b sin(t)`.
#[derive(Clone, Copy, Debug)]
pub struct AnalyticTrajectory {
    pub phi0: Vec3,
    pub w: Vec3,
    pub p0: Vec3,
    pub v0: Vec3,
    pub a: Vec3,
    pub b: Vec3,
}

impl AnalyticTrajectory {
    /// The IMU state at time `t`.
    pub fn pose(&self, t: f64) -> PoseAtMeasurement {
        PoseAtMeasurement {
            r_ig: (exp_so3(&self.phi0) * exp_so3(&(self.w * t))).inverse(),
            p_gi: self.p0 + self.v0 * t + 0.5 * self.a * t * t + self.b * t.sin(),
            v_gi: self.v0 + self.a * t + self.b * t.cos(),
            w_i: self.w,
        }
    }
}

/// Random [`AnalyticTrajectory`]s with rates up to 2 rad/s and speeds of a few m/s.
pub fn trajectory() -> impl Strategy<Value = AnalyticTrajectory> {
    (
        vec3(3.0),
        vec3(2.0),
        vec3(5.0),
        vec3(2.0),
        vec3(1.0),
        vec3(1.0),
    )
        .prop_map(|(phi0, w, p0, v0, a, b)| AnalyticTrajectory {
            phi0,
            w,
            p0,
            v0,
            a,
            b,
        })
}
