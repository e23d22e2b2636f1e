//! The contrast table in Markdown, CSV and JSON.
//!
//! Markdown: one row per motion and sensing case; for each estimator and calibration block the final
//! error, whether it converged, and its average NEES; the prediction of the observability analysis;
//! and a `DISAGREES` flag on every cell where the estimate disagrees with the prediction.

use crate::aggregate::{Block, ContrastRow, CONVERGED_FRACTION};
use crate::consistency::{ConsistencyRow, NeesBlock};
use crate::scenario::EstimatorKind;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use vicalib_shared::trajectory::Motion;

/// Rows of plain data as pretty-printed JSON.
fn pretty_json<T: serde::Serialize>(rows: &[T]) -> String {
    serde_json::to_string_pretty(rows).expect("table rows are plain data") + "\n"
}

/// `contrast.json`: the rows, pretty-printed.
pub fn contrast_json(rows: &[ContrastRow]) -> String {
    pretty_json(rows)
}

/// `contrast.csv`: one line per row of `contrast.json`.
pub fn contrast_csv(rows: &[ContrastRow]) -> String {
    let mut s = String::from(
        "motion,global_pose,estimator,block,final_error,initial_error,converged,predicted_observable,agrees,anees,anees_in_band,runs,failed\n",
    );
    for r in rows {
        let anees = optional(r.anees);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.motion,
            r.global_pose,
            r.estimator,
            r.block.name(),
            r.final_error,
            r.initial_error,
            r.converged,
            r.predicted_observable,
            r.agrees,
            anees,
            optional(r.anees_in_band),
            r.runs,
            r.failed
        );
    }
    s
}

/// A CSV field: the value, or empty.
fn optional(v: Option<f64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

fn format_error(block: Block, v: f64) -> String {
    match block {
        Block::Rotation => format!("{v:.3} deg"),
        Block::Translation => format!("{:.1} mm", v * 1e3),
        Block::TimeOffset => format!("{:.2} ms", v * 1e3),
    }
}

fn cell(r: &ContrastRow) -> String {
    let verdict = if r.converged { "conv" } else { "not conv" };
    let nees = r
        .anees
        .map(|v| format!(", NEES {v:.2}"))
        .unwrap_or_default();
    let in_band = r
        .anees_in_band
        .map(|f| format!(" ({:.0}% in band)", 100.0 * f))
        .unwrap_or_default();
    let flag = if r.agrees { "" } else { " **DISAGREES**" };
    let failed = if r.failed > 0 {
        format!(", {} failed", r.failed)
    } else {
        String::new()
    };
    format!(
        "{} {verdict}{nees}{in_band}{failed}{flag}",
        format_error(r.block, r.final_error)
    )
}

/// The Markdown contrast table.
pub fn contrast_markdown(rows: &[ContrastRow]) -> String {
    let estimators: Vec<EstimatorKind> = {
        let mut e: Vec<_> = rows.iter().map(|r| r.estimator).collect();
        e.sort();
        e.dedup();
        e
    };
    type Cells<'a> = BTreeMap<(EstimatorKind, Block), &'a ContrastRow>;
    let mut by_case: BTreeMap<(Motion, bool), Cells> = BTreeMap::new();
    for r in rows {
        by_case
            .entry((r.motion, r.global_pose))
            .or_default()
            .insert((r.estimator, r.block), r);
    }
    let mut s = String::new();
    s.push_str("| motion | sensing | predicted observable (R, p, t_d) |");
    for e in &estimators {
        for b in Block::ALL {
            let _ = write!(s, " {e} {} |", b.name());
        }
    }
    s.push_str("\n|---|---|---|");
    for _ in 0..estimators.len() * Block::ALL.len() {
        s.push_str("---|");
    }
    s.push('\n');
    for ((motion, global), cells) in &by_case {
        let sensing = if *global { "local+global" } else { "local" };
        let predicted: Vec<&str> = Block::ALL
            .iter()
            .map(|b| {
                let observable = cells
                    .values()
                    .find(|r| r.block == *b)
                    .is_some_and(|r| r.predicted_observable);
                if observable {
                    "obs"
                } else {
                    "unobs"
                }
            })
            .collect();
        let _ = write!(s, "| {motion} | {sensing} | {} |", predicted.join(", "));
        for e in &estimators {
            for b in Block::ALL {
                let text = cells
                    .get(&(*e, b))
                    .map(|r| cell(r))
                    .unwrap_or_else(|| "-".into());
                let _ = write!(s, " {text} |");
            }
        }
        s.push('\n');
    }
    let _ = write!(
        s,
        "\nFinal errors are means over seeds; \"conv\" means the mean final error is at most {CONVERGED_FRACTION} of \
         the mean initial error; NEES is the time-averaged NEES averaged over seeds (3 dof for R and p, 1 for t_d), \
         \"in band\" the fraction of update times at which the NEES averaged over seeds lies in its 95% chi-square band. \
         **DISAGREES** marks a cell where convergence differs from the observability prediction.\n"
    );
    s
}

/// `consistency.json`: the consistency rows, pretty-printed.
pub fn consistency_json(rows: &[ConsistencyRow]) -> String {
    pretty_json(rows)
}

/// `consistency.csv`: one line per (motion, sensing, estimator, NEES block).
pub fn consistency_csv(rows: &[ConsistencyRow]) -> String {
    let mut s = String::from(
        "motion,global_pose,estimator,block,dof,band_low,band_high,anees_mean,in_band,runs\n",
    );
    for r in rows {
        for b in &r.blocks {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{}",
                r.motion,
                r.global_pose,
                r.estimator,
                b.block.name(),
                b.dof,
                b.band[0],
                b.band[1],
                optional(b.anees_mean),
                optional(b.in_band),
                r.runs
            );
        }
    }
    s
}

