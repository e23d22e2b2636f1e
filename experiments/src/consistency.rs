//! Consistency over seeds: the average NEES over time with its 95% band, and the information gained
//! along the paper's null vectors, per (motion, sensing, estimator).
//!
//! **ANEES over time.** The runs of a cell update at slightly different times (the filter's at
//! `stamp - t_d_hat`), so they are put on a common grid: the update times of the run with the fewest
//! updates inside the span all runs cover, each run holding its latest estimate at or before a grid
//! time (the estimate in force then). At each grid time the ANEES of a `d`-dof block is the mean of
//! the `N` runs' NEES; for a consistent estimator `N * ANEES` is chi-squared with `d N` degrees of
//! freedom, so its two-sided 95% band is `[chi2(0.025, d N), chi2(0.975, d N)] / N` (the quantiles of
//! `vicalib_filter::chi2`, tested against tables). A grid time where some run has no NEES (a block
//! held fixed) is left out.
//!
//! **Null-vector information.** Per vector the mean and sample standard deviation over seeds of the
//! gain of `vicalib_shared::estimate::null_information` (at most 0 for a consistent estimator).

use crate::aggregate::{by_cell, Cell};
use crate::result::{JobResult, Series};
use crate::scenario::EstimatorKind;
use serde::{Deserialize, Serialize};
use vicalib_filter::chi2::chi2_quantile;
use vicalib_shared::estimate::Nees;
use vicalib_shared::observability::PaperVector;
use vicalib_shared::trajectory::Motion;

/// A NEES block of the consistency table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NeesBlock {
    Orientation,
    Position,
    CalibRotation,
    CalibTranslation,
    TimeOffset,
}

impl NeesBlock {
    pub const ALL: [NeesBlock; 5] = [
        NeesBlock::Orientation,
        NeesBlock::Position,
        NeesBlock::CalibRotation,
        NeesBlock::CalibTranslation,
        NeesBlock::TimeOffset,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Orientation => "orientation",
            Self::Position => "position",
            Self::CalibRotation => "calib_rotation",
            Self::CalibTranslation => "calib_translation",
            Self::TimeOffset => "time_offset",
        }
    }

    /// Degrees of freedom of the block.
    pub fn dof(self) -> usize {
        match self {
            Self::TimeOffset => 1,
            _ => 3,
        }
    }

    pub fn pick(self, n: &Nees) -> Option<f64> {
        match self {
            Self::Orientation => n.orientation,
            Self::Position => n.position,
            Self::CalibRotation => n.calib_rotation,
            Self::CalibTranslation => n.calib_translation,
            Self::TimeOffset => n.time_offset,
        }
    }
}

/// The two-sided 95% band of the average of `runs` NEES values of `dof` degrees of freedom.
pub fn anees_band(dof: usize, runs: usize) -> (f64, f64) {
    let k = dof * runs.max(1);
    let n = runs.max(1) as f64;
    (chi2_quantile(0.025, k) / n, chi2_quantile(0.975, k) / n)
}

/// The ANEES of one block over the common grid of a cell's runs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AneesSeries {
    pub t: Vec<f64>,
    pub anees: Vec<f64>,
    /// Runs averaged.
    pub runs: usize,
}

/// The value of `values` (paired with the sorted times `t`) in force at `tau`: the latest at or
/// before it.
fn held(t: &[f64], values: &[Option<f64>], tau: f64) -> Option<f64> {
    let k = t.partition_point(|&x| x <= tau);
    k.checked_sub(1).and_then(|i| values[i])
}

/// The ANEES of `block` over the successful runs among `records` (module docs).
pub fn anees_over_time(records: &[&JobResult], block: NeesBlock) -> AneesSeries {
    let runs: Vec<&Series> = records
        .iter()
        .filter_map(|r| r.outcome.as_ref().ok())
        .map(|m| &m.series)
        .filter(|s| !s.t.is_empty())
        .collect();
    if runs.is_empty() {
        return AneesSeries::default();
    }
    let start = runs.iter().map(|s| s.t[0]).fold(f64::MIN, f64::max);
    let end = runs
        .iter()
        .map(|s| s.t[s.t.len() - 1])
        .fold(f64::MAX, f64::min);
    let in_span = |s: &Series| s.t.iter().filter(|&&t| t >= start && t <= end).count();
    let Some(grid) = runs.iter().min_by_key(|s| in_span(s)) else {
        return AneesSeries::default();
    };
    let values: Vec<Vec<Option<f64>>> = runs
        .iter()
        .map(|s| s.nees.iter().map(|n| block.pick(n)).collect())
        .collect();
    let mut out = AneesSeries {
        runs: runs.len(),
        ..AneesSeries::default()
    };
    for &tau in grid.t.iter().filter(|&&t| t >= start && t <= end) {
        let at: Option<Vec<f64>> = runs
            .iter()
            .zip(&values)
            .map(|(s, v)| held(&s.t, v, tau))
            .collect();
        if let Some(at) = at {
            out.t.push(tau);
            out.anees.push(at.iter().sum::<f64>() / at.len() as f64);
        }
    }
    out
}

