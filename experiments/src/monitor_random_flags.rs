//! The estimators' own verdicts in random segments (issue #8's "no flag during random segments
//! after the first second", read for the two detectors that run inside the estimators, where the
//! detection part of [`crate::monitor`] scores the after-the-fact classifier): per protection run,
//! the estimates after the first [`RANDOM_GRACE_S`] of every random segment, and among them those
//! at which the information detector raised a flag (`source = information`) and those at which
//! the estimator's own classifier held a degenerate class's directions (`motion-held`; the
//! classifier runs only with `hold = "motion"` or `"both"`). The chain's first segment, which
//! starts with the run, is counted apart from the later ones: after its first second the
//! estimators are still starting up, while a later random segment follows a transition. A random
//! segment excites every calibration direction, so each flag is false by the segment's label;
//! what the motion really was there is the detection part's [`crate::monitor::TrueRateCheck`].
//!
//! An estimate counts as flagged when a verdict made at its time flagged: the counts are of
//! verdicts, not of time under a flag (a frame without an update makes no verdict, and the
//! previous one stays in force).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

use vicalib_shared::monitor::information::{FlagSource, InformationFlag};
use vicalib_shared::trajectory::Motion;

use crate::monitor::{in_random_after_grace, RANDOM_GRACE_S};
use crate::monitor_protection::cell;

/// Two times closer than this (s) are one verdict. The estimators stamp a verdict with the time of
/// the estimate it was made at, except the MSCKF's verdicts at global-pose updates (with
/// `measure_global_pose`), which fall between estimates and are counted in
/// [`RandomFlags::unmatched`] only.
const SAME_TIME_S: f64 = 1e-9;

/// The estimates of one part of a run's random segments (module docs) and the flagged ones.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RandomCounts {
    /// Estimates at least [`RANDOM_GRACE_S`] after the segment's start.
    pub estimates: usize,
    /// Of those, the estimates at which the information detector flagged each block (rotation,
    /// translation, time offset), and any block.
    pub information: [usize; 3],
    pub information_any: usize,
    /// Of those, the estimates at which the estimator's own classifier held a class; `None` when
    /// the run's configuration does not run the classifier.
    pub motion_held: Option<usize>,
}

/// The flags of one run in its random segments after their first second.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RandomFlags {
    pub seed: u64,
    pub estimator: String,
    pub protection: String,
    /// The chain's first segment when it is random (it starts with the run), and the later
    /// random segments.
    pub first: RandomCounts,
    pub later: RandomCounts,
    /// Flags inside the same spans at the time of no estimate ([`SAME_TIME_S`]).
    pub unmatched: usize,
    /// Every flagged estimate: its time (s) and the `reason`s of its flags
    /// ([`FlagSource::reason`], with the block for the information detector's).
    pub flagged: Vec<(f64, Vec<String>)>,
}

/// What a flag says, for [`RandomFlags::flagged`]: the detector and, for the information
/// detector, the block.
fn reason_with_block(flag: &InformationFlag) -> String {
    match flag.source {
        FlagSource::Information => format!("information:{}", flag.block.name()),
        source => source.reason(),
    }
}

