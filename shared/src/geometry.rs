//! Rotations and the error convention of the whole workspace.
//!
//! Rotations are `nalgebra::Rotation3<f64>` (aliased [`Rot3`]). The rotation `R_IG` takes vectors from
//! the global frame {G} into the IMU frame {I}. The **error convention** (MODEL.md) is
//!
//! ```text
//!     R_IG = Exp(-dtheta) * R_IG_hat          (equivalently R_GI = R_GI_hat * Exp(dtheta))
//! ```
//!
//! so `dtheta` is a small rotation expressed in the local frame {I}. The same convention holds for the
//! extrinsic rotation `R_CI`. [`perturb`] applies an error, [`rotation_error`] recovers it; every
//! estimator and every Jacobian in the workspace goes through these two functions.
//!
//! Quaternions: nalgebra's are Hamilton. Files hold Hamilton `(x, y, z, w)`; the paper writes JPL
//! quaternions. [`Quaternion`] conversions between the two live only in this module.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3, Vector4};

/// 3-vector of f64.
pub type Vec3 = Vector3<f64>;
/// 3x3 matrix of f64.
pub type Mat3 = Matrix3<f64>;
/// A rotation matrix in SO(3).
pub type Rot3 = Rotation3<f64>;

/// Below this angle (rad) the series expansions (to `a^4`, truncation below 1e-16) replace the closed
/// forms, which lose precision as `1 - cos(a)` and `a - sin(a)` cancel.
const SMALL_ANGLE: f64 = 1e-2;

/// The skew-symmetric matrix `[v]x`, with `[v]x u = v x u`.
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The vector of a skew-symmetric matrix: `vee(skew(v)) = v` (uses the antisymmetric part).
pub fn vee(m: &Mat3) -> Vec3 {
    0.5 * Vec3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    )
}

/// `Exp(phi)`: the rotation by angle `|phi|` about `phi / |phi|` (Rodrigues' formula).
pub fn exp_so3(phi: &Vec3) -> Rot3 {
    Rot3::from_scaled_axis(*phi)
}

/// `Log(R)`: the rotation vector of `R`, with angle in `[0, pi]`.
///
/// Computed from the quaternion `(w, v)` as `2 atan2(|v|, w) v / |v|`, which keeps full relative
/// precision for small angles (nalgebra's `scaled_axis` goes through `acos` of the trace and loses
/// half the digits there).
pub fn log_so3(r: &Rot3) -> Vec3 {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n = v.norm();
    if n < 1e-8 {
        // atan2(n, w) / n = (1 - n^2 / (3 w^2)) / w to O(n^4).
        v * (2.0 / w) * (1.0 - n * n / (3.0 * w * w))
    } else {
        v * (2.0 * n.atan2(w) / n)
    }
}

/// Right Jacobian of SO(3): `Exp(phi + dphi) ~= Exp(phi) Exp(Jr(phi) dphi)`.
///
/// `Jr(phi) = I - (1 - cos a)/a^2 [phi]x + (a - sin a)/a^3 [phi]x^2`, `a = |phi|`.
pub fn right_jacobian(phi: &Vec3) -> Mat3 {
    left_jacobian(&-phi)
}

/// Left Jacobian of SO(3): `Exp(phi + dphi) ~= Exp(Jl(phi) dphi) Exp(phi)`; `Jl(phi) = Jr(-phi)`.
pub fn left_jacobian(phi: &Vec3) -> Mat3 {
    let a2 = phi.norm_squared();
    let k = skew(phi);
    let (c1, c2) = if a2 < SMALL_ANGLE * SMALL_ANGLE {
        (
            0.5 - a2 / 24.0 + a2 * a2 / 720.0,
            1.0 / 6.0 - a2 / 120.0 + a2 * a2 / 5040.0,
        )
    } else {
        let a = a2.sqrt();
        ((1.0 - a.cos()) / a2, (a - a.sin()) / (a2 * a))
    };
    Mat3::identity() + c1 * k + c2 * k * k
}

/// Inverse of the right Jacobian: `Jr(phi)^-1 = I + [phi]x/2 + (1/a^2 - (1+cos a)/(2 a sin a)) [phi]x^2`.
pub fn right_jacobian_inv(phi: &Vec3) -> Mat3 {
    left_jacobian_inv(&-phi)
}

/// Inverse of the left Jacobian: `Jl(phi)^-1 = Jr(-phi)^-1`.
pub fn left_jacobian_inv(phi: &Vec3) -> Mat3 {
    let a2 = phi.norm_squared();
    let k = skew(phi);
    let c = if a2 < SMALL_ANGLE * SMALL_ANGLE {
        1.0 / 12.0 + a2 / 720.0 + a2 * a2 / 30240.0
    } else {
        let a = a2.sqrt();
        1.0 / a2 - (1.0 + a.cos()) / (2.0 * a * a.sin())
    };
    Mat3::identity() - 0.5 * k + c * k * k
}

