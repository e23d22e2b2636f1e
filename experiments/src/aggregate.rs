//! Monte-Carlo aggregation: per (motion, sensing, estimator) and calibration block, the final error
//! over seeds, convergence, average NEES, and the RMSE over time.

use crate::consistency::{block_consistency, null_summaries, NeesBlock, NullSummary};
use crate::job::Job;
use crate::result::{JobResult, RunMetrics, Series};
use crate::scenario::{EstimatorKind, Sensing};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use vicalib_shared::trajectory::Motion;

/// A block counts as converged when its mean final error is at most this fraction of its mean
/// initial error. Chosen before any run: with the paper's Table II initial errors (2.8 deg, 69 mm,
/// 20 ms) an observable block ends one to two orders of magnitude lower within 20-40 s, while an
/// unobservable direction keeps its initial error, which dominates the block's error norm.
pub const CONVERGED_FRACTION: f64 = 0.2;

pub use vicalib_shared::state::CalibrationBlock as Block;

/// The NEES block of the consistency table that holds a calibration block.
pub fn nees_block(block: Block) -> NeesBlock {
    match block {
        Block::Rotation => NeesBlock::CalibRotation,
        Block::Translation => NeesBlock::CalibTranslation,
        Block::TimeOffset => NeesBlock::TimeOffset,
    }
}

/// A run's mean NEES of a calibration block.
fn block_nees(block: Block, m: &RunMetrics) -> Option<f64> {
    match block {
        Block::Rotation => m.mean_nees.calib_rotation,
        Block::Translation => m.mean_nees.calib_translation,
        Block::TimeOffset => m.mean_nees.time_offset,
    }
}

/// One (motion, sensing, estimator) cell of a study.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Cell {
    pub motion: Motion,
    pub sensing: Sensing,
    pub estimator: EstimatorKind,
}

impl Cell {
    pub fn of(job: &Job) -> Self {
        Self {
            motion: job.motion,
            sensing: job.sensing,
            estimator: job.estimator,
        }
    }
}

/// One row of `contrast.json` (INTERFACE.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContrastRow {
    pub motion: Motion,
    pub global_pose: bool,
    pub estimator: EstimatorKind,
    pub block: Block,
    /// Mean over the successful seeds of the final error (deg, m or s).
    pub final_error: f64,
    pub initial_error: f64,
    pub converged: bool,
    /// From the observability analysis of this motion and sensing case.
    pub predicted_observable: bool,
    /// `converged == predicted_observable`.
    pub agrees: bool,
    /// Average over seeds of the time-averaged NEES of the block (3, 3 and 1 dof).
    pub anees: Option<f64>,
    /// Fraction of the update times at which the NEES averaged over seeds lies inside its 95%
    /// band ([`crate::consistency`]).
    pub anees_in_band: Option<f64>,
    /// Information gained along each null vector of the cell (the same in its three block rows).
    pub null_information: Vec<NullSummary>,
    /// Successful runs aggregated.
    pub runs: usize,
    /// Runs that failed (the estimator stopped with an error).
    pub failed: usize,
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Groups job records by cell, in cell order.
pub fn by_cell(results: &[JobResult]) -> BTreeMap<Cell, Vec<&JobResult>> {
    let mut cells: BTreeMap<Cell, Vec<&JobResult>> = BTreeMap::new();
    for r in results {
        cells.entry(Cell::of(&r.job)).or_default().push(r);
    }
    cells
}

