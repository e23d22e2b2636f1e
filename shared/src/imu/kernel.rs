//! The integration kernel: the motion increment between two consecutive IMU samples.
//!
//! Both estimators integrate only through [`ImuIncrement::new`]: the filter applies increments in the
//! global frame ([`propagate`](super::propagate)), the smoother composes them in the body frame of a
//! keyframe ([`Preintegrated`](super::Preintegrated)).
//!
//! # Scheme
//!
//! Over `[t0, t1]`, `h = t1 - t0`, with bias-corrected samples `w_k - b_g`, `a_k - b_a` (k = 0, 1):
//!
//! - **Rotation.** The angular rate is linear in time between the samples. The rotation of `I(t1)`
//!   relative to `I(t0)` solves `d/ds dR = dR [w(s)]x`; its fourth-order Magnus expansion is
//!   `dR = Exp(phi)`, `phi = h (w0 + w1) / 2 + h^2/12 (w0 x w1)`, exact to `O(h^5)` for a linear rate
//!   (the second term is the coning correction a midpoint rate leaves out).
//! - **Specific force.** The specific force *expressed in the fixed frame* `I(t0)`,
//!   `f(s) = dR(s) (a(s) - b_a)`, is linear between `f0 = a0 - b_a` and `f1 = dR (a1 - b_a)`; then
//!   `dv = h (f0 + f1) / 2` and `dp = h^2 (2 f0 + f1) / 6` exactly. In `I(t0)` the gravity part of `f`
//!   is constant and is integrated without error, so only the kinematic acceleration carries the
//!   interpolation error (`h^3/12 d^2 a_G/dt^2` per step). Interpolating in the rotating body frame
//!   instead would shorten gravity along the chord of its arc: a velocity drift of
//!   `|w|^2 h^2 g / 12` (`w` across gravity), 2 mm of position after a minute at 400 Hz and 0.5 rad/s.
//!
//! # Noise
//!
//! A measurement `w_m = w + b_g + n_g` shifts the effective bias by the noise. Taking the noise constant
//! over the sub-interval (zero-order hold, standard deviation `density / sqrt(h)`, as MODEL.md
//! discretizes it) its effect on the increment is the bias Jacobian times the noise, so the bias
//! Jacobians are also the noise-input maps ([`ErrorStep::input`], [`white_noise_covariance`]).

use super::ImuNoise;
use super::ImuSample;
use crate::geometry::{exp_so3, right_jacobian, skew, Mat3, Rot3, Vec3};
use nalgebra::SMatrix;

/// 9x9 matrix over the navigation errors `[theta, v, p]` (three 3-blocks in this order).
pub type Matrix9 = SMatrix<f64, 9, 9>;
/// 9x6 matrix from `[b_g, b_a]` (or the white noises `[n_g, n_a]`) to `[theta, v, p]`.
pub type Matrix9x6 = SMatrix<f64, 9, 6>;
/// 6x6 matrix over `[gyro, accel]` quantities.
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// The motion between two times expressed in the body frame `I0` at the first one, for fixed biases.
///
/// `delta_r = R_{I0 I1} = R_I0G R_I1G^T`; `delta_v = int R_{I0 I(s)} (a(s) - b_a) ds`;
/// `delta_p` its double integral; gravity is not included. The bias Jacobians give the first-order
/// change for biases `b + db`:
/// `delta_r(b + db) = delta_r Exp(dr_dbg db_g)`, `delta_v(b + db) = delta_v + dv_dbg db_g + dv_dba db_a`,
/// `delta_p(b + db) = delta_p + dp_dbg db_g + dp_dba db_a`. They are the exact derivatives of the
/// discrete scheme, so compositions ([`then`](Self::then)) keep them exact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuIncrement {
    /// Length of the interval (s).
    pub dt: f64,
    pub delta_r: Rot3,
    pub delta_v: Vec3,
    pub delta_p: Vec3,
    pub dr_dbg: Mat3,
    pub dv_dbg: Mat3,
    pub dv_dba: Mat3,
    pub dp_dbg: Mat3,
    pub dp_dba: Mat3,
}