/// Applies an error-state rotation: `R = Exp(-dtheta) * R_hat` (MODEL.md convention).
pub fn perturb(r_hat: &Rot3, dtheta: &Vec3) -> Rot3 {
    exp_so3(&-dtheta) * r_hat
}

/// The error `dtheta` with `R = Exp(-dtheta) * R_hat`, i.e. `dtheta = -Log(R * R_hat^T)`.
/// Inverse of [`perturb`]: `rotation_error(&perturb(&r, &d), &r) == d` for `|d| < pi`.
pub fn rotation_error(r: &Rot3, r_hat: &Rot3) -> Vec3 {
    -log_so3(&(r * r_hat.inverse()))
}

/// The rotation of a Hamilton quaternion given as `(x, y, z, w)`; the quaternion is normalized.
/// Returns `None` for a (near-)zero quaternion.
pub fn rotation_from_hamilton_xyzw(q: [f64; 4]) -> Option<Rot3> {
    let raw = Quaternion::new(q[3], q[0], q[1], q[2]);
    let n = raw.norm();
    if !(n.is_finite() && n > 1e-12) {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(raw).to_rotation_matrix())
}

/// The Hamilton quaternion `(x, y, z, w)` of a rotation, with `w >= 0`.
pub fn hamilton_xyzw(r: &Rot3) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let c: Vector4<f64> = if q.w < 0.0 { -q.coords } else { q.coords };
    [c.x, c.y, c.z, c.w]
}

/// The rotation of a JPL quaternion `(x, y, z, w)` (vector first, as the paper writes it).
///
/// JPL: `R(q) = (2 w^2 - 1) I - 2 w [q_v]x + 2 q_v q_v^T`, which is the Hamilton rotation of the
/// conjugate `(-x, -y, -z, w)`. For example the paper's initial guess `q_CI = [0.0099, 0.0198,
/// -0.0099, 0.9997]` is `R_CI ~= Exp(-2 q_v)`.
pub fn rotation_from_jpl_xyzw(q: [f64; 4]) -> Option<Rot3> {
    rotation_from_hamilton_xyzw([-q[0], -q[1], -q[2], q[3]])
}

/// The JPL quaternion `(x, y, z, w)` of a rotation, with `w >= 0`.
pub fn jpl_xyzw(r: &Rot3) -> [f64; 4] {
    let h = hamilton_xyzw(r);
    [-h[0], -h[1], -h[2], h[3]]
}

