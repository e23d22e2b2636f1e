//! Protection on the chained scenario (issue #8, second Show point): per seed, both estimators run
//! over the chained sequence with the information detector on (`[monitor] detect`) in four
//! configurations ([`PROTECTIONS`]): protection off, holding the information detector's flags
//! (`hold = "information"`), holding the directions of the estimator's own motion classifier
//! (`hold = "motion"`), and the same with the rewind over the classifier's latency
//! (`motion+rewind`: `rewind = true`, [`vicalib_shared::monitor::rewind`]); every degenerate
//! segment records the calibration error at its start and end.
//!
//! Per (segment, block): the error norm `|e_b|` (rotation deg, translation m, `|t_d|` s) at the
//! first sample at or after the segment's start and at the last at or before its end (transitions
//! excluded); the *held-direction* error `|U_b^T e_b|`, `U_b` the unit directions of the block the
//! segment's class cannot support ([`unsupported_directions`] with the chain's axis and the true
//! `R_CI`: the same `U_b` for every configuration), also at the first sample after the first
//! settled window (`start + window_s`, when the classifier has had a whole window of the segment)
//! and at the estimate *in force* at the start, the last at or before it (the calibration changes
//! only at updates, so that is the estimate the segment starts from; unless an estimate falls on
//! the start itself, the first one at or after it has already taken in the first update inside
//! the segment);
//! and for every block the change `|e_b(end) - e_b(start)|` over the block's RMS 1-sigma of the
//! estimator at the start. A cell meets the target when `end <= 1.1 start` ([`TOLERANCE`], the
//! issue's 10%).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use vicalib_filter::{run_msckf_with_flags, MsckfConfig};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, EstimateSample, SampleError};
use vicalib_shared::geometry::{Rot3, Vec3};
use vicalib_shared::monitor::information::{
    CalibrationBlock, FlagSource, Hold, InformationFlag, InformationMonitorConfig,
};
use vicalib_shared::monitor::{unsupported_directions, Classification, MotionMonitorConfig};
use vicalib_shared::trajectory::{ChainedTrajectory, Motion};
use vicalib_smoother::{run_smoother_detailed, SmootherConfig};

use crate::monitor::{is_degenerate, simulate_seed, MonitorScenario};
use crate::monitor_random_flags::{random_flags, random_flags_markdown, RandomFlags};
use crate::plots::{line_plot, Line};

/// A cell meets the target when `end <= TOLERANCE * start`.
pub const TOLERANCE: f64 = 1.1;

/// The estimators compared.
pub const ESTIMATORS: [&str; 2] = ["msckf", "smoother"];

/// The configurations: protection off, holding the information flags, holding the motion's, and
/// holding the motion's after rewinding along them.
pub const PROTECTIONS: [&str; 4] = ["off", "information", "motion", "motion+rewind"];

/// Column names of the blocks.
pub const BLOCKS: [&str; 3] = ["rotation", "translation", "time offset"];

/// Errors at a degenerate segment's start and end in one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentRecord {
    pub seed: u64,
    pub estimator: String,
    /// One of [`PROTECTIONS`].
    pub protection: String,
    /// The segment's index in its chain's plan (`ChainedTrajectory::plan`, from 0).
    pub segment: usize,
    /// The segment's class.
    pub class: String,
    pub start_t: f64,
    pub end_t: f64,
    /// `|e_b|` per block `[rotation deg, translation m, |t_d| s]`.
    pub start: [f64; 3],
    pub end: [f64; 3],
    /// `|U_b^T e_b|` along the class's unsupported directions of each block at the start, after
    /// the first settled window, and at the end; `None` for a block the class fully supports.
    pub held_start: [Option<f64>; 3],
    pub held_settled: [Option<f64>; 3],
    pub held_end: [Option<f64>; 3],
    /// `|U_b^T e_b|` at the estimate in force at the start: the last at or before it (module
    /// docs; `None` also without an estimate at or before the start, and in records written
    /// before the field existed).
    #[serde(default)]
    pub held_in_force: [Option<f64>; 3],
    /// The first time inside the segment the estimator's classifier held the segment's class
    /// (its first `motion-held` flag of that class; `None` without one, e.g. protection off).
    #[serde(default)]
    pub first_hold_t: Option<f64>,
    /// The time of the estimate the first rewind inside the segment went back to (its flags'
    /// `rewound_to`; `None` without a rewind).
    #[serde(default)]
    pub rewound_to_t: Option<f64>,
    /// `|e_b(end) - e_b(start)|` over the estimator's RMS 1-sigma of the block at the start.
    pub moved_sigmas: [f64; 3],
    /// The block of the information detector's weakest flag in the segment.
    pub flagged_block: Option<String>,
}

