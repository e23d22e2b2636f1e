//! The simulated IMU and the ground truth at its samples (MODEL.md):
//!
//! ```text
//!     w_m = w_I + b_g + n_g,    a_m = R_IG (a_G + g_G) + b_a + n_a
//!     b(t_k+1) = b(t_k) + sigma_w sqrt(dt) n,    n_g, n_a ~ N(0, sigma^2 / dt)
//! ```
//!
//! with `sigma` the noise densities, `sigma_w` the random walks, `dt` the sample period and `n`
//! standard normal; sample `k` carries the biases `b(t_k)`, as does its ground truth.

use super::config::ImuBias;
use super::noise::gaussian_vec3;
use crate::dataset::{ns_to_seconds, GroundTruth};
use crate::geometry::Vec3;
use crate::imu::{ImuNoise, ImuSample, GRAVITY};
use crate::state::ImuState;
use crate::trajectory::Trajectory;
use rand_chacha::ChaCha8Rng;

/// IMU samples and the true state at each.
pub(super) struct ImuRecord {
    pub samples: Vec<ImuSample>,
    pub truth: Vec<GroundTruth>,
}

/// The IMU along `trajectory` at the times `ticks` (ns, spaced `dt` seconds), starting from the
/// biases `initial`, drawing its noise from `rng` (the module's equations).
pub(super) fn simulate_imu(
    trajectory: &dyn Trajectory,
    ticks: &[i64],
    dt: f64,
    noise: &ImuNoise,
    initial: &ImuBias,
    rng: &mut ChaCha8Rng,
) -> ImuRecord {
    let white = (
        noise.gyro_noise_density / dt.sqrt(),
        noise.accel_noise_density / dt.sqrt(),
    );
    let walk = (
        noise.gyro_random_walk * dt.sqrt(),
        noise.accel_random_walk * dt.sqrt(),
    );
    let (mut b_g, mut b_a) = (Vec3::from(initial.gyro), Vec3::from(initial.accel));
    let mut record = ImuRecord {
        samples: Vec::with_capacity(ticks.len()),
        truth: Vec::with_capacity(ticks.len()),
    };
    for &ns in ticks {
        let t = ns_to_seconds(ns);
        let k = trajectory.kinematics(t);
        let w = k.w_i + b_g + gaussian_vec3(rng, white.0);
        let a = k.r_ig * (k.a_gi + GRAVITY) + b_a + gaussian_vec3(rng, white.1);
        record.samples.push(ImuSample { t, w, a });
        let state = ImuState {
            r_ig: k.r_ig,
            b_g,
            v_gi: k.v_gi,
            b_a,
            p_gi: k.p_gi,
        };
        record.truth.push(GroundTruth { t, state });
        b_g += gaussian_vec3(rng, walk.0);
        b_a += gaussian_vec3(rng, walk.1);
    }
    record
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::clock::Period;
    use crate::sim::noise::{stream, Stream};
    use crate::trajectory::{build_motion, Motion, MotionConfig};

    /// Standard deviation of every axis of `vectors` pooled (their mean is zero by construction).
    fn pooled_std(vectors: &[Vec3]) -> f64 {
        let sum: f64 = vectors.iter().map(|v| v.norm_squared()).sum();
        (sum / (3 * vectors.len()) as f64).sqrt()
    }

    #[test]
    fn white_noise_and_bias_steps_have_the_configured_statistics() {
        let noise = ImuNoise::default();
        let period = Period::from_rate(400.0);
        let dt = period.seconds();
        let ticks: Vec<i64> = period.ticks(0.0, 250.0).collect();
        assert!(ticks.len() > 100_000);
        // A moving trajectory: the noise must be what is left after removing the true signal.
        let trajectory =
            build_motion(Motion::Random, &MotionConfig::default(), 250.0).expect("motion");
        let bias = ImuBias {
            gyro: [0.01, -0.02, 0.03],
            accel: [0.1, 0.2, -0.3],
        };
        let mut rng = stream(3, Stream::Imu);
        let record = simulate_imu(&trajectory, &ticks, dt, &noise, &bias, &mut rng);
        assert_eq!(record.truth[0].state.b_g, Vec3::from(bias.gyro));

        let (mut n_g, mut n_a, mut step_g, mut step_a) = (vec![], vec![], vec![], vec![]);
        for (pair, truth) in record.samples.iter().zip(&record.truth) {
            let k = trajectory.kinematics(pair.t);
            assert_eq!(truth.t, pair.t);
            assert_eq!((truth.state.r_ig, truth.state.p_gi), (k.r_ig, k.p_gi));
            n_g.push(pair.w - k.w_i - truth.state.b_g);
            n_a.push(pair.a - k.r_ig * (k.a_gi + GRAVITY) - truth.state.b_a);
        }
        for w in record.truth.windows(2) {
            step_g.push(w[1].state.b_g - w[0].state.b_g);
            step_a.push(w[1].state.b_a - w[0].state.b_a);
        }
        let cases = [
            (
                "gyro white",
                pooled_std(&n_g),
                noise.gyro_noise_density / dt.sqrt(),
            ),
            (
                "accel white",
                pooled_std(&n_a),
                noise.accel_noise_density / dt.sqrt(),
            ),
            (
                "gyro walk",
                pooled_std(&step_g),
                noise.gyro_random_walk * dt.sqrt(),
            ),
            (
                "accel walk",
                pooled_std(&step_a),
                noise.accel_random_walk * dt.sqrt(),
            ),
        ];
        for (name, measured, expected) in cases {
            assert!(
                (measured / expected - 1.0).abs() < 0.05,
                "{name}: std {measured:e}, configured {expected:e}"
            );
        }
        // Independent axes and samples: the mean of 3e5 draws is within a few sigma / sqrt(N).
        let mean = n_g.iter().sum::<Vec3>() / n_g.len() as f64;
        assert!(mean.norm() < 5.0 * cases[0].2 / (n_g.len() as f64).sqrt());
    }
}
