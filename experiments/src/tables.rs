//! The contrast table in Markdown, CSV and JSON.
//!
//! Markdown: one row per motion and sensing case; for each estimator and calibration block the final
//! error, whether it converged, and its average NEES; the prediction of the observability analysis;
//! and a `DISAGREES` flag on every cell where the estimate disagrees with the prediction.

use crate::aggregate::{Block, ContrastRow, CONVERGED_FRACTION};
use crate::scenario::EstimatorKind;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use vicalib_shared::trajectory::Motion;

/// `contrast.json`: the rows, pretty-printed.
pub fn contrast_json(rows: &[ContrastRow]) -> String {
    serde_json::to_string_pretty(rows).expect("contrast rows are plain data") + "\n"
}

/// `contrast.csv`: one line per row of `contrast.json`.
pub fn contrast_csv(rows: &[ContrastRow]) -> String {
    let mut s = String::from(
        "motion,global_pose,estimator,block,final_error,initial_error,converged,predicted_observable,agrees,anees,runs,failed\n",
    );
    for r in rows {
        let anees = r.anees.map(|v| v.to_string()).unwrap_or_default();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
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
            r.runs,
            r.failed
        );
    }
    s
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
    let flag = if r.agrees { "" } else { " **DISAGREES**" };
    let failed = if r.failed > 0 {
        format!(", {} failed", r.failed)
    } else {
        String::new()
    };
    format!(
        "{} {verdict}{nees}{failed}{flag}",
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
         the mean initial error; NEES is the time-averaged NEES averaged over seeds (3 dof for R and p, 1 for t_d). \
         **DISAGREES** marks a cell where convergence differs from the observability prediction.\n"
    );
    s
}
