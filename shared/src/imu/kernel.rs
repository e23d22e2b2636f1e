//! The integration kernel: the motion increment over a piece of one sample interval.
//!
//! Both estimators integrate only through [`ImuIncrement::over`]: the filter applies increments in the
//! global frame ([`propagate`](super::propagate)), the smoother composes them in the body frame of a
//! keyframe ([`Preintegrated`](super::Preintegrated)).
//!
//! # Scheme
//!
//! Over the sample interval `[t_k, t_k+1]`, with times `tau` from `t_k` and bias-corrected readings,
//! the readings are the [`Interpolant`]'s polynomials: the quadratic through the samples at `t_k-1`,
//! `t_k`, `t_k+1` (linear through the last two on a slice's first interval, where `t_k-1` is missing,
//! and across a gap).
//!
//! - **Rotation.** With the rate `w(tau) = A + B tau + C tau^2` (`A = w_k - b_g`), the rotation
//!   `R(tau) = R_{I(t_k) I(t_k + tau)}` solves `dR/dtau = R [w]x`; its fourth-order Magnus expansion is
//!   `R(tau) = Exp(phi(tau))`,
//!   `phi = A tau + B tau^2/2 + C tau^3/3 + (A x B) tau^3/12 + (A x C) tau^4/12 + (B x C) tau^5/60`:
//!   the integral of the rate plus its coning correction `1/2 int int_{s < s'} w(s) x w(s')`, exact to
//!   `O(h^5)`. For a linear rate over `h` it is `h (w0 + w1)/2 + h^2/12 w0 x w1`.
//! - **Specific force.** The specific force *expressed in the fixed frame* `I(t_k)`,
//!   `f(tau) = R(tau) (a(tau) - b_a)`, is the polynomial through the nodes' forces rotated into `I(t_k)`,
//!   `f_j = R(tau_j) (a_j - b_a)` (`R(tau_k-1)` runs the same rotation back to the previous sample), and
//!   is integrated exactly. In `I(t_k)` the gravity part of `f` is constant and is integrated without
//!   error, so only the kinematic acceleration carries the interpolation error. Interpolating in the
//!   rotating body frame instead would shorten gravity along the chord of its arc (with linear
//!   readings, a velocity drift of `|w|^2 h^2 g / 12` for `w` across gravity).
//! - **Pieces.** A piece `[t0, t1]` of the interval (ends at `t_a`, `t_b` cut it) gives
//!   `delta_r = R(tau0)^T R(tau1)`, `delta_v = R(tau0)^T int_tau0^tau1 f`,
//!   `delta_p = R(tau0)^T int_tau0^tau1 (tau1 - s) f(s) ds`. Pieces of one interval compose
//!   ([`ImuIncrement::then`]) into the whole interval's increment, bias Jacobians included, up to
//!   rounding: splitting a propagation at any time changes neither its mean nor `Phi` (only `Q_d`,
//!   whose noise is held per piece, unless the split is at a sample time).
//!
//! **Accuracy.** The quadratic reproduces the readings to `O(h^3)`, so an interval's increment is off
//! by `O(h^4)` and an integration over a fixed time by `O(h^3)`: third order. (Linear readings are
//! second order: the trapezoidal rule on the rate leaves a tilt `h^2/12 (w'(t) - w'(t_a))`, which
//! gravity turns into a position error `g t^2/2` times it; the quadratic's tilt is
//! `h^3/24 (w''(t) - w''(t_a))` on a uniform grid.) The linear first interval of a slice adds one
//! local error of `O(h^3)`, the same order.
//!
//! # Noise
//!
//! A measurement `w_m = w + b_g + n_g` shifts the effective bias by the noise. Taking the noise constant
//! over the piece (zero-order hold, standard deviation `density / sqrt(h)`, as MODEL.md discretizes
//! it) its effect on the increment is the bias Jacobian times the noise, so the bias Jacobians are
//! also the noise-input maps ([`ErrorStep::input`], [`white_noise_covariance`]).

