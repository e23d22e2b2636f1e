//! The random streams of a simulation: one ChaCha8 stream of the seed per sensor, so that
//! enabling, disabling or resampling one sensor leaves the draws of the others unchanged.

use crate::geometry::Vec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Which sensor a stream belongs to (its ChaCha stream number).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Stream {
    Imu = 1,
    Camera = 2,
    GlobalPose = 3,
    /// The sensor faults (`faults.rs`).
    Faults = 4,
}

/// The stream of `sensor` for `seed`.
pub(super) fn stream(seed: u64, sensor: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(sensor as u64);
    rng
}

/// A draw of `N(0, sigma^2)`.
pub(super) fn gaussian(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    sigma * rng.sample::<f64, _>(StandardNormal)
}

/// A vector of three independent `N(0, sigma^2)` draws.
pub(super) fn gaussian_vec3(rng: &mut ChaCha8Rng, sigma: f64) -> Vec3 {
    Vec3::from_fn(|_, _| gaussian(rng, sigma))
}
