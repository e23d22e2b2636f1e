//! The numerical rank and nullspace of an observability matrix.
//!
//! **Scaling.** The columns of `M` carry different units (pixels per radian, per metre, per second,
//! per rad/s of gyro bias, ...), and their norms span many decades: a gyro bias error grows into a
//! position error as `g t^3 / 6`. Singular values, and so any relative rank threshold, depend on
//! that choice of units. Before the SVD every column is divided by its Euclidean norm (column
//! equilibration, which van der Sluis showed to be within a factor `sqrt(n)` of the best-conditioned
//! diagonal scaling). A column whose norm is below [`ZERO_COLUMN`] times the largest is exactly zero
//! up to round-off (e.g. the `t_d` column without motion) and is scaled as the largest column is, so
//! that its round-off stays round-off. The nullspace itself does not depend on the scaling (only its
//! numerical determination does); bases are returned in the scaled coordinates `y = D^-1 x` of
//! [`Equilibration`].
//!
//! **Rank.** With `s_1 >= s_2 >= ...` the singular values of the scaled matrix, a singular value
//! counts as zero when `s_i <= RANK_THRESHOLD * s_1`. The rank means something only with its gap:
//! [`Nullspace::gap`] is the smallest kept over the largest discarded singular value, and
//! [`Nullspace::margin`] the factor by which the two neighbours of the threshold clear it.

use faer::{Mat, MatRef};

use super::ObservabilityError;

/// Relative threshold of the numerical rank: `s_i <= RANK_THRESHOLD * s_max` counts as zero.
pub const RANK_THRESHOLD: f64 = 1e-7;

/// A gap below this is reported as not resolving the rank.
pub const MIN_GAP: f64 = 1e3;

/// A margin below this (a singular value within this factor of the threshold) is reported as not
/// resolving the rank.
pub const MIN_MARGIN: f64 = 10.0;

/// Columns with norm below this fraction of the largest are treated as zero columns (module docs).
pub const ZERO_COLUMN: f64 = 1e-12;

/// The column scaling `D` (module docs): `M D` has unit columns.
#[derive(Clone, Debug, PartialEq)]
pub struct Equilibration {
    /// Diagonal of `D`.
    pub scales: Vec<f64>,
}

impl Equilibration {
    /// The scaling that gives the columns of `m` unit norm (zero columns: module docs).
    pub fn of(m: MatRef<'_, f64>) -> Self {
        let norms: Vec<f64> = (0..m.ncols()).map(|j| m.col(j).norm_l2()).collect();
        let largest = norms.iter().copied().fold(0.0, f64::max);
        let zero_column_scale = if largest > 0.0 { 1.0 / largest } else { 1.0 };
        let scales = norms
            .iter()
            .map(|&n| {
                if n > ZERO_COLUMN * largest {
                    1.0 / n
                } else {
                    zero_column_scale
                }
            })
            .collect();
        Self { scales }
    }

    /// `M D`.
    pub fn apply(&self, m: MatRef<'_, f64>) -> Mat<f64> {
        Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * self.scales[j])
    }

    /// A physical vector (or columns) `x` in scaled coordinates `D^-1 x`.
    pub fn to_scaled(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        Mat::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] / self.scales[i])
    }

    /// Scaled coordinates `y` back to physical ones, `D y`.
    pub fn to_physical(&self, y: MatRef<'_, f64>) -> Mat<f64> {
        Mat::from_fn(y.nrows(), y.ncols(), |i, j| y[(i, j)] * self.scales[i])
    }
}

/// Singular values, rank and nullspace of a (scaled) matrix.
#[derive(Clone, Debug)]
pub struct Nullspace {
    /// All `n` singular values, descending (zero rows appended when the matrix is wide).
    pub singular_values: Vec<f64>,
    pub rank: usize,
    /// Orthonormal basis of the nullspace, `n x (n - rank)`.
    pub basis: Mat<f64>,
}

impl Nullspace {
    /// The SVD of `m` (faer) and the rank at [`RANK_THRESHOLD`].
    pub fn of(m: MatRef<'_, f64>) -> Result<Self, ObservabilityError> {
        let n = m.ncols();
        // A wide matrix gets zero rows: the thin SVD then returns all n right singular vectors.
        let padded;
        let m = if m.nrows() < n {
            padded = Mat::from_fn(n, n, |i, j| if i < m.nrows() { m[(i, j)] } else { 0.0 });
            padded.as_ref()
        } else {
            m
        };
        let svd = m.thin_svd().map_err(|_| ObservabilityError::Svd)?;
        let singular_values: Vec<f64> = (0..n).map(|i| svd.S()[i]).collect();
        let largest = singular_values.first().copied().unwrap_or(0.0);
        let rank = singular_values
            .iter()
            .take_while(|&&s| s > RANK_THRESHOLD * largest)
            .count();
        let v = svd.V();
        let basis = Mat::from_fn(n, n - rank, |i, j| v[(i, rank + j)]);
        Ok(Self {
            singular_values,
            rank,
            basis,
        })
    }

    /// Dimension of the nullspace.
    pub fn nullity(&self) -> usize {
        self.basis.ncols()
    }

