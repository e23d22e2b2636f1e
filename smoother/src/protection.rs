//! The smoother's information monitor and the protected step (issue #8,
//! [`vicalib_shared::monitor::information`]).
//!
//! **Information received.** After each window solve, at the final estimates, the information the
//! window's measurements (IMU, features, global poses) add to each estimated calibration block,
//!
//! ```text
//!     M_b(H_prior + H_meas) - M_b(H_prior),      M_b = Schur complement onto b
//! ```
//!
//! ([`marginal_information`], scaled by the diagonal of `H_prior + H_meas`): the marginal
//! information of the block after the window minus before it, with the marginalization prior as
//! "before", as the filter's `P_bb(end)^-1 - P_bb(start)^-1`. The measurement information alone,
//! `M_b(H_meas)`, is not used: with every other state of a 1 s window free (velocities, biases,
//! poses), `p_CI` gets almost nothing from it even under random motion (below the threshold
//! throughout a run), while the prior holds those states from earlier windows.
//! A direction whose received information is below `ratio` times the reference information is
//! flagged at the newest keyframe's time; the window (`window` keyframes, one per frame) is the
//! "configured time".
//!
//! **Protection.** While directions `U` (orthonormal, calibration coordinates) are flagged, the
//! step is taken in the basis `T = diag(I, Q)`, `Q = [N | U]` orthogonal: the damped system becomes
//! `T^T H T y = -T^T b`, the coordinates of `U` are removed like a fixed block, and `dx = T y`, so
//! the calibration step is orthogonal to `U` and is the minimizer of the model over that subspace.
//! The flags of one solve hold the next (the monitor measures after the solve), and the measurement
//! information does not depend on the steps taken, so a direction is released as soon as the
//! window sees it again.
//!
//! **What is held** (`monitor.hold`): the information flags (default), the directions the motion
//! class cannot support (the shared online classifier `MotionHold`, fed the IMU and the newest
//! keyframe's solved state after each solve, `R_CI` its current estimate), or both
//! (`vicalib_shared::monitor::online::held_flags`); the class of one solve holds the next and a
//! change of class releases.

use crate::inspection::RELATIVE_EIGENVALUE_TOLERANCE;
use nalgebra::{DMatrix, DVector};
use vicalib_shared::estimate::EstimatedBlocks;
use vicalib_shared::monitor::information::{
    held_basis, marginal_information, symmetric_eigen, weak_directions, CalibrationBlock,
    InformationFlag, ReferenceSigmas, CALIBRATION_DIM,
};

/// The weak directions of the window at time `t` (module docs): `with_prior` its information with the
/// prior, `measurements` without (same layout, calibration at `offset`). `None` if an eigensolver
/// fails.
pub(crate) fn window_flags(
    t: f64,
    with_prior: &DMatrix<f64>,
    measurements: &DMatrix<f64>,
    offset: usize,
    estimated: &EstimatedBlocks,
    sigmas: &ReferenceSigmas,
    ratio: f64,
) -> Option<Vec<InformationFlag>> {
    let prior_only = with_prior - measurements;
    let mut flags = Vec::new();
    for block in CalibrationBlock::ALL {
        if !block.is_estimated(estimated) {
            continue;
        }
        let r = block.range();
        let entries = offset + r.start..offset + r.end;
        let tolerance = RELATIVE_EIGENVALUE_TOLERANCE;
        let after = marginal_information(with_prior, with_prior, entries.clone(), tolerance)?;
        let before = marginal_information(&prior_only, with_prior, entries, tolerance)?;
        let m = after - before;
        let prior = sigmas.information(block);
        flags.extend(weak_directions(t, block, &m, &prior, ratio)?);
    }
    Some(flags)
}

/// The change of basis of the calibration block that isolates the held directions (module docs).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct HeldBasis {
    /// Window index of `theta_c`.
    offset: usize,
    /// `[N | U]`, 7 x 7 orthogonal.
    q: DMatrix<f64>,
    /// Columns of `U` (the last `held` of `q`).
    held: usize,
}

