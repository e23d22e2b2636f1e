//! Which calibration directions the nullspace contains, block by block.
//!
//! Given an orthonormal nullspace basis `N` (scaled coordinates of [`Equilibration`]):
//!
//! 1. the global directions `N_g`, `N_p` are removed where they lie in the nullspace: `C` is the
//!    orthogonal complement of their span within span(`N`). They have no calibration entries, so this
//!    changes the printed basis, not the ranks;
//! 2. **projected rank** of a block (INTERFACE.md's `calibration_null_rank`): the rank of the block's
//!    rows of `C`, i.e. the dimension of the block's directions that some unobservable direction
//!    moves;
//! 3. **isolated rank**: the same restricted to the unobservable directions that leave the other two
//!    calibration blocks unchanged, i.e. what stays unobservable in this block when the other blocks
//!    are known. A block with projected rank 1 and isolated rank 0 is unobservable only jointly with
//!    another block (e.g. `R_CI` about `w` together with `t_d`);
//! 4. a readable basis of the calibration part of `C`: column echelon form with pivots sought in the
//!    order `t_d`, `theta_c`, `p_CI`, in physical units (`t_d = 1` s where `t_d` moves).
//!
//! Entries of the orthonormal `C` are O(1) in the scaled coordinates; a block's singular values
//! below [`BLOCK_TOLERANCE`] count as zero (the largest discarded and smallest kept are reported).

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use super::nullspace::Equilibration;
use super::subspace::{
    column_space, echelon_basis, largest_principal_angle_sine, null_space,
    orthogonal_complement_within, rows, singular_values,
};
use super::ObservabilityError;

/// Singular values of a block of the orthonormal basis below this count as zero.
pub const BLOCK_TOLERANCE: f64 = 1e-6;

/// Completions ([`CalibrationDirection::compensated_by`]) show entries above this fraction of the
/// null vector's norm (scaled coordinates).
const SHOWN: f64 = 1e-3;

/// The nullspace contains a direction when its principal-angle sine to the nullspace is below this.
pub const CONTAINED: f64 = 1e-6;

/// A rank per calibration block.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BlockRanks {
    /// Extrinsic rotation `R_CI` (0..=3).
    pub rotation: usize,
    /// Extrinsic translation `p_CI` (0..=3).
    pub translation: usize,
    /// Time offset `t_d` (0..=1).
    pub time_offset: usize,
}

/// One unobservable calibration direction, in physical units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationDirection {
    /// `theta_c` (rad).
    pub rotation: [f64; 3],
    /// `p_CI` (m).
    pub translation: [f64; 3],
    /// `t_d` (s).
    pub time_offset: f64,
    /// E.g. `t_d 1 s + rotation 0.5 rad about (0, 1, 0) + translation 1 m along (-1, 0, 0)`.
    pub description: String,
    /// The IMU-state blocks and landmarks that move with it in the unobservable direction (the
    /// minimum-norm completion in scaled coordinates), e.g. `b_g (0, 0.5, 0) rad/s, landmarks`.
    pub compensated_by: String,
}

/// The calibration part of a nullspace (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationNull {
    /// Projected ranks.
    pub ranks: BlockRanks,
    /// Isolated ranks.
    pub isolated: BlockRanks,
    /// Readable basis of the unobservable calibration directions.
    pub basis: Vec<CalibrationDirection>,
    /// Largest block singular value counted as zero and smallest counted as non-zero, over the
    /// projected blocks (`None` when there is none): the evidence of the block ranks.
    pub block_zero_max: Option<f64>,
    pub block_nonzero_min: Option<f64>,
}

/// Offsets of the blocks in the columns of the analysed matrix.
#[derive(Clone, Copy, Debug)]
pub struct CalibrationColumns {
    pub rotation: usize,
    pub translation: usize,
    pub time_offset: usize,
    /// First column of the IMU state `[theta, b_g, v, b_a, p]`, when it is a column of the matrix.
    pub imu: Option<usize>,
    /// First landmark column.
    pub landmarks: usize,
}

