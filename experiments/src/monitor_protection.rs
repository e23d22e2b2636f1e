//! Protection on the chained scenario (issue #8, second Show point): per seed, both estimators run
//! over the chained sequence with the information detector on (`[monitor] detect`), protection
//! off and on, and every degenerate segment records the calibration error at its start and end.
//!
//! Per (segment, block) cell, the block's error is the norm `|e_b|` (rotation deg, translation m,
//! `|t_d|` s) of the estimate of the first sample at or after the segment's start and of the last
//! sample at or before its end (transitions excluded); the *flagged* cell is `|u^T e|` along the
//! run's most weakly informed flagged direction `u` of the segment (smallest
//! `information / prior_information` among its flags; no cell when nothing was flagged). A cell
//! meets the target when `end <= 1.1 start` ([`TOLERANCE`], the 10%).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use vicalib_filter::{run_msckf_with_flags, MsckfConfig};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, SampleError};
use vicalib_shared::monitor::information::{
    CalibrationBlock, InformationFlag, InformationMonitorConfig,
};
use vicalib_shared::trajectory::{ChainedTrajectory, Motion};
use vicalib_smoother::{run_smoother_detailed, SmootherConfig};

use crate::monitor::{is_degenerate, simulate_seed, MonitorScenario};
use crate::plots::{line_plot, Line};

/// A cell meets the target when `end <= TOLERANCE * start`.
pub const TOLERANCE: f64 = 1.1;

/// The estimators compared.
pub const ESTIMATORS: [&str; 2] = ["msckf", "smoother"];

/// Column names of the cells: the three blocks, then the flagged direction.
pub const CELLS: [&str; 4] = ["rotation", "translation", "time offset", "flagged"];

/// Errors at a degenerate segment's start and end in one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentRecord {
    pub seed: u64,
    pub estimator: String,
    pub protect: bool,
    /// The segment's class.
    pub class: String,
    pub start_t: f64,
    pub end_t: f64,
    /// `[rotation deg, translation m, |t_d| s, along the flagged direction (unit of its block)]`;
    /// the last is `None` when nothing was flagged in the segment.
    pub start: [Option<f64>; 4],
    pub end: [Option<f64>; 4],
    /// The block of the flagged direction.
    pub flagged_block: Option<String>,
}

/// One run: its calibration error over time and its degenerate segments.
#[derive(Clone, Debug, PartialEq)]
pub struct ProtectionRun {
    /// `(t, [rotation deg, translation m, |t_d| s])` per estimate.
    pub errors: Vec<(f64, [f64; 3])>,
    pub segments: Vec<SegmentRecord>,
}