impl HeldBasis {
    /// The basis for the directions of `flags` (`None` when there are none, or the eigensolver
    /// fails), calibration at window index `offset`.
    pub(crate) fn new(flags: &[InformationFlag], offset: usize) -> Option<Self> {
        let u = held_basis(flags);
        let held = u.ncols();
        if held == 0 {
            return None;
        }
        // U U^T has eigenvalues 0 on N and 1 on U, ascending: the eigenvectors are [N | U].
        let (_, q) = symmetric_eigen(&(&u * u.transpose()))?;
        Some(Self { offset, q, held })
    }

    /// Window indices of the held coordinates in the rotated basis.
    pub(crate) fn held_indices(&self) -> Vec<usize> {
        let end = self.offset + CALIBRATION_DIM;
        (end - self.held..end).collect()
    }

    /// `H <- T^T H T`, `b <- T^T b`.
    pub(crate) fn rotate(&self, h: &mut DMatrix<f64>, b: &mut DVector<f64>) {
        let (o, n) = (self.offset, CALIBRATION_DIM);
        let columns = h.columns(o, n) * &self.q;
        h.columns_mut(o, n).copy_from(&columns);
        let rows = self.q.transpose() * h.rows(o, n);
        h.rows_mut(o, n).copy_from(&rows);
        let b_c = self.q.transpose() * b.rows(o, n);
        b.rows_mut(o, n).copy_from(&b_c);
    }

    /// `dx = T y`.
    pub(crate) fn unrotate(&self, y: &mut DVector<f64>) {
        let (o, n) = (self.offset, CALIBRATION_DIM);
        let dx_c = &self.q * y.rows(o, n);
        y.rows_mut(o, n).copy_from(&dx_c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::Cholesky;
    use crate::solver::hold_fixed;

    #[test]
    fn the_held_step_is_the_minimizer_orthogonal_to_the_held_directions() {
        // A random SPD system of 3 + 7 unknowns, calibration at 3.
        let n = 10;
        let a = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        let h = &a * a.transpose() + DMatrix::identity(n, n);
        let b = DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
        let flag = InformationFlag {
            t: 0.0,
            block: CalibrationBlock::Translation,
            direction: [0.0, 0.6, 0.8],
            information: 0.0,
            prior_information: 1.0,
            source: Default::default(),
            rewound_to: None,
        };
        let basis = HeldBasis::new(&[flag], 3).unwrap();
        assert_eq!(basis.held_indices(), vec![9]);
        let (mut hr, mut br) = (h.clone(), b.clone());
        basis.rotate(&mut hr, &mut br);
        hold_fixed(&mut hr, &mut br, &basis.held_indices());
        let mut dx = DMatrix::from_column_slice(n, 1, (-br).as_slice());
        Cholesky::new(&hr).unwrap().solve_in_place(&mut dx);
        let mut dx = dx.column(0).into_owned();
        basis.unrotate(&mut dx);
        // Orthogonal to U (p_CI is at 3 + 3)...
        assert!((0.6 * dx[7] + 0.8 * dx[8]).abs() < 1e-12);
        // ...and the minimizer over that subspace: with a basis B of it (every coordinate but
        // p_CI y, z, and (0.8, -0.6) on those), dx = -B (B^T H B)^-1 B^T b.
        let mut basis_columns = DMatrix::zeros(n, n - 1);
        for i in 0..7 {
            basis_columns[(i, i)] = 1.0;
        }
        (basis_columns[(7, 7)], basis_columns[(8, 7)]) = (0.8, -0.6);
        basis_columns[(9, 8)] = 1.0;
        let reduced = basis_columns.transpose() * &h * &basis_columns;
        let z = reduced.try_inverse().unwrap() * (basis_columns.transpose() * &b);
        let expected = -(&basis_columns * z);
        assert!((dx - expected).norm() < 1e-10);
    }
}
