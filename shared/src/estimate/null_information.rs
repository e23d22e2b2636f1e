//! Information an estimator gains along the paper's null vectors, which a consistent estimator keeps
//! at or below zero (issue 6, "Metrics").
//!
//! **Measure.** With `N` the `22 x c` IMU and calibration rows of a null vector
//! ([`PaperVector::state_rows`]) at the true state, the information along it is the `c x c` matrix
//! `A = N^T P^-1 N` ([`information_along`]), and the gain of a run is
//! `lambda_max(A_0^-1/2 A_f A_0^-1/2) - 1` ([`information_gain`]): `A_0` from the estimator's prior
//! `P_0` at its start time `t_0`, `A_f` from its last joint covariance `P_f` at `t_f`, with `N(t_f)`
//! the vector propagated from `t_0` ([`VectorPoint::elapsed`]). For one column that is
//! `i_f / i_0 - 1`; for `N_p` and `N_pt` it is the largest relative gain over the directions of the
//! span. Along a direction the measurements cannot see, a consistent estimator only propagates the
//! prior's information (`n(t)^T (Phi P Phi^T)^-1 n(t) = n(t0)^T P^-1 n(t0)` for `n(t) = Phi n(t0)`)
//! and loses some to process noise, so its gain is at most 0; a positive gain is information from
//! nowhere (the inconsistency FEJ removes for `N_g`). Along an observable direction the gain is
//! large (e.g. `p_CI` on random motion).
//!
//! **Why information, not the covariance reduction `1 - n^T P_f n / n^T P_0 n`.** Measurements with
//! `H n = 0` leave `n^T P^-1 n` unchanged (`(P_0^-1 + H^T R^-1 H) n = P_0^-1 n` along it), while
//! `n^T P n` still shrinks when `P_0` correlates `n` with directions they do observe; so only the
//! information is zero for every consistent estimator (see the test).
//!
//! **Why the 22 IMU and calibration rows suffice.** Features (and the filter's clones, the
//! smoother's older keyframes) are marginalized: `P_f` restricted to the 22 rows is the inverse of
//! the Schur complement `S = J_xx - J_xf J_ff^-1 J_fx` of the full information `J`. The features
//! carry no prior, so the full null vector `[n_x; n_f]` of the measurement information satisfies
//! `J_fx n_x + J_ff n_f = 0`, whence `S n_x = J_xx n_x + J_xf n_f = 0`: `n_x` is in the nullspace
//! of the marginal information. Marginalizing the other states can only lower `n_x^T P_f^-1 n_x`
//! (it is `min_z [n_x; z]^T J [n_x; z]`), so a consistent estimator still has gain at most 0.

use super::{JointCovariance, RunHistory};
use crate::geometry::{Rot3, Vec3};
use crate::observability::{paper_row, PaperVector, VectorPoint};
use crate::state::index;
use crate::trajectory::{Motion, Trajectory};
use faer::Mat;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// The gain of one run along one null vector; `None` where it is undefined (no covariance
/// exported, or the vector has no component on the estimated rows).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NullGain {
    pub vector: PaperVector,
    pub gain: Option<f64>,
}

/// The true trajectory and calibration at which the vectors are evaluated.
#[derive(Clone, Copy)]
pub struct TrueMotion<'a> {
    pub trajectory: &'a dyn Trajectory,
    pub r_ci: Rot3,
    /// Unit rotation axis `k` of the motion, in {I}.
    pub axis: Vec3,
}

/// The paper's null vectors of `motion` (claims.rs): `N_g` and `N_p` without global pose (a global
/// pose measurement fixes yaw and position), and the vectors the paper names for the motion.
pub fn null_vectors(motion: Motion, global_pose: bool) -> Vec<PaperVector> {
    let mut vectors = if global_pose {
        Vec::new()
    } else {
        vec![PaperVector::Ng, PaperVector::Np]
    };
    vectors.extend(paper_row(motion, global_pose).vectors);
    vectors
}

/// `N^T P^-1 N` over the rows `i` with `P_ii > 0` that `keep` accepts (rows held fixed have zero
/// variance and are left out, and so are the components of `N` on them); `None` when `P` restricted
/// to those rows is not positive definite.
pub fn information_along(
    p: &DMatrix<f64>,
    n: &DMatrix<f64>,
    keep: impl Fn(usize) -> bool,
) -> Option<DMatrix<f64>> {
    let kept: Vec<usize> = (0..p.nrows())
        .filter(|&i| p[(i, i)] > 0.0 && keep(i))
        .collect();
    let pk = DMatrix::from_fn(kept.len(), kept.len(), |r, c| p[(kept[r], kept[c])]);
    let nk = DMatrix::from_fn(kept.len(), n.ncols(), |r, c| n[(kept[r], c)]);
    let chol = pk.cholesky()?;
    Some(nk.transpose() * chol.solve(&nk))
}