/// One run: its calibration error over time, its degenerate segments and its flags in the random
/// segments.
#[derive(Clone, Debug, PartialEq)]
pub struct ProtectionRun {
    /// `(t, [rotation deg, translation m, |t_d| s])` per estimate.
    pub errors: Vec<(f64, [f64; 3])>,
    pub segments: Vec<SegmentRecord>,
    pub random: RandomFlags,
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

/// The RMS 1-sigma of each block of a sample, in the units of [`block_vectors`].
fn block_sigmas(s: &EstimateSample) -> [f64; 3] {
    let sigma = s.calibration_sigma();
    CalibrationBlock::ALL.map(|b| {
        let r = b.range();
        let n = r.len() as f64;
        let rms = (r.map(|i| sigma[i] * sigma[i]).sum::<f64>() / n).sqrt();
        if b == CalibrationBlock::Rotation {
            rms.to_degrees()
        } else {
            rms
        }
    })
}

/// The unit directions of each block that `class` (about `axis` in {I}) cannot support, in the
/// block's frame with the true `r_ci`.
pub fn held_directions(
    class: Motion,
    axis: Vec3,
    global_pose: bool,
    r_ci: &Rot3,
) -> [Vec<Vec<f64>>; 3] {
    let class = Classification {
        motion: class,
        axis: Some(axis),
    };
    let dirs = unsupported_directions(&class, global_pose, r_ci);
    CalibrationBlock::ALL.map(|b| {
        dirs.iter()
            .filter(|d| d.block == b)
            .map(|d| d.direction.as_slice()[..b.range().len()].to_vec())
            .collect()
    })
}

/// `|U^T e|` for the unit directions `u` (orthonormal), `None` without any.
fn along(u: &[Vec<f64>], e: &[f64]) -> Option<f64> {
    (!u.is_empty()).then(|| {
        let dots: Vec<f64> = u
            .iter()
            .map(|d| d.iter().zip(e).map(|(a, b)| a * b).sum())
            .collect();
        norm(&dots)
    })
}

/// What a segment record is measured from: the run's sample errors, its estimates (for the
/// sigmas), its flags, the held directions of the segment's class and the classifier's window.
pub struct RunView<'a> {
    pub errors: &'a [SampleError],
    pub samples: &'a [EstimateSample],
    pub flags: &'a [InformationFlag],
    pub held: &'a [Vec<Vec<f64>>; 3],
    pub window_s: f64,
}

/// The record of one segment `[start_t, end_t]` of one run, the `segment`-th of its chain's plan.
pub fn segment_record(
    (seed, estimator, protection): (u64, &str, &str),
    (segment, class, start_t, end_t): (usize, Motion, f64, f64),
    run: &RunView<'_>,
) -> Option<SegmentRecord> {
    let at = |t: f64| run.errors.iter().find(|e| e.t >= t);
    let first = at(start_t)?;
    let settled = at(start_t + run.window_s)?;
    let at_or_before = |t: f64| run.errors.iter().rev().find(|e| e.t <= t);
    let last = at_or_before(end_t)?;
    let in_force = at_or_before(start_t).map(block_vectors);
    let sigma = run
        .samples
        .iter()
        .find(|s| s.t == first.t)
        .map_or([f64::NAN; 3], block_sigmas);
    let weakest = run
        .flags
        .iter()
        .filter(|f| f.source == FlagSource::Information && f.t >= start_t && f.t <= end_t)
        .min_by(|a, b| {
            let r = |f: &InformationFlag| f.information / f.prior_information;
            r(a).total_cmp(&r(b))
        });
    let (v0, v1, vs) = (
        block_vectors(first),
        block_vectors(last),
        block_vectors(settled),
    );
    let held = |v: &[Vec<f64>; 3]| [0, 1, 2].map(|b| along(&run.held[b], &v[b]));
    // The earliest flag of `source` inside the segment.
    let first = |source: FlagSource| {
        run.flags
            .iter()
            .filter(|f| f.source == source && f.t >= start_t && f.t <= end_t)
            .min_by(|a, b| a.t.total_cmp(&b.t))
    };
    let first_hold_t = first(FlagSource::Motion(class)).map(|f| f.t);
    let rewound_to_t = first(FlagSource::Rewound(class)).and_then(|f| f.rewound_to);
    let moved = [0, 1, 2].map(|b| {
        let d: Vec<f64> = v1[b].iter().zip(&v0[b]).map(|(a, c)| a - c).collect();
        norm(&d) / sigma[b]
    });
    Some(SegmentRecord {
        seed,
        estimator: estimator.to_string(),
        protection: protection.to_string(),
        segment,
        class: class.name().to_string(),
        start_t,
        end_t,
        start: [0, 1, 2].map(|b| norm(&v0[b])),
        end: [0, 1, 2].map(|b| norm(&v1[b])),
        held_start: held(&v0),
        held_settled: held(&vs),
        held_end: held(&v1),
        held_in_force: in_force.map_or([None; 3], |v| held(&v)),
        first_hold_t,
        rewound_to_t,
        moved_sigmas: moved,
        flagged_block: weakest.map(|f| f.block.name().to_string()),
    })
}

/// The monitor of a run: detection on, protection as `protection` says ([`PROTECTIONS`]), the
/// reference the dataset's own prior (`sensor.toml`, the simulator's default), the estimator's
/// classifier with the scenario's settings.
fn monitor(protection: &str, motion: MotionMonitorConfig) -> InformationMonitorConfig {
    InformationMonitorConfig {
        detect: true,
        protect: protection != "off",
        hold: if protection.starts_with("motion") {
            Hold::Motion
        } else {
            Hold::Information
        },
        rewind: protection == "motion+rewind",
        motion,
        ..InformationMonitorConfig::default()
    }
}

