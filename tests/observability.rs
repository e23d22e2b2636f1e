//! The observability analysis of every motion primitive, local and with global pose (bearing
//! measurements, default settings): the calibration ranks, which of the paper's null vectors are null,
//! agreement of the analytic and the finite-difference routes, and the `observability` command.
//!
//! The expected table is what the analysis measures (docs/OBSERVABILITY.md discusses each row); where it
//! differs from the paper's Table I / Lemma 5, the paper-claim test says so explicitly.

use std::sync::LazyLock;

use vicalib::shared::observability::{
    analyze_motion, AnalysisConfig, BlockRanks, CaseReport, Outcome, PaperVector, MIN_GAP,
    MIN_MARGIN,
};
use vicalib::shared::sensors::MeasurementKind;
use vicalib::shared::trajectory::Motion;

/// Both sensing cases of every motion, computed once for all tests.
static TABLE: LazyLock<Vec<CaseReport>> = LazyLock::new(|| {
    Motion::ALL
        .iter()
        .flat_map(|&motion| {
            analyze_motion(motion, MeasurementKind::Bearing, &AnalysisConfig::default())
                .expect("the analysis runs")
        })
        .collect()
});

fn case(motion: Motion, global_pose: bool) -> &'static CaseReport {
    TABLE
        .iter()
        .find(|c| c.motion == motion && c.global_pose == global_pose)
        .expect("every case is analysed")
}

/// Projected ranks `(R_CI, p_CI, t_d)`, with the IMU trajectory unknown and known, and the paper
/// vectors that are null, per motion and sensing case.
struct Expected {
    motion: Motion,
    global_pose: bool,
    ranks: (usize, usize, usize),
    imu_known: (usize, usize, usize),
    null: &'static [PaperVector],
}

const fn row(
    motion: Motion,
    global_pose: bool,
    ranks: (usize, usize, usize),
    imu_known: (usize, usize, usize),
    null: &'static [PaperVector],
) -> Expected {
    Expected {
        motion,
        global_pose,
        ranks,
        imu_known,
        null,
    }
}

use Motion::*;
use PaperVector::{Ng, Nor, Np, Npt, Ntd, Ntd2};

mod support;
use support::vicalib;

const EXPECTED: [Expected; 16] = [
    row(Random, false, (0, 0, 0), (0, 0, 0), &[Ng, Np]),
    row(Random, true, (0, 0, 0), (0, 0, 0), &[]),
    row(
        Static,
        false,
        (3, 3, 1),
        (3, 3, 1),
        &[Ng, Np, Npt, Nor, Ntd, Ntd2],
    ),
    row(Static, true, (3, 3, 1), (3, 3, 1), &[Npt, Nor, Ntd, Ntd2]),
    row(
        PureTranslation,
        false,
        (0, 3, 0),
        (0, 3, 0),
        &[Ng, Np, Npt, Nor],
    ),
    row(PureTranslation, true, (0, 3, 0), (0, 3, 0), &[Npt, Nor]),
    row(OneAxisRotation, false, (0, 1, 0), (0, 1, 0), &[Ng, Np, Nor]),
    row(OneAxisRotation, true, (0, 1, 0), (0, 1, 0), &[Nor]),
    row(
        CircularPlanar,
        false,
        (3, 3, 1),
        (1, 3, 1),
        &[Ng, Np, Nor, Ntd],
    ),
    row(CircularPlanar, true, (1, 3, 1), (1, 3, 1), &[Nor, Ntd]),
    row(
        ConstantRateAccel,
        false,
        (1, 3, 1),
        (0, 1, 0),
        &[Ng, Np, Nor, Ntd2],
    ),
    row(ConstantRateAccel, true, (0, 1, 0), (0, 1, 0), &[Nor]),
    row(
        StraightLine,
        false,
        (3, 3, 1),
        (1, 3, 1),
        &[Ng, Np, Npt, Nor, Ntd, Ntd2],
    ),
    row(
        StraightLine,
        true,
        (1, 3, 1),
        (1, 3, 1),
        &[Npt, Nor, Ntd, Ntd2],
    ),
    row(
        OneAxisTranslationTwoAxisRotation,
        false,
        (0, 0, 0),
        (0, 0, 0),
        &[Ng, Np],
    ),
    row(
        OneAxisTranslationTwoAxisRotation,
        true,
        (0, 0, 0),
        (0, 0, 0),
        &[],
    ),
];

fn ranks(r: &BlockRanks) -> (usize, usize, usize) {
    (r.rotation, r.translation, r.time_offset)
}

#[test]
fn calibration_ranks_match_the_expected_table() {
    for e in &EXPECTED {
        let c = case(e.motion, e.global_pose);
        let label = format!("{} (global pose: {})", e.motion, e.global_pose);
        assert_eq!(ranks(&c.calibration_null_rank), e.ranks, "{label}");
        assert_eq!(
            ranks(&c.calibration_null_rank_imu_known),
            e.imu_known,
            "{label}"
        );
    }
}

#[test]
fn paper_vectors_are_null_exactly_where_expected() {
    for e in &EXPECTED {
        let c = case(e.motion, e.global_pose);
        for v in PaperVector::ALL {
            let r = c.paper_vectors[&v];
            let label = format!("{} (global pose: {}) {}", e.motion, e.global_pose, v.name());
            if e.null.contains(&v) {
                assert!(r < 1e-8, "{label} should be null: {r:e}");
            } else {
                assert!(r > 1e-4, "{label} should not be null: {r:e}");
            }
        }
    }
}

