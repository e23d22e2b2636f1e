//! Propagation of the mean and covariance with the shared IMU kernel.
//!
//! [`vicalib_shared::imu::propagate`] gives the mean at `t_b`, `Phi(t_b, t_a)` and `Q_d`. Only the IMU
//! block moves (calibration, time offset and clones are constant):
//!
//! ```text
//!     P_II <- Phi P_II Phi^T + Q_d,      P_IX <- Phi P_IX,      P_XX unchanged
//! ```
//!
//! # First-estimate Jacobians
//!
//! The shared `Phi` is the exact derivative at the current (updated) estimate. Its orientation
//! columns are, over any interval, functions of the end states only (`R_GI = R_GI_hat Exp(theta)`,
//! `T = t_b - t_a`):
//!
//! ```text
//!     Phi_theta,theta = R_IG(b) R_GI(a)
//!     Phi_v,theta     = -[v(b) - v(a) + g T]x R_GI(a)
//!     Phi_p,theta     = -[p(b) - p(a) - v(a) T + g T^2 / 2]x R_GI(a)
//! ```
//!
//! With FEJ they are evaluated at the first estimates: `a` the first estimate at `t_a` (the mean
//! before any update there), `b` the propagated mean. Then `Phi N_g(a) = N_g(b)` exactly for the
//! global-yaw direction `N_g = [theta: R_IG g, v: -[v]x g, p: -[p]x g]` (and trivially for the
//! position directions), so the filter gains no information along them.

use crate::state::FilterState;
use vicalib_shared::geometry::{skew, Mat3};
use vicalib_shared::imu::{
    is_gap, propagate, ImuChecks, ImuError, ImuNoise, ImuSample, Matrix15, GRAVITY,
};
use vicalib_shared::state::{index, ImuState};

/// Propagates `state` to the IMU time `t_b >= state.t` through `samples`.
pub fn propagate_state(
    state: &mut FilterState,
    samples: &[ImuSample],
    t_b: f64,
    noise: &ImuNoise,
    fej: bool,
) -> Result<(), ImuError> {
    if t_b == state.t {
        return Ok(());
    }
    let out = propagate(&state.imu, samples, state.t, t_b, noise)?;
    let phi = if fej {
        with_first_estimate_orientation_columns(
            &out.phi,
            &state.imu_first_estimate,
            &out.state,
            t_b - state.t,
        )
    } else {
        out.phi
    };
    propagate_covariance(&mut state.covariance, &phi, &out.q_d);
    state.t = t_b;
    state.imu = out.state;
    state.imu_first_estimate = out.state;
    state.symmetrize();
    Ok(())
}

/// [`propagate_state`] through `samples` nominally `period` seconds apart (`1 / imu.rate_hz`), each
/// sample interval that is an IMU gap (`vicalib_shared::imu::is_gap`) with the noise `checks.gap_noise` gives it (the
/// Brownian-bridge variance of the unmeasured motion, `vicalib_shared::imu::ImuChecks::gap_noise`
/// gives the formula) and `noise` elsewhere. Chaining the pieces gives the same mean and transition
/// as one call.
pub fn propagate_across_gaps(
    state: &mut FilterState,
    samples: &[ImuSample],
    t_b: f64,
    noise: &ImuNoise,
    (checks, period): (&ImuChecks, f64),
    fej: bool,
) -> Result<(), ImuError> {
    let first = samples
        .partition_point(|s| s.t <= state.t)
        .saturating_sub(1);
    // One past the first sample at or after `t_b`: the pair around `t_b` is visited too, so a
    // propagation that ends inside a gap gets its part of the gap's noise.
    let last = (samples.partition_point(|s| s.t < t_b) + 1).min(samples.len());
    for pair in samples[first..last.max(first)].windows(2) {
        let (s0, s1) = (pair[0].t, pair[1].t);
        let (start, end) = (s0.max(state.t), s1.min(t_b));
        if !is_gap(s1 - s0, period) || end <= start {
            continue;
        }
        propagate_state(state, samples, start, noise, fej)?;
        let gap_noise = checks.gap_noise(noise, samples, period, (start, end));
        propagate_state(state, samples, end, &gap_noise, fej)?;
    }
    propagate_state(state, samples, t_b, noise, fej)
}

