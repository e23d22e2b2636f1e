//! Dense linear algebra of the reduced system, by faer on nalgebra storage (zero-copy views), always
//! single-threaded (`Par::Seq`): at these sizes threads cost more than they save, and a Monte-Carlo
//! caller runs one smoother per thread.
//!
//! Why dense: after the per-feature Schur complement every keyframe that shares a feature with
//! another is coupled to it, and tracks span the window, so the reduced matrix (`15 K + 7`, 172 for
//! K = 11) is nearly full; a dense Cholesky of it takes about 0.1 ms, less than building a sparse
//! symbolic structure would.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::{factor, solve};
use faer::{MatMut, MatRef, Par, Side};
use nalgebra::DMatrix;

/// Cholesky factorization `H = L L^T` of a symmetric positive definite matrix (`L` in the lower
/// triangle of `l`).
pub(crate) struct Cholesky {
    l: DMatrix<f64>,
}

impl Cholesky {
    /// `None` when `h` is not (numerically) positive definite.
    pub(crate) fn new(h: &DMatrix<f64>) -> Option<Self> {
        Self::in_place(h.clone())
    }

    /// [`Cholesky::new`] of `h`, factored in its own storage (no copy).
    pub(crate) fn in_place(mut l: DMatrix<f64>) -> Option<Self> {
        let n = l.nrows();
        let view = MatMut::from_column_major_slice_mut(l.as_mut_slice(), n, n);
        let scratch = factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default());
        let mut buffer = MemBuffer::new(scratch);
        factor::cholesky_in_place(
            view,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut buffer),
            Default::default(),
        )
        .ok()?;
        Some(Self { l })
    }

    /// The factorization of `h`, or of `h + eps diag(h)` with the smallest `eps` in 1e-12, 1e-10, ..,
    /// 1e-4 that makes it positive definite (round-off along a direction the data do not see, e.g.
    /// a gauge direction weakly held by the prior). `None` if none does.
    pub(crate) fn regularized(h: &DMatrix<f64>) -> Option<Self> {
        Self::new(h).or_else(|| {
            let floor = 1e-300_f64.max(h.diagonal().max() * 1e-16);
            (0..5).find_map(|k| {
                let eps = 10f64.powi(-12 + 2 * k);
                let mut damped = h.clone();
                for i in 0..h.nrows() {
                    damped[(i, i)] += eps * h[(i, i)].max(floor);
                }
                Self::in_place(damped)
            })
        })
    }

    /// Overwrites the columns of `rhs` (any number) with `H^-1 rhs`.
    pub(crate) fn solve_in_place(&self, rhs: &mut DMatrix<f64>) {
        let n = self.l.nrows();
        let cols = rhs.ncols();
        let l = MatRef::from_column_major_slice(self.l.as_slice(), n, n);
        let view = MatMut::from_column_major_slice_mut(rhs.as_mut_slice(), n, cols);
        let scratch = solve::solve_in_place_scratch::<f64>(n, cols, Par::Seq);
        let mut buffer = MemBuffer::new(scratch);
        solve::solve_in_place(l, view, Par::Seq, MemStack::new(&mut buffer));
    }
}

/// Eigenvalues (ascending) and eigenvectors (columns) of the symmetric matrix `h`.
pub(crate) fn symmetric_eigen(h: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let n = h.nrows();
    let view = MatRef::from_column_major_slice(h.as_slice(), n, n);
    let evd = view.self_adjoint_eigen(Side::Lower).ok()?;
    let values = evd.S().column_vector().iter().copied().collect();
    let u = evd.U();
    Some((values, DMatrix::from_fn(n, n, |i, j| u[(i, j)])))
}
