//! Mean and error-state propagation of the IMU state between two arbitrary times (the filter's route).
//!
//! Per piece (cut as the [module docs](super) say) the kernel increment with the state's biases
//! (constant in the mean) is applied in {G}:
//!
//! ```text
//! R_IG(t1) = dR^T R_IG(t0),   v1 = v0 - g h + R_GI(t0) dv,   p1 = p0 + v0 h - g h^2/2 + R_GI(t0) dp
//! ```
//!
//! # Error-state transition
//!
//! `Phi` (MODEL order `[theta, b_g, v, b_a, p]`, `R_GI = R_GI_hat Exp(theta)`) is the product of the
//! per-interval maps [`ImuIncrement::error_step`] taken at `R_GI(t0)`, with identity on the biases. It is
//! the exact derivative of the discrete propagation.
//!
//! # Process noise (discretization)
//!
//! Per piece of length `h`, four independent discrete noises:
//! - white rate and specific-force noise, constant over the piece with covariance `sigma^2 / h`
//!   ([`white_noise_covariance`]); each acts like a bias error, so it enters through the bias Jacobians
//!   (`input` of the error step);
//! - bias random walks `b(t1) = b(t0) + w`, `cov(w) = sigma_w^2 h I`, taken as a linear ramp within the
//!   interval, so that `w` enters the bias with `I` and the motion with half the bias Jacobian (this
//!   keeps the exact continuous-time cross-covariance `-sigma_w^2 h^2 / 2` between `theta` and `b_g`).
//!
//! `Q_d = sum_k Phi(t_b, t_{k+1}) G_k Q_k G_k^T Phi(t_b, t_{k+1})^T` agrees with the continuous
//! `int Phi G Qc G^T Phi^T` to `O(h^2)` relative (tested by quadrature).

use super::kernel::{white_noise_covariance, ErrorStep, ImuIncrement};
use super::samples::for_each_piece;
use super::{ImuError, ImuNoise, ImuSample, GRAVITY};
use crate::geometry::renormalize;
use crate::state::{index, ImuState};
use nalgebra::{SMatrix, SVector};

/// 15x15 matrix over the IMU error state (MODEL order).
pub type Matrix15 = SMatrix<f64, 15, 15>;

/// Offsets in MODEL order of the three `[theta, v, p]` blocks of an [`ErrorStep`].
const NAVIGATION: [usize; 3] = [index::THETA, index::V, index::P];
/// Offsets in MODEL order of the two `[b_g, b_a]` blocks of an [`ErrorStep`].
const BIASES: [usize; 2] = [index::BG, index::BA];

/// The result of [`propagate`]: mean at `t_b`, transition and process noise from `t_a` to `t_b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Propagation {
    /// Mean state at `t_b`.
    pub state: ImuState,
    /// Error-state transition `Phi(t_b, t_a)`: `dx(t_b) = Phi dx(t_a) + noise` (MODEL order).
    pub phi: Matrix15,
    /// Discrete process-noise covariance accumulated over `[t_a, t_b]` (MODEL order).
    pub q_d: Matrix15,
}

/// Propagates `state` (valid at `t_a`) to `t_b >= t_a` through the sorted `samples`, which must cover
/// `[t_a, t_b]`; the ends need not be sample times (the readings' interpolant is evaluated there).
///
/// **Keep one sample before the interval holding `t_a`** in `samples` (two samples at or before
/// `t_a`): the readings of each sample interval are the quadratic through its two samples and the one
/// before (third order, [`ImuIncrement`]); without that sample the first interval is integrated with
/// linear readings (a local error of `O(h^3)` instead of `O(h^4)`, and other numbers than a longer
/// slice gives). Propagating `[t_a, t_m]` then `[t_m, t_b]` through the same slice gives the mean and
/// `Phi` of `[t_a, t_b]` (up to rounding) for any `t_m`.
///
/// Returns an error when the interval is invalid, outside the samples, or crosses unsorted samples.
/// Fixed-size matrices only: no heap allocation.
pub fn propagate(
    state: &ImuState,
    samples: &[ImuSample],
    t_a: f64,
    t_b: f64,
    noise: &ImuNoise,
) -> Result<Propagation, ImuError> {
    let mut out = Propagation {
        state: *state,
        phi: Matrix15::identity(),
        q_d: Matrix15::zeros(),
    };
    for_each_piece(samples, t_a, t_b, |model, t0, t1| {
        out.advance(
            &ImuIncrement::over(model, t0, t1, &out.state.b_g, &out.state.b_a),
            noise,
        );
    })?;
    out.state.r_ig = renormalize(&out.state.r_ig);
    out.q_d = 0.5 * (out.q_d + out.q_d.transpose());
    Ok(out)
}