/// `phi` with its orientation columns of the `theta`, `v` and `p` rows replaced by the module's
/// formulas at the states `a` (start) and `b` (end) over `duration` seconds.
pub fn with_first_estimate_orientation_columns(
    phi: &Matrix15,
    a: &ImuState,
    b: &ImuState,
    duration: f64,
) -> Matrix15 {
    let r_gi_a = a.r_ig.inverse();
    let h = duration;
    let dv = b.v_gi - a.v_gi + GRAVITY * h;
    let dp = b.p_gi - a.p_gi - a.v_gi * h + GRAVITY * (0.5 * h * h);
    let mut out = *phi;
    let blocks: [(usize, Mat3); 3] = [
        (index::THETA, (b.r_ig * r_gi_a).into_inner()),
        (index::V, -skew(&dv) * r_gi_a.matrix()),
        (index::P, -skew(&dp) * r_gi_a.matrix()),
    ];
    for (row, block) in blocks {
        out.fixed_view_mut::<3, 3>(row, index::THETA)
            .copy_from(&block);
    }
    out
}

/// `P_II <- Phi P_II Phi^T + Q`, `P_IX <- Phi P_IX` (and its transpose) on the IMU block `0..15`.
fn propagate_covariance(p: &mut nalgebra::DMatrix<f64>, phi: &Matrix15, q: &Matrix15) {
    const N: usize = index::IMU_DIM;
    let n = p.nrows();
    let p_ii = phi * p.fixed_view::<N, N>(0, 0) * phi.transpose() + q;
    p.fixed_view_mut::<N, N>(0, 0).copy_from(&p_ii);
    if n > N {
        let p_ix = phi * p.view((0, N), (N, n - N));
        p.view_mut((0, N), (N, n - N)).copy_from(&p_ix);
        p.view_mut((N, 0), (n - N, N)).copy_from(&p_ix.transpose());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, SVector};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use vicalib_shared::geometry::{exp_so3, Vec3};
    use vicalib_shared::state::Calibration;

    fn vec3(rng: &mut ChaCha8Rng, s: f64) -> Vec3 {
        Vec3::new(
            rng.random_range(-s..s),
            rng.random_range(-s..s),
            rng.random_range(-s..s),
        )
    }

    fn random_state(rng: &mut ChaCha8Rng) -> ImuState {
        ImuState {
            r_ig: exp_so3(&vec3(rng, 2.0)),
            b_g: vec3(rng, 0.05),
            v_gi: vec3(rng, 2.0),
            b_a: vec3(rng, 0.2),
            p_gi: vec3(rng, 5.0),
        }
    }

    fn samples(rng: &mut ChaCha8Rng) -> Vec<ImuSample> {
        (0..=40)
            .map(|k| ImuSample {
                t: k as f64 * 0.0025,
                w: vec3(rng, 1.0),
                a: vec3(rng, 3.0) + Vec3::new(0.0, 0.0, 9.81),
            })
            .collect()
    }

    /// `N_g` on the IMU block at `x` (MODEL.md): `theta: R_IG g, v: -[v]x g, p: -[p]x g`.
    fn yaw_direction(x: &ImuState) -> SVector<f64, 15> {
        let mut n = SVector::<f64, 15>::zeros();
        n.fixed_rows_mut::<3>(index::THETA)
            .copy_from(&(x.r_ig * GRAVITY));
        n.fixed_rows_mut::<3>(index::V)
            .copy_from(&(-x.v_gi.cross(&GRAVITY)));
        n.fixed_rows_mut::<3>(index::P)
            .copy_from(&(-x.p_gi.cross(&GRAVITY)));
        n
    }

    #[test]
    fn first_estimate_columns_at_the_current_estimate_are_the_shared_phi() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..10 {
            let a = random_state(&mut rng);
            let s = samples(&mut rng);
            let out = propagate(&a, &s, 0.001, 0.093, &ImuNoise::default()).unwrap();
            let phi = with_first_estimate_orientation_columns(&out.phi, &a, &out.state, 0.092);
            let err = (phi - out.phi).norm() / out.phi.norm();
            assert!(err < 1e-12, "relative difference {err:e}");
        }
    }

    #[test]
    fn first_estimate_transition_maps_the_yaw_direction_between_first_estimates() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let s = samples(&mut rng);
        let first = random_state(&mut rng);
        // The updated estimate differs from the first estimate.
        let updated = first.perturbed(&[
            0.01, 0.0, 0.002, 0.1, -0.2, 0.05, 0.01, 0.0, 0.0, 0.02, 0.3, -0.1, 0.05, 0.1, 0.2,
        ]);
        let out = propagate(&updated, &s, 0.0, 0.1, &ImuNoise::default()).unwrap();
        let fej = with_first_estimate_orientation_columns(&out.phi, &first, &out.state, 0.1);
        let mapped = fej * yaw_direction(&first);
        let expected = yaw_direction(&out.state);
        assert!((mapped - expected).norm() < 1e-9 * expected.norm());
        // Without FEJ the direction is not preserved.
        let plain = out.phi * yaw_direction(&first);
        assert!((plain - expected).norm() > 1e-3 * expected.norm());
    }

    /// Stopping inside an IMU gap (a global pose there, say) and going on gives the covariance of
    /// one call through the gap: the part of the gap before the stop gets its share of the gap's
    /// noise. Measured: 5.3e-4 relative (the bridge enters as an equivalent white density, whose
    /// position terms depend on where a piece ends; without a gap the split agrees to 1e-6); 0.15
    /// when the pair around the stop was skipped, which dropped the gap noise before it.
    #[test]
    fn a_propagation_that_stops_inside_a_gap_gets_its_share_of_the_gap_noise() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut s = samples(&mut rng);
        s.drain(10..30); // a gap from 22.5 ms to 75 ms
        let calibration = Calibration {
            r_ci: exp_so3(&Vec3::new(0.0, 0.1, 0.0)),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let start = FilterState::new(
            0.001,
            random_state(&mut rng),
            calibration,
            DMatrix::identity(22, 22) * 1e-4,
        );
        let gaps = (&ImuChecks::default(), 0.0025);
        let noise = ImuNoise::default();
        let mut whole = start.clone();
        propagate_across_gaps(&mut whole, &s, 0.09, &noise, gaps, true).unwrap();
        let mut split = start;
        propagate_across_gaps(&mut split, &s, 0.05, &noise, gaps, true).unwrap();
        propagate_across_gaps(&mut split, &s, 0.09, &noise, gaps, true).unwrap();
        let err = (&whole.covariance - &split.covariance).norm() / whole.covariance.norm();
        assert!(err < 1e-2, "relative difference {err:e}");
    }

    #[test]
    fn covariance_propagation_moves_only_the_imu_rows_and_stays_symmetric() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = samples(&mut rng);
        let imu = random_state(&mut rng);
        let calibration = Calibration {
            r_ci: exp_so3(&Vec3::new(0.0, 0.1, 0.0)),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let a = DMatrix::from_fn(22, 22, |_, _| rng.random_range(-1.0..1.0));
        let p0 = &a * a.transpose();
        let mut state = FilterState::new(0.0, imu, calibration, p0.clone());
        propagate_state(&mut state, &s, 0.05, &ImuNoise::default(), false).unwrap();
        let out = propagate(&imu, &s, 0.0, 0.05, &ImuNoise::default()).unwrap();
        let mut phi = DMatrix::identity(22, 22);
        phi.view_mut((0, 0), (15, 15)).copy_from(&out.phi);
        let mut q = DMatrix::zeros(22, 22);
        q.view_mut((0, 0), (15, 15)).copy_from(&out.q_d);
        let expected = &phi * p0 * phi.transpose() + q;
        assert!((&state.covariance - &expected).norm() < 1e-12 * expected.norm());
        assert_eq!(state.covariance, state.covariance.transpose());
        assert_eq!(state.t, 0.05);
        assert_eq!(state.imu_first_estimate, state.imu);
    }
}
