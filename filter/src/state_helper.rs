//! Changes of the state's size and the EKF update: cloning (with the time-offset column),
//! marginalization of the oldest clone, and the update in a symmetric, stable form.

use crate::error::FilterError;
use crate::state::{FilterState, PoseClone, CLONES, CLONE_DIM};
use nalgebra::{DMatrix, DVector};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::sensors::ImuPose;
use vicalib_shared::state::index;

/// Appends a clone of the IMU pose at the current time `state.t` for the frame `stamp`.
///
/// The clone stands for the pose at the true IMU time `stamp - t_d` of the measurement, while it is
/// taken at `stamp - t_d_hat`; a time-offset error `dt_d` moves it by `dtheta = -w_I dt_d`,
/// `dp = -v_GI dt_d` (MODEL.md). Its error is therefore `J dx` with
///
/// ```text
///     J = [ I3 on theta, -w_I on t_d ]        (rows of the clone orientation)
///         [ I3 on p_GI,  -v_GI on t_d ]       (rows of the clone position)
/// ```
///
/// and the covariance grows by the rows `J P` and the block `J P J^T`. `w_i` is the bias-corrected
/// rate at `state.t`.
pub fn add_clone(state: &mut FilterState, frame: u64, stamp: f64, w_i: &Vec3) {
    let n = state.dim();
    let v = state.imu.v_gi;
    let p = &state.covariance;
    // J P: 6 x n, rows of theta and p_GI minus the t_d row times the rate and the velocity.
    let mut jp = DMatrix::zeros(CLONE_DIM, n);
    for c in 0..n {
        let t_d = p[(index::TD, c)];
        for i in 0..3 {
            jp[(i, c)] = p[(index::THETA + i, c)] - w_i[i] * t_d;
            jp[(3 + i, c)] = p[(index::P + i, c)] - v[i] * t_d;
        }
    }
    let mut jpj = DMatrix::zeros(CLONE_DIM, CLONE_DIM);
    for r in 0..CLONE_DIM {
        for i in 0..3 {
            jpj[(r, i)] = jp[(r, index::THETA + i)] - w_i[i] * jp[(r, index::TD)];
            jpj[(r, 3 + i)] = jp[(r, index::P + i)] - v[i] * jp[(r, index::TD)];
        }
    }
    let mut grown = DMatrix::zeros(n + CLONE_DIM, n + CLONE_DIM);
    grown.view_mut((0, 0), (n, n)).copy_from(p);
    grown.view_mut((n, 0), (CLONE_DIM, n)).copy_from(&jp);
    grown
        .view_mut((0, n), (n, CLONE_DIM))
        .copy_from(&jp.transpose());
    grown
        .view_mut((n, n), (CLONE_DIM, CLONE_DIM))
        .copy_from(&(0.5 * (&jpj + jpj.transpose())));
    state.covariance = grown;
    let pose = ImuPose {
        r_ig: state.imu.r_ig,
        p_gi: state.imu.p_gi,
    };
    let first = state.imu_first_estimate;
    state.clones.push_back(PoseClone {
        frame,
        stamp,
        t: state.t,
        pose,
        first_estimate: ImuPose {
            r_ig: first.r_ig,
            p_gi: first.p_gi,
        },
        v_gi: v,
        w_i: *w_i,
    });
}

/// Removes the oldest clone and its rows and columns (marginalization in covariance form).
pub fn marginalize_oldest(state: &mut FilterState) {
    if state.clones.pop_front().is_some() {
        let p = std::mem::replace(&mut state.covariance, DMatrix::zeros(0, 0));
        state.covariance = p
            .remove_rows(CLONES, CLONE_DIM)
            .remove_columns(CLONES, CLONE_DIM);
    }
}

/// `H P` (`m x n`, reading only the `w` rows of `P` from `first` that `H` touches) and the
/// Cholesky factor of the whitened innovation covariance `S = H P_w H^T + I` (symmetrized).
pub(crate) fn innovation(
    state: &FilterState,
    first: usize,
    h: &DMatrix<f64>,
    what: &'static str,
) -> Result<(DMatrix<f64>, nalgebra::Cholesky<f64, nalgebra::Dyn>), FilterError> {
    let n = state.dim();
    let (m, w) = h.shape();
    let hp = h * state.covariance.view((first, 0), (w, n));
    let mut s = hp.columns(first, w) * h.transpose();
    for i in 0..m {
        s[(i, i)] += 1.0;
    }
    let s = 0.5 * (&s + s.transpose());
    let chol = nalgebra::Cholesky::new(s).ok_or(FilterError::NotPositiveDefinite(what))?;
    Ok((hp, chol))
}

