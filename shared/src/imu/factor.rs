//! The IMU factor between two navigation states, built on a [`Preintegrated`] measurement.
//!
//! With `R_i = R_GI(t_i)`, the biases of state `i` correcting the increments ([`Preintegrated::corrected`]),
//! and `dt = t_j - t_i`, the residual (order in [`residual`]) is
//!
//! ```text
//! r_R  = Log( dR^T R_i^T R_j )
//! r_v  = R_i^T (v_j - v_i + g dt) - dv
//! r_p  = R_i^T (p_j - p_i - v_i dt + g dt^2/2) - dp
//! r_bg = b_g,j - b_g,i          r_ba = b_a,j - b_a,i
//! ```
//!
//! zero for states that [`propagate`](super::propagate) produces from the same samples. Its covariance
//! is block-diagonal (Forster): the preintegration covariance on `[r_R, r_v, r_p]`, the bias random walks
//! over `dt`, `sigma_w^2 dt I`, on the bias rows. Jacobians are with respect to the MODEL-order error
//! states of both endpoints (`R_GI = R_GI_hat Exp(theta)`, the rest additive).

use super::{ImuError, ImuNoise, Matrix15, Preintegrated, GRAVITY};
use crate::geometry::{exp_so3, log_so3, right_jacobian, right_jacobian_inv, skew, Mat3, Vec3};
use crate::state::{index, ImuState};
use nalgebra::SVector;

/// Offsets of the residual blocks of [`ImuFactor`].
pub mod residual {
    /// Rotation residual `Log(dR^T R_i^T R_j)`.
    pub const ROTATION: usize = 0;
    /// Velocity residual, in `I_i`.
    pub const VELOCITY: usize = 3;
    /// Position residual, in `I_i`.
    pub const POSITION: usize = 6;
    /// Gyroscope bias random-walk difference `b_g,j - b_g,i`.
    pub const GYRO_BIAS: usize = 9;
    /// Accelerometer bias random-walk difference `b_a,j - b_a,i`.
    pub const ACCEL_BIAS: usize = 12;
    /// Dimension of the residual.
    pub const DIM: usize = 15;
}

/// A 15-vector (IMU factor residual).
pub type Vector15 = SVector<f64, 15>;

/// A preintegrated measurement with its residual covariance, linking the states at `t_i` and `t_j`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuFactor {
    preintegrated: Preintegrated,
    covariance: Matrix15,
    information: Matrix15,
}

/// Residual and Jacobians of an [`ImuFactor`] at a pair of states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuFactorLinearization {
    pub residual: Vector15,
    /// `d residual / d dx_i` (columns in MODEL order).
    pub jacobian_i: Matrix15,
    /// `d residual / d dx_j` (columns in MODEL order).
    pub jacobian_j: Matrix15,
}

/// The quantities residual and Jacobians share.
struct Terms {
    residual: Vector15,
    /// `R_i^T (v_j - v_i + g dt)`.
    velocity_in_i: Vec3,
    /// `R_i^T (p_j - p_i - v_i dt + g dt^2/2)`.
    position_in_i: Vec3,
    /// `dr_dbg (b_g,i - b_g,linearization)`, the rotation bias correction.
    rotation_correction: Vec3,
}

impl ImuFactor {
    /// The factor of `preintegrated` with the bias random walks of `noise`. Fails when the covariance
    /// is not positive definite (zero noise densities or an empty interval).
    pub fn new(preintegrated: Preintegrated, noise: &ImuNoise) -> Result<Self, ImuError> {
        let dt = preintegrated.delta.dt;
        let mut covariance = Matrix15::zeros();
        covariance
            .fixed_view_mut::<9, 9>(0, 0)
            .copy_from(&preintegrated.covariance);
        let walks = [
            (residual::GYRO_BIAS, noise.gyro_random_walk),
            (residual::ACCEL_BIAS, noise.accel_random_walk),
        ];
        for (row, sigma) in walks {
            covariance
                .fixed_view_mut::<3, 3>(row, row)
                .copy_from(&(sigma * sigma * dt * Mat3::identity()));
        }
        let information = covariance
            .cholesky()
            .ok_or(ImuError::SingularCovariance)?
            .inverse();
        Ok(Self {
            preintegrated,
            covariance,
            information,
        })
    }

    /// The preintegrated measurement.
    pub fn preintegrated(&self) -> &Preintegrated {
        &self.preintegrated
    }

    /// Covariance of the residual (residual order).
    pub fn covariance(&self) -> &Matrix15 {
        &self.covariance
    }

    /// Inverse of [`covariance`](Self::covariance).
    pub fn information(&self) -> &Matrix15 {
        &self.information
    }