/// The first-order error map of one increment applied after a frame rotation `r_start`:
/// `[theta, v, p]_1 = transition [theta, v, p]_0 + input [db_g, db_a]` (0: start, 1: end).
///
/// `theta` is the local rotation error of the moving frame (`R = R_hat Exp(theta)`), `v` and `p` are
/// additive errors in the accumulation frame. Since noise acts as a bias error over the interval,
/// `input` is also the map of the white noises `[n_g, n_a]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorStep {
    pub transition: Matrix9,
    pub input: Matrix9x6,
}

impl ImuIncrement {
    /// No motion over no time.
    pub fn identity() -> Self {
        Self {
            dt: 0.0,
            delta_r: Rot3::identity(),
            delta_v: Vec3::zeros(),
            delta_p: Vec3::zeros(),
            dr_dbg: Mat3::zeros(),
            dv_dbg: Mat3::zeros(),
            dv_dba: Mat3::zeros(),
            dp_dbg: Mat3::zeros(),
            dp_dba: Mat3::zeros(),
        }
    }

    /// The increment from `s0` to `s1` (`s1.t >= s0.t`) with biases `b_g`, `b_a` (module docs).
    pub fn new(s0: &ImuSample, s1: &ImuSample, b_g: &Vec3, b_a: &Vec3) -> Self {
        let h = s1.t - s0.t;
        let (w0, w1) = (s0.w - b_g, s1.w - b_g);
        let (a0, a1) = (s0.a - b_a, s1.a - b_a);
        let phi = 0.5 * h * (w0 + w1) + (h * h / 12.0) * w0.cross(&w1);
        // d(w0 x w1)/db_g = [w1 - w0]x, since (w0 - db) x (w1 - db) = w0 x w1 + [w1 - w0]x db.
        let dphi_dbg = -h * Mat3::identity() + (h * h / 12.0) * skew(&(w1 - w0));
        let delta_r = exp_so3(&phi);
        let dr_dbg = right_jacobian(&phi) * dphi_dbg;
        let f1 = delta_r * a1;
        // d(delta_r a1)/db_g = -delta_r [a1]x dr_dbg.
        let df1_dbg = -(delta_r.matrix() * skew(&a1)) * dr_dbg;
        let identity = Mat3::identity();
        Self {
            dt: h,
            delta_r,
            delta_v: 0.5 * h * (a0 + f1),
            delta_p: (h * h / 6.0) * (2.0 * a0 + f1),
            dr_dbg,
            dv_dbg: 0.5 * h * df1_dbg,
            dv_dba: -0.5 * h * (identity + delta_r.matrix()),
            dp_dbg: (h * h / 6.0) * df1_dbg,
            dp_dba: -(h * h / 6.0) * (2.0 * identity + delta_r.matrix()),
        }
    }