/// The EKF update with whitened measurements `r = H dx + n`, `n ~ N(0, I)`, where `H` (`m x w`)
/// acts on the error-state columns `first..first + w` only.
///
/// With `H P` (`m x n`, only the `w` rows of `P` that `H` touches are read), `S = H P_w H^T + I =
/// L L^T` (Cholesky) and `W^T = L^-1 H P`:
///
/// ```text
///     dx = W L^-1 r,        P <- P - W W^T
/// ```
///
/// which is the Joseph form `(I - K H) P (I - K H)^T + K K^T` for the optimal gain `K = W L^-1`,
/// evaluated as a rank-m downdate and symmetrized. Held-fixed blocks (zero rows of `P`) get exactly
/// zero corrections. Applies `dx` to the state.
pub fn update(
    state: &mut FilterState,
    first: usize,
    h: &DMatrix<f64>,
    r: &DVector<f64>,
    what: &'static str,
) -> Result<(), FilterError> {
    let (mut w_t, chol) = innovation(state, first, h, what)?;
    chol.l_dirty().solve_lower_triangular_mut(&mut w_t);
    let mut white = r.clone();
    chol.l_dirty().solve_lower_triangular_mut(&mut white);
    let dx = w_t.tr_mul(&white);
    // P -= W W^T through the blocked product (`gemm_tr` would take column dot products).
    let w_mat = w_t.transpose();
    state.covariance.gemm(-1.0, &w_mat, &w_t, 1.0);
    state.symmetrize();
    state.correct(&dx);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use vicalib_shared::geometry::{exp_so3, Rot3};
    use vicalib_shared::state::{Calibration, ImuState};

    fn random_spd(rng: &mut ChaCha8Rng, n: usize) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        &a * a.transpose() + DMatrix::identity(n, n) * 0.1
    }

    fn state_with_clones(rng: &mut ChaCha8Rng, clones: usize) -> FilterState {
        let imu = ImuState {
            r_ig: exp_so3(&Vec3::new(0.3, -0.2, 0.5)),
            b_g: Vec3::zeros(),
            v_gi: Vec3::new(0.5, -1.0, 0.2),
            b_a: Vec3::zeros(),
            p_gi: Vec3::new(1.0, 2.0, 0.0),
        };
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let mut s = FilterState::new(0.0, imu, calibration, random_spd(rng, CLONES));
        for k in 0..clones {
            add_clone(&mut s, k as u64, 0.0, &Vec3::new(0.1, 0.2, -0.3));
        }
        s
    }

    #[test]
    fn clone_covariance_is_j_p_j_transpose() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut s = state_with_clones(&mut rng, 1);
        let p0 = s.covariance.clone();
        let w = Vec3::new(0.4, -0.7, 1.1);
        add_clone(&mut s, 9, 1.0, &w);
        let n = p0.nrows();
        let mut j = DMatrix::zeros(n + 6, n);
        j.view_mut((0, 0), (n, n)).fill_with_identity();
        for i in 0..3 {
            j[(n + i, index::THETA + i)] = 1.0;
            j[(n + i, index::TD)] = -w[i];
            j[(n + 3 + i, index::P + i)] = 1.0;
            j[(n + 3 + i, index::TD)] = -s.imu.v_gi[i];
        }
        let expected = &j * &p0 * j.transpose();
        assert!((&s.covariance - &expected).norm() < 1e-12 * expected.norm());
        assert_eq!(s.clones.len(), 2);
        let grown = s.covariance.clone();
        marginalize_oldest(&mut s);
        // What remains is the covariance without the first clone's rows and columns.
        let kept: Vec<usize> = (0..CLONES).chain(CLONES + 6..n + 6).collect();
        let sub = DMatrix::from_fn(kept.len(), kept.len(), |r, c| grown[(kept[r], kept[c])]);
        assert_eq!(s.covariance, sub);
        assert_eq!(s.clones[0].frame, 9);
    }

    #[test]
    fn update_equals_the_joseph_form_and_leaves_fixed_blocks_alone() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut s = state_with_clones(&mut rng, 2);
        // Hold the time offset fixed: zero row and column.
        s.covariance.row_mut(index::TD).fill(0.0);
        s.covariance.column_mut(index::TD).fill(0.0);
        let n = s.dim();
        let (first, w, m) = (15, n - 15, 9);
        let h = DMatrix::from_fn(m, w, |_, _| rng.random_range(-1.0..1.0));
        let r = DVector::from_fn(m, |_, _| rng.random_range(-1.0..1.0));
        let p0 = s.covariance.clone();
        let before = s.clone();
        update(&mut s, first, &h, &r, "test").unwrap();

        let mut h_full = DMatrix::zeros(m, n);
        h_full.view_mut((0, first), (m, w)).copy_from(&h);
        let sm = &h_full * &p0 * h_full.transpose() + DMatrix::identity(m, m);
        let k = &p0 * h_full.transpose() * sm.try_inverse().unwrap();
        let ikh = DMatrix::identity(n, n) - &k * &h_full;
        let joseph = &ikh * &p0 * ikh.transpose() + &k * k.transpose();
        assert!((&s.covariance - &joseph).norm() < 1e-10 * joseph.norm());
        let dx = &k * &r;
        let mut expected = before.clone();
        expected.correct(&dx);
        assert!((s.imu.p_gi - expected.imu.p_gi).norm() < 1e-12);
        assert!((s.clones[1].pose.p_gi - expected.clones[1].pose.p_gi).norm() < 1e-12);
        assert_eq!(s.calibration.t_d, before.calibration.t_d);
        assert!(s.covariance.row(index::TD).iter().all(|&v| v == 0.0));
    }
}
