//! The Markdown report of `vicalib observability --format md`: one table row per motion beside the
//! paper's claim, then the evidence of every row.

use std::fmt::Write;

use super::claims::{Claim, ClaimCheck, Outcome, PaperRow};
use super::identifiability::{BlockRanks, CalibrationNull};
use super::null_vectors::PaperVector;
use super::nullspace::{MIN_GAP, MIN_MARGIN, RANK_THRESHOLD};
use super::report::CaseReport;
use super::AnalysisConfig;
use crate::sensors::MeasurementKind;

/// The report of `cases` (one sensing case, any motions) analysed with `config`.
pub fn markdown(cases: &[CaseReport], config: &AnalysisConfig) -> String {
    let mut out = String::new();
    let global = cases.first().is_some_and(|c| c.global_pose);
    let kind = cases
        .first()
        .map_or("bearing".to_string(), |c| kind_name(c.measurement));
    let sensing = if global {
        "local measurements + global pose"
    } else {
        "local measurements"
    };
    let _ = writeln!(out, "## Calibration observability: {sensing} ({kind})\n");
    let _ = writeln!(out, "{}\n", settings(config));
    out.push_str(
        "| motion | paper: unobservable | measured: unobservable R / p / t_d, projected (isolated) | \
         IMU known | paper's null vectors: residual | nullity, gap | routes: angle | verdict |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for c in cases {
        let _ = writeln!(
            out,
            "| {} | {} | {} ({}) | {} | {} | {}, {} | {} rad | {} |",
            c.motion.name(),
            claimed(&c.paper.paper),
            ranks(&c.calibration_null_rank),
            ranks(&c.calibration_null.isolated),
            ranks(&c.calibration_null_rank_imu_known),
            named_vectors(c),
            c.nullity,
            optional(c.gap),
            sci(c.finite_difference.largest_principal_angle),
            verdict(&c.paper),
        );
    }
    out.push_str("\n### Evidence per row\n");
    for c in cases {
        details(&mut out, c);
    }
    out
}

fn settings(config: &AnalysisConfig) -> String {
    format!(
        "Window {} s from the start of each motion; camera (and global pose) at {} Hz; noise-free IMU at \
         {} Hz integrated by the shared propagation; {} landmarks placed {}-{} m deep; true \
         calibration of the paper's Table II. `M` is linearized at the integrated truth, its rows are \
         divided by 1-sigma ({} px, {} m, {} rad, {} m), its columns by their norms; a singular value \
         counts as zero below {} sigma_max. Ranks are per block (R = `R_CI`, p = `p_CI`, t_d): \
         *projected* = directions of the block moved by some unobservable direction (`N_g`, `N_p` \
         removed); *isolated* = those unobservable with the other two blocks known. Residuals are \
         `||M n|| / (sigma_max ||n||)`; a vector is null at or below {}. *routes*: largest principal \
         angle between the nullspaces of `M` and of the finite-difference Jacobian of the nonlinear \
         map.",
        config.window,
        config.camera_rate,
        config.imu_rate,
        config.features,
        config.depth.0,
        config.depth.1,
        config.pixel_sigma,
        config.range_sigma,
        config.pose_sigma_theta,
        config.pose_sigma_p,
        sci(RANK_THRESHOLD),
        sci(RANK_THRESHOLD),
    )
}

/// The blocks the paper calls unobservable.
fn claimed(row: &PaperRow) -> String {
    let mut parts = Vec::new();
    for (claim, name) in [
        (row.rotation, "R_CI"),
        (row.translation, "p_CI"),
        (row.time_offset, "t_d"),
    ] {
        match claim {
            Claim::Observable => {}
            Claim::Unobservable => parts.push(format!("`{name}`")),
            Claim::UnobservableAlongAxis => parts.push(format!("`{name}` along the axis")),
        }
    }
    if parts.is_empty() {
        "none".into()
    } else {
        parts.join(", ")
    }
}

fn ranks(r: &BlockRanks) -> String {
    format!("{} / {} / {}", r.rotation, r.translation, r.time_offset)
}

/// The paper's vectors for the motion with their residuals.
fn named_vectors(c: &CaseReport) -> String {
    if c.paper.vectors_null.is_empty() {
        return "-".into();
    }
    c.paper
        .vectors_null
        .iter()
        .map(|(v, _)| format!("`{}` {}", v.name(), sci(c.paper_vectors[v])))
        .collect::<Vec<_>>()
        .join(", ")
}

