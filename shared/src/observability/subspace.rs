//! Small subspace computations on faer matrices: orthonormal bases, ranks, principal angles,
//! complements, and a canonical (row-echelon) basis for printing.

use faer::{Mat, MatRef};

use super::ObservabilityError;

/// Singular values of `m`, descending (empty for an empty matrix).
pub fn singular_values(m: MatRef<'_, f64>) -> Result<Vec<f64>, ObservabilityError> {
    if m.nrows() == 0 || m.ncols() == 0 {
        return Ok(Vec::new());
    }
    m.singular_values().map_err(|_| ObservabilityError::Svd)
}

/// Largest singular value of `m` (0 for an empty matrix).
pub fn spectral_norm(m: MatRef<'_, f64>) -> Result<f64, ObservabilityError> {
    Ok(singular_values(m)?.first().copied().unwrap_or(0.0))
}

/// Orthonormal basis of the column space of `m`: the left singular vectors whose singular value
/// exceeds `tolerance` (absolute).
pub fn column_space(m: MatRef<'_, f64>, tolerance: f64) -> Result<Mat<f64>, ObservabilityError> {
    if m.ncols() == 0 || m.nrows() == 0 {
        return Ok(Mat::zeros(m.nrows(), 0));
    }
    let svd = m.thin_svd().map_err(|_| ObservabilityError::Svd)?;
    let count = (0..m.ncols().min(m.nrows()))
        .take_while(|&i| svd.S()[i] > tolerance)
        .count();
    let u = svd.U();
    Ok(Mat::from_fn(m.nrows(), count, |i, j| u[(i, j)]))
}

/// Orthonormal basis of the null space of `m` (right singular vectors with singular value at most
/// `tolerance`, absolute).
pub fn null_space(m: MatRef<'_, f64>, tolerance: f64) -> Result<Mat<f64>, ObservabilityError> {
    let n = m.ncols();
    if m.nrows() == 0 {
        return Ok(Mat::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 }));
    }
    let padded = Mat::from_fn(m.nrows().max(n), n, |i, j| {
        if i < m.nrows() {
            m[(i, j)]
        } else {
            0.0
        }
    });
    let svd = padded.thin_svd().map_err(|_| ObservabilityError::Svd)?;
    let rank = (0..n).take_while(|&i| svd.S()[i] > tolerance).count();
    let v = svd.V();
    Ok(Mat::from_fn(n, n - rank, |i, j| v[(i, rank + j)]))
}

/// Sine of the largest principal angle between the spans of the orthonormal `q1` and `q2`:
/// `max(||(I - Q1 Q1^T) Q2||, ||(I - Q2 Q2^T) Q1||)` (1 when the dimensions differ; accurate for
/// small angles, unlike the arccosine of the singular values of `Q1^T Q2`).
pub fn largest_principal_angle_sine(
    q1: MatRef<'_, f64>,
    q2: MatRef<'_, f64>,
) -> Result<f64, ObservabilityError> {
    if q1.ncols() != q2.ncols() {
        return Ok(1.0);
    }
    let residual = |a: MatRef<'_, f64>, b: MatRef<'_, f64>| -> Result<f64, ObservabilityError> {
        let projected = a * (a.transpose() * b);
        spectral_norm((b - projected).as_ref())
    };
    Ok(residual(q1, q2)?.max(residual(q2, q1)?).min(1.0))
}

/// Orthonormal basis of the part of span(`basis`) (orthonormal columns) orthogonal to the columns of
/// `remove`.
pub fn orthogonal_complement_within(
    basis: MatRef<'_, f64>,
    remove: MatRef<'_, f64>,
    tolerance: f64,
) -> Result<Mat<f64>, ObservabilityError> {
    let coefficients = null_space((remove.transpose() * basis).as_ref(), tolerance)?;
    Ok(basis * coefficients)
}

/// Rows `start..start + len` of `m`.
pub fn rows(m: MatRef<'_, f64>, start: usize, len: usize) -> Mat<f64> {
    m.subrows(start, len).to_owned()
}