/// The flags of a run (the times of its estimates and its flags) in the random segments of
/// `segments` (the chain's, in order); `classifier` whether the run's configuration runs the
/// estimator's own classifier.
pub fn random_flags(
    (seed, estimator, protection): (u64, &str, &str),
    segments: &[(Motion, f64, f64)],
    classifier: bool,
    estimate_times: &[f64],
    flags: &[InformationFlag],
) -> RandomFlags {
    let held = classifier.then_some(0);
    let counts = RandomCounts {
        motion_held: held,
        ..RandomCounts::default()
    };
    let mut out = RandomFlags {
        seed,
        estimator: estimator.to_string(),
        protection: protection.to_string(),
        first: counts.clone(),
        later: counts,
        ..RandomFlags::default()
    };
    let first_end = match segments.first() {
        Some(&(Motion::Random, _, end)) => end,
        _ => f64::NEG_INFINITY,
    };
    let inside: Vec<&InformationFlag> = flags
        .iter()
        .filter(|f| in_random_after_grace(segments, f.t))
        .collect();
    let kept: Vec<f64> = estimate_times
        .iter()
        .copied()
        .filter(|&t| in_random_after_grace(segments, t))
        .collect();
    out.unmatched = inside
        .iter()
        .filter(|f| !kept.iter().any(|t| (f.t - t).abs() <= SAME_TIME_S))
        .count();
    for t in kept {
        let part = if t <= first_end {
            &mut out.first
        } else {
            &mut out.later
        };
        part.estimates += 1;
        // A rewind comes with the hold it starts: it is listed, not counted.
        let here: Vec<&InformationFlag> = inside
            .iter()
            .copied()
            .filter(|f| (f.t - t).abs() <= SAME_TIME_S)
            .collect();
        let mut blocks = [false; 3];
        let mut classified = false;
        for f in &here {
            match f.source {
                FlagSource::Information => blocks[f.block.position()] = true,
                FlagSource::Motion(_) => classified = true,
                FlagSource::Rewound(_) => {}
            }
        }
        if !classified && !blocks.contains(&true) {
            continue;
        }
        for (count, flagged) in part.information.iter_mut().zip(blocks) {
            *count += usize::from(flagged);
        }
        part.information_any += usize::from(blocks.contains(&true));
        if let Some(n) = part.motion_held.as_mut() {
            *n += usize::from(classified);
        }
        let mut reasons: Vec<String> = here.iter().map(|f| reason_with_block(f)).collect();
        reasons.sort();
        reasons.dedup();
        out.flagged.push((t, reasons));
    }
    out
}

/// The markdown: per estimator and configuration, the flagged estimates over all seeds, in the
/// first segment and in the later ones; then every seed with a flag, its first and last flagged
/// time and what flagged.
pub fn random_flags_markdown(runs: &[RandomFlags], order: &[(&str, &str)]) -> String {
    let mut md = format!(
        "\nThe estimators' own detectors in random segments after their first {RANDOM_GRACE_S} s: estimates \
         flagged / estimates over the seeds, by the information detector (any block) and by the estimator's \
         own classifier (holding a class; `-`: the configuration does not run it), in the chain's first \
         segment (it starts with the run) and in the later random segments:\n\n\
         | estimator | protection | first segment, information | first segment, own classifier | \
         later segments, information | later segments, own classifier | flags at no estimate |\n\
         |---|---|---|---|---|---|---|\n"
    );
    for &(estimator, protection) in order {
        let rows: Vec<&RandomFlags> = runs
            .iter()
            .filter(|r| r.estimator == estimator && r.protection == protection)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let total = |part: fn(&RandomFlags) -> &RandomCounts| {
            let counts: Vec<&RandomCounts> = rows.iter().map(|r| part(r)).collect();
            let n: usize = counts.iter().map(|c| c.estimates).sum();
            let information: usize = counts.iter().map(|c| c.information_any).sum();
            let held: Option<usize> = counts.iter().map(|c| c.motion_held).sum();
            (
                cell((information, n)),
                held.map_or_else(|| "-".to_string(), |h| cell((h, n))),
            )
        };
        let (first, later) = (total(|r| &r.first), total(|r| &r.later));
        let unmatched: usize = rows.iter().map(|r| r.unmatched).sum();
        let _ = writeln!(
            md,
            "| {estimator} | {protection} | {} | {} | {} | {} | {unmatched} |",
            first.0, first.1, later.0, later.1
        );
    }
    let flagged: Vec<&RandomFlags> = runs.iter().filter(|r| !r.flagged.is_empty()).collect();
    if flagged.is_empty() {
        md.push_str("\nNo run has a flagged estimate there.\n");
        return md;
    }
    md.push_str(
        "\nRuns with a flagged estimate there (the configurations of a seed with the same count, first and last \
         time and reasons in one row): the flagged estimates, the first and last of their times (s) and what \
         flagged (with the estimates each reason was given at):\n\n\
         | estimator | seed | protection | flagged | first (s) | last (s) | reasons |\n|---|---|---|---|---|---|---|\n",
    );
    let mut rows: Vec<(ListingKey, Vec<&str>)> = Vec::new();
    for r in flagged {
        let mut reasons: BTreeMap<&str, usize> = BTreeMap::new();
        for reason in r.flagged.iter().flat_map(|(_, rs)| rs) {
            *reasons.entry(reason).or_default() += 1;
        }
        let reasons: Vec<String> = reasons.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let cells = format!(
            "{} | {:.2} | {:.2} | {}",
            r.flagged.len(),
            r.flagged[0].0,
            r.flagged[r.flagged.len() - 1].0,
            reasons.join(", ")
        );
        let key = (r.estimator.as_str(), r.seed, cells);
        match rows.iter_mut().find(|(k, _)| *k == key) {
            Some((_, protections)) => protections.push(&r.protection),
            None => rows.push((key, vec![&r.protection])),
        }
    }
    for ((estimator, seed, cells), protections) in rows {
        let _ = writeln!(
            md,
            "| {estimator} | {seed} | {} | {cells} |",
            protections.join(", ")
        );
    }
    md
}

