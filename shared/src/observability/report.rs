//! One motion, both sensing cases: both routes, the nullspace, the paper's vectors and the
//! per-block identifiability, gathered in a [`CaseReport`] (the JSON of `vicalib observability`).

use std::collections::BTreeMap;

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::sensors::MeasurementKind;
use crate::state::index;
use crate::trajectory::Motion;

use super::claims::{check, ClaimCheck};
use super::finite_difference::numerical_jacobian;
use super::identifiability::{calibration_null, BlockRanks, CalibrationColumns, CalibrationNull};
use super::matrix::observability_matrix;
use super::null_vectors::{normalized_residual, PaperVector};
use super::nullspace::{Equilibration, Nullspace, RANK_THRESHOLD};
use super::subspace::largest_principal_angle_sine;
use super::timeline::integration_error;
use super::{AnalysisConfig, ObservabilityError, Scenario};

/// Residual of a paper vector on each kind of rows (relative to `sigma_max` of the whole `M`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowResiduals {
    pub feature_rows: f64,
    /// `None` without global pose.
    pub global_pose_rows: Option<f64>,
}

/// The finite-difference route against the analytic one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RouteComparison {
    /// Nullity of the finite-difference Jacobian (same scaling and threshold).
    pub nullity: usize,
    pub gap: Option<f64>,
    /// Largest principal angle (rad) between the two nullspaces (`pi/2` when the nullities differ).
    pub largest_principal_angle: f64,
    /// Largest relative difference between a column of `M` and of the finite-difference Jacobian,
    /// `||m_j - j_j|| / ||m_j||` (columns that are zero up to round-off: relative to that floor),
    /// over all columns but `t_d`.
    pub largest_column_difference: f64,
    /// The same for the `t_d` column. The direct route takes the rate interpolated at the frame's
    /// IMU time and the integrated velocity; the derivative of the discrete integration with respect
    /// to its end time differs from them at third order in the IMU period (measured for `random`:
    /// 6.6e-8 at 600 Hz, 8.6e-9 at 1200 Hz), and not at all at constant rate.
    pub time_offset_column_difference: f64,
}

/// Largest differences between the integrated linearization point and the analytic trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntegrationError {
    pub position_m: f64,
    pub orientation_rad: f64,
}

/// The analysis of one motion and sensing case. The first fields are INTERFACE.md's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseReport {
    pub motion: Motion,
    pub global_pose: bool,
    /// Dimension of the numerical nullspace of `M`.
    pub nullity: usize,
    /// Smallest kept over largest discarded singular value: `None` (JSON `null`) when one side is
    /// empty; infinite (also written `null` in JSON) when the discarded values are exactly zero, which
    /// `largest_discarded` then shows.
    pub gap: Option<f64>,
    pub calibration_null_rank: BlockRanks,
    pub calibration_null_rank_imu_known: BlockRanks,
    /// `||M n|| / (sigma_max ||n||)` of each paper vector (largest over its span for `N_p`, `N_pt`).
    pub paper_vectors: BTreeMap<PaperVector, f64>,
    pub measurement: MeasurementKind,
    /// Columns of `M` (`22 + 3 * landmarks`) and rows.
    pub state_dim: usize,
    pub rows: usize,
    pub rank: usize,
    pub rank_threshold: f64,
    /// Smallest kept and largest discarded singular values over `sigma_max`.
    pub smallest_kept: Option<f64>,
    pub largest_discarded: Option<f64>,
    /// `min(kept / threshold, threshold / discarded)`.
    pub margin: f64,
    /// Isolated ranks, readable basis and block evidence (local and IMU-known).
    pub calibration_null: CalibrationNull,
    pub calibration_null_imu_known: CalibrationNull,
    pub imu_known_nullity: usize,
    pub imu_known_gap: Option<f64>,
    pub paper_vector_rows: BTreeMap<PaperVector, RowResiduals>,
    pub finite_difference: RouteComparison,
    pub integration_error: IntegrationError,
    /// The paper's claim for this case and how it fares.
    pub paper: ClaimCheck,
}

/// Analyses `motion` with `kind` measurements: the local case, then local + global pose.
pub fn analyze_motion(
    motion: Motion,
    kind: MeasurementKind,
    config: &AnalysisConfig,
) -> Result<[CaseReport; 2], ObservabilityError> {
    let scenario = Scenario::new(motion, kind, config)?;
    let (stacked, timeline) = observability_matrix(&scenario)?;
    let numerical = numerical_jacobian(&scenario)?;
    let (position_m, orientation_rad) = integration_error(&scenario, &timeline);
    let integration = IntegrationError {
        position_m,
        orientation_rad,
    };
    let camera_rows = stacked.camera_rows;
    let case = |global_pose: bool| -> Result<CaseReport, ObservabilityError> {
        let m = stacked.rows(global_pose);
        let fd = numerical.as_ref().subrows(0, m.nrows());
        analyze_case(&scenario, m, fd, camera_rows, global_pose, integration)
    };
    Ok([case(false)?, case(true)?])
}

