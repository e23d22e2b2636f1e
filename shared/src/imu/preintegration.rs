//! On-manifold preintegration between two keyframe times (the smoother's route).
//!
//! Forster, Carlone, Dellaert, Scaramuzza, "On-Manifold Preintegration for Real-Time Visual-Inertial
//! Odometry", T-RO 2017. The kernel increments of the pieces of `[t_i, t_j]` (cut as the
//! [module docs](super) say, ends inside sample intervals) are composed in the body frame `I_i` with
//! [`ImuIncrement::then`]; the result is again an increment: `delta_r = R_{I_i I_j}`, `delta_v`,
//! `delta_p` (gravity-free), `dt`, and the bias Jacobians at the linearization biases.
//!
//! Noise: `[dphi, dv, dp]` with `delta_r_true = delta_r Exp(dphi)`, additive on `delta_v`, `delta_p`.
//! This right perturbation is the MODEL.md local error: with `R_GI(t_j) = R_GI(t_i) delta_r`, a state
//! error `theta` at `t_j` is `dphi`. Each piece's white noise enters through the input map of
//! [`ImuIncrement::error_step`] taken at the accumulated `delta_r`, exactly as the filter's `Q_d` does
//! at `R_GI`; so the covariance equals the `[theta, v, p]` block of `Q_d` mapped by `R_GI(t_i)`
//! (with the bias random walks left out: `Q_d` couples them into the motion, Forster's factor keeps
//! them on separate bias rows, see [`ImuFactor`](super::ImuFactor)).

use super::kernel::{white_noise_covariance, ImuIncrement, Matrix9};
use super::samples::for_each_piece;
use super::{ImuError, ImuNoise, ImuSample};
use crate::geometry::{exp_so3, Rot3, Vec3};

/// The IMU measurements between `t_i` and `t_j`, integrated once at the linearization biases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preintegrated {
    /// Start time (IMU clock, s).
    pub t_i: f64,
    /// End time (IMU clock, s).
    pub t_j: f64,
    /// `delta_r = R_{I_i I_j}`, `delta_v`, `delta_p`, `dt` and their bias Jacobians.
    pub delta: ImuIncrement,
    /// Covariance of `[dphi, dv, dp]` from the white measurement noise.
    pub covariance: Matrix9,
    /// Gyroscope bias the samples were integrated with.
    pub b_g: Vec3,
    /// Accelerometer bias the samples were integrated with.
    pub b_a: Vec3,
}

/// The preintegrated increments re-expressed for other biases, to first order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasCorrected {
    pub delta_r: Rot3,
    pub delta_v: Vec3,
    pub delta_p: Vec3,
}

impl Preintegrated {
    /// Integrates the sorted `samples` over `[t_i, t_j]` (`t_i <= t_j`, both within the samples) with
    /// biases `b_g`, `b_a`; `noise` gives the covariance.
    ///
    /// **Keep one sample before the interval holding `t_i`** in `samples` (two samples at or before
    /// `t_i`), as for [`propagate`](super::propagate), which this integration then matches exactly:
    /// without it the first interval is integrated with linear readings.
    pub fn new(
        samples: &[ImuSample],
        t_i: f64,
        t_j: f64,
        b_g: &Vec3,
        b_a: &Vec3,
        noise: &ImuNoise,
    ) -> Result<Self, ImuError> {
        let mut delta = ImuIncrement::identity();
        let mut covariance = Matrix9::zeros();
        for_each_piece(samples, t_i, t_j, |model, t0, t1| {
            let next = ImuIncrement::over(model, t0, t1, b_g, b_a);
            let step = next.error_step(&delta.delta_r);
            covariance = step.transition * covariance * step.transition.transpose()
                + step.input * white_noise_covariance(noise, next.dt) * step.input.transpose();
            delta = delta.then(&next);
        })?;
        let covariance = 0.5 * (covariance + covariance.transpose());
        Ok(Self {
            t_i,
            t_j,
            delta,
            covariance,
            b_g: *b_g,
            b_a: *b_a,
        })
    }