/// `lambda_max(A_0^-1/2 A_f A_0^-1/2) - 1` (module docs); `None` when `A_0` is singular.
pub fn information_gain(initial: &DMatrix<f64>, last: &DMatrix<f64>) -> Option<f64> {
    let l = initial.clone().cholesky()?.l();
    // M = L^-1 A_f L^-T, from L^-1 (L^-1 A_f)^T with A_f symmetric.
    let half = l.solve_lower_triangular(last)?;
    let m = l.solve_lower_triangular(&half.transpose())?;
    let m = (&m + m.transpose()) * 0.5;
    let largest = m.symmetric_eigenvalues().max();
    largest.is_finite().then_some(largest - 1.0)
}

fn to_nalgebra(m: &Mat<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

fn covariance(c: &JointCovariance) -> DMatrix<f64> {
    DMatrix::from_column_slice(index::BASE_DIM, index::BASE_DIM, c.covariance.as_slice())
}

/// The gain of `run` along each of `vectors` (module docs); empty when the run exports no initial or
/// final covariance.
pub fn null_information(
    run: &RunHistory,
    vectors: &[PaperVector],
    truth: &TrueMotion<'_>,
) -> Vec<NullGain> {
    let (Some(initial), Some(last)) = (&run.initial_covariance, &run.final_covariance) else {
        return Vec::new();
    };
    let point = |t: f64| {
        let k = truth.trajectory.kinematics(t);
        VectorPoint::from_kinematics(&k, &truth.r_ci, truth.axis, t - initial.t)
    };
    let (p0, pf) = (covariance(initial), covariance(last));
    let (x0, xf) = (point(initial.t), point(last.t));
    vectors
        .iter()
        .map(|&vector| {
            let along = |p: &DMatrix<f64>, x: &VectorPoint| {
                information_along(p, &to_nalgebra(&vector.state_rows(x)), |_| true)
            };
            let gain = along(&p0, &x0)
                .zip(along(&pf, &xf))
                .and_then(|(a0, af)| information_gain(&a0, &af));
            NullGain { vector, gain }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn information_is_the_quadratic_form_of_the_inverse_on_kept_rows() {
        let p = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![4.0, 0.0, 0.25]));
        let n = DMatrix::from_column_slice(3, 1, &[1.0, 5.0, 1.0]);
        // Row 1 is held fixed: its component is left out. 1/4 + 1/0.25 = 4.25.
        let a = information_along(&p, &n, |_| true).unwrap();
        assert!((a[(0, 0)] - 4.25).abs() < 1e-12);
        let a = information_along(&p, &n, |i| i != 2).unwrap();
        assert!((a[(0, 0)] - 0.25).abs() < 1e-12);
    }

    #[test]
    fn an_unseen_direction_gains_no_information_though_its_covariance_shrinks() {
        // Measurement z = H x with H n = 0: P_f^-1 = P_0^-1 + H^T H / r.
        // A prior that correlates n with the directions H observes (information form, SPD).
        let j0 = DMatrix::from_row_slice(
            4,
            4,
            &[
                2.0, 0.2, 0.9, 0.0, 0.2, 2.0, 0.0, -0.9, 0.9, 0.0, 1.0, 0.0, 0.0, -0.9, 0.0, 1.0,
            ],
        );
        let info = |p: &DMatrix<f64>| p.clone().try_inverse().unwrap();
        let p0 = info(&j0);
        let n = DMatrix::from_column_slice(4, 1, &[1.0, -1.0, 0.0, 0.0]);
        let h = DMatrix::from_row_slice(2, 4, &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0]);
        assert!((&h * &n).norm() == 0.0);
        let pf = info(&(info(&p0) + h.transpose() * &h * 100.0));
        let a0 = information_along(&p0, &n, |_| true).unwrap();
        let af = information_along(&pf, &n, |_| true).unwrap();
        assert!(information_gain(&a0, &af).unwrap().abs() < 1e-10);
        let var = |p: &DMatrix<f64>| (n.transpose() * p * &n)[(0, 0)];
        let reduction = 1.0 - var(&pf) / var(&p0);
        assert!(
            reduction > 0.05,
            "the covariance along n shrinks: {reduction}"
        );
        // An observed direction gains: e1 is measured by the first row of H.
        let e1 = DMatrix::from_column_slice(4, 1, &[1.0, 0.0, 0.0, 0.0]);
        let g0 = information_along(&p0, &e1, |_| true).unwrap();
        let gf = information_along(&pf, &e1, |_| true).unwrap();
        assert!(information_gain(&g0, &gf).unwrap() > 10.0);
    }

    #[test]
    fn the_gain_of_a_span_is_its_largest_relative_gain() {
        let a0 = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![2.0, 4.0]));
        let af = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 12.0]));
        assert!((information_gain(&a0, &af).unwrap() - 2.0).abs() < 1e-12);
        assert!(information_gain(&DMatrix::zeros(2, 2), &af).is_none());
    }

    #[test]
    fn global_pose_removes_yaw_and_position_but_not_the_calibration_vectors() {
        use PaperVector::*;
        assert_eq!(null_vectors(Motion::Random, false), vec![Ng, Np]);
        assert!(null_vectors(Motion::Random, true).is_empty());
        assert_eq!(
            null_vectors(Motion::CircularPlanar, false),
            vec![Ng, Np, Nor, Ntd]
        );
        assert_eq!(null_vectors(Motion::StraightLine, true), vec![Npt, Ntd]);
    }
}