    /// The residual at states `i` (at `t_i`) and `j` (at `t_j`).
    pub fn residual(&self, i: &ImuState, j: &ImuState) -> Vector15 {
        self.terms(i, j).residual
    }

    /// Residual and its Jacobians with respect to both endpoints' error states.
    pub fn linearize(&self, i: &ImuState, j: &ImuState) -> ImuFactorLinearization {
        let terms = self.terms(i, j);
        let d = &self.preintegrated.delta;
        let r_rot = terms
            .residual
            .fixed_rows::<3>(residual::ROTATION)
            .into_owned();
        let jr_inv = right_jacobian_inv(&r_rot);
        let r_ig_i = *i.r_ig.matrix();
        let identity = Mat3::identity();
        let mut jac_i = Matrix15::zeros();
        let mut jac_j = Matrix15::zeros();
        let set = |jac: &mut Matrix15, row: usize, col: usize, block: Mat3| {
            jac.fixed_view_mut::<3, 3>(row, col).copy_from(&block);
        };
        // Rotation: R_i -> R_i Exp(theta_i) moves the residual by -Jr^-1 R_j^T R_i theta_i; a gyro bias
        // change moves the corrected dR by Exp(dr_dbg db): -Jr^-1 Exp(r)^T Jr(dr_dbg db_i) dr_dbg.
        set(
            &mut jac_i,
            residual::ROTATION,
            index::THETA,
            -jr_inv * (j.r_ig * i.r_ig.inverse()).matrix(),
        );
        let exp_r_t = exp_so3(&-r_rot);
        set(
            &mut jac_i,
            residual::ROTATION,
            index::BG,
            -jr_inv * exp_r_t.matrix() * right_jacobian(&terms.rotation_correction) * d.dr_dbg,
        );
        set(&mut jac_j, residual::ROTATION, index::THETA, jr_inv);
        // Velocity and position: R_i^T u -> Exp(-theta_i) R_i^T u.
        set(
            &mut jac_i,
            residual::VELOCITY,
            index::THETA,
            skew(&terms.velocity_in_i),
        );
        set(&mut jac_i, residual::VELOCITY, index::V, -r_ig_i);
        set(&mut jac_i, residual::VELOCITY, index::BG, -d.dv_dbg);
        set(&mut jac_i, residual::VELOCITY, index::BA, -d.dv_dba);
        set(&mut jac_j, residual::VELOCITY, index::V, r_ig_i);
        set(
            &mut jac_i,
            residual::POSITION,
            index::THETA,
            skew(&terms.position_in_i),
        );
        set(&mut jac_i, residual::POSITION, index::V, -d.dt * r_ig_i);
        set(&mut jac_i, residual::POSITION, index::P, -r_ig_i);
        set(&mut jac_i, residual::POSITION, index::BG, -d.dp_dbg);
        set(&mut jac_i, residual::POSITION, index::BA, -d.dp_dba);
        set(&mut jac_j, residual::POSITION, index::P, r_ig_i);
        for (row, col) in [
            (residual::GYRO_BIAS, index::BG),
            (residual::ACCEL_BIAS, index::BA),
        ] {
            set(&mut jac_i, row, col, -identity);
            set(&mut jac_j, row, col, identity);
        }
        ImuFactorLinearization {
            residual: terms.residual,
            jacobian_i: jac_i,
            jacobian_j: jac_j,
        }
    }