#[test]
fn both_routes_give_the_same_nullspace() {
    for c in TABLE.iter() {
        let label = format!("{} (global pose: {})", c.motion, c.global_pose);
        let fd = &c.finite_difference;
        assert_eq!(fd.nullity, c.nullity, "{label}");
        assert!(
            fd.largest_principal_angle < 1e-6,
            "{label}: {:e} rad",
            fd.largest_principal_angle
        );
        // Columns agree too; the time-offset column only to the third-order (in the IMU period)
        // difference between the direct route and the discrete integration (docs/OBSERVABILITY.md).
        assert!(
            fd.largest_column_difference < 1e-7,
            "{label}: {:e}",
            fd.largest_column_difference
        );
        assert!(
            fd.time_offset_column_difference < 1e-6,
            "{label}: t_d column {:e}",
            fd.time_offset_column_difference
        );
    }
}

#[test]
fn every_rank_is_resolved_by_a_wide_gap() {
    for c in TABLE.iter() {
        let label = format!("{} (global pose: {})", c.motion, c.global_pose);
        if let Some(gap) = c.gap {
            assert!(gap >= MIN_GAP, "{label}: gap {gap:e}");
        }
        assert!(c.margin >= MIN_MARGIN, "{label}: margin {:e}", c.margin);
        assert!(c.imu_known_gap.is_none_or(|g| g >= MIN_GAP), "{label}");
    }
}

#[test]
fn the_paper_holds_for_five_motions_and_fails_for_the_constant_rate_ones() {
    let verdict = |m, g| case(m, g).paper.verdict;
    for global_pose in [false, true] {
        for m in [
            Random,
            Static,
            PureTranslation,
            OneAxisRotation,
            OneAxisTranslationTwoAxisRotation,
        ] {
            assert_eq!(verdict(m, global_pose), Outcome::Holds, "{m} {global_pose}");
        }
        for m in [CircularPlanar, ConstantRateAccel, StraightLine] {
            assert_eq!(verdict(m, global_pose), Outcome::Fails, "{m} {global_pose}");
        }
    }
    // Locally, R_CI is claimed observable but a constant rate lets the gyro bias (and, with
    // constant specific force, the accelerometer bias) absorb it.
    let circle = &case(CircularPlanar, false).paper;
    assert_eq!(
        (circle.rotation, circle.translation, circle.time_offset),
        (Outcome::Fails, Outcome::Fails, Outcome::Holds)
    );
    let accel = &case(ConstantRateAccel, false).paper;
    assert_eq!(
        (accel.rotation, accel.translation, accel.time_offset),
        (Outcome::Fails, Outcome::Fails, Outcome::Holds)
    );
    assert_eq!(case(StraightLine, false).paper.rotation, Outcome::Fails);
}

#[test]
fn lemma_5_fails_for_constant_rate_and_acceleration_on_the_pose_rows() {
    // N_td2 moves the velocity: the global position rows H_p Phi(t, t0) see it as a_G (t - t0).
    let c = case(ConstantRateAccel, true);
    let rows = &c.paper_vector_rows[&Ntd2];
    assert!(rows.feature_rows < 1e-12, "{:e}", rows.feature_rows);
    assert!(
        rows.global_pose_rows.is_some_and(|r| r > 1e-4),
        "{:?}",
        rows.global_pose_rows
    );
    assert_eq!(c.calibration_null_rank.time_offset, 0);
    assert_eq!(c.paper.time_offset, Outcome::Fails);
}

#[test]
fn json_output_has_the_interface_fields() {
    let out = vicalib(&["observability", "--motion", "static", "--format", "json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let cases = json.as_array().expect("an array");
    assert_eq!(cases.len(), 1);
    let c = &cases[0];
    assert_eq!(c["motion"], "static");
    assert_eq!(c["global_pose"], false);
    assert!(c["nullity"].as_u64().is_some_and(|n| n >= 7));
    assert!(c["gap"].as_f64().is_some_and(|g| g > MIN_GAP));
    for field in ["calibration_null_rank", "calibration_null_rank_imu_known"] {
        let r = &c[field];
        assert_eq!(
            (&r["rotation"], &r["translation"], &r["time_offset"]),
            (&3.into(), &3.into(), &1.into()),
            "{field}"
        );
    }
    let vectors = c["paper_vectors"].as_object().expect("an object");
    let names: Vec<&str> = vectors.keys().map(String::as_str).collect();
    assert_eq!(names.len(), 6);
    for v in PaperVector::ALL {
        assert!(
            vectors[v.name()].as_f64().is_some_and(|r| r < 1e-8),
            "{}",
            v.name()
        );
    }
}

#[test]
fn markdown_output_puts_the_measured_row_beside_the_claim() {
    let out = vicalib(&[
        "observability",
        "--motion",
        "one-axis-rotation",
        "--global-pose",
        "--measurement",
        "range-bearing",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = String::from_utf8(out.stdout).expect("UTF-8");
    assert!(
        md.contains("local measurements + global pose (range-bearing)"),
        "{md}"
    );
    let row = md
        .lines()
        .find(|l| l.starts_with("| one-axis-rotation |"))
        .expect("a table row");
    assert!(
        row.contains("`p_CI` along the axis")
            && row.contains("0 / 1 / 0")
            && row.ends_with("agrees |"),
        "{row}"
    );
}

#[test]
fn unknown_motion_fails_with_a_one_line_cause() {
    let out = vicalib(&["observability", "--motion", "spinning"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("unknown motion `spinning`"), "{err}");
}
