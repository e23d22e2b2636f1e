//! Global pose measurement (MODEL.md, paper eq. 13; e.g. motion capture): the IMU orientation and
//! position, taken at IMU time (no time offset).
//!
//! The residual is `r = [rotation_error(R_IG_meas, R_IG_hat); p_GI_meas - p_GI_hat]`: the error
//! `[theta, dp]` that would take the estimate to the measurement. Correcting the estimate by
//! `dx = [theta; dp]` (`R_IG = Exp(-theta) R_IG_hat`, `p_GI = p_GI_hat + dp`) changes it to
//!
//! ```text
//!     r(dx) = [ -Log(Exp(-r_theta) Exp(theta)) ; r_p - dp ]  =  r - H dx + O(|dx|^2),
//!     H = [ Jl^-1(r_theta)  0  ]
//!         [ 0               I3 ]
//! ```
//!
//! because `R_IG_meas R_IG_hat^T = Exp(-r_theta)` and `Log(Exp(a) Exp(b)) = a + Jr^-1(a) b + O(b^2)`,
//! with `Jr^-1(-r_theta) = Jl^-1(r_theta)`. `H` tends to MODEL.md's `[I3 0; 0 I3]` as the residual
//! vanishes.

use crate::geometry::{left_jacobian_inv, rotation_error};
use crate::sensors::pose::ImuPose;
use nalgebra::{Matrix6, Vector6};

/// A global pose residual and its Jacobian on the error `[theta, p_GI]` (the module's equations).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlobalPoseResidual {
    /// `[rotation_error(R_IG_meas, R_IG_hat); p_GI_meas - p_GI_hat]`.
    pub residual: Vector6<f64>,
    /// `H`, columns `[theta, p_GI]`: correcting the estimate by `dx` leaves the residual `r - H dx`.
    pub jacobian: Matrix6<f64>,
}

/// The residual of the global pose measurement `measured` against the estimate, with its Jacobian.
pub fn global_pose_residual(measured: &ImuPose, estimate: &ImuPose) -> GlobalPoseResidual {
    let rotation = rotation_error(&measured.r_ig, &estimate.r_ig);
    let mut residual = Vector6::zeros();
    residual.fixed_rows_mut::<3>(0).copy_from(&rotation);
    residual
        .fixed_rows_mut::<3>(3)
        .copy_from(&(measured.p_gi - estimate.p_gi));
    let mut jacobian = Matrix6::identity();
    jacobian
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&left_jacobian_inv(&rotation));
    GlobalPoseResidual { residual, jacobian }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{perturb, Vec3};
    use crate::sensors::test_support::{
        central_difference, config, relative_error, rotation, vec3,
    };
    use proptest::prelude::*;

    /// The estimate corrected by `dx = [theta; dp]` with the MODEL.md convention.
    fn corrected(estimate: &ImuPose, dx: &Vector6<f64>) -> ImuPose {
        ImuPose {
            r_ig: perturb(&estimate.r_ig, &dx.fixed_rows::<3>(0).into_owned()),
            p_gi: estimate.p_gi + dx.fixed_rows::<3>(3),
        }
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn jacobian_matches_central_differences(
            r_ig in rotation(),
            p_gi in vec3(5.0),
            error in vec3(1.5),
            dp in vec3(1.0),
        ) {
            let estimate = ImuPose { r_ig, p_gi };
            let measured = ImuPose { r_ig: perturb(&r_ig, &error), p_gi: p_gi + dp };
            let analytic = global_pose_residual(&measured, &estimate);
            // The residual is the error between estimate and measurement...
            prop_assert!((analytic.residual.fixed_rows::<3>(0) - error).norm() < 1e-12);
            // ...and H is minus its derivative along a correction of the estimate.
            let numeric = -central_difference(|dx: &Vector6<f64>| {
                global_pose_residual(&measured, &corrected(&estimate, dx)).residual
            });
            prop_assert!(relative_error(&numeric, &analytic.jacobian) < 1e-6);
        }
    }

    #[test]
    fn jacobian_is_identity_at_zero_residual_and_not_beyond() {
        let estimate = ImuPose {
            r_ig: crate::geometry::exp_so3(&Vec3::new(0.3, -0.2, 1.0)),
            p_gi: Vec3::new(1.0, 2.0, 3.0),
        };
        let at_estimate = global_pose_residual(&estimate, &estimate);
        assert_eq!(at_estimate.residual, Vector6::zeros());
        assert!((at_estimate.jacobian - Matrix6::identity()).norm() < 1e-15);
        let measured = ImuPose {
            r_ig: perturb(&estimate.r_ig, &Vec3::new(0.0, 0.5, 0.0)),
            ..estimate
        };
        let far = global_pose_residual(&measured, &estimate);
        assert!((far.jacobian - Matrix6::identity()).norm() > 0.1);
        assert_eq!(
            far.jacobian.fixed_view::<3, 3>(3, 3),
            nalgebra::Matrix3::identity()
        );
    }
}