    /// The increments for biases `b_g`, `b_a` by the first-order bias Jacobians:
    /// `delta_r Exp(dr_dbg db_g)`, `delta_v + dv_dbg db_g + dv_dba db_a`, `delta_p + ...`, with
    /// `db = b - b_linearization`. Re-integrate (call [`new`](Self::new) again) when `db` grows large.
    pub fn corrected(&self, b_g: &Vec3, b_a: &Vec3) -> BiasCorrected {
        let d = &self.delta;
        let (dbg, dba) = (b_g - self.b_g, b_a - self.b_a);
        BiasCorrected {
            delta_r: d.delta_r * exp_so3(&(d.dr_dbg * dbg)),
            delta_v: d.delta_v + d.dv_dbg * dbg + d.dv_dba * dba,
            delta_p: d.delta_p + d.dp_dbg * dbg + d.dp_dba * dba,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::log_so3;
    use crate::imu::propagate;
    use crate::imu::test_support::{
        random_samples, random_state, random_vec3, relative_error, rng, strong_noise,
    };
    use crate::imu::{residual, ImuFactor};
    use crate::state::index;
    use nalgebra::{SMatrix, SVector};

    /// `[Log(a.dR^T b.dR), b.dv - a.dv, b.dp - a.dp]`.
    fn difference(a: &BiasCorrected, b: &BiasCorrected) -> SVector<f64, 9> {
        let mut d = SVector::<f64, 9>::zeros();
        d.fixed_rows_mut::<3>(0)
            .copy_from(&log_so3(&(a.delta_r.inverse() * b.delta_r)));
        d.fixed_rows_mut::<3>(3).copy_from(&(b.delta_v - a.delta_v));
        d.fixed_rows_mut::<3>(6).copy_from(&(b.delta_p - a.delta_p));
        d
    }

    #[test]
    fn bias_correction_is_accurate_to_second_order() {
        let noise = ImuNoise::default();
        for seed in 0..8 {
            let mut rng = rng(seed);
            let samples = random_samples(&mut rng, 0.0, 0.2);
            let (b_g, b_a) = (random_vec3(&mut rng, 0.05), random_vec3(&mut rng, 0.2));
            let pre = Preintegrated::new(&samples, 0.013, 0.19, &b_g, &b_a, &noise).unwrap();
            let (dir_g, dir_a) = (random_vec3(&mut rng, 1.0), random_vec3(&mut rng, 5.0));
            // Error of the first-order correction and the total change, against re-integration
            // with b + eps * dir (whose own correction to its linearization biases is the identity).
            let errors = |eps: f64| {
                let (bg, ba) = (b_g + eps * dir_g, b_a + eps * dir_a);
                let again = Preintegrated::new(&samples, 0.013, 0.19, &bg, &ba, &noise).unwrap();
                let exact = again.corrected(&bg, &ba);
                (
                    difference(&pre.corrected(&bg, &ba), &exact).norm(),
                    difference(&pre.corrected(&b_g, &b_a), &exact).norm(),
                )
            };
            let (coarse, change) = errors(0.02);
            let (fine, _) = errors(0.01);
            assert!(
                coarse < 1e-2 * change,
                "seed {seed}: correction error {coarse:e} vs change {change:e}"
            );
            let ratio = coarse / fine;
            assert!(
                (3.5..4.5).contains(&ratio),
                "seed {seed}: halving db divides the error by {ratio}"
            );
        }
    }

    #[test]
    fn covariance_equals_the_filter_process_noise_mapped_to_the_body_frame() {
        for seed in 0..8 {
            let mut rng = rng(seed);
            let state = random_state(&mut rng);
            let samples = random_samples(&mut rng, 0.0, 0.1);
            let (t_i, t_j) = (0.0042, 0.0931);
            let q_d = |noise: &ImuNoise| propagate(&state, &samples, t_i, t_j, noise).unwrap().q_d;
            // White noise only: the filter's [theta, v, p] block is diag(I, R_GI, R_GI) Sigma (...)^T.
            let white = ImuNoise {
                gyro_random_walk: 0.0,
                accel_random_walk: 0.0,
                ..strong_noise()
            };
            let pre =
                Preintegrated::new(&samples, t_i, t_j, &state.b_g, &state.b_a, &white).unwrap();
            let mut map = SMatrix::<f64, 15, 9>::zeros();
            map.fixed_view_mut::<3, 3>(index::THETA, 0)
                .fill_with_identity();
            map.fixed_view_mut::<3, 3>(index::V, 3)
                .copy_from(state.r_ig.inverse().matrix());
            map.fixed_view_mut::<3, 3>(index::P, 6)
                .copy_from(state.r_ig.inverse().matrix());
            let mapped = map * pre.covariance * map.transpose();
            let filter = q_d(&white);
            assert!(
                relative_error(&filter, &mapped) < 1e-9,
                "seed {seed}: {:e}",
                relative_error(&filter, &mapped)
            );
            // Bias blocks with random walks: sigma_w^2 dt on both routes.
            let full = q_d(&strong_noise());
            let factor = ImuFactor::new(pre, &strong_noise()).unwrap();
            for (q_row, r_row) in [
                (index::BG, residual::GYRO_BIAS),
                (index::BA, residual::ACCEL_BIAS),
            ] {
                let a = full.fixed_view::<3, 3>(q_row, q_row).into_owned();
                let b = factor
                    .covariance()
                    .fixed_view::<3, 3>(r_row, r_row)
                    .into_owned();
                assert!(relative_error(&a, &b) < 1e-12);
            }
        }
    }

    #[test]
    fn times_outside_the_samples_are_errors() {
        let samples = random_samples(&mut rng(1), 0.0, 0.05);
        let zero = Vec3::zeros();
        let result = Preintegrated::new(&samples, 0.01, 0.06, &zero, &zero, &ImuNoise::default());
        assert!(matches!(result, Err(ImuError::OutOfRange { .. })));
    }
}
