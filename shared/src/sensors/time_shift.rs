//! The IMU pose at a measurement's IMU time, extrapolated from a state held at a nearby time.
//!
//! A smoother keeps the state of a keyframe at the fixed IMU time `tau = stamp - t_d_lin` (its IMU
//! factors do not move), while its estimate of `t_d` keeps moving. The frame was taken at IMU time
//! `stamp - t_d = tau - s`, `s = t_d - t_d_lin`. Over that short gap the pose is extrapolated at the
//! keyframe's angular rate `w = w_m - b_g` and velocity, both held constant:
//!
//! ```text
//!     R_IG(tau - s) = Exp(w s) R_IG(tau),    p_GI(tau - s) = p_GI(tau) - v_GI s,    v, w unchanged
//! ```
//!
//! (from `d/dt R_IG = -[w]x R_IG`, `d/dt p_GI = v_GI`; the neglected terms are `a s^2 / 2` and the
//! change of `w`, second order in `s`, and `s` shrinks as new keyframes use the converged `t_d`).
//!
//! Jacobians of the shifted pose's error `[theta', p']` (MODEL.md convention) on the state's error
//! (`R_IG = Exp(-theta) R_IG_hat`, the rest additive) and on `s`, with `phi = w s`:
//!
//! ```text
//!     theta' = Exp(phi) theta + s Jl(phi) db_g - w ds
//!     p'     = dp - s dv - v ds
//! ```
//!
//! since `Exp(phi) Exp(-theta) = Exp(-Exp(phi) theta) Exp(phi)`, `Exp(phi + d) = Exp(Jl(phi) d)
//! Exp(phi)` to first order, and `Jl(phi) w = w`. The `ds` column is the clone route of
//! [`FeatureJacobians::t_d_via_clone`](super::FeatureJacobians::t_d_via_clone): a change of `t_d`
//! shifts the measurement in time.

use crate::geometry::{exp_so3, left_jacobian, perturb, Vec3};
use crate::sensors::PoseAtMeasurement;
use crate::state::{index, ImuState};
use nalgebra::{SMatrix, Vector6};

/// Rows of the shifted pose's error in [`ShiftedPose`]'s Jacobians: `[theta', p']`.
pub mod row {
    /// Orientation error `theta'`.
    pub const THETA: usize = 0;
    /// Position error `p'`.
    pub const P: usize = 3;
}

/// The pose at IMU time `tau - s` and the Jacobians of its error `[theta', p']`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftedPose {
    /// The extrapolated pose (velocity and angular rate those of the state).
    pub pose: PoseAtMeasurement,
    /// `d [theta', p'] / d dx` (state error in MODEL order).
    pub state: SMatrix<f64, 6, 15>,
    /// `d [theta', p'] / d s`.
    pub shift: Vector6<f64>,
}

/// Extrapolates `state` (at IMU time `tau`, gyro reading `w_m` there) to `tau - shift` (module docs).
pub fn shifted_pose(state: &ImuState, w_m: &Vec3, shift: f64) -> ShiftedPose {
    let w = w_m - state.b_g;
    let phi = w * shift;
    let rotation = exp_so3(&phi);
    let pose = PoseAtMeasurement {
        r_ig: perturb(&state.r_ig, &-phi),
        p_gi: state.p_gi - state.v_gi * shift,
        v_gi: state.v_gi,
        w_i: w,
    };
    let mut jacobian = SMatrix::<f64, 6, 15>::zeros();
    jacobian
        .fixed_view_mut::<3, 3>(row::THETA, index::THETA)
        .copy_from(rotation.matrix());
    jacobian
        .fixed_view_mut::<3, 3>(row::THETA, index::BG)
        .copy_from(&(shift * left_jacobian(&phi)));
    jacobian
        .fixed_view_mut::<3, 3>(row::P, index::P)
        .fill_with_identity();
    jacobian
        .fixed_view_mut::<3, 3>(row::P, index::V)
        .copy_from(&(-shift * nalgebra::Matrix3::identity()));
    let mut shift_column = Vector6::zeros();
    shift_column.fixed_rows_mut::<3>(row::THETA).copy_from(&-w);
    shift_column
        .fixed_rows_mut::<3>(row::P)
        .copy_from(&-state.v_gi);
    ShiftedPose {
        pose,
        state: jacobian,
        shift: shift_column,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation_error;
    use crate::sensors::test_support::{
        central_difference, config, relative_error, rotation, vec3,
    };
    use nalgebra::SVector;
    use proptest::prelude::*;

    /// The error `[theta', p']` of `pose` relative to `reference`.
    fn pose_error(pose: &PoseAtMeasurement, reference: &PoseAtMeasurement) -> Vector6<f64> {
        let mut e = Vector6::zeros();
        e.fixed_rows_mut::<3>(0)
            .copy_from(&rotation_error(&pose.r_ig, &reference.r_ig));
        e.fixed_rows_mut::<3>(3)
            .copy_from(&(pose.p_gi - reference.p_gi));
        e
    }

    fn state() -> impl Strategy<Value = ImuState> {
        (rotation(), vec3(0.1), vec3(3.0), vec3(0.3), vec3(5.0)).prop_map(
            |(r_ig, b_g, v_gi, b_a, p_gi)| ImuState {
                r_ig,
                b_g,
                v_gi,
                b_a,
                p_gi,
            },
        )
    }

    #[test]
    fn zero_shift_is_the_state_itself() {
        let s = ImuState::at_rest(
            exp_so3(&Vec3::new(0.3, -0.2, 1.0)),
            Vec3::new(1.0, 2.0, 3.0),
        );
        let shifted = shifted_pose(&s, &Vec3::new(0.5, 0.1, -0.3), 0.0);
        assert_eq!(shifted.pose.r_ig, s.r_ig);
        assert_eq!(shifted.pose.p_gi, s.p_gi);
    }

    #[test]
    fn extrapolation_follows_a_constant_rate_rotation() {
        // R_IG(t) = Exp(-w t) R0 has d/dt R_IG = -[w]x R_IG: going back by s multiplies by Exp(w s).
        let w = Vec3::new(0.2, -0.7, 0.4);
        let r0 = exp_so3(&Vec3::new(0.1, 0.2, 0.3));
        let (tau, s) = (1.3, 0.04);
        let state = ImuState::at_rest(exp_so3(&(-w * tau)) * r0, Vec3::zeros());
        let shifted = shifted_pose(&state, &w, s);
        let expected = exp_so3(&(-w * (tau - s))) * r0;
        assert!(rotation_error(&shifted.pose.r_ig, &expected).norm() < 1e-14);
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn jacobians_match_central_differences(
            state in state(),
            w_m in vec3(2.0),
            shift in -0.05..0.05f64,
        ) {
            let reference = shifted_pose(&state, &w_m, shift);
            let numeric_state = central_difference(|dx: &SVector<f64, 15>| {
                pose_error(&shifted_pose(&state.perturbed(dx.as_slice()), &w_m, shift).pose, &reference.pose)
            });
            let numeric_shift = central_difference(|ds: &SVector<f64, 1>| {
                pose_error(&shifted_pose(&state, &w_m, shift + ds[0]).pose, &reference.pose)
            });
            let e_state = relative_error(&numeric_state, &reference.state);
            let e_shift = relative_error(&numeric_shift, &SMatrix::<f64, 6, 1>::from(reference.shift));
            prop_assert!(e_state < 1e-6, "state: {e_state:e}");
            prop_assert!(e_shift < 1e-6, "shift: {e_shift:e}");
        }
    }
}
