//! The damped step under bounds on some calibration entries, as a box-constrained QP (clarabel).
//!
//! The step minimizes `q(dx) = b^T dx + dx^T H dx / 2` (`H` damped, positive definite). With the
//! bounded entries `y` and the unconstrained minimizer `dx*`, minimizing over the other entries for
//! fixed `dx_y` leaves a QP in `dx_y` alone:
//!
//! ```text
//!     min  (dx_y - dx*_y)^T S (dx_y - dx*_y) / 2     s.t.  lower <= dx_y <= upper,
//!     S = ((H^-1)_yy)^-1,      dx = dx* + (H^-1)_{:,y} S (dx_y - dx*_y)
//! ```
//!
//! (block inverse: `(H^-1)_{ry} = -H_rr^-1 H_ry S^-1`). So clarabel solves a QP of at most 4
//! variables (`p_CI`, `t_d`) instead of the whole window.

use crate::linear::Cholesky;
use crate::SmootherError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use nalgebra::{DMatrix, DVector};

/// `lower <= dx[index] <= upper` (a bound on the step of one state entry).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StepBound {
    pub index: usize,
    pub lower: f64,
    pub upper: f64,
}

/// Whether `dx` satisfies every bound.
pub(crate) fn within(dx: &DVector<f64>, bounds: &[StepBound]) -> bool {
    bounds
        .iter()
        .all(|b| (b.lower..=b.upper).contains(&dx[b.index]))
}

/// The minimizer of `q` under `bounds`, from the factorization of the damped `H` and the
/// unconstrained minimizer `unconstrained` (module docs).
pub(crate) fn bounded_step(
    h: &Cholesky,
    unconstrained: &DVector<f64>,
    bounds: &[StepBound],
) -> Result<DVector<f64>, SmootherError> {
    let (n, m) = (unconstrained.len(), bounds.len());
    let mut columns = DMatrix::zeros(n, m);
    for (k, b) in bounds.iter().enumerate() {
        columns[(b.index, k)] = 1.0;
    }
    h.solve_in_place(&mut columns);
    let sigma = DMatrix::from_fn(m, m, |i, j| columns[(bounds[i].index, j)]);
    let s = sigma
        .cholesky()
        .ok_or_else(|| SmootherError::BoundedStep("singular marginal Hessian".into()))?
        .inverse();
    let free = DVector::from_fn(m, |k, _| unconstrained[bounds[k].index]);
    let z = box_qp(&s, &(-(&s * &free)), bounds)?;
    Ok(unconstrained + columns * (&s * (z - free)))
}

/// `min z^T S z / 2 + c^T z` s.t. `lower <= z <= upper`, as `A z + s = b`, `s >= 0` with
/// `A = [I; -I]`, `b = [upper; -lower]`. The result is clamped into the box (the interior-point
/// solution sits within the solver's tolerance of an active bound).
fn box_qp(
    s: &DMatrix<f64>,
    c: &DVector<f64>,
    bounds: &[StepBound],
) -> Result<DVector<f64>, SmootherError> {
    let m = bounds.len();
    // Upper triangle of S, column by column.
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..m {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(s[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(m, m, colptr, rowval, nzval);
    let a = CscMatrix::new(
        2 * m,
        m,
        (0..=m).map(|j| 2 * j).collect(),
        (0..m).flat_map(|j| [j, m + j]).collect(),
        (0..m).flat_map(|_| [1.0, -1.0]).collect(),
    );
    let b: Vec<f64> = bounds
        .iter()
        .map(|b| b.upper)
        .chain(bounds.iter().map(|b| -b.lower))
        .collect();
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let cones = [NonnegativeConeT(2 * m)];
    let mut solver = DefaultSolver::new(&p, c.as_slice(), &a, &b, &cones, settings)
        .map_err(|e| SmootherError::BoundedStep(format!("{e:?}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(DVector::from_fn(m, |k, _| {
            solver.solution.x[k].clamp(bounds[k].lower, bounds[k].upper)
        })),
        status => Err(SmootherError::BoundedStep(format!("QP status {status:?}"))),
    }
}
