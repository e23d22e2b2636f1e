//! The estimators' own verdicts in random segments (issue #8's "no flag during random segments
//! after the first second", read for the two detectors that run inside the estimators, where the
//! detection part of [`crate::monitor`] scores the after-the-fact classifier): per protection run,
//! the estimates after the first [`RANDOM_GRACE_S`] of every random segment, and among them those
//! at which the information detector flagged a block (`source = information`) and those at which
//! the estimator's own classifier held a degenerate class's directions (`motion-held`, only with
//! `hold = "motion"`). A random segment excites every calibration direction, so each is a false
//! flag by the segment's label; what the motion really was there is the detection part's
//! [`crate::monitor::TrueRateCheck`].

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

use vicalib_shared::monitor::information::{FlagSource, InformationFlag};
use vicalib_shared::trajectory::Motion;

use crate::monitor::RANDOM_GRACE_S;

/// Two times closer than this (s) are one verdict: the estimators stamp a flag with the time of
/// the estimate it was raised at ([`RandomFlags::unmatched`] counts any that is not).
const SAME_TIME_S: f64 = 1e-9;

/// The flags of one run in its random segments after their first second.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RandomFlags {
    pub seed: u64,
    pub estimator: String,
    pub protection: String,
    /// Estimates inside random segments at least [`RANDOM_GRACE_S`] after the segment's start.
    pub estimates: usize,
    /// Of those, the estimates at which the information detector flagged each block
    /// (rotation, translation, time offset), and any block.
    pub information: [usize; 3],
    pub information_any: usize,
    /// Of those, the estimates at which the estimator's own classifier held a class.
    pub motion_held: usize,
    /// Flags inside the same spans at the time of no estimate (0 when every verdict is stamped
    /// with its estimate's time, as the counts above assume).
    pub unmatched: usize,
    /// Every flagged estimate: its time (s) and the `reason`s of its flags
    /// ([`FlagSource::reason`], with the block for the information detector's).
    pub flagged: Vec<(f64, Vec<String>)>,
}

/// Whether `t` lies in a random segment of `segments` (`(motion, start, end)`) at least
/// [`RANDOM_GRACE_S`] after its start.
pub fn in_random_after_grace(segments: &[(Motion, f64, f64)], t: f64) -> bool {
    segments
        .iter()
        .any(|&(m, start, end)| m == Motion::Random && t >= start + RANDOM_GRACE_S && t <= end)
}

/// What a flag says, for [`RandomFlags::flagged`]: the detector and, for the information
/// detector, the block.
fn what(flag: &InformationFlag) -> String {
    match flag.source {
        FlagSource::Information => format!("information:{}", flag.block.name()),
        source => source.reason(),
    }
}

/// The flags of a run (the times of its estimates and its flags) in the random segments of
/// `segments`.
pub fn random_flags(
    (seed, estimator, protection): (u64, &str, &str),
    segments: &[(Motion, f64, f64)],
    estimate_times: &[f64],
    flags: &[InformationFlag],
) -> RandomFlags {
    let mut out = RandomFlags {
        seed,
        estimator: estimator.to_string(),
        protection: protection.to_string(),
        ..RandomFlags::default()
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
        out.estimates += 1;
        let at: Vec<&&InformationFlag> = inside
            .iter()
            .filter(|f| (f.t - t).abs() <= SAME_TIME_S)
            .collect();
        if at.is_empty() {
            continue;
        }
        let mut blocks = [false; 3];
        let mut held = false;
        for f in &at {
            match f.source {
                FlagSource::Information => blocks[f.block.position()] = true,
                FlagSource::Motion(_) => held = true,
                FlagSource::Rewound(_) => {}
            }
        }
        for (count, flagged) in out.information.iter_mut().zip(blocks) {
            *count += usize::from(flagged);
        }
        out.information_any += usize::from(blocks.contains(&true));
        out.motion_held += usize::from(held);
        let mut reasons: Vec<String> = at.iter().map(|f| what(f)).collect();
        reasons.sort();
        reasons.dedup();
        out.flagged.push((t, reasons));
    }
    out
}

/// A row of the listing of [`random_flags_markdown`]: estimator, seed and the row's last four
/// cells; the configurations with the same key share the row.
type ListingKey<'a> = (&'a str, u64, String);