/// Orthonormalizes a rotation that has drifted by round-off (through its quaternion).
///
/// The quaternion read off a drifted matrix has a norm off one by about the drift, so it is
/// normalized before going back: otherwise the drift is not removed but amplified, and grows
/// exponentially over repeated calls.
pub fn renormalize(r: &Rot3) -> Rot3 {
    let q = UnitQuaternion::from_rotation_matrix(r);
    UnitQuaternion::from_quaternion(q.into_inner()).to_rotation_matrix()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn vec3(max: f64) -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(-max..max).prop_map(|a| Vec3::new(a[0], a[1], a[2]))
    }

    /// Central difference of `f` at `x` along each axis, step `h`.
    fn numeric_jacobian(f: impl Fn(&Vec3) -> Vec3, x: &Vec3, h: f64) -> Mat3 {
        let mut j = Mat3::zeros();
        for i in 0..3 {
            let mut e = Vec3::zeros();
            e[i] = h;
            j.set_column(i, &((f(&(x + e)) - f(&(x - e))) / (2.0 * h)));
        }
        j
    }

    #[test]
    fn skew_is_cross_product_and_vee_inverts_it() {
        let v = Vec3::new(0.3, -1.2, 2.0);
        let u = Vec3::new(-0.7, 0.1, 0.5);
        assert_relative_eq!(skew(&v) * u, v.cross(&u), epsilon = 1e-15);
        assert_relative_eq!(vee(&skew(&v)), v, epsilon = 1e-15);
    }

    #[test]
    fn log_keeps_precision_at_small_angles() {
        for &a in &[1e-12, 1e-9, 1e-7, 1e-5, 1e-3] {
            let phi = Vec3::new(0.6, -0.8, 0.0) * a;
            assert!((log_so3(&exp_so3(&phi)) - phi).norm() < 1e-12 * a);
        }
        let phi = Vec3::new(0.0, 0.0, std::f64::consts::PI - 1e-9);
        assert!((log_so3(&exp_so3(&phi)) - phi).norm() < 1e-8);
    }

    #[test]
    fn jpl_initial_guess_of_the_paper_is_small_rotation_of_minus_twice_its_vector() {
        let q = [0.0099, 0.0198, -0.0099, 0.9997];
        let r = rotation_from_jpl_xyzw(q).unwrap();
        let expected = exp_so3(&Vec3::new(-0.0198, -0.0396, 0.0198));
        assert!(rotation_error(&r, &expected).norm() < 1e-4);
        // The JPL matrix formula, written out.
        let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
        let qv = Vec3::new(q[0], q[1], q[2]) / n;
        let w = q[3] / n;
        let m = (2.0 * w * w - 1.0) * Mat3::identity() - 2.0 * w * skew(&qv)
            + 2.0 * qv * qv.transpose();
        assert_relative_eq!(*r.matrix(), m, epsilon = 1e-12);
    }

    proptest! {
        #[test]
        fn exp_log_round_trip(phi in vec3(3.0)) {
            prop_assume!(phi.norm() < 3.1);
            prop_assert!((log_so3(&exp_so3(&phi)) - phi).norm() < 1e-12);
        }

        #[test]
        fn perturb_and_error_are_inverse(phi in vec3(2.0), d in vec3(1.0)) {
            let r = exp_so3(&phi);
            prop_assert!((rotation_error(&perturb(&r, &d), &r) - d).norm() < 1e-12);
            // R_GI = R_GI_hat Exp(dtheta): the error lives in the local frame.
            let r_gi = perturb(&r, &d).inverse();
            let local = r.inverse() * exp_so3(&d);
            prop_assert!((r_gi.matrix() - local.matrix()).norm() < 1e-12);
        }

        #[test]
        fn hamilton_and_jpl_round_trip(phi in vec3(3.0)) {
            let r = exp_so3(&phi);
            let h = rotation_from_hamilton_xyzw(hamilton_xyzw(&r)).unwrap();
            let j = rotation_from_jpl_xyzw(jpl_xyzw(&r)).unwrap();
            prop_assert!((h.matrix() - r.matrix()).norm() < 1e-12);
            prop_assert!((j.matrix() - r.matrix()).norm() < 1e-12);
            // JPL quaternion of R is the Hamilton quaternion of R^T.
            let jq = jpl_xyzw(&r);
            let ht = hamilton_xyzw(&r.inverse());
            for k in 0..4 { prop_assert!((jq[k] - ht[k]).abs() < 1e-12); }
        }

        #[test]
        fn right_jacobian_matches_central_differences(phi in vec3(2.5)) {
            // Jr(phi) is d/d(dphi) of Log(Exp(phi)^-1 Exp(phi + dphi)) at dphi = 0.
            let base = exp_so3(&phi);
            let f = |x: &Vec3| log_so3(&(base.inverse() * exp_so3(&(phi + x))));
            let num = numeric_jacobian(f, &Vec3::zeros(), 1e-6);
            let ana = right_jacobian(&phi);
            prop_assert!((num - ana).norm() < 1e-6 * ana.norm());
            // Left Jacobian: Log(Exp(phi + dphi) Exp(phi)^-1).
            let g = |x: &Vec3| log_so3(&(exp_so3(&(phi + x)) * base.inverse()));
            let numl = numeric_jacobian(g, &Vec3::zeros(), 1e-6);
            prop_assert!((numl - left_jacobian(&phi)).norm() < 1e-6 * ana.norm());
        }

        #[test]
        fn jacobian_inverses_are_inverses(phi in vec3(2.5)) {
            prop_assert!((right_jacobian(&phi) * right_jacobian_inv(&phi) - Mat3::identity()).norm() < 1e-10);
            prop_assert!((left_jacobian(&phi) * left_jacobian_inv(&phi) - Mat3::identity()).norm() < 1e-10);
        }
    }

    #[test]
    fn renormalize_removes_drift_instead_of_amplifying_it() {
        let mut r = exp_so3(&Vec3::new(0.3, 2.9, -0.4));
        for _ in 0..50 {
            // A 1e-6 drift (far above round-off), then renormalized.
            let drifted = Rot3::from_matrix_unchecked(r.matrix() * (1.0 + 1e-6));
            r = renormalize(&drifted);
            let m = r.matrix();
            assert!((m * m.transpose() - Mat3::identity()).norm() < 1e-14);
        }
    }

    #[test]
    fn small_angle_series_are_continuous_with_closed_forms() {
        let dir = Vec3::new(1.0, -0.5, 0.25).normalize();
        let below = dir * (SMALL_ANGLE * (1.0 - 1e-13));
        let above = dir * (SMALL_ANGLE * (1.0 + 1e-13));
        let jump = (right_jacobian(&below) - right_jacobian(&above)).norm();
        assert!(jump < 1e-12, "jump {jump:e}");
        assert!((left_jacobian_inv(&below) - left_jacobian_inv(&above)).norm() < 1e-12);
        for &a in &[0.0, 1e-9, 1e-6, 0.999e-2, 1.001e-2] {
            let phi = dir * a;
            assert!(
                (right_jacobian(&phi) * right_jacobian_inv(&phi) - Mat3::identity()).norm() < 1e-14
            );
        }
    }
}