impl Propagation {
    /// Applies the increment `inc` of one piece (at the state's biases) to the mean, `phi` and `q_d`.
    fn advance(&mut self, inc: &ImuIncrement, noise: &ImuNoise) {
        let x = &mut self.state;
        let r_gi = x.r_ig.inverse();
        let step = inc.error_step(&r_gi);
        let phi = transition(&step);
        let g = noise_input(&step);
        self.phi = phi * self.phi;
        self.q_d = phi * self.q_d * phi.transpose()
            + g * SMatrix::<f64, 12, 12>::from_diagonal(&noise_variances(noise, inc.dt))
                * g.transpose();
        let h = inc.dt;
        x.p_gi += h * x.v_gi - (0.5 * h * h) * GRAVITY + r_gi * inc.delta_p;
        x.v_gi += -h * GRAVITY + r_gi * inc.delta_v;
        x.r_ig = inc.delta_r.inverse() * x.r_ig;
    }
}

/// The 15x15 transition of one piece: the error step on `[theta, v, p]`, biases constant.
fn transition(step: &ErrorStep) -> Matrix15 {
    let mut phi = Matrix15::identity();
    for (r, &row) in NAVIGATION.iter().enumerate() {
        for (c, &col) in NAVIGATION.iter().enumerate() {
            phi.fixed_view_mut::<3, 3>(row, col)
                .copy_from(&step.transition.fixed_view::<3, 3>(3 * r, 3 * c));
        }
        for (c, &col) in BIASES.iter().enumerate() {
            phi.fixed_view_mut::<3, 3>(row, col)
                .copy_from(&step.input.fixed_view::<3, 3>(3 * r, 3 * c));
        }
    }
    phi
}

/// The 15x12 map of the discrete noises `[n_g, n_a, w_g, w_a]` of one piece (module docs).
fn noise_input(step: &ErrorStep) -> SMatrix<f64, 15, 12> {
    let mut g = SMatrix::<f64, 15, 12>::zeros();
    for (r, &row) in NAVIGATION.iter().enumerate() {
        for c in 0..2 {
            let block = step.input.fixed_view::<3, 3>(3 * r, 3 * c);
            g.fixed_view_mut::<3, 3>(row, 3 * c).copy_from(&block);
            g.fixed_view_mut::<3, 3>(row, 6 + 3 * c)
                .copy_from(&(0.5 * block));
        }
    }
    for (c, &row) in BIASES.iter().enumerate() {
        g.fixed_view_mut::<3, 3>(row, 6 + 3 * c)
            .fill_with_identity();
    }
    g
}

