//! Degeneracy events and `degeneracy.csv`.
//!
//! The classifications of [`super::motion::classify_stream`] are grouped into *stretches* of one
//! class (consecutive windows with the same primitive; the axis is the first window's). A stretch
//! of a class with unsupported directions ([`super::directions`]) gives one event per direction
//! when it starts (`edge = start`, at the first window's time) and one when it ends (`edge = end`, at
//! the time of the first window of the next stretch, or the last window). `degeneracy.csv` has the
//! columns of INTERFACE.md plus `edge` at the end:
//!
//! ```text
//! timestamp_ns,block,direction_x,direction_y,direction_z,reason,information,edge
//! ```
//!
//! `reason` is `motion:<class>` for the motion classifier and `information` for the information
//! detector ([`super::information`]); `information` is the information the window gave along the
//! direction for information events and exactly 0 for motion events (the classifier measures no
//! information; 0 rather than NaN keeps the column numeric).
//!
//! The information detector gives a verdict at every estimator update; a block's flags form one
//! stretch while consecutive flagged verdicts are at most [`INFORMATION_GAP_UPDATES`] update
//! intervals apart. The directions an estimator held from its own motion classifier
//! (`monitor.hold`, [`super::online`]) come as flags too, grouped apart, with `reason`
//! `motion-held:<class>`, and the rewinds of `monitor.rewind` ([`super::rewind`]) with
//! `motion-rewound:<class>` and `information` the correction along the direction. A stretch writes one `start` row per direction flagged at its first verdict and
//! one `end` row per direction flagged at its last.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::directions::unsupported_directions;
use super::information::{FlagSource, InformationFlag};
use super::motion::Classification;
use crate::atomic::write_atomic;
use crate::dataset::seconds_to_ns;
use crate::geometry::{Rot3, Vec3};
use crate::state::CalibrationBlock;
use crate::trajectory::Motion;

/// Whether an event opens or closes a flag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edge {
    Start,
    End,
}

/// One row of `degeneracy.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// IMU time (s); written in integer ns.
    pub t: f64,
    pub block: CalibrationBlock,
    /// Unit vector in the block's frame; `[1, 0, 0]` for `t_d`.
    pub direction: Vec3,
    /// `motion:<class>` or `information`.
    pub reason: String,
    /// Information along the direction (0 for motion events).
    pub information: f64,
    pub edge: Edge,
}

/// A run of consecutive windows of one class: `[start, end]` (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stretch {
    pub start: f64,
    pub end: f64,
    pub class: Classification,
}

/// Groups timed classifications into stretches of one primitive; each ends where the next begins.
pub fn stretches(timeline: &[(f64, Classification)]) -> Vec<Stretch> {
    let mut out: Vec<Stretch> = Vec::new();
    for &(t, class) in timeline {
        match out.last_mut() {
            Some(last) if last.class.motion == class.motion => last.end = t,
            Some(last) => {
                last.end = t;
                out.push(Stretch {
                    start: t,
                    end: t,
                    class,
                });
            }
            None => out.push(Stretch {
                start: t,
                end: t,
                class,
            }),
        }
    }
    out
}

/// The motion events of `stretches` (module doc), `r_ci` the `R_CI` estimate.
pub fn motion_events(stretches: &[Stretch], global_pose: bool, r_ci: &Rot3) -> Vec<Event> {
    let mut events = Vec::new();
    for stretch in stretches {
        let reason = format!("motion:{}", stretch.class.motion);
        let dirs = unsupported_directions(&stretch.class, global_pose, r_ci);
        for (edge, t) in [(Edge::Start, stretch.start), (Edge::End, stretch.end)] {
            events.extend(dirs.iter().map(|d| Event {
                t,
                block: d.block,
                direction: d.direction,
                reason: reason.clone(),
                information: 0.0,
                edge,
            }));
        }
    }
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    events
}

/// Consecutive flagged verdicts of one block further apart than this many update intervals belong
/// to different stretches (1.5: one missed verdict is a release).
pub const INFORMATION_GAP_UPDATES: f64 = 1.5;

/// The information events of `flags` (module doc); `update_interval` is the estimator's mean time
/// between updates (s).
pub fn information_events(flags: &[InformationFlag], update_interval: f64) -> Vec<Event> {
    let gap = INFORMATION_GAP_UPDATES * update_interval;
    let mut events = Vec::new();
    let mut sources: Vec<FlagSource> = flags.iter().map(|f| f.source).collect();
    sources.sort_by_key(|s| s.reason());
    sources.dedup();
    for (source, block) in sources
        .into_iter()
        .flat_map(|s| CalibrationBlock::ALL.map(|b| (s, b)))
    {
        let of = |f: &&InformationFlag| f.block == block && f.source == source;
        let mut times: Vec<f64> = flags.iter().filter(of).map(|f| f.t).collect();
        times.sort_by(f64::total_cmp);
        times.dedup();
        let mut start = 0;
        for i in 0..times.len() {
            if i + 1 == times.len() || times[i + 1] - times[i] > gap {
                for (t, edge) in [(times[start], Edge::Start), (times[i], Edge::End)] {
                    events.extend(flags.iter().filter(of).filter(|f| f.t == t).map(|f| Event {
                        t,
                        block,
                        direction: Vec3::from(f.direction),
                        reason: source.reason(),
                        information: f.information,
                        edge,
                    }));
                }
                start = i + 1;
            }
        }
    }
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    events
}