/// The block error vectors of a sample: rotation (deg), translation (m), time offset (s).
fn block_vectors(e: &SampleError) -> [Vec<f64>; 3] {
    let deg = e.calib_rotation.map(f64::to_degrees);
    let v = |x: nalgebra::Vector3<f64>| vec![x.x, x.y, x.z];
    [v(deg), v(e.calib_translation), vec![e.time_offset]]
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The record of one segment `[start_t, end_t]` from a run's sample errors and flags.
pub fn segment_record(
    (seed, estimator, protect): (u64, &str, bool),
    (class, start_t, end_t): (Motion, f64, f64),
    errors: &[SampleError],
    flags: &[InformationFlag],
) -> Option<SegmentRecord> {
    let first = errors.iter().find(|e| e.t >= start_t)?;
    let last = errors.iter().rev().find(|e| e.t <= end_t)?;
    let weakest = flags
        .iter()
        .filter(|f| f.t >= start_t && f.t <= end_t)
        .min_by(|a, b| {
            let r = |f: &InformationFlag| f.information / f.prior_information;
            r(a).total_cmp(&r(b))
        });
    let cells = |e: &SampleError| {
        let v = block_vectors(e);
        let along = weakest.map(|f| {
            let b = CalibrationBlock::ALL
                .iter()
                .position(|b| *b == f.block)
                .unwrap_or(0);
            v[b].iter()
                .zip(f.direction)
                .map(|(x, u)| x * u)
                .sum::<f64>()
                .abs()
        });
        [
            Some(norm(&v[0])),
            Some(norm(&v[1])),
            Some(norm(&v[2])),
            along,
        ]
    };
    Some(SegmentRecord {
        seed,
        estimator: estimator.to_string(),
        protect,
        class: class.name().to_string(),
        start_t,
        end_t,
        start: cells(first),
        end: cells(last),
        flagged_block: weakest.map(|f| f.block.name().to_string()),
    })
}

/// The information monitor of both runs: detection on, protection as asked, the reference the
/// dataset's own prior (`sensor.toml`, the simulator's default).
fn monitor(protect: bool) -> InformationMonitorConfig {
    InformationMonitorConfig {
        detect: true,
        protect,
        ..InformationMonitorConfig::default()
    }
}

/// Runs `estimator` on `data` and records its errors and degenerate segments.
pub fn run_protection(
    data: &Dataset,
    chain: &ChainedTrajectory,
    (seed, estimator, protect): (u64, &str, bool),
) -> Result<ProtectionRun, String> {
    let fail = |e: &dyn std::fmt::Display| format!("seed {seed}, {estimator}: {e}");
    let (history, flags) = match estimator {
        "msckf" => {
            let config = MsckfConfig {
                monitor: monitor(protect),
                ..MsckfConfig::default()
            };
            run_msckf_with_flags(data, &config, |_, _| {}).map_err(|e| fail(&e))?
        }
        _ => {
            let config = SmootherConfig {
                monitor: monitor(protect),
                ..SmootherConfig::default()
            };
            let run = run_smoother_detailed(data, &config).map_err(|e| fail(&e))?;
            (run.history, run.flags)
        }
    };
    let truth = data
        .sensor
        .calibration_truth
        .ok_or_else(|| fail(&"no calibration truth"))?;
    let initial = &data.sensor.calibration_initial.guess;
    let evaluation = evaluate(&history, &data.groundtruth, &truth, initial)
        .ok_or_else(|| fail(&"no estimate to evaluate"))?;
    let errors = evaluation
        .samples
        .iter()
        .map(|e| {
            let v = block_vectors(e);
            (e.t, [norm(&v[0]), norm(&v[1]), norm(&v[2])])
        })
        .collect();
    let segments = chain
        .segments()
        .into_iter()
        .filter(|(m, _, _)| is_degenerate(*m))
        .filter_map(|s| segment_record((seed, estimator, protect), s, &evaluation.samples, &flags))
        .collect();
    Ok(ProtectionRun { errors, segments })
}

/// Whether a cell meets the target; `None` without a value.
fn meets(start: Option<f64>, end: Option<f64>) -> Option<bool> {
    Some(end? <= TOLERANCE * start?)
}

/// `(met, cells)` per (estimator, protect) and column of [`CELLS`].
pub type Fractions = BTreeMap<(String, bool), [(usize, usize); 4]>;

/// Counts the cells meeting the target.
pub fn fractions(records: &[SegmentRecord]) -> Fractions {
    let mut out = Fractions::new();
    for r in records {
        let row = out.entry((r.estimator.clone(), r.protect)).or_default();
        for (k, cell) in row.iter_mut().enumerate() {
            if let Some(ok) = meets(r.start[k], r.end[k]) {
                cell.0 += usize::from(ok);
                cell.1 += 1;
            }
        }
    }
    out
}

/// The tables: the fraction of cells meeting the target; per class and cell the mean end/start
/// ratio over the seeds, without / with protection; the convergence of the first segment.
pub fn protection_markdown(records: &[SegmentRecord], converged: &[ConvergenceRow]) -> String {
    let mut md = format!(
        "Cells meeting `end <= {TOLERANCE} x start`, over the degenerate segments of every seed (met / cells):\n\n\
         | estimator | protection | rotation | translation | time offset | all blocks | flagged direction |\n|---|---|---|---|---|---|---|\n"
    );
    for ((estimator, protect), row) in fractions(records) {
        let cell = |(met, n): (usize, usize)| {
            if n == 0 {
                "-".to_string()
            } else {
                format!("{met}/{n} ({:.2})", met as f64 / n as f64)
            }
        };
        let all = (0..3).fold((0, 0), |(m, n), k| (m + row[k].0, n + row[k].1));
        let _ = writeln!(
            md,
            "| {estimator} | {} | {} | {} | {} | {} | {} |",
            if protect { "on" } else { "off" },
            cell(row[0]),
            cell(row[1]),
            cell(row[2]),
            cell(all),
            cell(row[3])
        );
    }
    md.push_str(
        "\nMean end/start ratio over the seeds, protection off / on (largest over the seeds in brackets):\n\n\
         | estimator | segment | rotation | translation | time offset | flagged direction | flagged block (on) |\n|---|---|---|---|---|---|---|\n",
    );
    // In chain order: by the segment's start in whole milliseconds.
    let mut groups: BTreeMap<(String, i64, String), Vec<&SegmentRecord>> = BTreeMap::new();
    for r in records {
        let start_ms = (r.start_t * 1e3).round() as i64;
        groups
            .entry((r.estimator.clone(), start_ms, r.class.clone()))
            .or_default()
            .push(r);
    }
    for ((estimator, _, class), rs) in groups {
        let _ = write!(md, "| {estimator} | {class} |");
        for k in 0..4 {
            let stat = |protect: bool| {
                let ratios: Vec<f64> = rs
                    .iter()
                    .filter(|r| r.protect == protect)
                    .filter_map(|r| Some(r.end[k]? / r.start[k]?))
                    .collect();
                if ratios.is_empty() {
                    "-".to_string()
                } else {
                    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
                    let max = ratios.iter().copied().fold(f64::MIN, f64::max);
                    format!("{mean:.2} [{max:.2}]")
                }
            };
            let _ = write!(md, " {} / {} |", stat(false), stat(true));
        }
        let mut blocks: BTreeMap<&str, usize> = BTreeMap::new();
        for r in rs.iter().filter(|r| r.protect) {
            *blocks
                .entry(r.flagged_block.as_deref().unwrap_or("none"))
                .or_default() += 1;
        }
        let blocks: Vec<String> = blocks.iter().map(|(b, n)| format!("{b} {n}")).collect();
        let _ = writeln!(md, " {} |", blocks.join(", "));
    }
    md.push_str(
        "\nConvergence during the first (random) segment, mean over the seeds: error at the first estimate and at the segment's end.\n\n\
         | estimator | rotation (deg) | translation (mm) | time offset (ms) |\n|---|---|---|---|\n",
    );
    for c in converged {
        let _ = writeln!(
            md,
            "| {} | {:.3} -> {:.3} | {:.2} -> {:.2} | {:.3} -> {:.3} |",
            c.estimator,
            c.first[0],
            c.end[0],
            c.first[1] * 1e3,
            c.end[1] * 1e3,
            c.first[2] * 1e3,
            c.end[2] * 1e3
        );
    }
    md
}

/// The mean error per block at an estimator's first estimate and at the end of the first segment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceRow {
    pub estimator: String,
    pub first: [f64; 3],
    pub end: [f64; 3],
}