use super::interpolant::Interpolant;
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

    /// The two-sample increment from `s0` to `s1` (`s1.t >= s0.t`): the linear scheme of a slice's
    /// first interval (module docs). [`propagate`](super::propagate) and
    /// [`Preintegrated`](super::Preintegrated) use the sample before `s0` as well when they have it.
    pub fn new(s0: &ImuSample, s1: &ImuSample, b_g: &Vec3, b_a: &Vec3) -> Self {
        if s1.t == s0.t {
            return Self::identity();
        }
        Self::over(&Interpolant::new(None, s0, s1), s0.t, s1.t, b_g, b_a)
    }

    /// The increment over the piece `[t0, t1]` (`t0 < t1`) of the interval of `model`, with biases
    /// `b_g`, `b_a` (module docs).
    ///
    /// Bias Jacobians: with `R(tau; b_g + db) = R(tau) Exp(D(tau) db)`,
    /// `D = Jr(phi) dphi/db_g`, `dphi/db_g = -tau I + [B tau^3/12 + C tau^4/12]x` (only `A` holds
    /// `b_g`), and `f_j(b + db) = f_j - R_j [a_j - b_a]x D_j db_g - R_j db_a`, the increment is linear
    /// in the node forces and in `R(tau0)^T`, whose derivative is `[R(tau0)^T u]x D(tau0)`.
    pub(crate) fn over(model: &Interpolant, t0: f64, t1: f64, b_g: &Vec3, b_a: &Vec3) -> Self {
        let origin = model.start().t;
        let rate = RatePolynomial::new(model, b_g);
        let (r0, d0) = rate.rotation(t0 - origin);
        let (r1, d1) = rate.rotation(t1 - origin);
        let h = t1 - t0;
        // Sums over the nodes, in I(t_k): the two integrals of f and their bias derivatives.
        let (mut fv, mut fp) = (Vec3::zeros(), Vec3::zeros());
        let (mut fv_dbg, mut fp_dbg) = (Mat3::zeros(), Mat3::zeros());
        let (mut fv_dba, mut fp_dba) = (Mat3::zeros(), Mat3::zeros());
        for (node, c) in model.nodes().iter().zip(model.basis(t0)) {
            // int_0^h L(t0 + u) du and int_0^h (h - u) L(t0 + u) du.
            let weight_v = h * (c[0] + h * (c[1] / 2.0 + h * c[2] / 3.0));
            let weight_p = h * h * (c[0] / 2.0 + h * (c[1] / 6.0 + h * c[2] / 12.0));
            let (r, d) = rate.rotation(node.t - origin);
            let a = node.a - b_a;
            let f = r * a;
            let df_dbg = -(r.matrix() * skew(&a)) * d;
            fv += weight_v * f;
            fp += weight_p * f;
            fv_dbg += weight_v * df_dbg;
            fp_dbg += weight_p * df_dbg;
            fv_dba -= weight_v * r.matrix();
            fp_dba -= weight_p * r.matrix();
        }
        let r0_t = r0.inverse();
        let (delta_r, delta_v, delta_p) = (r0_t * r1, r0_t * fv, r0_t * fp);
        Self {
            dt: h,
            delta_r,
            delta_v,
            delta_p,
            dr_dbg: d1 - delta_r.matrix().transpose() * d0,
            dv_dbg: skew(&delta_v) * d0 + r0_t.matrix() * fv_dbg,
            dv_dba: r0_t.matrix() * fv_dba,
            dp_dbg: skew(&delta_p) * d0 + r0_t.matrix() * fp_dbg,
            dp_dba: r0_t.matrix() * fp_dba,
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

/// The bias-corrected rate of one interval, `w(tau) = A + B tau + C tau^2` (`tau` from its start).
struct RatePolynomial {
    a: Vec3,
    b: Vec3,
    c: Vec3,
}

impl RatePolynomial {
    fn new(model: &Interpolant, b_g: &Vec3) -> Self {
        let basis = model.basis(model.start().t);
        let coefficient = |k: usize| -> Vec3 {
            model
                .nodes()
                .iter()
                .zip(basis)
                .fold(Vec3::zeros(), |acc, (node, c)| acc + c[k] * node.w)
        };
        Self {
            a: coefficient(0) - b_g,
            b: coefficient(1),
            c: coefficient(2),
        }
    }

    /// `R(tau) = Exp(phi(tau))` (module docs) and `D(tau) = Jr(phi) dphi/db_g`, with which
    /// `R(tau; b_g + db) = R(tau) Exp(D(tau) db)` to first order.
    fn rotation(&self, tau: f64) -> (Rot3, Mat3) {
        let (a, b, c) = (&self.a, &self.b, &self.c);
        let (tau2, tau3) = (tau * tau, tau * tau * tau);
        let phi = a * tau
            + b * (tau2 / 2.0)
            + c * (tau3 / 3.0)
            + a.cross(b) * (tau3 / 12.0)
            + a.cross(c) * (tau3 * tau / 12.0)
            + b.cross(c) * (tau3 * tau2 / 60.0);
        // (A - db) x B = A x B + [B]x db, and likewise for C.
        let dphi_dbg =
            -tau * Mat3::identity() + skew(&(b * (tau3 / 12.0) + c * (tau3 * tau / 12.0)));
        (exp_so3(&phi), right_jacobian(&phi) * dphi_dbg)
    }
}

/// Covariance of the white measurement noises `[n_g, n_a]` held constant over a piece of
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
    use rand::RngExt;
    use rand_chacha::ChaCha8Rng;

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

    /// Rotation error of the kernel over `[0, h]` against a fine integration of `dR/ds = dR [w(s)]x`,
    /// with the rate sampled at `0`, `h` and, for `with_previous`, at `-h`.
    fn rotation_error_over(rate: impl Fn(f64) -> Vec3, h: f64, with_previous: bool) -> f64 {
        let at = |t: f64| sample(t, rate(t), Vec3::zeros());
        let previous = at(-h);
        let model = Interpolant::new(with_previous.then_some(&previous), &at(0.0), &at(h));
        let zero = Vec3::zeros();
        let inc = ImuIncrement::over(&model, 0.0, h, &zero, &zero);
        let n = 20_000;
        let ds = h / n as f64;
        let fine = (0..n).fold(Rot3::identity(), |r, k| {
            r * exp_so3(&(rate((k as f64 + 0.5) * ds) * ds))
        });
        log_so3(&(fine.inverse() * inc.delta_r)).norm()
    }

    #[test]
    fn rotation_is_fifth_order_accurate_for_a_linear_rate() {
        // A fast-changing rate: over 50 ms the coning term h^2/12 w0 x w1 is ~1e-3 rad.
        let (w0, slope) = (Vec3::new(2.0, -1.0, 0.5), Vec3::new(-60.0, 70.0, 20.0));
        let rate = |s: f64| w0 + slope * s;
        let (coarse, fine) = (
            rotation_error_over(rate, 0.05, false),
            rotation_error_over(rate, 0.025, false),
        );
        let coning = (0.05f64.powi(2) / 12.0) * w0.cross(&rate(0.05)).norm();
        assert!(
            coning > 1e-3 && coarse < 0.02 * coning,
            "error {coarse:e}, coning {coning:e}"
        );
        // Local error O(h^5): halving h divides it by ~32 (a midpoint rate alone: by ~8).
        assert!(coarse / fine > 24.0, "ratio {}", coarse / fine);
    }

    #[test]
    fn rotation_is_fifth_order_accurate_for_a_quadratic_rate() {
        let (w0, slope, curvature) = (
            Vec3::new(2.0, -1.0, 0.5),
            Vec3::new(-60.0, 70.0, 20.0),
            Vec3::new(900.0, 400.0, -1500.0),
        );
        let rate = |s: f64| w0 + slope * s + curvature * (s * s);
        let h = 0.05;
        let (coarse, fine) = (
            rotation_error_over(rate, h, true),
            rotation_error_over(rate, 0.5 * h, true),
        );
        // The coning terms of the quadratic part, A x C h^4/12 + B x C h^5/60, are ~1e-3 rad; the
        // linear scheme misses the quadratic part of the rate itself.
        let coning = (w0.cross(&curvature) * (h.powi(4) / 12.0)
            + slope.cross(&curvature) * (h.powi(5) / 60.0))
            .norm();
        assert!(
            coning > 1e-3 && coarse < 0.02 * coning,
            "error {coarse:e}, coning {coning:e}"
        );
        assert!(rotation_error_over(rate, h, false) > 100.0 * coarse);
        assert!(coarse / fine > 24.0, "ratio {}", coarse / fine);
    }

    /// Random readings at three times about 2.5 ms apart (jittered), from `t = 0.1`.
    fn random_nodes(rng: &mut ChaCha8Rng) -> [ImuSample; 3] {
        let mut t = 0.1;
        [(); 3].map(|_| {
            t += rng.random_range(0.0018..0.0032);
            sample(t, random_vec3(rng, 3.0), random_vec3(rng, 12.0))
        })
    }

    /// The interpolant of the nodes' last interval, quadratic or (without the first node) linear, and
    /// a random piece `[t0, t1]` of it (the whole interval for `whole`).
    fn random_piece(rng: &mut ChaCha8Rng, quadratic: bool, whole: bool) -> (Interpolant, f64, f64) {
        let nodes = random_nodes(rng);
        let model = Interpolant::new(quadratic.then_some(&nodes[0]), &nodes[1], &nodes[2]);
        let (start, end) = (nodes[1].t, nodes[2].t);
        if whole {
            return (model, start, end);
        }
        let t0 = start + (end - start) * rng.random_range(0.0..0.5);
        let t1 = start + (end - start) * rng.random_range(0.6..1.0);
        (model, t0, t1)
    }

    #[test]
    fn a_force_fixed_in_the_start_frame_integrates_exactly() {
        // Gravity, seen from a rotating body: a force fixed in I(t_k) is read as R(tau)^T f.
        let mut rng = rng(3);
        for quadratic in [true, false] {
            for _ in 0..10 {
                let nodes = random_nodes(&mut rng);
                let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
                let origin = nodes[1].t;
                let rates = Interpolant::new(quadratic.then_some(&nodes[0]), &nodes[1], &nodes[2]);
                let rotation = |t: f64| RatePolynomial::new(&rates, &b_g).rotation(t - origin).0;
                let f = Vec3::new(0.3, -2.0, 9.81);
                let [previous, start, end] =
                    nodes.map(|s| sample(s.t, s.w, rotation(s.t).inverse() * f + b_a));
                let model = Interpolant::new(quadratic.then_some(&previous), &start, &end);
                let (t0, t1) = (origin + 4e-4, end.t - 3e-4);
                let inc = ImuIncrement::over(&model, t0, t1, &b_g, &b_a);
                // In I(t0) the force is the constant R(t0)^T f.
                let (h, f0) = (t1 - t0, rotation(t0).inverse() * f);
                assert!((inc.delta_v - h * f0).norm() < 1e-14);
                assert!((inc.delta_p - 0.5 * h * h * f0).norm() < 1e-15);
            }
        }
    }

    #[test]
    fn a_quadratic_force_without_rotation_integrates_exactly() {
        // a(t) = c0 + c1 t + c2 t^2 with integrals from t0 in closed form.
        let (c0, c1, c2) = (
            Vec3::new(1.0, -9.0, 4.0),
            Vec3::new(300.0, 120.0, -80.0),
            Vec3::new(-4e4, 2e4, 9e4),
        );
        let force = |t: f64| c0 + c1 * t + c2 * (t * t);
        let at = |t: f64| sample(t, Vec3::zeros(), force(t));
        let model = Interpolant::new(Some(&at(0.0)), &at(0.0027), &at(0.0049));
        let (t0, t1) = (0.0031, 0.0046);
        let h = t1 - t0;
        // With u = t - t0: a = force(t0) + (c1 + 2 c2 t0) u + c2 u^2.
        let (d0, d1) = (force(t0), c1 + c2 * (2.0 * t0));
        let velocity = d0 * h + d1 * (h * h / 2.0) + c2 * (h.powi(3) / 3.0);
        let position = d0 * (h * h / 2.0) + d1 * (h.powi(3) / 6.0) + c2 * (h.powi(4) / 12.0);
        let zero = Vec3::zeros();
        let inc = ImuIncrement::over(&model, t0, t1, &zero, &zero);
        assert!((inc.delta_v - velocity).norm() < 1e-14 * velocity.norm());
        assert!((inc.delta_p - position).norm() < 1e-14 * position.norm());
    }

    #[test]
    fn pieces_of_an_interval_compose_into_the_whole_interval() {
        let mut rng = rng(7);
        for quadratic in [true, false] {
            let (model, t0, t1) = random_piece(&mut rng, quadratic, false);
            let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
            let t_m = 0.5 * (t0 + t1);
            let whole = ImuIncrement::over(&model, t0, t1, &b_g, &b_a);
            let halves = ImuIncrement::over(&model, t0, t_m, &b_g, &b_a)
                .then(&ImuIncrement::over(&model, t_m, t1, &b_g, &b_a));
            assert!((halves.dt - whole.dt).abs() < 1e-18);
            assert!(log_so3(&(whole.delta_r.inverse() * halves.delta_r)).norm() < 1e-15);
            assert!((halves.delta_v - whole.delta_v).norm() < 1e-14 * whole.delta_v.norm());
            assert!((halves.delta_p - whole.delta_p).norm() < 1e-14 * whole.delta_p.norm());
            assert!(relative_error(&halves.bias_jacobian(), &whole.bias_jacobian()) < 1e-12);
        }
    }

    #[test]
    fn the_two_sample_increment_is_the_linear_interpolant() {
        let mut rng = rng(9);
        let (model, t0, t1) = random_piece(&mut rng, false, true);
        let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
        let [s0, s1] = [model.sample_at(t0), model.sample_at(t1)];
        assert_eq!(
            ImuIncrement::new(&s0, &s1, &b_g, &b_a),
            ImuIncrement::over(&model, t0, t1, &b_g, &b_a)
        );
        assert_eq!(
            ImuIncrement::new(&s0, &s0, &b_g, &b_a),
            ImuIncrement::identity()
        );
    }

    proptest! {
        #![proptest_config(proptest_config())]

        #[test]
        fn bias_jacobians_match_central_differences(seed in any::<u64>()) {
            let mut rng = rng(seed);
            for (quadratic, whole) in [(true, false), (true, true), (false, false)] {
                let (model, t0, t1) = random_piece(&mut rng, quadratic, whole);
                let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
                let make = |bg: &Vec3, ba: &Vec3| ImuIncrement::over(&model, t0, t1, bg, ba);
                let base = make(&b_g, &b_a);
                let num = numeric_jacobian(|db| increment_difference(&base, make, &b_g, &b_a, db), 1e-6);
                let error = relative_error(&num, &base.bias_jacobian());
                prop_assert!(error < 1e-6, "quadratic {}, whole {}: {:e}", quadratic, whole, error);
            }
        }

        #[test]
        fn composed_bias_jacobians_match_central_differences(seed in any::<u64>()) {
            let mut rng = rng(seed);
            let samples: Vec<ImuSample> = (0..6)
                .map(|k| sample(0.01 * k as f64, random_vec3(&mut rng, 3.0), random_vec3(&mut rng, 12.0)))
                .collect();
            let (b_g, b_a) = (random_vec3(&mut rng, 0.1), random_vec3(&mut rng, 0.3));
            let make = |bg: &Vec3, ba: &Vec3| {
                (1..samples.len()).fold(ImuIncrement::identity(), |acc, k| {
                    let model = Interpolant::new(k.checked_sub(2).map(|i| &samples[i]), &samples[k - 1], &samples[k]);
                    acc.then(&ImuIncrement::over(&model, samples[k - 1].t, samples[k].t, bg, ba))
                })
            };
            let base = make(&b_g, &b_a);
            prop_assert!((base.dt - 0.05).abs() < 1e-15);
            let num = numeric_jacobian(|db| increment_difference(&base, make, &b_g, &b_a, db), 1e-6);
            prop_assert!(relative_error(&num, &base.bias_jacobian()) < 1e-6);
        }
    }
}