/// The contrast rows of a study; `predicted` gives, per (motion, global pose), whether each block
/// `[rotation, translation, time_offset]` is observable.
pub fn contrast(
    results: &[JobResult],
    predicted: &dyn Fn(Motion, bool) -> [bool; 3],
) -> Vec<ContrastRow> {
    let mut rows = Vec::new();
    for (cell, records) in by_cell(results) {
        let ok: Vec<&RunMetrics> = records
            .iter()
            .filter_map(|r| r.outcome.as_ref().ok())
            .collect();
        let failed = records.len() - ok.len();
        let global = cell.sensing.global_pose();
        let prediction = predicted(cell.motion, global);
        let null_information = null_summaries(&records);
        for block in Block::ALL {
            let final_error = mean(ok.iter().map(|m| m.final_error.of(block))).unwrap_or(f64::NAN);
            let initial_error =
                mean(ok.iter().map(|m| m.initial_error.of(block))).unwrap_or(f64::NAN);
            let converged = !ok.is_empty() && final_error <= CONVERGED_FRACTION * initial_error;
            let predicted_observable = prediction[block.position()];
            rows.push(ContrastRow {
                motion: cell.motion,
                global_pose: global,
                estimator: cell.estimator,
                block,
                final_error,
                initial_error,
                converged,
                predicted_observable,
                agrees: converged == predicted_observable,
                anees: mean(ok.iter().filter_map(|m| block_nees(block, m))),
                anees_in_band: block_consistency(&records, nees_block(block)).in_band,
                null_information: null_information.clone(),
                runs: ok.len(),
                failed,
            });
        }
    }
    rows
}

/// RMSE over seeds at each update index: `sqrt(mean_k e_k(t)^2)`, over the common length of the
/// successful runs; `pick` extracts the error series from a run.
pub fn rmse_over_time(
    records: &[&JobResult],
    pick: &dyn Fn(&Series) -> Vec<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let runs: Vec<&Series> = records
        .iter()
        .filter_map(|r| r.outcome.as_ref().ok())
        .map(|m| &m.series)
        .collect();
    let Some(len) = runs.iter().map(|s| s.t.len()).min() else {
        return (Vec::new(), Vec::new());
    };
    let picked: Vec<Vec<f64>> = runs.iter().map(|s| pick(s)).collect();
    let t = runs[0].t[..len].to_vec();
    let rmse = (0..len)
        .map(|i| (picked.iter().map(|p| p[i] * p[i]).sum::<f64>() / picked.len() as f64).sqrt())
        .collect();
    (t, rmse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::result::Series;
    use vicalib_shared::estimate::{FinalCalibrationError, MeanNees};

    fn error(rotation_deg: f64, translation: f64, t_d: f64) -> FinalCalibrationError {
        FinalCalibrationError {
            rotation_deg,
            translation_m: [translation, 0.0, 0.0],
            translation_norm_m: translation,
            time_offset_s: t_d,
        }
    }

    fn record(seed: u64, final_error: FinalCalibrationError, nees: f64) -> JobResult {
        JobResult {
            job: Job {
                motion: Motion::CircularPlanar,
                sensing: Sensing::Local,
                estimator: EstimatorKind::Msckf,
                seed,
            },
            wall_time_s: 0.0,
            outcome: Ok(RunMetrics {
                initial_error: error(2.0, 0.05, 0.02),
                final_error,
                position_rmse_m: 0.0,
                orientation_rmse_deg: 0.0,
                mean_nees: MeanNees {
                    calib_rotation: Some(nees),
                    ..MeanNees::default()
                },
                series: Series::default(),
                null_information: Vec::new(),
            }),
        }
    }

    #[test]
    fn convergence_is_the_mean_final_error_against_a_fraction_of_the_initial_one() {
        // Rotation converges (mean 0.3 deg <= 0.2 * 2 deg); translation does not (mean 0.04 m);
        // the time offset's error is signed: its mean absolute value (0.0045 s) is above 0.004 s.
        let results = vec![
            record(1, error(0.2, 0.03, -0.004), 2.0),
            record(2, error(0.4, 0.05, 0.005), 4.0),
            JobResult {
                outcome: Err("diverged".into()),
                ..record(3, error(0.0, 0.0, 0.0), 0.0)
            },
        ];
        let predicted = |_: Motion, _: bool| [false, false, true];
        let rows = contrast(&results, &predicted);
        assert_eq!(rows.len(), 3);
        let [r, p, t] = [&rows[0], &rows[1], &rows[2]];
        assert_eq!(
            (r.block, p.block, t.block),
            (Block::Rotation, Block::Translation, Block::TimeOffset)
        );
        assert!((r.final_error - 0.3).abs() < 1e-12 && r.converged && !r.agrees);
        assert_eq!(r.anees, Some(3.0));
        assert!(!p.converged && p.agrees);
        assert!((t.final_error - 0.0045).abs() < 1e-12 && !t.converged && !t.agrees);
        assert!(rows.iter().all(|row| row.runs == 2 && row.failed == 1));
    }
}