    fn terms(&self, i: &ImuState, j: &ImuState) -> Terms {
        let pre = &self.preintegrated;
        let dt = pre.delta.dt;
        let corrected = pre.corrected(&i.b_g, &i.b_a);
        let velocity_in_i = i.r_ig * (j.v_gi - i.v_gi + dt * GRAVITY);
        let position_in_i = i.r_ig * (j.p_gi - i.p_gi - dt * i.v_gi + (0.5 * dt * dt) * GRAVITY);
        let mut residual = Vector15::zeros();
        let blocks = [
            (
                residual::ROTATION,
                log_so3(&(corrected.delta_r.inverse() * i.r_ig * j.r_ig.inverse())),
            ),
            (residual::VELOCITY, velocity_in_i - corrected.delta_v),
            (residual::POSITION, position_in_i - corrected.delta_p),
            (residual::GYRO_BIAS, j.b_g - i.b_g),
            (residual::ACCEL_BIAS, j.b_a - i.b_a),
        ];
        for (row, block) in blocks {
            residual.fixed_rows_mut::<3>(row).copy_from(&block);
        }
        Terms {
            residual,
            velocity_in_i,
            position_in_i,
            rotation_correction: pre.delta.dr_dbg * (i.b_g - pre.b_g),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu::propagate;
    use crate::imu::test_support::{
        numeric_jacobian, proptest_config, random_samples, random_state, random_vec3,
        relative_error, rng, strong_noise,
    };
    use nalgebra::SVector;
    use proptest::prelude::*;
    use rand::RngExt;

    /// Samples on [0, 0.1] s, a factor over a partial-ended interval, and the state at its start.
    fn random_factor(seed: u64) -> (ImuFactor, ImuState, Vec<crate::imu::ImuSample>) {
        let mut rng = rng(seed);
        let state_i = random_state(&mut rng);
        let samples = random_samples(&mut rng, 0.0, 0.1);
        let (t_i, t_j) = (rng.random_range(0.001..0.01), rng.random_range(0.05..0.099));
        let noise = strong_noise();
        let pre =
            Preintegrated::new(&samples, t_i, t_j, &state_i.b_g, &state_i.b_a, &noise).unwrap();
        (ImuFactor::new(pre, &noise).unwrap(), state_i, samples)
    }

    #[test]
    fn residual_vanishes_at_states_the_filter_propagation_produces() {
        for seed in 0..16 {
            let (factor, state_i, samples) = random_factor(seed);
            let pre = factor.preintegrated();
            let state_j = propagate(&state_i, &samples, pre.t_i, pre.t_j, &strong_noise())
                .unwrap()
                .state;
            let r = factor.residual(&state_i, &state_j);
            assert!(r.norm() < 1e-9, "seed {seed}: residual {:e}", r.norm());
        }
    }

    #[test]
    fn information_inverts_the_block_diagonal_covariance() {
        let (factor, _, _) = random_factor(2);
        let c = factor.covariance();
        let product = factor.information() * c;
        assert!((product - Matrix15::identity()).norm() < 1e-8);
        assert_eq!(
            c.fixed_view::<9, 9>(0, 0),
            factor.preintegrated().covariance.fixed_view::<9, 9>(0, 0)
        );
        assert_eq!(c.fixed_view::<9, 6>(0, 9).norm(), 0.0);
        let dt = factor.preintegrated().delta.dt;
        let walk = strong_noise().accel_random_walk;
        assert!((c[(residual::ACCEL_BIAS, residual::ACCEL_BIAS)] - walk * walk * dt).abs() < 1e-18);
        let silent = ImuNoise {
            gyro_noise_density: 0.0,
            gyro_random_walk: 0.0,
            accel_noise_density: 0.0,
            accel_random_walk: 0.0,
        };
        assert_eq!(
            ImuFactor::new(*factor.preintegrated(), &silent),
            Err(ImuError::SingularCovariance)
        );
    }

    proptest! {
        #![proptest_config(proptest_config())]

        #[test]
        fn jacobians_match_central_differences(seed in any::<u64>()) {
            let (factor, linearization_state, samples) = random_factor(seed);
            let mut rng = rng(seed ^ 0x5eed);
            let pre = factor.preintegrated();
            // Endpoints away from the propagated ones (non-zero residual) and biases away from the
            // linearization point.
            let mut offset = |scale: [f64; 5]| {
                let mut dx = SVector::<f64, 15>::zeros();
                for (k, s) in scale.into_iter().enumerate() {
                    dx.fixed_rows_mut::<3>(3 * k).copy_from(&random_vec3(&mut rng, s));
                }
                dx
            };
            let state_i = linearization_state.perturbed(offset([0.0, 0.02, 0.0, 0.1, 0.0]).as_slice());
            let propagated = propagate(&state_i, &samples, pre.t_i, pre.t_j, &strong_noise()).unwrap().state;
            let state_j = propagated.perturbed(offset([0.3, 0.02, 0.5, 0.1, 0.5]).as_slice());
            let lin = factor.linearize(&state_i, &state_j);
            prop_assert_eq!(lin.residual, factor.residual(&state_i, &state_j));
            prop_assert!(lin.residual.fixed_rows::<3>(residual::ROTATION).norm() > 1e-2);
            let num_i = numeric_jacobian(|dx: &SVector<f64, 15>| factor.residual(&state_i.perturbed(dx.as_slice()), &state_j), 1e-6);
            let num_j = numeric_jacobian(|dx: &SVector<f64, 15>| factor.residual(&state_i, &state_j.perturbed(dx.as_slice())), 1e-6);
            prop_assert!(relative_error(&num_i, &lin.jacobian_i) < 1e-6, "i: {:e}", relative_error(&num_i, &lin.jacobian_i));
            prop_assert!(relative_error(&num_j, &lin.jacobian_j) < 1e-6, "j: {:e}", relative_error(&num_j, &lin.jacobian_j));
        }
    }
}