/// `null-information.csv`: one line per (motion, sensing, estimator, null vector).
pub fn null_information_csv(rows: &[ConsistencyRow]) -> String {
    let mut s = String::from("motion,global_pose,estimator,vector,mean_gain,std_gain,runs\n");
    for r in rows {
        for n in &r.null_information {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                r.motion,
                r.global_pose,
                r.estimator,
                n.vector.name(),
                n.mean_gain,
                optional(n.std_gain),
                n.runs
            );
        }
    }
    s
}

fn sensing_name(global_pose: bool) -> &'static str {
    if global_pose {
        "local+global"
    } else {
        "local"
    }
}

/// `consistency.md`: the ANEES and its fraction of time in the band per NEES block, then the
/// information gained along each null vector.
pub fn consistency_markdown(rows: &[ConsistencyRow]) -> String {
    let mut s = String::from("| motion | sensing | estimator | runs |");
    for b in NeesBlock::ALL {
        let _ = write!(s, " {} ({} dof) |", b.name(), b.dof());
    }
    s.push_str("\n|---|---|---|---|");
    s.push_str(&"---|".repeat(NeesBlock::ALL.len()));
    s.push('\n');
    for r in rows {
        let _ = write!(
            s,
            "| {} | {} | {} | {} |",
            r.motion,
            sensing_name(r.global_pose),
            r.estimator,
            r.runs
        );
        for b in &r.blocks {
            let text = match (b.anees_mean, b.in_band) {
                (Some(a), Some(f)) => format!("{a:.2}, {:.0}% in band", 100.0 * f),
                _ => "-".into(),
            };
            let _ = write!(s, " {text} |");
        }
        s.push('\n');
    }
    s.push_str(
        "\nEach cell: the time average of the NEES averaged over seeds on a common time grid, and the \
         fraction of grid times at which it lies inside the two-sided 95% chi-square band \
         [chi2(0.025, dof N), chi2(0.975, dof N)] / N for N runs.\n\n",
    );
    s.push_str("| motion | sensing | estimator | information gain along the null vectors (mean +- sd over seeds) |\n|---|---|---|---|\n");
    for r in rows {
        let gains: Vec<String> = r
            .null_information
            .iter()
            .map(|n| match n.std_gain {
                Some(sd) => format!("{} {:+.3} +- {sd:.3}", n.vector.name(), n.mean_gain),
                None => format!("{} {:+.3}", n.vector.name(), n.mean_gain),
            })
            .collect();
        let text = if gains.is_empty() {
            "-".into()
        } else {
            gains.join("; ")
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {text} |",
            r.motion,
            sensing_name(r.global_pose),
            r.estimator
        );
    }
    s.push_str(
        "\nGain: `lambda_max(A_0^-1/2 A_f A_0^-1/2) - 1` with `A = N^T P^-1 N` the information along the \
         null vector `N` (IMU and calibration rows, true state) at the start and at the last estimate; \
         at most 0 for a consistent estimator, large along an observable direction.\n",
    );
    s
}