    /// The bias Jacobians stacked as a 9x6 map `[db_g, db_a] -> [theta, v, p]`.
    pub fn bias_jacobian(&self) -> Matrix9x6 {
        let mut j = Matrix9x6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.dr_dbg);
        j.fixed_view_mut::<3, 3>(3, 0).copy_from(&self.dv_dbg);
        j.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.dv_dba);
        j.fixed_view_mut::<3, 3>(6, 0).copy_from(&self.dp_dbg);
        j.fixed_view_mut::<3, 3>(6, 3).copy_from(&self.dp_dba);
        j
    }

    /// The error map of this increment applied after the rotation `r_start` of its start frame
    /// relative to the accumulation frame (`R_GI(t0)` when propagating in {G}, the accumulated
    /// `delta_r` when preintegrating). From `R1 = R0 dR`, `v1 = v0 + R0 dv (+ gravity)`,
    /// `p1 = p0 + h v0 + R0 dp (+ gravity)` with `R0 = R0_hat Exp(theta0)`:
    ///
    /// ```text
    /// transition = [ dR^T          0    0 ]      input = [ dr_dbg         0         ]
    ///              [ -R0 [dv]x     I    0 ]              [ R0 dv_dbg   R0 dv_dba ]
    ///              [ -R0 [dp]x    h I   I ]              [ R0 dp_dbg   R0 dp_dba ]
    /// ```
    pub fn error_step(&self, r_start: &Rot3) -> ErrorStep {
        let r0 = r_start.matrix();
        let mut transition = Matrix9::identity();
        transition
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.delta_r.matrix().transpose());
        transition
            .fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-r0 * skew(&self.delta_v)));
        transition
            .fixed_view_mut::<3, 3>(6, 0)
            .copy_from(&(-r0 * skew(&self.delta_p)));
        transition
            .fixed_view_mut::<3, 3>(6, 3)
            .copy_from(&(self.dt * Mat3::identity()));
        let mut input = self.bias_jacobian();
        for row in [3, 6] {
            let rotated = r0 * input.fixed_view::<3, 6>(row, 0);
            input.fixed_view_mut::<3, 6>(row, 0).copy_from(&rotated);
        }
        ErrorStep { transition, input }
    }

    /// This increment followed by `next` (which starts where this one ends): the increment over both
    /// intervals, bias Jacobians included (`J = transition J_self + input` of `next.error_step`).
    pub fn then(&self, next: &ImuIncrement) -> ImuIncrement {
        let step = next.error_step(&self.delta_r);
        let j = step.transition * self.bias_jacobian() + step.input;
        let block = |r: usize, c: usize| -> Mat3 { j.fixed_view::<3, 3>(r, c).into_owned() };
        ImuIncrement {
            dt: self.dt + next.dt,
            delta_r: self.delta_r * next.delta_r,
            delta_v: self.delta_v + self.delta_r * next.delta_v,
            delta_p: self.delta_p + next.dt * self.delta_v + self.delta_r * next.delta_p,
            dr_dbg: block(0, 0),
            dv_dbg: block(3, 0),
            dv_dba: block(3, 3),
            dp_dbg: block(6, 0),
            dp_dba: block(6, 3),
        }
    }
}