/// The markdown: per estimator and configuration, the flagged estimates over all seeds; then
/// every seed with a flag, its first and last flagged time and what flagged.
pub fn random_flags_markdown(runs: &[RandomFlags], order: &[(&str, &str)]) -> String {
    let mut md = format!(
        "\nThe estimators' own detectors in random segments after their first {RANDOM_GRACE_S} s \
         (estimates flagged / estimates, over the seeds; information detector per block and any block, \
         the estimator's own classifier holding a class):\n\n\
         | estimator | protection | estimates | information, rotation | information, translation | \
         information, time offset | information, any | own classifier held | flags at no estimate |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    for &(estimator, protection) in order {
        let rows: Vec<&RandomFlags> = runs
            .iter()
            .filter(|r| r.estimator == estimator && r.protection == protection)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let sum = |f: &dyn Fn(&RandomFlags) -> usize| rows.iter().map(|r| f(r)).sum::<usize>();
        let n = sum(&|r| r.estimates);
        let _ = writeln!(
            md,
            "| {estimator} | {protection} | {n} | {} | {} | {} | {} | {} | {} |",
            sum(&|r| r.information[0]),
            sum(&|r| r.information[1]),
            sum(&|r| r.information[2]),
            sum(&|r| r.information_any),
            sum(&|r| r.motion_held),
            sum(&|r| r.unmatched)
        );
    }
    let flagged: Vec<&RandomFlags> = runs.iter().filter(|r| !r.flagged.is_empty()).collect();
    if flagged.is_empty() {
        md.push_str("\nNo run has a flagged estimate there.\n");
        return md;
    }
    md.push_str(
        "\nRuns with a flagged estimate there, the configurations with the same flags in one row: the flagged \
         estimates, the first and last of their times (s) and what flagged (with the estimates each reason was \
         given at):\n\n\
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
            "{} | {:.1} | {:.1} | {}",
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
    fn flagged_estimates_are_counted_per_detector_and_block() {
        use CalibrationBlock::{Rotation, TimeOffset, Translation};
        let held = FlagSource::Motion(Motion::OneAxisRotation);
        let rewound = FlagSource::Rewound(Motion::OneAxisRotation);
        let times: Vec<f64> = (0..=300).map(|k| f64::from(k) * 0.1).collect();
        let flags = [
            // The first second of each random segment and the circle: not counted.
            flag(times[5], Translation, FlagSource::Information),
            flag(times[150], Translation, FlagSource::Information),
            flag(times[212], Rotation, FlagSource::Information),
            // Two blocks at one estimate, then a hold with a rewind at another, then a hold alone.
            flag(times[40], Translation, FlagSource::Information),
            flag(times[40], TimeOffset, FlagSource::Information),
            flag(times[41], Translation, held),
            flag(times[41], Translation, rewound),
            flag(times[250], Translation, held),
            // Between two estimates.
            flag(25.05, Translation, FlagSource::Information),
        ];
        let r = random_flags((7, "msckf", "motion"), &segments(), &times, &flags);
        // Estimates at 1.0..=10.0 s and 21.5..=30.0 s.
        assert_eq!(r.estimates, 91 + 86);
        assert_eq!(r.information, [0, 1, 1]);
        assert_eq!(r.information_any, 1);
        assert_eq!(r.motion_held, 2);
        assert_eq!(r.unmatched, 1);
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
    }

    #[test]
    fn the_table_sums_over_seeds_and_lists_every_run_with_a_flag_once_per_kind_of_flags() {
        let run = |seed: u64, protection: &str, flagged: Vec<(f64, Vec<String>)>| RandomFlags {
            seed,
            estimator: "smoother".into(),
            protection: protection.into(),
            estimates: 100,
            information: [0, usize::from(!flagged.is_empty()), 0],
            information_any: usize::from(!flagged.is_empty()),
            motion_held: 0,
            unmatched: 0,
            flagged,
        };
        let one = vec![(12.34, vec!["information:translation".to_string()])];
        let held = vec![(12.34, vec!["motion-held:circular-planar".to_string()])];
        let runs = [
            run(1, "off", one.clone()),
            run(2, "off", Vec::new()),
            run(1, "motion", one),
            run(1, "motion+rewind", held),
        ];
        let order = [
            ("smoother", "off"),
            ("smoother", "motion"),
            ("msckf", "off"),
        ];
        let md = random_flags_markdown(&runs, &order);
        let has = |row: &str| assert!(md.contains(row), "{row}\n{md}");
        has("| smoother | off | 200 | 0 | 1 | 0 | 1 | 0 | 0 |");
        has("| smoother | motion | 100 | 0 | 1 | 0 | 1 | 0 | 0 |");
        assert!(!md.contains("| msckf |"), "no row without runs");
        // The same flags in two configurations: one row; other flags: a row of their own.
        has("| smoother | 1 | off, motion | 1 | 12.3 | 12.3 | information:translation 1 |");
        has("| smoother | 1 | motion+rewind | 1 | 12.3 | 12.3 | motion-held:circular-planar 1 |");
        assert!(
            !md.contains("| smoother | 2 |"),
            "only runs with a flag are listed"
        );
        let quiet = random_flags_markdown(&runs[1..2], &order);
        assert!(quiet.contains("No run has a flagged estimate there."));
    }
}