/// A row of the listing of [`random_flags_markdown`]: estimator, seed and the row's last four
/// cells; the configurations with the same key share the row.
type ListingKey<'a> = (&'a str, u64, String);

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::monitor::information::CalibrationBlock;

    fn flag(t: f64, block: CalibrationBlock, source: FlagSource) -> InformationFlag {
        InformationFlag {
            t,
            block,
            direction: [1.0, 0.0, 0.0],
            information: 0.0,
            prior_information: 1.0,
            source,
            rewound_to: None,
        }
    }

    /// Random 0-10 s, a circle 10.5-20 s, random again 20.5-30 s.
    fn segments() -> Vec<(Motion, f64, f64)> {
        vec![
            (Motion::Random, 0.0, 10.0),
            (Motion::CircularPlanar, 10.5, 20.0),
            (Motion::Random, 20.5, 30.0),
        ]
    }

    /// Estimates every 0.1 s over 0-30 s (exact tenths).
    fn times() -> Vec<f64> {
        (0..=300).map(|k| f64::from(k) / 10.0).collect()
    }

    #[test]
    fn only_random_segments_after_their_first_second_count() {
        let s = segments();
        for (t, inside) in [
            (0.99, false),
            (1.0, true),
            (10.0, true),
            (10.2, false),
            (15.0, false),
            (21.4, false),
            (21.5, true),
            (30.0, true),
            (30.1, false),
        ] {
            assert_eq!(in_random_after_grace(&s, t), inside, "t = {t}");
        }
    }

    #[test]
    fn flagged_estimates_are_counted_per_detector_and_block_in_the_first_and_later_segments() {
        use CalibrationBlock::{Rotation, TimeOffset, Translation};
        let held = FlagSource::Motion(Motion::OneAxisRotation);
        let rewound = FlagSource::Rewound(Motion::OneAxisRotation);
        let times = times();
        let flags = [
            // The first second of each random segment and the circle: not counted.
            flag(times[5], Translation, FlagSource::Information),
            flag(times[150], Translation, FlagSource::Information),
            flag(times[212], Rotation, FlagSource::Information),
            // Two blocks at one estimate, then a hold with a rewind at another (first segment),
            // then a hold alone (later segment).
            flag(times[40], Translation, FlagSource::Information),
            flag(times[40], TimeOffset, FlagSource::Information),
            flag(times[41], Translation, held),
            flag(times[41], Translation, rewound),
            flag(times[250], Translation, held),
            // Between two estimates.
            flag(25.05, Translation, FlagSource::Information),
        ];
        let r = random_flags((7, "msckf", "motion"), &segments(), true, &times, &flags);
        // Estimates at 1.0..=10.0 s and 21.5..=30.0 s.
        let first = RandomCounts {
            estimates: 91,
            information: [0, 1, 1],
            information_any: 1,
            motion_held: Some(1),
        };
        let later = RandomCounts {
            estimates: 86,
            information: [0, 0, 0],
            information_any: 0,
            motion_held: Some(1),
        };
        assert_eq!((&r.first, &r.later, r.unmatched), (&first, &later, 1));
        let reasons = |k: usize| {
            r.flagged
                .iter()
                .find(|f| f.0 == times[k])
                .map(|f| f.1.clone())
        };
        assert_eq!(r.flagged.len(), 3);
        assert_eq!(
            reasons(40).unwrap(),
            ["information:time_offset", "information:translation"]
        );
        assert_eq!(
            reasons(41).unwrap(),
            [
                "motion-held:one-axis-rotation",
                "motion-rewound:one-axis-rotation"
            ]
        );
        assert_eq!(reasons(250).unwrap(), ["motion-held:one-axis-rotation"]);
        // Without the classifier there is no count of its holds.
        let off = random_flags((7, "msckf", "off"), &segments(), false, &times, &flags[..5]);
        assert_eq!((off.first.motion_held, off.later.motion_held), (None, None));
        assert_eq!(off.first.information_any, 1);
    }

    #[test]
    fn a_chain_that_does_not_start_random_and_a_run_without_estimates() {
        let flags = [flag(
            25.0,
            CalibrationBlock::Translation,
            FlagSource::Information,
        )];
        let mut chain = segments();
        chain[0].0 = Motion::StraightLine;
        let r = random_flags((1, "smoother", "off"), &chain, false, &times(), &flags);
        assert_eq!((r.first.estimates, r.later.estimates), (0, 86));
        assert_eq!(r.later.information_any, 1);
        // No estimate: every flag in the spans is unmatched, none counted.
        let r = random_flags((1, "smoother", "off"), &segments(), false, &[], &flags);
        assert_eq!(
            (r.first.estimates, r.later.estimates, r.unmatched),
            (0, 0, 1)
        );
        assert!(r.flagged.is_empty());
    }

    #[test]
    fn the_table_sums_over_seeds_and_lists_every_run_with_a_flag_once_per_kind_of_flags() {
        let counts = |flagged: bool, held: Option<usize>| RandomCounts {
            estimates: 100,
            information: [0, usize::from(flagged), 0],
            information_any: usize::from(flagged),
            motion_held: held,
        };
        let run = |seed: u64, protection: &str, flagged: Vec<(f64, Vec<String>)>| {
            let held = (protection != "off").then_some(usize::from(protection == "motion+rewind"));
            RandomFlags {
                seed,
                estimator: "smoother".into(),
                protection: protection.into(),
                first: counts(
                    flagged.iter().any(|f| f.1[0].starts_with("information")),
                    held,
                ),
                later: counts(false, held.map(|_| 0)),
                unmatched: 0,
                flagged,
            }
        };
        let one = vec![(12.345, vec!["information:translation".to_string()])];
        let held = vec![(12.345, vec!["motion-held:circular-planar".to_string()])];
        let runs = [
            run(1, "off", one.clone()),
            run(2, "off", Vec::new()),
            run(1, "motion", one),
            run(1, "motion+rewind", held),
        ];
        let order = [
            ("smoother", "off"),
            ("smoother", "motion"),
            ("smoother", "motion+rewind"),
            ("msckf", "off"),
        ];
        let md = random_flags_markdown(&runs, &order);
        let has = |row: &str| assert!(md.contains(row), "{row}\n{md}");
        has("| smoother | off | 1/200 (0.01) | - | 0/200 (0.00) | - | 0 |");
        has(
            "| smoother | motion | 1/100 (0.01) | 0/100 (0.00) | 0/100 (0.00) | 0/100 (0.00) | 0 |",
        );
        has("| smoother | motion+rewind | 0/100 (0.00) | 1/100 (0.01) | 0/100 (0.00) | 0/100 (0.00) | 0 |");
        assert!(!md.contains("| msckf |"), "no row without runs");
        // The same flags in two configurations: one row; other flags: a row of their own.
        has("| smoother | 1 | off, motion | 1 | 12.35 | 12.35 | information:translation 1 |");
        has("| smoother | 1 | motion+rewind | 1 | 12.35 | 12.35 | motion-held:circular-planar 1 |");
        assert!(
            !md.contains("| smoother | 2 |"),
            "only runs with a flag are listed"
        );
        let quiet = random_flags_markdown(&runs[1..2], &order);
        assert!(quiet.contains("No run has a flagged estimate there."));
    }
}