/// Runs `estimator` on `data` and records its errors and degenerate segments.
pub fn run_protection(
    data: &Dataset,
    (chain, scenario): (&ChainedTrajectory, &MonitorScenario),
    (seed, estimator, protection): (u64, &str, &str),
) -> Result<ProtectionRun, String> {
    let fail = |e: &dyn std::fmt::Display| format!("seed {seed}, {estimator}: {e}");
    let monitor = monitor(protection, scenario.monitor);
    let (history, flags) = match estimator {
        "msckf" => {
            let config = MsckfConfig {
                monitor,
                ..MsckfConfig::default()
            };
            run_msckf_with_flags(data, &config, |_, _| {}).map_err(|e| fail(&e))?
        }
        _ => {
            let config = SmootherConfig {
                monitor,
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
    let global_pose = data.sensor.global_pose.is_some();
    let times: Vec<f64> = history.samples.iter().map(|s| s.t).collect();
    let classifier = monitor.protect && monitor.hold.motion();
    let spans = chain.segments();
    let random = random_flags(
        (seed, estimator, protection),
        &spans,
        classifier,
        &times,
        &flags,
    );
    let segments = spans
        .into_iter()
        .zip(chain.plan())
        .enumerate()
        .filter(|(_, ((m, _, _), _))| is_degenerate(*m))
        .filter_map(|(k, (s, planned))| {
            let axis = Vec3::from(planned.parameters.axis).normalize();
            let held = held_directions(s.0, axis, global_pose, &truth.r_ci);
            let view = RunView {
                errors: &evaluation.samples,
                samples: &history.samples,
                flags: &flags,
                held: &held,
                window_s: scenario.monitor.window_s,
            };
            segment_record((seed, estimator, protection), (k, s.0, s.1, s.2), &view)
        })
        .collect();
    Ok(ProtectionRun {
        errors,
        segments,
        random,
    })
}

/// `(met, cells)` per (estimator, protection): the three blocks' norms, the held directions
/// from the start, from the first settled window, and from the estimate in force at the start.
pub type Fractions = BTreeMap<(String, String), [(usize, usize); 6]>;

/// Counts the cells meeting the target.
pub fn fractions(records: &[SegmentRecord]) -> Fractions {
    let mut out = Fractions::new();
    for r in records {
        let row = out
            .entry((r.estimator.clone(), r.protection.clone()))
            .or_default();
        let mut count = |k: usize, start: f64, end: f64| {
            row[k].0 += usize::from(end <= TOLERANCE * start);
            row[k].1 += 1;
        };
        for b in 0..3 {
            count(b, r.start[b], r.end[b]);
            if let (Some(s), Some(m), Some(e)) = (r.held_start[b], r.held_settled[b], r.held_end[b])
            {
                count(3, s, e);
                count(4, m, e);
            }
            if let (Some(f), Some(e)) = (r.held_in_force[b], r.held_end[b]) {
                count(5, f, e);
            }
        }
    }
    out
}

/// `met/n (fraction)`, `-` without cells.
pub(crate) fn cell((met, n): (usize, usize)) -> String {
    if n == 0 {
        "-".to_string()
    } else {
        format!("{met}/{n} ({:.2})", met as f64 / n as f64)
    }
}

/// `mean [largest]` of `values`, `-` without any.
fn mean_max(values: &[f64]) -> String {
    if values.is_empty() {
        return "-".to_string();
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let max = values.iter().copied().fold(f64::MIN, f64::max);
    format!("{mean:.2} [{max:.2}]")
}

/// The records per (estimator, segment index in the chain's plan, class): the `k`-th planned
/// segment of every run (each seed has its own chain, its segments at their own times, in the
/// same order), keyed on the plan's index so that a segment without a record (no estimate inside
/// it) leaves the later ones in their rows.
fn by_segment(records: &[SegmentRecord]) -> BTreeMap<(String, usize, String), Vec<&SegmentRecord>> {
    let mut groups: BTreeMap<(String, usize, String), Vec<&SegmentRecord>> = BTreeMap::new();
    for r in records {
        let key = (r.estimator.clone(), r.segment, r.class.clone());
        groups.entry(key).or_default().push(r);
    }
    groups
}

/// `f` of the records of one configuration.
fn of(
    rs: &[&SegmentRecord],
    protection: &str,
    f: impl Fn(&SegmentRecord) -> Option<f64>,
) -> Vec<f64> {
    rs.iter()
        .filter(|r| r.protection == protection)
        .filter_map(|r| f(r))
        .collect()
}

/// Per segment and block, the held-direction cells meeting the target in each configuration:
/// from the start and from the estimate in force at it, over the seeds.
fn held_met_by_segment(records: &[SegmentRecord]) -> String {
    let mut md = format!(
        "\nHeld-direction cells meeting `end <= {TOLERANCE} x` the reference per segment, over the seeds: \
         from the segment's start, from the estimate in force at it (met / cells each):\n\n\
         | estimator | segment | block | off | information | motion | motion+rewind |\n|---|---|---|---|---|---|---|\n"
    );
    for ((estimator, _, class), rs) in &by_segment(records) {
        for (b, block) in BLOCKS.iter().enumerate() {
            let met = |protection: &str| {
                let (mut start, mut in_force) = ((0, 0), (0, 0));
                for r in rs.iter().filter(|r| r.protection == protection) {
                    let Some(end) = r.held_end[b] else { continue };
                    for (reference, count) in [
                        (r.held_start[b], &mut start),
                        (r.held_in_force[b], &mut in_force),
                    ] {
                        if let Some(reference) = reference {
                            count.0 += usize::from(end <= TOLERANCE * reference);
                            count.1 += 1;
                        }
                    }
                }
                (start, in_force)
            };
            let counts = PROTECTIONS.map(met);
            if counts
                .iter()
                .all(|(start, in_force)| start.1 == 0 && in_force.1 == 0)
            {
                continue;
            }
            let cells = counts.map(|counts| match counts {
                ((_, 0), (_, 0)) => "-".to_string(),
                (start, in_force) => {
                    format!("{}/{}, {}/{}", start.0, start.1, in_force.0, in_force.1)
                }
            });
            let _ = writeln!(
                md,
                "| {estimator} | {class} | {block} | {} |",
                cells.join(" | ")
            );
        }
    }
    md
}

/// The held-direction cells `motion+rewind` misses from the segment's start, one row each, with
/// the same segment's errors along the same directions without protection (`off`): start, first
/// settled window and end, in the block's units (deg, m, s).
fn rewind_misses(records: &[SegmentRecord]) -> String {
    let mut md = format!(
        "\nHeld-direction cells `motion+rewind` misses from the segment's start or from the estimate in force at it \
         (`end > {TOLERANCE} x` the reference; the reading missed), `|U_b^T e_b|` at the estimate in force at the start, the segment's start, \
         its first settled window and its end, with and without (`off`) protection; \
         the first hold of the class after the segment's start and the estimate the rewind went back to, in s from the segment's start:\n\n\
         | estimator | seed | segment | block | missed | in force | start | settled, rewind | end, rewind | settled, off | end, off | first hold - start (s) | rewound to - start (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let off = |r: &SegmentRecord| {
        records.iter().find(|o| {
            o.protection == "off"
                && (o.seed, &o.estimator, o.segment) == (r.seed, &r.estimator, r.segment)
        })
    };
    for r in records.iter().filter(|r| r.protection == "motion+rewind") {
        for (b, block) in BLOCKS.iter().enumerate() {
            let (Some(start), Some(settled), Some(end)) =
                (r.held_start[b], r.held_settled[b], r.held_end[b])
            else {
                continue;
            };
            let misses_in_force = r.held_in_force[b].is_some_and(|f| end > TOLERANCE * f);
            let missed = match (end > TOLERANCE * start, misses_in_force) {
                (true, true) => "both",
                (true, false) => "start",
                (false, true) => "in force",
                (false, false) => continue,
            };
            let (off_settled, off_end) = off(r)
                .and_then(|o| Some((o.held_settled[b]?, o.held_end[b]?)))
                .map_or(("-".into(), "-".into()), |(a, e)| {
                    (format!("{a:.3e}"), format!("{e:.3e}"))
                });
            let in_force = r.held_in_force[b].map_or("-".into(), |v| format!("{v:.3e}"));
            let hold = r
                .first_hold_t
                .map_or("-".into(), |t| format!("{:.2}", t - r.start_t));
            let back = r
                .rewound_to_t
                .map_or("-".into(), |t| format!("{:.3}", t - r.start_t));
            let _ = writeln!(
                md,
                "| {} | {} | {} | {block} | {missed} | {in_force} | {start:.3e} | {settled:.3e} | {end:.3e} | {off_settled} | {off_end} | {hold} | {back} |",
                r.estimator, r.seed, r.class
            );
        }
    }
    md
}

/// Where the rewinds of `motion+rewind` went and what they left, per estimator: the time of the
/// estimate each segment's first rewind went back to, from the segment's start and from the first
/// hold's `t - W` (`window_s`); and the held cells meeting the target from the start or from the
/// estimate in force at the start, with the largest distance of the end from the nearer of the
/// two (`min(|end / start - 1|, |end / in force - 1|)`); and the segments whose first hold came
/// more than `W` after the start (at or after the first settled window's sample, the first
/// estimate at or after `start + W`), with how many of them end within 1% of the settled value in
/// every held block (when the hold falls on the settled sample itself, an estimator that records
/// that sample after the rewind, as the smoother does, ends there).
fn rewind_landing(records: &[SegmentRecord], window_s: f64) -> String {
    let mut md = String::from(
        "
Where `motion+rewind` went back to, per estimator: the estimate of each segment's first rewind, \
         in s from the segment's start and from the first hold's `t - W`; held cells meeting the target \
         from the start or from the estimate in force at the start, and the largest distance of the end \
         from the nearer of the two; the segments whose first hold came more than `W` after the start, and \
         how many of them end within 1% of the first settled window's value in every held block:\n\n\
         | estimator | rewinds | from the start (s) | before the start | from t - W (s) | at t - W (1 ms) | held, from the start or in force | end from the nearer | first hold after W | of those, end at settled (1%) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        format!("{lo:+.3} .. {hi:+.3}")
    };
    for estimator in ESTIMATORS {
        let rs: Vec<&SegmentRecord> = records
            .iter()
            .filter(|r| r.estimator == estimator && r.protection == "motion+rewind")
            .collect();
        let (mut back, mut from_w) = (Vec::new(), Vec::new());
        for r in &rs {
            if let Some(to) = r.rewound_to_t {
                back.push(to - r.start_t);
                if let Some(hold) = r.first_hold_t {
                    from_w.push(to - (hold - window_s));
                }
            }
        }
        let (mut met, mut cells, mut nearest) = (0, 0, 0.0f64);
        for r in &rs {
            for b in 0..3 {
                let (Some(start), Some(end)) = (r.held_start[b], r.held_end[b]) else {
                    continue;
                };
                let in_force = r.held_in_force[b];
                cells += 1;
                met += usize::from(
                    end <= TOLERANCE * start || in_force.is_some_and(|f| end <= TOLERANCE * f),
                );
                let off = |reference: f64| (end / reference - 1.0).abs();
                nearest = nearest.max(in_force.map_or(off(start), |f| off(start).min(off(f))));
            }
        }
        if back.is_empty() {
            continue;
        }
        let late: Vec<&&SegmentRecord> = rs
            .iter()
            .filter(|r| r.first_hold_t.is_some_and(|t| t - r.start_t > window_s))
            .collect();
        let at_settled = late
            .iter()
            .filter(|r| {
                (0..3).all(|b| match (r.held_settled[b], r.held_end[b]) {
                    (Some(settled), Some(end)) => (end / settled - 1.0).abs() <= 0.01,
                    _ => true,
                })
            })
            .count();
        let _ = writeln!(
            md,
            "| {estimator} | {} | {} | {} | {} | {} | {} | {:.1}% | {} | {at_settled} |",
            back.len(),
            range(&back),
            back.iter().filter(|&&b| b < 0.0).count(),
            if from_w.is_empty() {
                "-".into()
            } else {
                range(&from_w)
            },
            from_w.iter().filter(|&&d| d.abs() < 1e-3).count(),
            cell((met, cells)),
            100.0 * nearest,
            late.len()
        );
    }
    md
}

/// The tables (module docs): cells meeting the target; where the rewinds went; per segment and
/// held block the ratios of the held-direction error; per segment and observed block the ratios
/// and the change in sigmas; the information detector's flagged blocks; the convergence of the
/// first segment. `window_s` is the classifier's window.
pub fn protection_markdown(
    records: &[SegmentRecord],
    converged: &[ConvergenceRow],
    window_s: f64,
) -> String {
    let mut md = format!(
        "Cells meeting `end <= {TOLERANCE} x start`, over the degenerate segments of every seed (met / cells). \
         *Held directions*: `|U_b^T e_b|` along the class's unsupported directions, from the segment's start \
         (the first estimate at or after it), from its first settled window, and from the estimate in force at the start \
         (the last at or before it):\n\n\
         | estimator | protection | rotation | translation | time offset | all blocks | held directions | held, from settled | held, from in force |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for estimator in ESTIMATORS {
        for protection in PROTECTIONS {
            let key = (estimator.to_string(), protection.to_string());
            let Some(row) = fractions(records).get(&key).copied() else {
                continue;
            };
            let all = (0..3).fold((0, 0), |(m, n), k| (m + row[k].0, n + row[k].1));
            let _ = writeln!(
                md,
                "| {estimator} | {protection} | {} | {} | {} | {} | {} | {} | {} |",
                cell(row[0]),
                cell(row[1]),
                cell(row[2]),
                cell(all),
                cell(row[3]),
                cell(row[4]),
                cell(row[5])
            );
        }
    }
    md.push_str(&rewind_landing(records, window_s));
    md.push_str(&rewind_misses(records));
    md.push_str(&held_met_by_segment(records));
    md.push_str(
        "\nHeld-direction error `|U_b^T e_b|`, mean over the seeds [largest]: end / start, off / information / motion / motion+rewind; \
         end / settled (from the first settled window), off / motion / motion+rewind:\n\n\
         | estimator | segment | block | off | information | motion | motion+rewind | off, end / settled | motion, end / settled | motion+rewind, end / settled |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let groups = by_segment(records);
    for ((estimator, _, class), rs) in &groups {
        for (b, block) in BLOCKS.iter().enumerate() {
            let ratio = |r: &SegmentRecord| Some(r.held_end[b]? / r.held_start[b]?);
            if of(rs, "off", ratio).is_empty() {
                continue;
            }
            let settled = |r: &SegmentRecord| Some(r.held_end[b]? / r.held_settled[b]?);
            let _ = writeln!(
                md,
                "| {estimator} | {class} | {block} | {} | {} | {} | {} | {} | {} | {} |",
                mean_max(&of(rs, "off", ratio)),
                mean_max(&of(rs, "information", ratio)),
                mean_max(&of(rs, "motion", ratio)),
                mean_max(&of(rs, "motion+rewind", ratio)),
                mean_max(&of(rs, "off", settled)),
                mean_max(&of(rs, "motion", settled)),
                mean_max(&of(rs, "motion+rewind", settled))
            );
        }
    }
    for estimator in ESTIMATORS {
        for protection in ["motion", "motion+rewind"] {
            let drift = records
                .iter()
                .filter(|r| r.estimator == estimator && r.protection == protection)
                .flat_map(|r| {
                    (0..3).filter_map(|b| Some((r.held_end[b]? / r.held_settled[b]? - 1.0).abs()))
                })
                .fold(0.0, f64::max);
            let _ = writeln!(
                md,
                "\n{estimator}, {protection}: largest `|end / settled - 1|` of the held-direction error: {drift:.1e}."
            );
        }
    }
    md.push_str(
        "\nBlocks the class observes (no unsupported direction): `|e_b|` end / start, and the change `|e_b(end) - e_b(start)|` \
         over the estimator's RMS 1-sigma of the block at the start, mean over the seeds [largest]:\n\n\
         | estimator | segment | block | end / start, off | end / start, motion | end / start, motion+rewind | change / sigma, off | change / sigma, motion | change / sigma, motion+rewind |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for ((estimator, _, class), rs) in &groups {
        for (b, block) in BLOCKS.iter().enumerate() {
            if rs.iter().any(|r| r.held_start[b].is_some()) {
                continue;
            }
            let ratio = |r: &SegmentRecord| Some(r.end[b] / r.start[b]);
            let moved = |r: &SegmentRecord| Some(r.moved_sigmas[b]);
            let _ = writeln!(
                md,
                "| {estimator} | {class} | {block} | {} | {} | {} | {} | {} | {} |",
                mean_max(&of(rs, "off", ratio)),
                mean_max(&of(rs, "motion", ratio)),
                mean_max(&of(rs, "motion+rewind", ratio)),
                mean_max(&of(rs, "off", moved)),
                mean_max(&of(rs, "motion", moved)),
                mean_max(&of(rs, "motion+rewind", moved))
            );
        }
    }
    md.push_str(
        "\nThe information detector's weakest flag per segment (protection on its flags), seeds per block:\n\n\
         | estimator | segment | flagged block |\n|---|---|---|\n",
    );
    for ((estimator, _, class), rs) in &groups {
        let mut blocks: BTreeMap<&str, usize> = BTreeMap::new();
        for r in rs.iter().filter(|r| r.protection == "information") {
            *blocks
                .entry(r.flagged_block.as_deref().unwrap_or("none"))
                .or_default() += 1;
        }
        let blocks: Vec<String> = blocks.iter().map(|(b, n)| format!("{b} {n}")).collect();
        let _ = writeln!(md, "| {estimator} | {class} | {} |", blocks.join(", "));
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

/// [`ConvergenceRow`] of `runs` (protection off), each with the end time of its chain's first
/// segment.
fn convergence(estimator: &str, runs: &[(&ProtectionRun, f64)]) -> ConvergenceRow {
    let mut row = ConvergenceRow {
        estimator: estimator.to_string(),
        first: [0.0; 3],
        end: [0.0; 3],
    };
    let n = runs.len().max(1) as f64;
    for &(run, end_t) in runs {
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

/// Runs both estimators in every configuration for every seed, `chains[i]` the chain of
/// `seeds[i]` (in parallel over the runs; each run depends only on its seed) and writes `protection.json`,
/// `protection-random.json` (the flags in random segments, [`crate::monitor_random_flags`]), `protection.md` and
/// `monitor-protection-{estimator}.svg` (the first seed) into `out`; returns the markdown.
pub fn run_protection_experiment(
    scenario: &MonitorScenario,
    chains: &[ChainedTrajectory],
    seeds: &[u64],
    out: &Path,
) -> Result<String, String> {
    if chains.len() != seeds.len() {
        return Err(format!(
            "{} chains for {} seeds: one chain per seed expected",
            chains.len(),
            seeds.len()
        ));
    }
    let datasets = seeds
        .par_iter()
        .zip(chains)
        .map(|(&seed, chain)| simulate_seed(scenario, chain, seed))
        .collect::<Result<Vec<_>, _>>()?;
    let jobs: Vec<(usize, &str, &str)> = (0..seeds.len())
        .flat_map(|i| {
            ESTIMATORS
                .into_iter()
                .flat_map(move |e| PROTECTIONS.map(|p| (i, e, p)))
        })
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(i, e, p)| run_protection(&datasets[i], (&chains[i], scenario), (seeds[i], e, p)))
        .collect::<Result<Vec<_>, _>>()?;
    let records: Vec<SegmentRecord> = runs.iter().flat_map(|r| r.segments.clone()).collect();
    let mut converged = Vec::new();
    for estimator in ESTIMATORS {
        let of = |protection: &str| -> Vec<(&ProtectionRun, f64)> {
            jobs.iter()
                .zip(&runs)
                .filter(|((_, e, p), _)| *e == estimator && *p == protection)
                .map(|(&(i, _, _), r)| {
                    let first_end = chains[i].segments().first().map_or(0.0, |s| s.2);
                    (r, first_end)
                })
                .collect()
        };
        converged.push(convergence(estimator, &of("off")));
        if let (Some((off, _)), Some((on, _))) = (of("off").first(), of("motion").first()) {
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
    let random: Vec<RandomFlags> = runs.iter().map(|r| r.random.clone()).collect();
    let json = serde_json::to_string_pretty(&random).map_err(|e| e.to_string())?;
    write("protection-random.json", json.as_bytes())?;
    let mut md = protection_markdown(&records, &converged, scenario.monitor.window_s);
    let order: Vec<(&str, &str)> = ESTIMATORS
        .iter()
        .flat_map(|&e| PROTECTIONS.map(|p| (e, p)))
        .collect();
    md.push_str(&random_flags_markdown(&random, &order));
    write("protection.md", md.as_bytes())?;
    Ok(md)
}

/// Each block's error over its prior sigma over time, protection off (solid) and motion-driven
/// (dashed).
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
    for (run, dashed, label) in [(off, false, "off"), (on, true, "motion")] {
        for (b, name) in BLOCKS.iter().enumerate() {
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

    fn record(protection: &str, start: [f64; 3], end: [f64; 3]) -> SegmentRecord {
        SegmentRecord {
            seed: 1,
            estimator: "msckf".into(),
            protection: protection.into(),
            segment: 1,
            class: "one-axis-rotation".into(),
            start_t: 20.5,
            end_t: 30.5,
            start,
            end,
            held_start: [None, Some(start[1]), None],
            held_settled: [None, Some(2.0 * start[1]), None],
            held_end: [None, Some(end[1]), None],
            held_in_force: [None, Some(start[1]), None],
            first_hold_t: Some(21.9),
            rewound_to_t: Some(20.3),
            moved_sigmas: [0.5, 1.0, 2.0],
            flagged_block: None,
        }
    }

    #[test]
    fn fractions_count_cells_within_ten_percent_and_only_held_blocks_along_directions() {
        let records = [
            // 1.1 meets (boundary), 1.11 fails, 0.5 meets; held: 1.11 fails from the start, meets
            // from the settled window (2.0) and from the estimate in force at the start (2.1).
            SegmentRecord {
                held_in_force: [None, Some(2.1), None],
                ..record("motion", [1.0, 2.0, 1.0], [1.1, 2.22, 0.5])
            },
            record("off", [1.0; 3], [0.9; 3]),
            // Held: 1.0 from the start, 0.5 from the settled window.
            record("motion+rewind", [1.0, 2.0, 1.0], [1.0, 2.0, 0.9]),
        ];
        let f = fractions(&records);
        assert_eq!(
            f[&("msckf".to_string(), "motion+rewind".to_string())],
            [(1, 1); 6]
        );
        let motion = f[&("msckf".to_string(), "motion".to_string())];
        assert_eq!(motion, [(1, 1), (0, 1), (1, 1), (0, 1), (1, 1), (1, 1)]);
        assert_eq!(f[&("msckf".to_string(), "off".to_string())], [(1, 1); 6]);
        let md = protection_markdown(&records, &[], 1.5);
        assert!(
            md.contains("| msckf | motion | 1/1 (1.00) | 0/1 (0.00) | 1/1 (1.00) | 2/3 (0.67) | 0/1 (0.00) | 1/1 (1.00) | 1/1 (1.00) |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| msckf | one-axis-rotation | translation | 0.90 [0.90] | - | 1.11 [1.11] | 1.00 [1.00] | 0.45 [0.45] | 0.56 [0.56] | 0.50 [0.50] |"
            ),
            "{md}"
        );
        for (protection, drift) in [("motion", "4.4e-1"), ("motion+rewind", "5.0e-1")] {
            let line = format!("msckf, {protection}: largest `|end / settled - 1|` of the held-direction error: {drift}.");
            assert!(md.contains(&line), "{md}");
        }
        assert!(
            md.contains("| msckf | one-axis-rotation | rotation | 0.90 [0.90] | 1.10 [1.10] | 1.00 [1.00] | 0.50 [0.50] | 0.50 [0.50] | 0.50 [0.50] |"),
            "{md}"
        );
    }

    #[test]
    fn each_held_cell_the_rewind_misses_is_listed_and_counted_per_segment() {
        // Held translation: start 2.0, settled 4.0; the rewind ends at 2.3 (> 1.1 x 2.0, and
        // x 2.0 in force: both missed), off at 0.9.
        let records = [
            record("off", [1.0, 2.0, 1.0], [1.0, 0.9, 1.0]),
            record("motion+rewind", [1.0, 2.0, 1.0], [1.0, 2.3, 1.0]),
            // Seed 2 ends at 2.5 but was not run without protection: `-` for off; 2.4 in force
            // meets it. Seed 3 ends at 2.1, within 1.1 x 2.0 at the start but not of 1.5 in
            // force. Seed 4 ends at 2.1 against 2.0 at both: not listed.
            SegmentRecord {
                seed: 2,
                held_in_force: [None, Some(2.4), None],
                ..record("motion+rewind", [1.0, 2.0, 1.0], [1.0, 2.5, 1.0])
            },
            SegmentRecord {
                seed: 3,
                held_in_force: [None, Some(1.5), None],
                ..record("motion+rewind", [1.0, 2.0, 1.0], [1.0, 2.1, 1.0])
            },
            SegmentRecord {
                seed: 4,
                ..record("motion+rewind", [1.0, 2.0, 1.0], [1.0, 2.1, 1.0])
            },
        ];
        // Per segment: off meets both readings; the rewind meets the start on seeds 3 and 4 and
        // the estimate in force on seeds 2 and 4; no other configuration ran. A circle (the next
        // segment) run with `motion` only ends at 2.1 against 2.0 and in force 2.0: met both.
        let circle = SegmentRecord {
            segment: 2,
            class: "circular-planar".into(),
            ..record("motion", [1.0, 2.0, 1.0], [1.0, 2.1, 1.0])
        };
        let with_circle: Vec<SegmentRecord> = records.iter().cloned().chain([circle]).collect();
        assert_eq!(
            held_met_by_segment(&with_circle)
                .lines()
                .filter(|l| l.starts_with("| msckf"))
                .collect::<Vec<_>>(),
            [
                "| msckf | one-axis-rotation | translation | 1/1, 1/1 | - | - | 2/4, 2/4 |",
                "| msckf | circular-planar | translation | - | - | 1/1, 1/1 | - |"
            ]
        );
        let md = rewind_misses(&records);
        let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| msckf")).collect();
        assert_eq!(
            rows,
            [
                "| msckf | 1 | one-axis-rotation | translation | both | 2.000e0 | 2.000e0 | 4.000e0 | 2.300e0 | 4.000e0 | 9.000e-1 | 1.40 | -0.200 |",
                "| msckf | 2 | one-axis-rotation | translation | start | 2.400e0 | 2.000e0 | 4.000e0 | 2.500e0 | - | - | 1.40 | -0.200 |",
                "| msckf | 3 | one-axis-rotation | translation | in force | 1.500e0 | 2.000e0 | 4.000e0 | 2.100e0 | - | - | 1.40 | -0.200 |"
            ],
            "{md}"
        );
    }

    #[test]
    fn the_rewind_landing_counts_where_each_rewind_went_and_the_cells_met_by_either_reading() {
        // Seed 1: back to 0.2 s before the start (0.1 s before t - W), held end 2.3 against 2.0
        // at the start (a miss) and 2.25 in force (met; 2.2% from it). Seed 2: back to t - W
        // itself, end 2.1 against 2.0 at both (met; 5.0% from both).
        // A first hold at `hold`, rewound to its `t - W`, the held end `end` against 2.0 at the
        // start, in force and settled.
        let late = |seed: u64, hold: f64, end: f64| SegmentRecord {
            seed,
            first_hold_t: Some(hold),
            rewound_to_t: Some(hold - 1.5),
            held_settled: [None, Some(2.0), None],
            ..record("motion+rewind", [1.0, 2.0, 1.0], [1.0, end, 1.0])
        };
        let records = [
            SegmentRecord {
                held_in_force: [None, Some(2.25), None],
                ..record("motion+rewind", [1.0, 2.0, 1.0], [1.0, 2.3, 1.0])
            },
            SegmentRecord {
                seed: 2,
                rewound_to_t: Some(21.9 - 1.5),
                ..record("motion+rewind", [1.0, 2.0, 1.0], [1.0, 2.1, 1.0])
            },
            // Seed 3: first hold 1.6 s after the start (after W), back to its t - W, 0.1 s after
            // the start; end 2.01 within 1% of 2.0 settled (and within 0.5% of the start's 2.0).
            late(3, 22.1, 2.01),
            // Seed 4: first hold 1.7 s after the start, back to its t - W; end 2.1, 5% off the
            // settled 2.0 (late, not at settled; met from the start).
            late(4, 22.2, 2.1),
            record("motion", [1.0, 2.0, 1.0], [1.0, 9.0, 1.0]),
        ];
        let md = rewind_landing(&records, 1.5);
        let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| ")).skip(1).collect();
        assert_eq!(
            rows,
            ["| msckf | 4 | -0.200 .. +0.200 | 2 | -0.100 .. +0.000 | 3 | 4/4 (1.00) | 5.0% | 2 | 1 |"],
            "{md}"
        );
    }

    #[test]
    fn segments_are_grouped_by_their_place_in_each_seeds_chain_not_by_time() {
        let at = |seed: u64, segment: usize, start_t: f64, class: &str| SegmentRecord {
            seed,
            segment,
            start_t,
            class: class.into(),
            ..record("off", [1.0; 3], [1.0; 3])
        };
        // Seed 2's chain starts its segments later; seed 1 has no record of its circle (segment
        // 2), which must not move its straight line (segment 3) into the circle's place.
        let records = [
            at(1, 1, 20.5, "one-axis-rotation"),
            at(1, 3, 45.0, "straight-line"),
            at(2, 1, 22.0, "one-axis-rotation"),
            at(2, 2, 35.5, "circular-planar"),
            at(2, 3, 48.0, "straight-line"),
        ];
        let groups = by_segment(&records);
        let sizes: Vec<(usize, &str, Vec<u64>)> = groups
            .iter()
            .map(|((_, k, class), rs)| (*k, class.as_str(), rs.iter().map(|r| r.seed).collect()))
            .collect();
        assert_eq!(
            sizes,
            [
                (1, "one-axis-rotation", vec![1, 2]),
                (2, "circular-planar", vec![2]),
                (3, "straight-line", vec![1, 2])
            ]
        );
    }

    #[test]
    fn the_held_directions_of_a_class_and_the_error_along_them() {
        let id = Rot3::identity();
        let held = held_directions(Motion::OneAxisRotation, Vec3::y(), false, &id);
        assert_eq!(held[1], vec![vec![0.0, 1.0, 0.0]]);
        assert!(held[0].is_empty() && held[2].is_empty());
        assert_eq!(along(&held[1], &[3.0, -4.0, 12.0]), Some(4.0));
        assert_eq!(along(&held[0], &[3.0, -4.0, 12.0]), None);
        let circle = held_directions(Motion::CircularPlanar, Vec3::y(), false, &id);
        assert_eq!(circle.each_ref().map(|d| d.len()), [3, 3, 1]);
        assert_eq!(along(&circle[1], &[3.0, -4.0, 12.0]), Some(13.0));
    }

    #[test]
    fn a_segment_record_takes_the_samples_inside_the_segment_and_the_weakest_information_flag() {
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
            sample(1.5, 3.0),
            sample(2.0, 2.0),
            sample(2.1, 9.0),
        ];
        let flag = |t, block, source, information| InformationFlag {
            t,
            block,
            direction: [0.0, 1.0, 0.0],
            information,
            prior_information: 10.0,
            source,
            rewound_to: None,
        };
        let motion = FlagSource::Motion(Motion::OneAxisRotation);
        let rewound = FlagSource::Rewound(Motion::OneAxisRotation);
        let flags = [
            flag(
                1.5,
                CalibrationBlock::Rotation,
                FlagSource::Information,
                0.5,
            ),
            // Holds and rewinds of the class before the segment, of another class inside it, and
            // a second rewind of the class inside it: none of them count.
            flag(0.9, CalibrationBlock::Translation, motion, 0.0),
            InformationFlag {
                rewound_to: Some(0.1),
                ..flag(0.8, CalibrationBlock::Translation, rewound, 1e-3)
            },
            flag(
                1.2,
                CalibrationBlock::Translation,
                FlagSource::Motion(Motion::CircularPlanar),
                0.0,
            ),
            InformationFlag {
                rewound_to: Some(0.4),
                ..flag(
                    1.65,
                    CalibrationBlock::Translation,
                    FlagSource::Rewound(Motion::CircularPlanar),
                    1e-3,
                )
            },
            flag(1.6, CalibrationBlock::Translation, motion, 0.0),
            InformationFlag {
                rewound_to: Some(0.95),
                ..flag(1.7, CalibrationBlock::Translation, rewound, 1e-3)
            },
            InformationFlag {
                rewound_to: Some(1.2),
                ..flag(1.9, CalibrationBlock::Translation, rewound, 1e-3)
            },
            flag(
                3.0,
                CalibrationBlock::TimeOffset,
                FlagSource::Information,
                0.0,
            ),
        ];
        let held = held_directions(Motion::OneAxisRotation, Vec3::y(), false, &Rot3::identity());
        let view = RunView {
            errors: &errors,
            samples: &[],
            flags: &flags,
            held: &held,
            window_s: 0.5,
        };
        let span = (1, Motion::OneAxisRotation, 1.0, 2.0);
        let r = segment_record((4, "msckf", "motion"), span, &view).unwrap();
        assert_eq!((r.segment, r.class.as_str()), (1, "one-axis-rotation"));
        let deg = 0.01f64.to_degrees();
        assert!((r.start[0] - deg).abs() < 1e-12);
        assert!((r.start[1] - 2f64.sqrt()).abs() < 1e-12);
        assert!((r.end[1] - 2.0 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(r.start[2], 1e-3);
        // Along IMU y: |-p| at the start (1), after the settled window (1.5 s: 3), at the end (2).
        assert_eq!(
            (r.held_start[1], r.held_settled[1], r.held_end[1]),
            (Some(1.0), Some(3.0), Some(2.0))
        );
        assert_eq!(r.held_start[0], None);
        // In force at the start: the estimate at the start itself (1); without one there, the
        // last before it (0.9 s: 9) while the start's is the first after it (1.5 s: 3); none when
        // the estimates begin inside the segment.
        assert_eq!(r.held_in_force[1], Some(1.0));
        let gap = [errors[0], errors[2], errors[3], errors[4]];
        let view_of = |errors| RunView { errors, ..view };
        let r_gap = segment_record((4, "msckf", "motion"), span, &view_of(&gap)).unwrap();
        assert_eq!(
            (r_gap.held_in_force[1], r_gap.held_start[1]),
            (Some(9.0), Some(3.0))
        );
        let r_late = segment_record((4, "msckf", "motion"), span, &view_of(&errors[2..])).unwrap();
        assert_eq!(r_late.held_in_force, [None; 3]);
        // The class's first hold inside the segment at 1.6 s, its first rewind there at 1.7 s,
        // back to 0.95 s.
        assert_eq!(r.first_hold_t, Some(1.6));
        assert_eq!(r.rewound_to_t, Some(0.95));
        // No estimate samples: no sigma.
        assert!(r.moved_sigmas[1].is_nan());
        assert_eq!(r.flagged_block.as_deref(), Some("rotation"));
    }
}