/// One NEES block of a cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockConsistency {
    pub block: NeesBlock,
    pub dof: usize,
    /// 95% band of the ANEES for this cell's number of runs.
    pub band: [f64; 2],
    /// Mean of the ANEES over the grid times.
    pub anees_mean: Option<f64>,
    /// Fraction of the grid times at which the ANEES lies inside the band.
    pub in_band: Option<f64>,
}

/// Mean and spread over seeds of the gain along one null vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NullSummary {
    pub vector: PaperVector,
    pub mean_gain: f64,
    /// Sample standard deviation over seeds; `None` for a single run.
    pub std_gain: Option<f64>,
    /// Runs with a defined gain.
    pub runs: usize,
}

/// One row of `consistency.json`: a (motion, sensing, estimator) cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConsistencyRow {
    pub motion: Motion,
    pub global_pose: bool,
    pub estimator: EstimatorKind,
    /// Successful runs.
    pub runs: usize,
    pub blocks: Vec<BlockConsistency>,
    pub null_information: Vec<NullSummary>,
}

/// The block's consistency over `records`.
pub fn block_consistency(records: &[&JobResult], block: NeesBlock) -> BlockConsistency {
    let series = anees_over_time(records, block);
    let band = anees_band(block.dof(), series.runs);
    let steps = series.anees.len();
    let defined = steps > 0;
    let inside = series
        .anees
        .iter()
        .filter(|a| (band.0..=band.1).contains(*a))
        .count();
    BlockConsistency {
        block,
        dof: block.dof(),
        band: [band.0, band.1],
        anees_mean: defined.then(|| series.anees.iter().sum::<f64>() / steps as f64),
        in_band: defined.then(|| inside as f64 / steps as f64),
    }
}