fn analyze_case(
    scenario: &Scenario,
    m: MatRef<'_, f64>,
    fd: MatRef<'_, f64>,
    camera_rows: usize,
    global_pose: bool,
    integration_error: IntegrationError,
) -> Result<CaseReport, ObservabilityError> {
    let scaling = Equilibration::of(m);
    let scaled = scaling.apply(m);
    let null = Nullspace::of(scaled.as_ref())?;
    let sigma_max = null.sigma_max();

    let fd_null = Nullspace::of(scaling.apply(fd).as_ref())?;
    let angle = largest_principal_angle_sine(null.basis.as_ref(), fd_null.basis.as_ref())?.asin();
    let differences = column_differences(m, fd);
    let time_offset_column_difference = differences[index::TD];
    let largest_column_difference = differences
        .iter()
        .enumerate()
        .filter(|(j, _)| *j != index::TD)
        .map(|(_, d)| *d)
        .fold(0.0, f64::max);

    let mut paper_vectors = BTreeMap::new();
    let mut paper_vector_rows = BTreeMap::new();
    let mut global = Mat::<f64>::zeros(scenario.state_dim(), 0);
    for v in PaperVector::ALL {
        let n = v.build(scenario);
        let residual =
            |rows: MatRef<'_, f64>| normalized_residual(rows, &scaling, sigma_max, n.as_ref());
        paper_vectors.insert(v, residual(scaled.as_ref())?);
        let pose_rows = scaled.nrows() - camera_rows;
        paper_vector_rows.insert(
            v,
            RowResiduals {
                feature_rows: residual(scaled.as_ref().subrows(0, camera_rows))?,
                global_pose_rows: if global_pose {
                    Some(residual(scaled.as_ref().subrows(camera_rows, pose_rows))?)
                } else {
                    None
                },
            },
        );
        if matches!(v, PaperVector::Ng | PaperVector::Np) {
            let y = scaling.to_scaled(n.as_ref());
            global = concat_columns(global.as_ref(), y.as_ref());
        }
    }

    let columns = CalibrationColumns {
        rotation: index::THETA_C,
        translation: index::P_CI,
        time_offset: index::TD,
        imu: Some(index::THETA),
        landmarks: index::BASE_DIM,
    };
    let calibration = calibration_null(null.basis.as_ref(), global.as_ref(), columns, &scaling)?;
    let paper = check(scenario.motion, global_pose, &calibration, &paper_vectors);

    // IMU trajectory known: drop the IMU columns.
    let known = m.subcols(index::IMU_DIM, m.ncols() - index::IMU_DIM);
    let known_scaling = Equilibration::of(known);
    let known_null = Nullspace::of(known_scaling.apply(known).as_ref())?;
    let shift = |o: usize| o - index::IMU_DIM;
    let known_columns = CalibrationColumns {
        rotation: shift(index::THETA_C),
        translation: shift(index::P_CI),
        time_offset: shift(index::TD),
        imu: None,
        landmarks: shift(index::BASE_DIM),
    };
    let none = Mat::<f64>::zeros(known.ncols(), 0);
    let calibration_known = calibration_null(
        known_null.basis.as_ref(),
        none.as_ref(),
        known_columns,
        &known_scaling,
    )?;

    Ok(CaseReport {
        motion: scenario.motion,
        global_pose,
        nullity: null.nullity(),
        gap: null.gap(),
        calibration_null_rank: calibration.ranks,
        calibration_null_rank_imu_known: calibration_known.ranks,
        paper_vectors,
        measurement: scenario.kind,
        state_dim: scenario.state_dim(),
        rows: m.nrows(),
        rank: null.rank,
        rank_threshold: RANK_THRESHOLD,
        smallest_kept: null.smallest_kept(),
        largest_discarded: null.largest_discarded(),
        margin: null.margin(),
        calibration_null: calibration,
        calibration_null_imu_known: calibration_known,
        imu_known_nullity: known_null.nullity(),
        imu_known_gap: known_null.gap(),
        paper_vector_rows,
        finite_difference: RouteComparison {
            nullity: fd_null.nullity(),
            gap: fd_null.gap(),
            largest_principal_angle: angle,
            largest_column_difference,
            time_offset_column_difference,
        },
        integration_error,
        paper,
    })
}

/// Relative column differences, each over `max(||a_j||, FD_FLOOR * max_k ||a_k||)`.
///
/// The floor is the round-off of the central differences, not [`ZERO_COLUMN`]: a column that is
/// exactly zero analytically (the `t_d` column of a static IMU) comes out of the differences at
/// round-off, about `eps |z| / h` for step `h`, which over the smallest step (1/50 of the IMU period)
/// is near 1e-12 of the largest column; relative to a 1e-12 floor that reads as a disagreement.
fn column_differences(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Vec<f64> {
    const FD_FLOOR: f64 = 1e-9;
    let norms: Vec<f64> = (0..a.ncols()).map(|j| a.col(j).norm_l2()).collect();
    let floor = FD_FLOOR * norms.iter().copied().fold(0.0, f64::max);
    (0..a.ncols())
        .map(|j| (b.col(j) - a.col(j)).norm_l2() / norms[j].max(floor).max(f64::MIN_POSITIVE))
        .collect()
}

/// `[a b]`.
fn concat_columns(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols() + b.ncols(), |i, j| {
        if j < a.ncols() {
            a[(i, j)]
        } else {
            b[(i, j - a.ncols())]
        }
    })
}