    /// Largest singular value.
    pub fn sigma_max(&self) -> f64 {
        self.singular_values.first().copied().unwrap_or(0.0)
    }

    /// Smallest kept over largest discarded singular value; `None` when either side is empty.
    pub fn gap(&self) -> Option<f64> {
        let kept = self.smallest_kept()?;
        let discarded = self.largest_discarded()?;
        Some(kept / discarded)
    }

    /// The smallest singular value above the threshold, relative to the largest.
    pub fn smallest_kept(&self) -> Option<f64> {
        let last = self.rank.checked_sub(1)?;
        Some(self.singular_values[last] / self.sigma_max())
    }

    /// The largest singular value at or below the threshold, relative to the largest.
    pub fn largest_discarded(&self) -> Option<f64> {
        let s = self.singular_values.get(self.rank)?;
        Some(if self.sigma_max() > 0.0 {
            s / self.sigma_max()
        } else {
            0.0
        })
    }

    /// How far the threshold's neighbours clear it: `min(kept / threshold, threshold / discarded)`
    /// over the sides that exist (relative singular values).
    pub fn margin(&self) -> f64 {
        let above = self.smallest_kept().map(|s| s / RANK_THRESHOLD);
        let below = self.largest_discarded().map(|s| RANK_THRESHOLD / s);
        [above, below]
            .into_iter()
            .flatten()
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observability::subspace::largest_principal_angle_sine;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A 40 x 6 matrix of rank 4 whose columns span eleven decades (column 2 is tiny but
    /// independent): columns 4 and 5 are combinations of the others, with known null vectors.
    fn badly_scaled() -> (Mat<f64>, Mat<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let scales = [1.0, 1e4, 1e-5, 1e6, 1.0, 1.0];
        let mut m = Mat::from_fn(40, 6, |_, j| rng.random_range(-1.0..1.0) * scales[j]);
        for i in 0..40 {
            m[(i, 4)] = m[(i, 0)] - 2e-4 * m[(i, 1)];
            m[(i, 5)] = 2.0 * m[(i, 0)] + 1e-6 * m[(i, 3)];
        }
        let mut null = Mat::<f64>::zeros(6, 2);
        (null[(0, 0)], null[(1, 0)], null[(4, 0)]) = (1.0, -2e-4, -1.0);
        (null[(0, 1)], null[(3, 1)], null[(5, 1)]) = (2.0, 1e-6, -1.0);
        (m, null)
    }

    #[test]
    fn equilibrated_rank_finds_the_nullspace_of_a_badly_scaled_matrix() {
        let (m, null) = badly_scaled();
        let scaling = Equilibration::of(m.as_ref());
        let scaled = scaling.apply(m.as_ref());
        for j in 0..6 {
            assert!((scaled.col(j).norm_l2() - 1.0).abs() < 1e-12);
        }
        let found = Nullspace::of(scaled.as_ref()).unwrap();
        assert_eq!((found.rank, found.nullity()), (4, 2));
        assert!(found.gap().unwrap() > 1e10, "gap {:?}", found.gap());
        assert!(found.margin() > MIN_GAP);
        // The basis spans the known null vectors (in scaled coordinates).
        let expected = crate::observability::subspace::column_space(
            scaling.to_scaled(null.as_ref()).as_ref(),
            1e-12,
        )
        .unwrap();
        let sine = largest_principal_angle_sine(found.basis.as_ref(), expected.as_ref()).unwrap();
        assert!(sine < 1e-12, "{sine:e}");
        // Without equilibration the same threshold takes the small column for a null direction.
        let raw = Nullspace::of(m.as_ref()).unwrap();
        assert_eq!(raw.nullity(), 3, "{:?}", raw.singular_values);
    }

    #[test]
    fn a_zero_column_keeps_its_round_off_small_and_is_null() {
        let (mut m, _) = badly_scaled();
        for i in 0..40 {
            m[(i, 2)] = 1e-30;
        }
        let scaling = Equilibration::of(m.as_ref());
        let largest = (0..6).map(|j| m.col(j).norm_l2()).fold(0.0, f64::max);
        assert_eq!(scaling.scales[2], 1.0 / largest);
        let found = Nullspace::of(scaling.apply(m.as_ref()).as_ref()).unwrap();
        assert!(found.basis.row(2).norm_l2() > 0.99);
    }

    #[test]
    fn full_rank_has_no_gap_but_a_margin_and_wide_matrices_are_padded() {
        let m = Mat::from_fn(3, 3, |i, j| if i == j { 1.0 + i as f64 } else { 0.0 });
        let found = Nullspace::of(m.as_ref()).unwrap();
        assert_eq!((found.rank, found.gap()), (3, None));
        assert!((found.margin() - (1.0 / 3.0) / RANK_THRESHOLD).abs() < 1e-3 / RANK_THRESHOLD);
        let wide = Mat::from_fn(2, 5, |i, j| {
            (i * 5 + j) as f64 + if i == j { 1.0 } else { 0.0 }
        });
        let found = Nullspace::of(wide.as_ref()).unwrap();
        assert_eq!((found.rank, found.nullity()), (2, 3));
        assert!((wide.as_ref() * found.basis.as_ref()).norm_l2() < 1e-12);
    }
}
