//! The paper's claims (Table I, Lemmas 1-5, Sec. V-A) per motion and sensing case, and whether the
//! numbers of an analysis ([`super::CaseReport`]) bear them out.
//!
//! Per calibration block the paper says *observable*, *unobservable*, or (translation) *unobservable
//! along the rotation axis only*. Against the measured ranks ([`super::identifiability`]):
//!
//! - *observable* holds when no unobservable direction moves the block (projected rank 0); it holds
//!   **only jointly** when the block moves only together with another calibration block (projected
//!   rank > 0, isolated rank 0: known the others, it is observable); otherwise it fails;
//! - *unobservable* holds when the whole block is unobservable (projected rank 3, or 1 for `t_d`);
//! - *along the axis* holds when `N_or` is null and the isolated translation rank is 1; extra
//!   directions that move only jointly with other blocks make it hold only jointly.
//!
//! A row agrees when every block holds and every null vector the paper names for the motion is null
//! (normalized residual at most the rank threshold).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::trajectory::Motion;

use super::identifiability::{BlockRanks, CalibrationNull};
use super::null_vectors::PaperVector;
use super::nullspace::RANK_THRESHOLD;

/// What the paper states about one calibration block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Claim {
    Observable,
    Unobservable,
    /// Translation along the rotation axis only.
    UnobservableAlongAxis,
}

/// The paper's statement for one motion and sensing case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperRow {
    /// Where the paper says it.
    pub source: String,
    pub rotation: Claim,
    pub translation: Claim,
    pub time_offset: Claim,
    /// The null vectors the paper gives for this motion (besides `N_g`, `N_p` without global pose).
    pub vectors: Vec<PaperVector>,
}

/// How a claim fares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Holds,
    /// Holds only with the other calibration blocks known.
    HoldsJointly,
    Fails,
}

/// The paper's row, the outcome per block and per vector, and the row's verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClaimCheck {
    pub paper: PaperRow,
    pub rotation: Outcome,
    pub translation: Outcome,
    pub time_offset: Outcome,
    /// Each vector the paper names, with whether it is null.
    pub vectors_null: Vec<(PaperVector, bool)>,
    pub verdict: Outcome,
}

/// The paper's row for `motion` (global pose: Lemma 5 and Sec. V-A).
pub fn paper_row(motion: Motion, global_pose: bool) -> PaperRow {
    use Claim::{Observable as O, Unobservable as U, UnobservableAlongAxis as A};
    use PaperVector::{Nor, Npt, Ntd, Ntd2};
    let (table, lemma, [r, p, t], vectors): (&str, &str, [Claim; 3], Vec<PaperVector>) =
        match motion {
            Motion::Random => ("random (general) motion", "Sec. V-A", [O, O, O], vec![]),
            Motion::Static => ("no motion", "no statement", [U, U, U], vec![]),
            Motion::PureTranslation => {
                ("pure translation, Lemma 1", "Lemma 5", [O, U, O], vec![Npt])
            }
            Motion::OneAxisRotation => (
                "one-axis rotation, Lemma 2",
                "Lemma 5",
                [O, A, O],
                vec![Nor],
            ),
            Motion::CircularPlanar => (
                "constant w_I and v_I, Lemma 3",
                "Lemma 5",
                [O, A, U],
                vec![Nor, Ntd],
            ),
            Motion::ConstantRateAccel => (
                "constant w_I and a_G, Lemma 4",
                "Lemma 5",
                [O, A, U],
                vec![Nor, Ntd2],
            ),
            Motion::StraightLine => (
                "pure translation with constant w_I = 0 and v_I, Lemmas 1 and 3",
                "Lemma 5",
                [O, U, U],
                vec![Npt, Ntd],
            ),
            Motion::OneAxisTranslationTwoAxisRotation => (
                "one global-axis translation with two-axis rotation",
                "no statement",
                [O, O, O],
                vec![],
            ),
        };
    let source = if global_pose {
        format!("Table I ({table}); with global pose: {lemma}")
    } else {
        format!("Table I ({table})")
    };
    PaperRow {
        source,
        rotation: r,
        translation: p,
        time_offset: t,
        vectors,
    }
}

/// Whether a paper vector's residual makes it numerically null.
pub fn is_null(residual: f64) -> bool {
    residual <= RANK_THRESHOLD
}