/// The text of `degeneracy.csv` (module doc).
pub fn degeneracy_csv(events: &[Event]) -> String {
    let mut text = String::from(
        "timestamp_ns,block,direction_x,direction_y,direction_z,reason,information,edge\n",
    );
    for e in events {
        let edge = match e.edge {
            Edge::Start => "start",
            Edge::End => "end",
        };
        // Event times are estimator times, read from integer-ns files: always representable.
        let Some(ns) = seconds_to_ns(e.t) else {
            continue;
        };
        let d = e.direction;
        let _ = writeln!(
            text,
            "{ns},{},{},{},{},{},{},{edge}",
            e.block, d.x, d.y, d.z, e.reason, e.information
        );
    }
    text
}

/// Writes `degeneracy.csv` into `dir` atomically.
pub fn write_degeneracy_csv(dir: &Path, events: &[Event]) -> std::io::Result<()> {
    write_atomic(
        &dir.join("degeneracy.csv"),
        degeneracy_csv(events).as_bytes(),
    )
}

/// Per class: number of stretches and their total length (s).
pub fn class_totals(stretches: &[Stretch]) -> BTreeMap<Motion, (usize, f64)> {
    let mut totals = BTreeMap::new();
    for s in stretches {
        let entry = totals.entry(s.class.motion).or_insert((0, 0.0));
        entry.0 += 1;
        entry.1 += s.end - s.start;
    }
    totals
}

/// A short human summary: stretches and time per class, and the total time with any flag.
pub fn summary(stretches: &[Stretch], global_pose: bool) -> String {
    let mut text = String::from("motion monitor: class, stretches, time (s)\n");
    let id = Rot3::identity();
    let mut flagged = 0.0;
    for (motion, (count, time)) in class_totals(stretches) {
        let _ = writeln!(text, "  {:<40} {count:>4} {time:>9.2}", motion.name());
        let class = Classification { motion, axis: None };
        if !unsupported_directions(&class, global_pose, &id).is_empty() {
            flagged += time;
        }
    }
    let _ = writeln!(text, "  flagged (degenerate motion): {flagged:.2} s");
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: f64, motion: Motion) -> (f64, Classification) {
        let axis = Some(Vec3::y());
        (t, Classification { motion, axis })
    }

    fn flag(t: f64, block: CalibrationBlock, information: f64) -> InformationFlag {
        InformationFlag {
            t,
            block,
            direction: [0.0, 1.0, 0.0],
            information,
            prior_information: 100.0,
            source: FlagSource::Information,
            rewound_to: None,
        }
    }

    #[test]
    fn information_flags_group_into_stretches_per_block() {
        use CalibrationBlock::{TimeOffset, Translation};
        let flags = [
            flag(1.0, Translation, 1.0),
            flag(1.1, Translation, 2.0),
            flag(1.2, Translation, 3.0),
            flag(1.1, TimeOffset, 0.5),
            // One missed verdict (1.3) ends the stretch; 1.4 opens a new one.
            flag(1.4, Translation, 4.0),
        ];
        let events = information_events(&flags, 0.1);
        let rows: Vec<(f64, CalibrationBlock, Edge, f64)> = events
            .iter()
            .map(|e| (e.t, e.block, e.edge, e.information))
            .collect();
        assert_eq!(
            rows,
            vec![
                (1.0, CalibrationBlock::Translation, Edge::Start, 1.0),
                (1.1, CalibrationBlock::TimeOffset, Edge::Start, 0.5),
                (1.1, CalibrationBlock::TimeOffset, Edge::End, 0.5),
                (1.2, CalibrationBlock::Translation, Edge::End, 3.0),
                (1.4, CalibrationBlock::Translation, Edge::Start, 4.0),
                (1.4, CalibrationBlock::Translation, Edge::End, 4.0),
            ]
        );
        assert!(events.iter().all(|e| e.reason == "information"));
        // A held direction of the motion at the same times is a stretch of its own.
        let held = InformationFlag {
            source: FlagSource::Motion(Motion::OneAxisRotation),
            rewound_to: None,
            ..flags[0]
        };
        let both = information_events(&[flags[0], held], 0.1);
        let reasons: Vec<&str> = both.iter().map(|e| e.reason.as_str()).collect();
        assert_eq!(reasons.len(), 4);
        assert_eq!(
            reasons
                .iter()
                .filter(|r| **r == "motion-held:one-axis-rotation")
                .count(),
            2
        );
    }

    #[test]
    fn stretches_split_at_class_changes_and_flags_open_and_close() {
        let timeline = [
            at(1.0, Motion::Random),
            at(1.1, Motion::Random),
            at(1.2, Motion::OneAxisRotation),
            at(1.3, Motion::OneAxisRotation),
            at(1.4, Motion::Random),
        ];
        let s = stretches(&timeline);
        assert_eq!(s.len(), 3);
        assert_eq!((s[1].start, s[1].end), (1.2, 1.4));
        let events = motion_events(&s, false, &Rot3::identity());
        assert_eq!(events.len(), 2);
        assert_eq!((events[0].t, events[0].edge), (1.2, Edge::Start));
        assert_eq!((events[1].t, events[1].edge), (1.4, Edge::End));
        let csv = degeneracy_csv(&events);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[1],
            "1200000000,translation,0,1,0,motion:one-axis-rotation,0,start"
        );
        let text = summary(&s, false);
        assert!(
            text.contains("flagged (degenerate motion): 0.20 s"),
            "{text}"
        );
    }
}