/// [`ConvergenceRow`] of `runs` (protection off) whose first segment ends at `end_t`.
fn convergence(estimator: &str, runs: &[&ProtectionRun], end_t: f64) -> ConvergenceRow {
    let mut row = ConvergenceRow {
        estimator: estimator.to_string(),
        first: [0.0; 3],
        end: [0.0; 3],
    };
    let n = runs.len().max(1) as f64;
    for run in runs {
        let first = run.errors.first().map_or([f64::NAN; 3], |e| e.1);
        let end = run
            .errors
            .iter()
            .rev()
            .find(|e| e.0 <= end_t)
            .map_or([f64::NAN; 3], |e| e.1);
        for b in 0..3 {
            row.first[b] += first[b] / n;
            row.end[b] += end[b] / n;
        }
    }
    row
}

/// Runs both estimators with protection off and on for every seed (in parallel over the runs;
/// each run depends only on its seed) and writes `protection.json`, `protection.md` and
/// `monitor-protection-{estimator}.svg` (the first seed) into `out`; returns the markdown.
pub fn run_protection_experiment(
    scenario: &MonitorScenario,
    chain: &ChainedTrajectory,
    seeds: &[u64],
    out: &Path,
) -> Result<String, String> {
    let datasets = seeds
        .par_iter()
        .map(|&seed| simulate_seed(scenario, chain, seed))
        .collect::<Result<Vec<_>, _>>()?;
    let jobs: Vec<(usize, &str, bool)> = (0..seeds.len())
        .flat_map(|i| {
            ESTIMATORS
                .into_iter()
                .flat_map(move |e| [(i, e, false), (i, e, true)])
        })
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(i, e, p)| run_protection(&datasets[i], chain, (seeds[i], e, p)))
        .collect::<Result<Vec<_>, _>>()?;
    let records: Vec<SegmentRecord> = runs.iter().flat_map(|r| r.segments.clone()).collect();
    let first_end = chain.segments().first().map_or(0.0, |s| s.2);
    let mut converged = Vec::new();
    for estimator in ESTIMATORS {
        let of = |protect: bool| -> Vec<&ProtectionRun> {
            jobs.iter()
                .zip(&runs)
                .filter(|((_, e, p), _)| *e == estimator && *p == protect)
                .map(|(_, r)| r)
                .collect()
        };
        converged.push(convergence(estimator, &of(false), first_end));
        if let (Some(off), Some(on)) = (of(false).first(), of(true).first()) {
            let path = out.join(format!("monitor-protection-{estimator}.svg"));
            error_plot(&path, estimator, seeds[0], off, on)?;
        }
    }
    let json = serde_json::to_string_pretty(&records).map_err(|e| e.to_string())?;
    let write = |name: &str, bytes: &[u8]| {
        vicalib_shared::atomic::write_atomic(&out.join(name), bytes)
            .map_err(|e| format!("{}: {e}", out.join(name).display()))
    };
    write("protection.json", json.as_bytes())?;
    let md = protection_markdown(&records, &converged);
    write("protection.md", md.as_bytes())?;
    Ok(md)
}