/// Checks the paper's row for `motion` and sensing case against the calibration part of the
/// nullspace and the paper vectors' residuals (module docs).
pub fn check(
    motion: Motion,
    global_pose: bool,
    calibration: &CalibrationNull,
    residuals: &BTreeMap<PaperVector, f64>,
) -> ClaimCheck {
    let paper = paper_row(motion, global_pose);
    let projected = calibration.ranks;
    let isolated = calibration.isolated;
    let axis_null = residuals
        .get(&PaperVector::Nor)
        .is_some_and(|&r| is_null(r));
    let outcome = |claim: Claim, pick: fn(&BlockRanks) -> usize, full: usize| match claim {
        Claim::Observable => observable(pick(&projected), pick(&isolated)),
        Claim::Unobservable if pick(&projected) == full => Outcome::Holds,
        Claim::Unobservable => Outcome::Fails,
        Claim::UnobservableAlongAxis => match (axis_null, pick(&isolated), pick(&projected)) {
            (true, 1, 1) => Outcome::Holds,
            (true, 1, _) => Outcome::HoldsJointly,
            _ => Outcome::Fails,
        },
    };
    let rotation = outcome(paper.rotation, |b| b.rotation, 3);
    let translation = outcome(paper.translation, |b| b.translation, 3);
    let time_offset = outcome(paper.time_offset, |b| b.time_offset, 1);
    let vectors_null: Vec<(PaperVector, bool)> = paper
        .vectors
        .iter()
        .map(|&v| (v, residuals.get(&v).is_some_and(|&r| is_null(r))))
        .collect();
    let outcomes = [rotation, translation, time_offset];
    let verdict = if outcomes.contains(&Outcome::Fails) || vectors_null.iter().any(|(_, n)| !n) {
        Outcome::Fails
    } else if outcomes.contains(&Outcome::HoldsJointly) {
        Outcome::HoldsJointly
    } else {
        Outcome::Holds
    };
    ClaimCheck {
        paper,
        rotation,
        translation,
        time_offset,
        vectors_null,
        verdict,
    }
}

fn observable(projected: usize, isolated: usize) -> Outcome {
    match (projected, isolated) {
        (0, _) => Outcome::Holds,
        (_, 0) => Outcome::HoldsJointly,
        _ => Outcome::Fails,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn null(projected: [usize; 3], isolated: [usize; 3]) -> CalibrationNull {
        let ranks = |r: [usize; 3]| BlockRanks {
            rotation: r[0],
            translation: r[1],
            time_offset: r[2],
        };
        CalibrationNull {
            ranks: ranks(projected),
            isolated: ranks(isolated),
            basis: Vec::new(),
            block_zero_max: None,
            block_nonzero_min: None,
        }
    }

    fn residuals(null_vectors: &[PaperVector]) -> BTreeMap<PaperVector, f64> {
        PaperVector::ALL
            .iter()
            .map(|&v| {
                (
                    v,
                    if null_vectors.contains(&v) {
                        1e-15
                    } else {
                        0.1
                    },
                )
            })
            .collect()
    }

    #[test]
    fn the_constant_rate_row_holds_jointly_or_fails_as_the_ranks_say() {
        use PaperVector::{Nor, Ntd};
        let vectors = residuals(&[Nor, Ntd]);
        // What Lemma 3 describes: R_CI and p_CI along v move only with t_d.
        let lemma = check(
            Motion::CircularPlanar,
            false,
            &null([1, 2, 1], [0, 1, 1]),
            &vectors,
        );
        assert_eq!(
            (
                lemma.rotation,
                lemma.translation,
                lemma.time_offset,
                lemma.verdict
            ),
            (
                Outcome::HoldsJointly,
                Outcome::HoldsJointly,
                Outcome::Holds,
                Outcome::HoldsJointly
            )
        );
        // Everything unobservable on its own: the claims about R_CI and p_CI fail.
        let all = check(
            Motion::CircularPlanar,
            false,
            &null([3, 3, 1], [3, 3, 1]),
            &vectors,
        );
        assert_eq!(
            (all.rotation, all.translation, all.verdict),
            (Outcome::Fails, Outcome::Fails, Outcome::Fails)
        );
        // A named vector that is not null fails the row even when the ranks agree.
        let missing = check(
            Motion::CircularPlanar,
            false,
            &null([1, 2, 1], [0, 1, 1]),
            &residuals(&[Nor]),
        );
        assert_eq!(missing.verdict, Outcome::Fails);
        assert_eq!(missing.vectors_null, vec![(Nor, true), (Ntd, false)]);
    }

    #[test]
    fn unobservable_blocks_must_be_whole_and_the_general_rows_need_nothing_null() {
        let vectors = residuals(&[]);
        let partial = check(Motion::Static, false, &null([3, 2, 1], [3, 2, 1]), &vectors);
        assert_eq!(
            (partial.translation, partial.verdict),
            (Outcome::Fails, Outcome::Fails)
        );
        let random = check(Motion::Random, true, &null([0, 0, 0], [0, 0, 0]), &vectors);
        assert_eq!(random.verdict, Outcome::Holds);
        assert!(random.paper.source.contains("Sec. V-A"));
        assert!(is_null(RANK_THRESHOLD) && !is_null(2.0 * RANK_THRESHOLD));
    }
}