/// The null-vector summaries over `records`, in the order the runs report the vectors.
pub fn null_summaries(records: &[&JobResult]) -> Vec<NullSummary> {
    let ok: Vec<_> = records
        .iter()
        .filter_map(|r| r.outcome.as_ref().ok())
        .collect();
    let mut vectors: Vec<PaperVector> = Vec::new();
    for m in &ok {
        for g in &m.null_information {
            if !vectors.contains(&g.vector) {
                vectors.push(g.vector);
            }
        }
    }
    vectors
        .into_iter()
        .filter_map(|vector| {
            let gains: Vec<f64> = ok
                .iter()
                .flat_map(|m| m.null_information.iter())
                .filter(|g| g.vector == vector)
                .filter_map(|g| g.gain)
                .collect();
            let n = gains.len();
            let mean = gains.iter().sum::<f64>() / n.max(1) as f64;
            let std = (n > 1).then(|| {
                (gains.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
            });
            (n > 0).then_some(NullSummary {
                vector,
                mean_gain: mean,
                std_gain: std,
                runs: n,
            })
        })
        .collect()
}

/// The consistency rows of a study, in cell order.
pub fn consistency(results: &[JobResult]) -> Vec<ConsistencyRow> {
    by_cell(results)
        .into_iter()
        .map(|(cell, records): (Cell, Vec<&JobResult>)| ConsistencyRow {
            motion: cell.motion,
            global_pose: cell.sensing.global_pose(),
            estimator: cell.estimator,
            runs: records.iter().filter(|r| r.outcome.is_ok()).count(),
            blocks: NeesBlock::ALL
                .iter()
                .map(|&b| block_consistency(&records, b))
                .collect(),
            null_information: null_summaries(&records),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::Job;
    use crate::result::RunMetrics;
    use crate::scenario::Sensing;
    use vicalib_shared::estimate::null_information::NullGain;
    use vicalib_shared::estimate::{FinalCalibrationError, MeanNees};

    fn record(seed: u64, t: &[f64], nees: &[f64], gains: &[(PaperVector, f64)]) -> JobResult {
        let zero = FinalCalibrationError {
            rotation_deg: 0.0,
            translation_m: [0.0; 3],
            translation_norm_m: 0.0,
            time_offset_s: 0.0,
        };
        JobResult {
            job: Job {
                motion: Motion::Random,
                sensing: Sensing::Local,
                estimator: EstimatorKind::Smoother,
                seed,
            },
            wall_time_s: 0.0,
            outcome: Ok(RunMetrics {
                initial_error: zero,
                final_error: zero,
                position_rmse_m: 0.0,
                orientation_rmse_deg: 0.0,
                mean_nees: MeanNees::default(),
                series: Series {
                    t: t.to_vec(),
                    nees: nees
                        .iter()
                        .map(|&v| Nees {
                            time_offset: Some(v),
                            ..Nees::default()
                        })
                        .collect(),
                    ..Series::default()
                },
                null_information: gains
                    .iter()
                    .map(|&(vector, g)| NullGain {
                        vector,
                        gain: Some(g),
                    })
                    .collect(),
            }),
        }
    }

    #[test]
    fn the_band_is_the_chi_square_quantiles_of_the_summed_nees() {
        // R: qchisq(c(0.025, 0.975), 60) / 20 = 40.48175 / 20, 83.29767 / 20.
        let (lo, hi) = anees_band(3, 20);
        assert!((lo - 40.48175 / 20.0).abs() < 1e-5 && (hi - 83.29767 / 20.0).abs() < 1e-5);
        let (lo, hi) = anees_band(1, 1);
        assert!((lo - 0.000982).abs() < 1e-6 && (hi - 5.023886).abs() < 1e-5);
    }

    #[test]
    fn anees_is_averaged_on_a_common_grid_with_held_values() {
        // Run 1 updates at 0, 1, 2, 3; run 2 at 0.5, 1.5, 2.5. Both cover [0.5, 2.5], where run 1
        // has the fewer updates (1, 2): the grid. At 1 run 2 holds its value of t = 0.5, at 2 that
        // of t = 1.5.
        let a = record(1, &[0.0, 1.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0], &[]);
        let b = record(2, &[0.5, 1.5, 2.5], &[3.0, 100.0, 5.0], &[]);
        let records = vec![&a, &b];
        let s = anees_over_time(&records, NeesBlock::TimeOffset);
        assert_eq!(s.t, vec![1.0, 2.0]);
        assert_eq!(s.anees, vec![2.5, 51.5]);
        assert_eq!(s.runs, 2);
        let c = block_consistency(&records, NeesBlock::TimeOffset);
        // Band for 2 runs, 1 dof: qchisq(c(0.025, 0.975), 2) / 2 = [0.0253, 3.6889]: 51.5 is out.
        assert!((c.in_band.unwrap() - 0.5).abs() < 1e-12, "{c:?}");
        assert!((c.anees_mean.unwrap() - 27.0).abs() < 1e-12);
        // A block no run reports has no consistency figures.
        let none = block_consistency(&records, NeesBlock::Position);
        assert_eq!((none.anees_mean, none.in_band), (None, None));
    }

    #[test]
    fn null_gains_are_summarized_per_vector_over_seeds() {
        let a = record(
            1,
            &[0.0],
            &[1.0],
            &[(PaperVector::Ng, -0.5), (PaperVector::Np, 0.1)],
        );
        let b = record(
            2,
            &[0.0],
            &[1.0],
            &[(PaperVector::Ng, -0.3), (PaperVector::Np, 0.3)],
        );
        let rows = consistency(&[a, b]);
        assert_eq!(rows.len(), 1);
        let n = &rows[0].null_information;
        assert_eq!(n.len(), 2);
        assert_eq!(n[0].vector, PaperVector::Ng);
        assert!((n[0].mean_gain + 0.4).abs() < 1e-12);
        assert!((n[1].mean_gain - 0.2).abs() < 1e-12);
        assert!((n[1].std_gain.unwrap() - 0.02f64.sqrt()).abs() < 1e-12);
        assert_eq!(n[1].runs, 2);
    }
}
