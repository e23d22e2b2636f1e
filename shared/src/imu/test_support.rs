//! Shared helpers of the IMU tests: random scenarios, error-state differences, numeric Jacobians.

use super::{ImuNoise, ImuSample};
use crate::geometry::{exp_so3, rotation_error, Vec3};
use crate::state::{index, ImuState};
use nalgebra::{SMatrix, SVector};
use proptest::test_runner::{Config, RngSeed};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

pub use rand::SeedableRng;

/// Proptest settings of the IMU tests: 64 cases from a fixed seed (deterministic).
pub fn proptest_config() -> Config {
    Config {
        cases: 64,
        rng_seed: RngSeed::Fixed(0x1a2b_3c4d),
        ..Config::default()
    }
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Uniform in the cube `[-max, max]^3` (zero for `max = 0`).
pub fn random_vec3(rng: &mut ChaCha8Rng, max: f64) -> Vec3 {
    Vec3::from_fn(|_, _| max * rng.random_range(-1.0..1.0))
}

/// A random navigation state with realistic magnitudes.
pub fn random_state(rng: &mut ChaCha8Rng) -> ImuState {
    ImuState {
        r_ig: exp_so3(&random_vec3(rng, 1.8)),
        b_g: random_vec3(rng, 0.05),
        v_gi: random_vec3(rng, 3.0),
        b_a: random_vec3(rng, 0.2),
        p_gi: random_vec3(rng, 5.0),
    }
}

/// A sum of three random sinusoids per axis around a random offset.
struct SmoothSignal {
    offset: Vec3,
    terms: [(Vec3, f64, Vec3); 3],
}

impl SmoothSignal {
    fn random(rng: &mut ChaCha8Rng, offset: Vec3, amplitude: f64) -> Self {
        let mut term = || {
            (
                random_vec3(rng, amplitude),
                rng.random_range(1.0..12.0),
                random_vec3(rng, 3.0),
            )
        };
        Self {
            offset,
            terms: [term(), term(), term()],
        }
    }

    fn at(&self, t: f64) -> Vec3 {
        self.terms
            .iter()
            .fold(self.offset, |acc, (amp, freq, phase)| {
                acc + amp.component_mul(&(phase + Vec3::repeat(freq * t)).map(f64::sin))
            })
    }
}

/// Smooth random measurements on `[t0, t1]` at about 400 Hz, with jittered (non-uniform) spacing;
/// the first and last samples lie at `t0` and `t1`. The jitter (up to 0.1 periods) keeps every
/// spacing at most 1.5 times the one before it, so no interval is a gap to the interpolant
/// (`gap::is_gap`, whose doc comment gives the bound).
pub fn random_samples(rng: &mut ChaCha8Rng, t0: f64, t1: f64) -> Vec<ImuSample> {
    let w_offset = random_vec3(rng, 0.5);
    let w = SmoothSignal::random(rng, w_offset, 1.0);
    let a_offset = exp_so3(&random_vec3(rng, 2.0)) * Vec3::new(0.0, 0.0, 9.81);
    let a = SmoothSignal::random(rng, a_offset, 2.0);
    let period = 1.0 / 400.0;
    let count = ((t1 - t0) / period).ceil() as usize;
    let mut times: Vec<f64> = (0..=count)
        .map(|k| t0 + (t1 - t0) * k as f64 / count as f64)
        .collect();
    for t in times.iter_mut().take(count).skip(1) {
        *t += rng.random_range(-0.1..0.1) * period;
    }
    times
        .into_iter()
        .map(|t| ImuSample {
            t,
            w: w.at(t),
            a: a.at(t),
        })
        .collect()
}

/// Noise densities with every term scaled up so that all covariance blocks are well above round-off.
pub fn strong_noise() -> ImuNoise {
    ImuNoise {
        gyro_noise_density: 1e-2,
        gyro_random_walk: 1e-3,
        accel_noise_density: 1e-1,
        accel_random_walk: 1e-2,
    }
}

/// The error state `dx` (MODEL order) with `x = x_hat.perturbed(dx)`.
pub fn state_error(x: &ImuState, x_hat: &ImuState) -> SVector<f64, 15> {
    let mut dx = SVector::<f64, 15>::zeros();
    let blocks = [
        (index::THETA, rotation_error(&x.r_ig, &x_hat.r_ig)),
        (index::BG, x.b_g - x_hat.b_g),
        (index::V, x.v_gi - x_hat.v_gi),
        (index::BA, x.b_a - x_hat.b_a),
        (index::P, x.p_gi - x_hat.p_gi),
    ];
    for (offset, block) in blocks {
        dx.fixed_rows_mut::<3>(offset).copy_from(&block);
    }
    dx
}

/// Central-difference Jacobian of `f` at zero, step `h` on each coordinate.
pub fn numeric_jacobian<const R: usize, const C: usize>(
    f: impl Fn(&SVector<f64, C>) -> SVector<f64, R>,
    h: f64,
) -> SMatrix<f64, R, C> {
    let mut j = SMatrix::<f64, R, C>::zeros();
    for c in 0..C {
        let mut e = SVector::<f64, C>::zeros();
        e[c] = h;
        j.set_column(c, &((f(&e) - f(&-e)) / (2.0 * h)));
    }
    j
}

/// `|a - b| / |b|` (Frobenius).
pub fn relative_error<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    b: &SMatrix<f64, R, C>,
) -> f64 {
    (a - b).norm() / b.norm()
}