/// Whether span(`directions`) (scaled, any columns) lies in span(`basis`) (orthonormal).
pub fn contains(
    basis: MatRef<'_, f64>,
    directions: MatRef<'_, f64>,
) -> Result<bool, ObservabilityError> {
    let q = column_space(
        directions,
        1e-12 * directions.norm_l2().max(f64::MIN_POSITIVE),
    )?;
    if q.ncols() == 0 {
        return Ok(true);
    }
    let projected = basis * (basis.transpose() * q.as_ref());
    let inside = column_space(projected.as_ref(), 1e-12)?;
    if inside.ncols() != q.ncols() {
        return Ok(false);
    }
    Ok(largest_principal_angle_sine(q.as_ref(), inside.as_ref())? < CONTAINED)
}

/// The calibration part of the nullspace `basis` (module docs); `global` holds the scaled global
/// directions to remove where they are null.
pub fn calibration_null(
    basis: MatRef<'_, f64>,
    global: MatRef<'_, f64>,
    columns: CalibrationColumns,
    scaling: &Equilibration,
) -> Result<CalibrationNull, ObservabilityError> {
    let complement = if global.ncols() > 0 && contains(basis, global)? {
        let directions = column_space(global, 1e-12 * global.norm_l2())?;
        orthogonal_complement_within(basis, directions.as_ref(), 1e-8)?
    } else {
        basis.to_owned()
    };
    let c = complement.as_ref();
    let blocks = [
        (columns.rotation, 3),
        (columns.translation, 3),
        (columns.time_offset, 1),
    ];
    let block_rows: Vec<Mat<f64>> = blocks.iter().map(|&(o, l)| rows(c, o, l)).collect();
    let mut zero_max: Option<f64> = None;
    let mut nonzero_min: Option<f64> = None;
    let mut projected = [0; 3];
    for (b, m) in block_rows.iter().enumerate() {
        for s in singular_values(m.as_ref())? {
            if s > BLOCK_TOLERANCE {
                projected[b] += 1;
                nonzero_min = Some(nonzero_min.map_or(s, |v| v.min(s)));
            } else {
                zero_max = Some(zero_max.map_or(s, |v| v.max(s)));
            }
        }
    }
    let mut isolated = [0; 3];
    for b in 0..3 {
        let others = stack_rows(
            &block_rows
                .iter()
                .enumerate()
                .filter(|(o, _)| *o != b)
                .map(|(_, m)| m.as_ref())
                .collect::<Vec<_>>(),
        );
        let keep = null_space(others.as_ref(), BLOCK_TOLERANCE)?;
        let moved = &block_rows[b] * &keep;
        isolated[b] = singular_values(moved.as_ref())?
            .iter()
            .filter(|&&s| s > BLOCK_TOLERANCE)
            .count();
    }
    let calibration = stack_rows(&block_rows.iter().map(|m| m.as_ref()).collect::<Vec<_>>());
    let indices: Vec<usize> = blocks.iter().flat_map(|&(o, l)| o..o + l).collect();
    let basis = readable_basis(c, calibration.as_ref(), &indices, columns, scaling)?;
    let ranks = |r: [usize; 3]| BlockRanks {
        rotation: r[0],
        translation: r[1],
        time_offset: r[2],
    };
    Ok(CalibrationNull {
        ranks: ranks(projected),
        isolated: ranks(isolated),
        basis,
        block_zero_max: zero_max,
        block_nonzero_min: nonzero_min,
    })
}