/// Variances of `[n_g, n_a, w_g, w_a]` over a piece of length `h`.
fn noise_variances(noise: &ImuNoise, h: f64) -> SVector<f64, 12> {
    let white = white_noise_covariance(noise, h).diagonal();
    let walk_g = noise.gyro_random_walk.powi(2) * h;
    let walk_a = noise.accel_random_walk.powi(2) * h;
    let mut v = SVector::<f64, 12>::zeros();
    v.fixed_rows_mut::<6>(0).copy_from(&white);
    v.fixed_rows_mut::<3>(6).fill(walk_g);
    v.fixed_rows_mut::<3>(9).fill(walk_a);
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{exp_so3, right_jacobian, rotation_error, Rot3, Vec3};
    use crate::imu::interpolate;
    use crate::imu::test_support::{
        numeric_jacobian, proptest_config, random_samples, random_state, relative_error, rng,
        state_error, strong_noise,
    };
    use proptest::prelude::*;
    use rand::RngExt;

    /// Sums of sinusoids `sum_k amp_k * sin(freq_k t + phase_k)` per axis, with their derivatives.
    struct Sinusoids(Vec<(Vec3, f64, f64)>);

    impl Sinusoids {
        /// The `order`-th time derivative at `t`.
        fn derivative(&self, t: f64, order: i32) -> Vec3 {
            self.0
                .iter()
                .fold(Vec3::zeros(), |acc, (amp, freq, phase)| {
                    let arg = freq * t + phase + f64::from(order) * std::f64::consts::FRAC_PI_2;
                    acc + amp * (freq.powi(order) * arg.sin())
                })
        }
    }

    /// `R_GI(t) = Exp(phi(t))`, `p_GI(t)`: the test's analytic trajectory.
    struct AnalyticTrajectory {
        phi: Sinusoids,
        position: Sinusoids,
    }

    impl AnalyticTrajectory {
        fn state(&self, t: f64, b_g: Vec3, b_a: Vec3) -> ImuState {
            ImuState {
                r_ig: exp_so3(&self.phi.derivative(t, 0)).inverse(),
                b_g,
                v_gi: self.position.derivative(t, 1),
                b_a,
                p_gi: self.position.derivative(t, 0),
            }
        }

        /// Noise-free measurements: `w_m = Jr(phi) phi' + b_g`, `a_m = R_IG (p'' + g) + b_a`.
        fn sample(&self, t: f64, b_g: Vec3, b_a: Vec3) -> ImuSample {
            let phi = self.phi.derivative(t, 0);
            let r_ig: Rot3 = exp_so3(&phi).inverse();
            ImuSample {
                t,
                w: right_jacobian(&phi) * self.phi.derivative(t, 1) + b_g,
                a: r_ig * (self.position.derivative(t, 2) + GRAVITY) + b_a,
            }
        }
    }

    /// The test trajectory: rate up to ~0.5 rad/s, angular acceleration up to ~0.45 rad/s^2,
    /// acceleration up to ~1.6 m/s^2, orientation up to ~45 deg from the start. It starts with an
    /// angular acceleration of ~0.3 rad/s^2, which linearly interpolated readings (a second-order
    /// scheme) turn into a fixed tilt `h^2/12 w'(t_a)` and 2.7 mm of position error after 60 s at
    /// 400 Hz.
    fn test_trajectory() -> AnalyticTrajectory {
        AnalyticTrajectory {
            phi: Sinusoids(vec![
                (Vec3::new(0.3, -0.25, 0.4), 0.5, 0.4),
                (Vec3::new(0.1, 0.15, -0.08), 1.3, 2.0),
            ]),
            position: Sinusoids(vec![
                (Vec3::new(2.0, 1.5, 0.5), 0.4, 0.3),
                (Vec3::new(-0.5, 0.8, 0.3), 1.1, 1.0),
            ]),
        }
    }

    /// Position (m) and orientation (rad) errors after 60 s of noise-free samples at `rate` Hz, with
    /// constant biases in the samples and the state.
    fn noise_free_errors(trajectory: &AnalyticTrajectory, rate: f64) -> (f64, f64) {
        let (b_g, b_a) = (Vec3::new(0.01, -0.02, 0.015), Vec3::new(0.1, 0.05, -0.08));
        let count = (60.0 * rate) as usize;
        let samples: Vec<ImuSample> = (0..=count)
            .map(|k| trajectory.sample(k as f64 / rate, b_g, b_a))
            .collect();
        let start = trajectory.state(0.0, b_g, b_a);
        let end = propagate(&start, &samples, 0.0, 60.0, &ImuNoise::default())
            .unwrap()
            .state;
        let truth = trajectory.state(60.0, b_g, b_a);
        (
            (end.p_gi - truth.p_gi).norm(),
            rotation_error(&end.r_ig, &truth.r_ig).norm(),
        )
    }

    #[test]
    fn noise_free_integration_is_third_order_and_within_a_millimetre_after_a_minute_at_400_hz() {
        let trajectory = test_trajectory();
        let [coarse, middle, fine] =
            [200.0, 400.0, 800.0].map(|rate| noise_free_errors(&trajectory, rate));
        let (position, angle) = middle;
        assert!(position < 1e-3, "position error {position:e} m");
        assert!(angle.to_degrees() < 1e-2, "orientation error {angle:e} rad");
        // The readings' quadratic interpolation error, O(h^3), is all that remains: halving the
        // period divides both errors by 8 (by 4 with linear readings).
        for (larger, smaller) in [(coarse, middle), (middle, fine)] {
            for (what, ratio) in [
                ("position", larger.0 / smaller.0),
                ("orientation", larger.1 / smaller.1),
            ] {
                let order = ratio.log2();
                assert!(
                    (order - 3.0).abs() < 0.05,
                    "{what}: order {order} (errors {larger:?}, {smaller:?})"
                );
            }
        }
    }

    /// A random state, random smooth samples on [0, 0.06] s and an interval with partial ends.
    fn random_scenario(seed: u64) -> (ImuState, Vec<ImuSample>, f64, f64) {
        let mut rng = rng(seed);
        let state = random_state(&mut rng);
        let samples = random_samples(&mut rng, 0.0, 0.06);
        let t_a = rng.random_range(0.001..0.01);
        let t_b = rng.random_range(0.04..0.059);
        (state, samples, t_a, t_b)
    }

    proptest! {
        #![proptest_config(proptest_config())]

        #[test]
        fn phi_matches_central_differences_of_the_propagation(seed in any::<u64>()) {
            let (state, samples, t_a, t_b) = random_scenario(seed);
            let noise = ImuNoise::default();
            let nominal = propagate(&state, &samples, t_a, t_b, &noise).unwrap();
            let end_error = |dx: &SVector<f64, 15>| {
                let perturbed = propagate(&state.perturbed(dx.as_slice()), &samples, t_a, t_b, &noise).unwrap();
                state_error(&perturbed.state, &nominal.state)
            };
            let num = numeric_jacobian(end_error, 1e-6);
            prop_assert!(relative_error(&num, &nominal.phi) < 1e-6, "relative error {:e}", relative_error(&num, &nominal.phi));
        }
    }

    /// The continuous-time noise input at the mean `x`: `d/dt dx = F dx + G [n_g, n_a, w_g, w_a]`,
    /// from `theta' = -[w]x theta - db_g - n_g`, `v' = -R_GI [a]x theta - R_GI (db_a + n_a)`,
    /// `b_g' = w_g`, `b_a' = w_a` (MODEL order).
    fn continuous_noise_input(x: &ImuState) -> SMatrix<f64, 15, 12> {
        let mut g = SMatrix::<f64, 15, 12>::zeros();
        g.fixed_view_mut::<3, 3>(index::THETA, 0)
            .copy_from(&-nalgebra::Matrix3::identity());
        g.fixed_view_mut::<3, 3>(index::V, 3)
            .copy_from(&-x.r_ig.inverse().matrix());
        g.fixed_view_mut::<3, 3>(index::BG, 6).fill_with_identity();
        g.fixed_view_mut::<3, 3>(index::BA, 9).fill_with_identity();
        g
    }

    /// `int_{t_a}^{t_b} Phi(t_b, s) G(s) Qc G(s)^T Phi(t_b, s)^T ds` by 3-point Gauss-Legendre on each
    /// piece (the integrand is smooth inside one).
    fn quadrature_of_process_noise(
        state: &ImuState,
        samples: &[ImuSample],
        t_a: f64,
        t_b: f64,
        noise: &ImuNoise,
    ) -> Matrix15 {
        let qc = SVector::<f64, 12>::from_iterator(
            [
                noise.gyro_noise_density,
                noise.accel_noise_density,
                noise.gyro_random_walk,
                noise.accel_random_walk,
            ]
            .iter()
            .flat_map(|sigma| [sigma * sigma; 3]),
        );
        let qc = SMatrix::<f64, 12, 12>::from_diagonal(&qc);
        let mut pieces = Vec::new();
        for_each_piece(samples, t_a, t_b, |_, t0, t1| pieces.push((t0, t1))).unwrap();
        let node = (0.6f64).sqrt();
        let mut total = Matrix15::zeros();
        for (t0, t1) in pieces {
            let (mid, half) = (0.5 * (t0 + t1), 0.5 * (t1 - t0));
            for (xi, weight) in [(-node, 5.0 / 9.0), (0.0, 8.0 / 9.0), (node, 5.0 / 9.0)] {
                let s = mid + xi * half;
                let at_s = propagate(state, samples, t_a, s, noise).unwrap().state;
                let phi = propagate(&at_s, samples, s, t_b, noise).unwrap().phi;
                let g = phi * continuous_noise_input(&at_s);
                total += (weight * half) * g * qc * g.transpose();
            }
        }
        total
    }

    #[test]
    fn process_noise_matches_quadrature_of_the_continuous_model() {
        let white_only = ImuNoise {
            gyro_random_walk: 0.0,
            accel_random_walk: 0.0,
            ..strong_noise()
        };
        let walk_only = ImuNoise {
            gyro_noise_density: 0.0,
            accel_noise_density: 0.0,
            ..strong_noise()
        };
        for (noise, seed) in [
            (strong_noise(), 0),
            (strong_noise(), 1),
            (white_only, 2),
            (walk_only, 3),
        ] {
            let (state, samples, t_a, t_b) = random_scenario(seed);
            let q_d = propagate(&state, &samples, t_a, t_b, &noise).unwrap().q_d;
            let reference = quadrature_of_process_noise(&state, &samples, t_a, t_b, &noise);
            // Entry-wise error relative to the reference standard deviations (a correlation scale).
            // The discretization differs from the continuous model by O((h / (t_b - t_a))^2), ~1e-3.
            let scale = reference.diagonal().map(|v| v.max(1e-300).sqrt());
            let (worst, at) = (0..15)
                .flat_map(|r| (0..15).map(move |c| (r, c)))
                .map(|(r, c)| {
                    (
                        (q_d[(r, c)] - reference[(r, c)]).abs() / (scale[r] * scale[c]),
                        (r, c),
                    )
                })
                .fold((0.0, (0, 0)), |best, e| if e.0 > best.0 { e } else { best });
            assert!(
                worst < 5e-3,
                "seed {seed}: worst normalized error {worst:e} at {at:?}"
            );
        }
    }

    #[test]
    fn propagation_splits_at_any_time() {
        let (state, samples, t_a, t_b) = random_scenario(11);
        let noise = strong_noise();
        let whole = propagate(&state, &samples, t_a, t_b, &noise).unwrap();
        let split = |t_m: f64| {
            let first = propagate(&state, &samples, t_a, t_m, &noise).unwrap();
            let second = propagate(&first.state, &samples, t_m, t_b, &noise).unwrap();
            assert!(
                state_error(&second.state, &whole.state).norm() < 1e-12,
                "at {t_m}"
            );
            assert!(
                relative_error(&(second.phi * first.phi), &whole.phi) < 1e-12,
                "at {t_m}"
            );
            second.phi * first.q_d * second.phi.transpose() + second.q_d
        };
        // Inside a sample interval both halves evaluate the same interpolant, so the mean and Phi
        // compose exactly; Q_d holds the white noise constant over each piece, so it composes exactly
        // only at sample times (within an interval it agrees to higher order in the piece length).
        split(0.5 * (samples[10].t + samples[11].t));
        assert!(relative_error(&split(samples[10].t), &whole.q_d) < 1e-12);
    }

    #[test]
    fn a_slice_needs_one_sample_before_the_interval_holding_t_a() {
        let (state, samples, t_a, t_b) = random_scenario(12);
        let noise = strong_noise();
        let whole = propagate(&state, &samples, t_a, t_b, &noise).unwrap();
        let holding = samples.partition_point(|s| s.t <= t_a) - 1;
        assert!(holding >= 1);
        let kept = propagate(&state, &samples[holding - 1..], t_a, t_b, &noise).unwrap();
        assert_eq!(kept, whole);
        // Without it the first interval falls back to linear readings: close, but not the same.
        let short = propagate(&state, &samples[holding..], t_a, t_b, &noise).unwrap();
        let difference = state_error(&short.state, &whole.state).norm();
        assert!(difference > 1e-12 && difference < 1e-6, "{difference:e}");
    }

    #[test]
    fn the_rate_at_the_end_of_a_propagation_is_the_interpolated_rate() {
        // What time-offset Jacobians rely on: d R_GI(t_b) / dt_b = R_GI [interpolate(t_b).w - b_g]x.
        let (state, samples, t_a, t_b) = random_scenario(13);
        let noise = ImuNoise::default();
        let end = |t: f64| {
            propagate(&state, &samples, t_a, t, &noise)
                .unwrap()
                .state
                .r_ig
        };
        let step = 1e-6;
        let rate = rotation_error(&end(t_b + step), &end(t_b - step)) / (2.0 * step);
        let expected = interpolate(&samples, t_b).unwrap().w - state.b_g;
        assert!(
            (rate - expected).norm() < 1e-6 * expected.norm(),
            "{:e}",
            (rate - expected).norm() / expected.norm()
        );
    }

    #[test]
    fn empty_interval_is_identity_and_bad_intervals_are_errors() {
        let (state, samples, t_a, _) = random_scenario(5);
        let noise = ImuNoise::default();
        let same = propagate(&state, &samples, t_a, t_a, &noise).unwrap();
        assert!(state_error(&same.state, &state).norm() < 1e-15);
        assert_eq!(same.phi, Matrix15::identity());
        assert_eq!(same.q_d, Matrix15::zeros());
        assert!(matches!(
            propagate(&state, &samples, t_a, 0.07, &noise),
            Err(ImuError::OutOfRange { .. })
        ));
        assert!(matches!(
            propagate(&state, &samples, -0.01, t_a, &noise),
            Err(ImuError::OutOfRange { .. })
        ));
        assert!(matches!(
            propagate(&state, &samples, 0.03, 0.02, &noise),
            Err(ImuError::InvalidInterval { .. })
        ));
    }
}