/// A canonical basis of span(`basis`) for printing: reduced column echelon form. Pivots are sought
/// group by group in the order of `groups` (within a group: the largest remaining entry over its
/// coordinates and the remaining vectors), each vector scaled to 1 at its pivot and eliminated from
/// the others there; entries of magnitude below `tolerance` are set to zero. Returns
/// `(pivot, vector)` pairs sorted by the position of the pivot in `groups`.
pub fn echelon_basis(
    basis: MatRef<'_, f64>,
    groups: &[&[usize]],
    tolerance: f64,
) -> Vec<(usize, Vec<f64>)> {
    let mut remaining: Vec<Vec<f64>> = (0..basis.ncols())
        .map(|j| (0..basis.nrows()).map(|i| basis[(i, j)]).collect())
        .collect();
    let mut result: Vec<(usize, Vec<f64>)> = Vec::new();
    for group in groups {
        loop {
            let best = remaining
                .iter()
                .enumerate()
                .flat_map(|(v, x)| group.iter().map(move |&i| (v, i, x[i].abs())))
                .max_by(|a, b| a.2.total_cmp(&b.2));
            let Some((v, pivot, size)) = best else { break };
            if size <= tolerance {
                break;
            }
            let mut chosen = remaining.swap_remove(v);
            let scale = chosen[pivot];
            chosen.iter_mut().for_each(|x| *x /= scale);
            for other in remaining
                .iter_mut()
                .chain(result.iter_mut().map(|(_, x)| x))
            {
                let factor = other[pivot];
                other
                    .iter_mut()
                    .zip(&chosen)
                    .for_each(|(x, c)| *x -= factor * c);
            }
            result.push((pivot, chosen));
        }
    }
    for (_, v) in result.iter_mut() {
        v.iter_mut()
            .filter(|x| x.abs() <= tolerance)
            .for_each(|x| *x = 0.0);
    }
    let rank = |pivot: usize| {
        groups
            .iter()
            .flat_map(|g| g.iter())
            .position(|&i| i == pivot)
    };
    result.sort_by_key(|(pivot, _)| rank(*pivot));
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plane spanned by e0 and `cos(a) e1 + sin(a) e2` in R^4.
    fn tilted_plane(a: f64) -> Mat<f64> {
        let mut q = Mat::<f64>::zeros(4, 2);
        q[(0, 0)] = 1.0;
        (q[(1, 1)], q[(2, 1)]) = (a.cos(), a.sin());
        q
    }

    #[test]
    fn principal_angle_sine_is_accurate_for_small_angles() {
        for a in [1e-12, 1e-7, 1e-3, 0.5] {
            let sine =
                largest_principal_angle_sine(tilted_plane(0.0).as_ref(), tilted_plane(a).as_ref())
                    .unwrap();
            assert!((sine - a.sin()).abs() < 1e-15 + 1e-12 * a, "{a}: {sine}");
        }
        let line = Mat::from_fn(4, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
        let angle = largest_principal_angle_sine(line.as_ref(), tilted_plane(0.0).as_ref());
        assert_eq!(angle.unwrap(), 1.0);
    }

    #[test]
    fn complement_removes_a_direction_and_null_space_solves() {
        let plane = tilted_plane(0.0);
        let remove = Mat::from_fn(4, 1, |i, _| if i == 0 { 2.0 } else { 0.0 });
        let rest = orthogonal_complement_within(plane.as_ref(), remove.as_ref(), 1e-10).unwrap();
        assert_eq!(rest.ncols(), 1);
        assert!((rest[(1, 0)].abs() - 1.0).abs() < 1e-14);
        let m = Mat::from_fn(2, 3, |i, j| [[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]][i][j]);
        let n = null_space(m.as_ref(), 1e-12).unwrap();
        assert_eq!(n.ncols(), 1);
        assert!((m.as_ref() * n.as_ref()).norm_l2() < 1e-14);
    }

    #[test]
    fn echelon_basis_pivots_group_by_group() {
        // span{(1, 2, 0), (0, 1, 1)}: t-like coordinate 2 first, then the largest of 0 and 1.
        let b = Mat::from_fn(3, 2, |i, j| [[1.0, 0.0], [2.0, 1.0], [0.0, 1.0]][i][j]);
        let basis = column_space(b.as_ref(), 1e-12).unwrap();
        let found = echelon_basis(basis.as_ref(), &[&[2], &[0, 1]], 1e-12);
        assert_eq!(found.len(), 2);
        assert_eq!(found[0].0, 2);
        let v = &found[0].1;
        assert!((v[2] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12, "{v:?}");
        // The second vector has a zero at the first pivot and 1 at its own.
        let (pivot, w) = &found[1];
        assert!(
            w[2].abs() < 1e-12 && (w[*pivot] - 1.0).abs() < 1e-12,
            "{w:?}"
        );
        // Both are in the span: (1, 2, 0) = w * a + v * b.
        let residual = {
            let p = Mat::from_fn(3, 1, |i, _| [1.0, 2.0, 0.0][i]);
            let q = column_space(
                Mat::from_fn(3, 2, |i, j| if j == 0 { v[i] } else { w[i] }).as_ref(),
                1e-12,
            )
            .unwrap();
            (&p - &q * (q.transpose() * &p)).norm_l2()
        };
        assert!(residual < 1e-12);
    }
}