/// Covariance of the white measurement noises `[n_g, n_a]` held constant over a sub-interval of
/// length `dt > 0`: `diag(sigma_g^2 / dt, sigma_a^2 / dt)` (densities from [`ImuNoise`]). The map
/// [`ErrorStep::input`] is `O(dt)`, so the mapped covariance grows as `sigma^2 dt`, like that of
/// continuous white noise.
pub fn white_noise_covariance(noise: &ImuNoise, dt: f64) -> Matrix6 {
    let g = noise.gyro_noise_density.powi(2) / dt;
    let a = noise.accel_noise_density.powi(2) / dt;
    Matrix6::from_diagonal(&nalgebra::Vector6::new(g, g, g, a, a, a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::log_so3;
    use crate::imu::test_support::{
        numeric_jacobian, proptest_config, random_vec3, relative_error, rng,
    };
    use nalgebra::SVector;
    use proptest::prelude::*;

    fn sample(t: f64, w: Vec3, a: Vec3) -> ImuSample {
        ImuSample { t, w, a }
    }

    /// Increment as a 9-vector `[Log(dR_hat^T dR), dv, dp]` relative to `base`, for biases `b + db`.
    fn increment_difference(
        base: &ImuIncrement,
        make: impl Fn(&Vec3, &Vec3) -> ImuIncrement,
        b_g: &Vec3,
        b_a: &Vec3,
        db: &SVector<f64, 6>,
    ) -> SVector<f64, 9> {
        let inc = make(
            &(b_g + db.fixed_rows::<3>(0)),
            &(b_a + db.fixed_rows::<3>(3)),
        );
        let mut out = SVector::<f64, 9>::zeros();
        out.fixed_rows_mut::<3>(0)
            .copy_from(&log_so3(&(base.delta_r.inverse() * inc.delta_r)));
        out.fixed_rows_mut::<3>(3)
            .copy_from(&(inc.delta_v - base.delta_v));
        out.fixed_rows_mut::<3>(6)
            .copy_from(&(inc.delta_p - base.delta_p));
        out
    }

    /// Rotation error of the kernel against a fine integration of `dR/ds = dR [w0 + rate s]x` over `h`.
    fn rotation_error_over(w0: Vec3, rate: Vec3, h: f64) -> f64 {
        let w1 = w0 + rate * h;
        let inc = ImuIncrement::new(
            &sample(0.0, w0, Vec3::zeros()),
            &sample(h, w1, Vec3::zeros()),
            &Vec3::zeros(),
            &Vec3::zeros(),
        );
        let n = 20_000;
        let ds = h / n as f64;
        let fine = (0..n).fold(Rot3::identity(), |r, k| {
            r * exp_so3(&((w0 + rate * ((k as f64 + 0.5) * ds)) * ds))
        });
        log_so3(&(fine.inverse() * inc.delta_r)).norm()
    }

    #[test]
    fn rotation_is_fifth_order_accurate_for_a_linear_rate() {
        // A fast-changing rate: over 50 ms the coning term h^2/12 w0 x w1 is ~1e-3 rad.
        let (w0, rate) = (Vec3::new(2.0, -1.0, 0.5), Vec3::new(-60.0, 70.0, 20.0));
        let (coarse, fine) = (
            rotation_error_over(w0, rate, 0.05),
            rotation_error_over(w0, rate, 0.025),
        );
        let coning = (0.05f64.powi(2) / 12.0) * w0.cross(&(w0 + rate * 0.05)).norm();
        assert!(
            coning > 1e-3 && coarse < 0.02 * coning,
            "error {coarse:e}, coning {coning:e}"
        );
        // Local error O(h^5): halving h divides it by ~32 (a midpoint rate alone: by ~8).
        assert!(coarse / fine > 24.0, "ratio {}", coarse / fine);
    }

    #[test]
    fn gravity_seen_from_a_rotating_body_integrates_exactly() {
        let mut rng = rng(3);
        for _ in 0..10 {
            let (w0, w1) = (random_vec3(&mut rng, 3.0), random_vec3(&mut rng, 3.0));
            let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
            let h = 0.02;
            let no_force =
                ImuIncrement::new(&sample(0.0, w0, b_a), &sample(h, w1, b_a), &b_g, &b_a);
            // A force fixed in I0 (like gravity) is read as dR^T f in I1.
            let f = Vec3::new(0.3, -2.0, 9.81);
            let a1 = no_force.delta_r.inverse() * f + b_a;
            let inc = ImuIncrement::new(&sample(0.0, w0, f + b_a), &sample(h, w1, a1), &b_g, &b_a);
            assert!((inc.delta_v - h * f).norm() < 1e-14);
            assert!((inc.delta_p - 0.5 * h * h * f).norm() < 1e-15);
        }
    }

    proptest! {
        #![proptest_config(proptest_config())]

        #[test]
        fn bias_jacobians_match_central_differences(seed in any::<u64>()) {
            let mut rng = rng(seed);
            let s0 = sample(0.0, random_vec3(&mut rng, 3.0), random_vec3(&mut rng, 12.0));
            let s1 = sample(rng.random_range(1e-3..0.05), random_vec3(&mut rng, 3.0), random_vec3(&mut rng, 12.0));
            let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
            let make = |bg: &Vec3, ba: &Vec3| ImuIncrement::new(&s0, &s1, bg, ba);
            let base = make(&b_g, &b_a);
            let num = numeric_jacobian(|db| increment_difference(&base, make, &b_g, &b_a, db), 1e-6);
            prop_assert!(relative_error(&num, &base.bias_jacobian()) < 1e-6);
        }

        #[test]
        fn composed_bias_jacobians_match_central_differences(seed in any::<u64>()) {
            let mut rng = rng(seed);
            let samples: Vec<ImuSample> = (0..6)
                .map(|k| sample(0.01 * k as f64, random_vec3(&mut rng, 3.0), random_vec3(&mut rng, 12.0)))
                .collect();
            let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
            let make = |bg: &Vec3, ba: &Vec3| {
                samples.windows(2).fold(ImuIncrement::identity(), |acc, s| acc.then(&ImuIncrement::new(&s[0], &s[1], bg, ba)))
            };
            let base = make(&b_g, &b_a);
            prop_assert!((base.dt - 0.05).abs() < 1e-15);
            let num = numeric_jacobian(|db| increment_difference(&base, make, &b_g, &b_a, db), 1e-6);
            prop_assert!(relative_error(&num, &base.bias_jacobian()) < 1e-6);
        }
    }
}