/// Rows of the matrices one after the other (same column count).
fn stack_rows(parts: &[MatRef<'_, f64>]) -> Mat<f64> {
    let cols = parts.first().map_or(0, |p| p.ncols());
    let total = parts.iter().map(|p| p.nrows()).sum();
    let mut out = Mat::<f64>::zeros(total, cols);
    let mut row = 0;
    for p in parts {
        out.as_mut().subrows_mut(row, p.nrows()).copy_from(p);
        row += p.nrows();
    }
    out
}

/// Echelon basis (module docs, step 4) of the span of the 7-row `calibration` = rows `indices` of
/// the nullspace basis `c` (scaled coordinates), each with its completion in `c`.
fn readable_basis(
    c: MatRef<'_, f64>,
    calibration: MatRef<'_, f64>,
    indices: &[usize],
    columns: CalibrationColumns,
    scaling: &Equilibration,
) -> Result<Vec<CalibrationDirection>, ObservabilityError> {
    let span = column_space(calibration, BLOCK_TOLERANCE)?;
    // Pivots: t_d (row 6) first, then theta_c (rows 0..3), then p_CI (rows 3..6).
    let groups: [&[usize]; 3] = [&[6], &[0, 1, 2], &[3, 4, 5]];
    let directions = echelon_basis(span.as_ref(), &groups, BLOCK_TOLERANCE);
    let solver = LeastSquares::new(calibration)?;
    Ok(directions
        .into_iter()
        .map(|(pivot, v)| {
            let unit = v[pivot] * scaling.scales[indices[pivot]];
            let p: Vec<f64> = v
                .iter()
                .zip(indices)
                .map(|(y, &i)| y * scaling.scales[i] / unit)
                .collect();
            let mut found = direction([p[0], p[1], p[2]], [p[3], p[4], p[5]], p[6]);
            let full = c * solver.solve(&v);
            found.compensated_by = compensation(full.as_ref(), unit, columns, scaling);
            found
        })
        .collect())
}

/// Minimum-norm solutions `a` of `A a = b` through the SVD of `A`.
struct LeastSquares {
    u: Mat<f64>,
    s: Vec<f64>,
    v: Mat<f64>,
}

impl LeastSquares {
    fn new(a: MatRef<'_, f64>) -> Result<Self, ObservabilityError> {
        let svd = a.thin_svd().map_err(|_| ObservabilityError::Svd)?;
        let k = a.nrows().min(a.ncols());
        Ok(Self {
            u: svd.U().to_owned(),
            s: (0..k).map(|i| svd.S()[i]).collect(),
            v: svd.V().to_owned(),
        })
    }

    /// `a = V S^+ U^T b`, singular values below [`BLOCK_TOLERANCE`] left out.
    fn solve(&self, b: &[f64]) -> Mat<f64> {
        let mut a = Mat::<f64>::zeros(self.v.nrows(), 1);
        for (k, &s) in self
            .s
            .iter()
            .enumerate()
            .filter(|(_, &s)| s > BLOCK_TOLERANCE)
        {
            let coefficient: f64 = b
                .iter()
                .enumerate()
                .map(|(i, x)| self.u[(i, k)] * x)
                .sum::<f64>()
                / s;
            for r in 0..a.nrows() {
                a[(r, 0)] += coefficient * self.v[(r, k)];
            }
        }
        a
    }
}

/// The IMU blocks (physical units, per unit of the direction's pivot) and whether landmarks move, in
/// the null vector `full` (scaled coordinates, one column). Entries below [`SHOWN`] of the vector's
/// (scaled) norm are left out, or printed as 0.
fn compensation(
    full: MatRef<'_, f64>,
    unit: f64,
    columns: CalibrationColumns,
    scaling: &Equilibration,
) -> String {
    let floor = SHOWN * full.norm_l2();
    let moves = |start: usize, len: usize| (start..start + len).any(|i| full[(i, 0)].abs() > floor);
    let mut parts = Vec::new();
    if let Some(imu) = columns.imu {
        let blocks = [
            ("theta", "rad"),
            ("b_g", "rad/s"),
            ("v", "m/s"),
            ("b_a", "m/s^2"),
            ("p", "m"),
        ];
        for (b, (name, unit_name)) in blocks.iter().enumerate() {
            let start = imu + 3 * b;
            if moves(start, 3) {
                let value: Vec<String> = (start..start + 3)
                    .map(|i| {
                        let shown = if full[(i, 0)].abs() > floor {
                            full[(i, 0)]
                        } else {
                            0.0
                        };
                        significant(shown * scaling.scales[i] / unit)
                    })
                    .collect();
                parts.push(format!("{name} ({}) {unit_name}", value.join(", ")));
            }
        }
    }
    if moves(columns.landmarks, full.nrows() - columns.landmarks) {
        parts.push("landmarks".to_string());
    }
    if parts.is_empty() {
        "nothing else".to_string()
    } else {
        parts.join(", ")
    }
}

/// A direction with its description.
fn direction(rotation: [f64; 3], translation: [f64; 3], time_offset: f64) -> CalibrationDirection {
    let mut parts = Vec::new();
    if time_offset != 0.0 {
        parts.push(format!("t_d {} s", significant(time_offset)));
    }
    for (name, unit, preposition, v) in [
        ("rotation", "rad", "about", rotation),
        ("translation", "m", "along", translation),
    ] {
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 0.0 {
            // Rounded first, so that -0.0001 prints as 0.000.
            let axis: Vec<String> = v
                .iter()
                .map(|x| format!("{:.3}", (x / norm * 1e3).round() / 1e3 + 0.0))
                .collect();
            parts.push(format!(
                "{name} {} {unit} {preposition} ({})",
                significant(norm),
                axis.join(", ")
            ));
        }
    }
    CalibrationDirection {
        rotation,
        translation,
        time_offset,
        description: parts.join(" + "),
        compensated_by: String::new(),
    }
}

/// Three significant digits (0 below 1e-12).
fn significant(x: f64) -> String {
    if x.abs() < 1e-12 {
        return "0".into();
    }
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::index;

    /// One landmark: 25 coordinates.
    const N: usize = index::BASE_DIM + 3;

    fn columns() -> CalibrationColumns {
        CalibrationColumns {
            rotation: index::THETA_C,
            translation: index::P_CI,
            time_offset: index::TD,
            imu: Some(index::THETA),
            landmarks: index::BASE_DIM,
        }
    }

    fn vector(entries: &[(usize, f64)]) -> Mat<f64> {
        let mut v = Mat::<f64>::zeros(N, 1);
        for &(i, x) in entries {
            v[(i, 0)] = x;
        }
        v
    }

    fn orthonormal(vectors: &[Mat<f64>]) -> Mat<f64> {
        let m = Mat::from_fn(N, vectors.len(), |i, j| vectors[j][(i, 0)]);
        column_space(m.as_ref(), 1e-12).unwrap()
    }

    #[test]
    fn a_coupled_time_offset_direction_is_projected_but_not_isolated() {
        let (tc, pc, td) = (index::THETA_C, index::P_CI, index::TD);
        // N_td-like: t_d with rotation about y and translation along -x; p_CI along y alone; and a
        // global position direction (p_GI and the landmark), which is removed.
        let coupled = vector(&[(td, 1.0), (tc + 1, 0.5), (pc, -1.0)]);
        let axis = vector(&[(pc + 1, 1.0), (index::BG + 2, 0.3)]);
        let position = vector(&[(index::P, 1.0), (index::BASE_DIM, 1.0)]);
        let basis = orthonormal(&[coupled, axis, position.clone()]);
        let scaling = Equilibration {
            scales: vec![1.0; N],
        };
        let null =
            calibration_null(basis.as_ref(), position.as_ref(), columns(), &scaling).unwrap();
        let ranks = |r: usize, p: usize, t: usize| BlockRanks {
            rotation: r,
            translation: p,
            time_offset: t,
        };
        assert_eq!(null.ranks, ranks(1, 2, 1));
        assert_eq!(null.isolated, ranks(0, 1, 0));
        assert_eq!(null.basis.len(), 2);
        assert_eq!(
            null.basis[0].description,
            "t_d 1.00 s + rotation 0.500 rad about (0.000, 1.000, 0.000) + translation 1.00 m along \
             (-1.000, 0.000, 0.000)"
        );
        assert_eq!(null.basis[0].compensated_by, "nothing else");
        assert_eq!(
            null.basis[1].description,
            "translation 1.00 m along (0.000, 1.000, 0.000)"
        );
        assert_eq!(null.basis[1].compensated_by, "b_g (0, 0, 0.300) rad/s");
        assert!(null.block_zero_max.is_some_and(|s| s < 1e-12));
        assert!(null.block_nonzero_min.is_some_and(|s| s > 0.1));
    }

    #[test]
    fn physical_units_come_back_through_the_scaling() {
        // A direction `t_d 1 s + p_CI 2 m along z`, in coordinates scaled by D = diag(scales).
        let mut scales = vec![1.0; N];
        scales[index::TD] = 1e-3;
        scales[index::P_CI + 2] = 10.0;
        let scaling = Equilibration { scales };
        let physical = vector(&[(index::TD, 1.0), (index::P_CI + 2, 2.0)]);
        let basis = orthonormal(&[scaling.to_scaled(physical.as_ref())]);
        let none = Mat::<f64>::zeros(N, 0);
        let null = calibration_null(basis.as_ref(), none.as_ref(), columns(), &scaling).unwrap();
        let d = &null.basis[0];
        assert!((d.time_offset - 1.0).abs() < 1e-12 && (d.translation[2] - 2.0).abs() < 1e-12);
        assert!(contains(
            basis.as_ref(),
            scaling.to_scaled(physical.as_ref()).as_ref()
        )
        .unwrap());
        assert!(!contains(basis.as_ref(), vector(&[(index::TD, 1.0)]).as_ref()).unwrap());
    }
}