/// Each block's error over its prior sigma over time, protection off (solid) and on (dashed).
fn error_plot(
    path: &Path,
    estimator: &str,
    seed: u64,
    off: &ProtectionRun,
    on: &ProtectionRun,
) -> Result<(), String> {
    let prior = vicalib_shared::sim::SimConfig::default().calibration_initial;
    let sigma = [
        prior.sigma_theta.to_degrees(),
        prior.sigma_p,
        prior.sigma_t_d,
    ];
    let mut lines = Vec::new();
    for (run, dashed, label) in [(off, false, "off"), (on, true, "on")] {
        for (b, name) in CELLS[..3].iter().enumerate() {
            lines.push(Line {
                name: format!("{name}, protection {label}"),
                points: run
                    .errors
                    .iter()
                    .map(|(t, e)| (*t, e[b] / sigma[b]))
                    .collect(),
                dashed,
            });
        }
    }
    line_plot(
        path,
        &format!("{estimator}: calibration error, chained scenario, seed {seed}"),
        "error / prior sigma",
        &lines,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(estimator: &str, protect: bool, start: [f64; 4], end: [f64; 4]) -> SegmentRecord {
        SegmentRecord {
            seed: 1,
            estimator: estimator.into(),
            protect,
            class: "straight-line".into(),
            start_t: 20.5,
            end_t: 30.5,
            start: start.map(Some),
            end: end.map(Some),
            flagged_block: Some("translation".into()),
        }
    }

    #[test]
    fn fractions_count_cells_within_ten_percent_and_skip_missing_directions() {
        let mut no_flag = record("msckf", true, [1.0; 4], [1.2, 1.0, 0.5, 9.0]);
        no_flag.start[3] = None;
        let records = [
            // 1.1 meets (boundary), 1.11 fails, 0.5 meets, 2.0 fails.
            record("msckf", true, [1.0, 2.0, 1.0, 1.0], [1.1, 2.22, 0.5, 2.0]),
            no_flag,
            record("smoother", false, [1.0; 4], [0.9; 4]),
        ];
        let f = fractions(&records);
        assert_eq!(
            f[&("msckf".to_string(), true)],
            [(1, 2), (1, 2), (2, 2), (0, 1)]
        );
        assert_eq!(f[&("smoother".to_string(), false)], [(1, 1); 4]);
        assert!(!f.contains_key(&("msckf".to_string(), false)));
        let md = protection_markdown(&records, &[]);
        assert!(
            md.contains(
                "| msckf | on | 1/2 (0.50) | 1/2 (0.50) | 2/2 (1.00) | 4/6 (0.67) | 0/1 (0.00) |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| msckf | straight-line | - / 1.15 [1.20] |"),
            "{md}"
        );
    }

    #[test]
    fn a_segment_record_takes_the_weakest_flag_and_the_samples_inside_the_segment() {
        let sample = |t: f64, p: f64| SampleError {
            t,
            orientation: Default::default(),
            position: Default::default(),
            calib_rotation: nalgebra::Vector3::new(0.01, 0.0, 0.0),
            calib_translation: nalgebra::Vector3::new(p, -p, 0.0),
            time_offset: -1e-3,
            nees: Default::default(),
        };
        let errors = [
            sample(0.9, 9.0),
            sample(1.0, 1.0),
            sample(2.0, 2.0),
            sample(2.1, 9.0),
        ];
        let flag = |t, block, direction, information| InformationFlag {
            t,
            block,
            direction,
            information,
            prior_information: 10.0,
        };
        let flags = [
            flag(1.5, CalibrationBlock::Translation, [0.0, 1.0, 0.0], 0.5),
            flag(1.6, CalibrationBlock::Rotation, [1.0, 0.0, 0.0], 0.8),
            flag(3.0, CalibrationBlock::TimeOffset, [1.0, 0.0, 0.0], 0.0),
        ];
        let r = segment_record(
            (4, "msckf", true),
            (Motion::OneAxisRotation, 1.0, 2.0),
            &errors,
            &flags,
        )
        .unwrap();
        let deg = 0.01f64.to_degrees();
        assert!((r.start[0].unwrap() - deg).abs() < 1e-12);
        assert!((r.start[1].unwrap() - 2f64.sqrt()).abs() < 1e-12);
        assert!((r.end[1].unwrap() - 2.0 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!((r.start[2], r.end[3]), (Some(1e-3), Some(2.0)));
        assert_eq!(r.flagged_block.as_deref(), Some("translation"));
        let none = segment_record(
            (4, "msckf", true),
            (Motion::StraightLine, 1.0, 2.0),
            &errors,
            &[],
        );
        assert_eq!(none.unwrap().start[3], None);
    }
}