fn verdict(check: &ClaimCheck) -> String {
    match check.verdict {
        Outcome::Holds => "agrees".into(),
        Outcome::HoldsJointly => "agrees, with coupling".into(),
        Outcome::Fails => {
            let failed: Vec<&str> = [
                (check.rotation, "R_CI"),
                (check.translation, "p_CI"),
                (check.time_offset, "t_d"),
            ]
            .iter()
            .filter(|(o, _)| *o == Outcome::Fails)
            .map(|(_, n)| *n)
            .chain(
                check
                    .vectors_null
                    .iter()
                    .filter(|(_, null)| !null)
                    .map(|(v, _)| v.name()),
            )
            .collect();
            format!("**disagrees** ({})", failed.join(", "))
        }
    }
}

fn outcome(o: Outcome) -> &'static str {
    match o {
        Outcome::Holds => "holds",
        Outcome::HoldsJointly => "holds only jointly with another block",
        Outcome::Fails => "fails",
    }
}

fn details(out: &mut String, c: &CaseReport) {
    let p = &c.paper;
    let _ = writeln!(
        out,
        "\n**{}**: {}. R_CI {}, p_CI {}, t_d {}.\n",
        c.motion.name(),
        p.paper.source,
        outcome(p.rotation),
        outcome(p.translation),
        outcome(p.time_offset),
    );
    if c.gap.is_some_and(|g| g < MIN_GAP) || c.margin < MIN_MARGIN {
        let _ = writeln!(
            out,
            "- **WARNING: the rank is not resolved**: gap {} (at least {} wanted), margin {} (at \
             least {} wanted).",
            optional(c.gap),
            sci(MIN_GAP),
            sci(c.margin),
            sci(MIN_MARGIN)
        );
    }
    directions(
        out,
        "unobservable calibration directions",
        &c.calibration_null,
    );
    directions(
        out,
        "with the IMU trajectory known",
        &c.calibration_null_imu_known,
    );
    let vectors: Vec<String> = PaperVector::ALL
        .iter()
        .map(|v| {
            let r = c.paper_vectors[v];
            let split = &c.paper_vector_rows[v];
            let rows = match split.global_pose_rows {
                Some(g) if !super::claims::is_null(r) => {
                    format!(
                        " [feature rows {}, pose rows {}]",
                        sci(split.feature_rows),
                        sci(g)
                    )
                }
                _ => String::new(),
            };
            let null = if super::claims::is_null(r) {
                " (null)"
            } else {
                ""
            };
            format!("`{}` {}{null}{rows}", v.name(), sci(r))
        })
        .collect();
    let _ = writeln!(out, "- paper vectors: {}", vectors.join(", "));
    let _ = writeln!(
        out,
        "- `M`: {} x {}, rank {}, nullity {}; smallest kept {}, largest discarded {}, gap {}; \
         IMU known: nullity {}, gap {}",
        c.rows,
        c.state_dim,
        c.rank,
        c.nullity,
        optional(c.smallest_kept),
        optional(c.largest_discarded),
        optional(c.gap),
        c.imu_known_nullity,
        optional(c.imu_known_gap),
    );
    let f = &c.finite_difference;
    let _ = writeln!(
        out,
        "- finite-difference route: nullity {}, gap {}, largest principal angle {} rad, largest \
         column difference {} (`t_d` column {}); integrated vs analytic trajectory: {} m, {} rad",
        f.nullity,
        optional(f.gap),
        sci(f.largest_principal_angle),
        sci(f.largest_column_difference),
        sci(f.time_offset_column_difference),
        sci(c.integration_error.position_m),
        sci(c.integration_error.orientation_rad),
    );
}

fn directions(out: &mut String, title: &str, null: &CalibrationNull) {
    if null.basis.is_empty() {
        let _ = writeln!(out, "- {title}: none");
        return;
    }
    let _ = writeln!(out, "- {title}:");
    for d in &null.basis {
        let _ = writeln!(
            out,
            "  - {} (moves with: {})",
            d.description, d.compensated_by
        );
    }
}

fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.1e}")
    }
}

/// A value that may be undefined ("-").
fn optional(x: Option<f64>) -> String {
    x.map_or("-".into(), sci)
}

/// The command-line name of a measurement kind.
fn kind_name(kind: MeasurementKind) -> String {
    match kind {
        MeasurementKind::Bearing => "bearing",
        MeasurementKind::Range => "range",
        MeasurementKind::RangeBearing => "range-bearing",
    }
    .into()
}
