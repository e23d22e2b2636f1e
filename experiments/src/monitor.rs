//! The motion monitor's detection experiment: the chained scenario (`scenarios/monitor.toml`)
//! simulated for several seeds, the MSCKF run on each, the classifier fed the noisy IMU and the
//! MSCKF's estimated orientation, velocity and biases (no ground truth), and scored against the
//! chain's labels.
//!
//! Scores, over the classifier's samples (one per MSCKF update) outside transitions:
//!
//! - per class, precision `TP / (TP + FP)` and recall `TP / (TP + FN)`, twice: over *all* samples of
//!   the segments, and over the *settled* ones, whose whole window lies inside the segment
//!   (`t - window_s >= segment start`; the first `window_s` of a segment is the detector's latency);
//! - per degenerate segment, the latency from its start to the first sample with its class (and,
//!   for the rotating classes, its axis within [`AXIS_TOLERANCE`]);
//! - false flags: samples of random segments after their first second classified as a class with
//!   unsupported directions.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use vicalib_filter::{run_msckf, MsckfConfig};
use vicalib_shared::atomic::write_atomic;
use vicalib_shared::dataset::Dataset;
use vicalib_shared::geometry::Vec3;
use vicalib_shared::monitor::{
    monitor_history, unsupported_directions, Classification, MotionMonitorConfig,
};
use vicalib_shared::sim::{simulate_along, SimConfig};
use vicalib_shared::trajectory::{ChainConfig, ChainedTrajectory, Motion};

use crate::monitor_protection::run_protection_experiment;
use crate::plots::{line_plot, Line};

/// Largest angle (rad) between a detected and the true rotation axis for a detection to count.
pub const AXIS_TOLERANCE: f64 = 0.2;

/// `scenarios/monitor.toml`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorScenario {
    pub runs: u32,
    pub first_seed: u64,
    #[serde(default)]
    pub chain: ChainConfig,
    #[serde(default)]
    pub monitor: MotionMonitorConfig,
}

impl MonitorScenario {
    /// The built-in scenario.
    pub fn builtin() -> Self {
        toml::from_str(include_str!("../scenarios/monitor.toml"))
            .expect("the built-in scenario parses")
    }
}

/// Sample counts of one class.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub tp: usize,
    pub fp: usize,
    pub fn_: usize,
}

impl Counts {
    fn add(&mut self, other: &Counts) {
        self.tp += other.tp;
        self.fp += other.fp;
        self.fn_ += other.fn_;
    }
}

/// The scores of one seed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SeedScores {
    pub seed: u64,
    /// Per class name: counts over all and over settled samples.
    pub all: BTreeMap<String, Counts>,
    pub settled: BTreeMap<String, Counts>,
    /// Per degenerate segment: (class, latency in s; `None`: never detected).
    pub latencies: Vec<(String, Option<f64>)>,
    /// Samples of random segments after their first second with a degenerate class, and how many
    /// such samples there were.
    pub false_flags: usize,
    pub random_samples: usize,
}

/// Whether the class has directions it cannot support (a degenerate segment).
pub fn is_degenerate(motion: Motion) -> bool {
    let class = Classification { motion, axis: None };
    !unsupported_directions(&class, false, &vicalib_shared::geometry::Rot3::identity()).is_empty()
}

/// Scores one timeline against the chain's labels; `axis` the true rotation axis in {I}.
pub fn score(
    seed: u64,
    chain: &ChainedTrajectory,
    timeline: &[(f64, Classification)],
    window_s: f64,
    axis: Vec3,
) -> SeedScores {
    let mut scores = SeedScores {
        seed,
        ..SeedScores::default()
    };
    let segments = chain.segments();
    for &(t, class) in timeline {
        let Some(&(label, start, _)) = segments.iter().find(|(_, s, e)| *s <= t && t <= *e) else {
            continue;
        };
        let settled = t - window_s >= start;
        for (motion, counts) in [(label, true), (class.motion, false)] {
            let hit = class.motion == label;
            for (map, use_it) in [(&mut scores.all, true), (&mut scores.settled, settled)] {
                if !use_it {
                    continue;
                }
                let c = map.entry(motion.name().to_string()).or_default();
                match (hit, counts) {
                    (true, true) => c.tp += 1,
                    (false, true) => c.fn_ += 1,
                    (false, false) => c.fp += 1,
                    (true, false) => {}
                }
            }
        }
        if label == Motion::Random && t >= start + 1.0 {
            scores.random_samples += 1;
            scores.false_flags += usize::from(is_degenerate(class.motion));
        }
    }
    for &(label, start, end) in &segments {
        if !is_degenerate(label) {
            continue;
        }
        let first = timeline.iter().find(|(t, c)| {
            *t >= start
                && *t <= end
                && c.motion == label
                && c.axis.is_none_or(|a| {
                    label == Motion::StraightLine || a.angle(&axis) < AXIS_TOLERANCE
                })
        });
        scores
            .latencies
            .push((label.name().to_string(), first.map(|(t, _)| t - start)));
    }
    scores
}

/// The simulated chain of one seed (the simulator's defaults otherwise).
pub fn simulate_seed(
    scenario: &MonitorScenario,
    chain: &ChainedTrajectory,
    seed: u64,
) -> Result<Dataset, String> {
    let config = SimConfig {
        seed,
        motion_parameters: scenario.chain.motion_parameters.clone(),
        ..SimConfig::default()
    };
    simulate_along(&config, chain).map_err(|e| format!("seed {seed}: {e}"))
}

/// The timeline of one seed: simulate the chain, run the MSCKF, classify its estimates.
pub fn run_seed(
    scenario: &MonitorScenario,
    chain: &ChainedTrajectory,
    seed: u64,
) -> Result<Vec<(f64, Classification)>, String> {
    let dataset = simulate_seed(scenario, chain, seed)?;
    let history =
        run_msckf(&dataset, &MsckfConfig::default()).map_err(|e| format!("seed {seed}: {e}"))?;
    Ok(monitor_history(&dataset, &history, &scenario.monitor).timeline)
}

/// Runs the experiment (`runs` overrides the scenario's count) and writes `monitor.json`,
/// `monitor.md` and `monitor-timeline.svg` (the first seed) into `out`, then the protection part
/// ([`run_protection_experiment`], appended to the markdown); returns the markdown.
pub fn run_monitor_experiment(
    scenario: &MonitorScenario,
    runs: Option<u32>,
    out: &Path,
) -> Result<String, String> {
    scenario.monitor.validate()?;
    let chain = ChainedTrajectory::new(&scenario.chain).map_err(|e| e.to_string())?;
    let axis = Vec3::from(scenario.chain.motion_parameters.axis).normalize();
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let seeds: Vec<u64> = (0..runs.unwrap_or(scenario.runs))
        .map(|i| scenario.first_seed + u64::from(i))
        .collect();
    let mut all = Vec::new();
    for &seed in &seeds {
        let timeline = run_seed(scenario, &chain, seed)?;
        if all.is_empty() {
            timeline_plot(&out.join("monitor-timeline.svg"), &chain, &timeline, seed)?;
        }
        all.push(score(
            seed,
            &chain,
            &timeline,
            scenario.monitor.window_s,
            axis,
        ));
    }
    let json = serde_json::to_string_pretty(&all).map_err(|e| e.to_string())?;
    write_atomic(&out.join("monitor.json"), json.as_bytes())
        .map_err(|e| format!("{}: {e}", out.display()))?;
    let mut md = markdown(&all);
    md.push_str("\n## Protection\n\n");
    md.push_str(&run_protection_experiment(scenario, &chain, &seeds, out)?);
    write_atomic(&out.join("monitor.md"), md.as_bytes())
        .map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(md)
}

/// Tables over all seeds: precision and recall per class (all / settled samples), latency (mean and
/// largest over seeds), false flags.
pub fn markdown(scores: &[SeedScores]) -> String {
    let mut total_all: BTreeMap<String, Counts> = BTreeMap::new();
    let mut total_settled: BTreeMap<String, Counts> = BTreeMap::new();
    let mut latencies: BTreeMap<String, Vec<Option<f64>>> = BTreeMap::new();
    for s in scores {
        for (k, c) in &s.all {
            total_all.entry(k.clone()).or_default().add(c);
        }
        for (k, c) in &s.settled {
            total_settled.entry(k.clone()).or_default().add(c);
        }
        for (k, l) in &s.latencies {
            latencies.entry(k.clone()).or_default().push(*l);
        }
    }
    let mut md = format!(
        "Seeds {}; samples at the MSCKF's updates (10 Hz), transitions excluded.\n\n",
        scores
            .iter()
            .map(|s| s.seed.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    md.push_str("| class | precision (all) | recall (all) | precision (settled) | recall (settled) | latency mean (s) | latency max (s) | missed segments |\n|---|---|---|---|---|---|---|---|\n");
    for (class, c) in &total_all {
        let s = total_settled.get(class).copied().unwrap_or_default();
        let lat = latencies.get(class).cloned().unwrap_or_default();
        let found: Vec<f64> = lat.iter().flatten().copied().collect();
        let (mean, max) = if found.is_empty() {
            ("-".to_string(), "-".to_string())
        } else {
            (
                format!("{:.2}", found.iter().sum::<f64>() / found.len() as f64),
                format!("{:.2}", found.iter().copied().fold(0.0, f64::max)),
            )
        };
        let missed = if lat.is_empty() {
            "-".to_string()
        } else {
            (lat.len() - found.len()).to_string()
        };
        let _ = writeln!(
            md,
            "| {class} | {} | {} | {} | {} | {mean} | {max} | {missed} |",
            ratio(c.tp, c.fp),
            ratio(c.tp, c.fn_),
            ratio(s.tp, s.fp),
            ratio(s.tp, s.fn_)
        );
    }
    let flags: usize = scores.iter().map(|s| s.false_flags).sum();
    let samples: usize = scores.iter().map(|s| s.random_samples).sum();
    let _ = writeln!(
        md,
        "\nFalse flags in random segments after their first second: {flags} of {samples} samples."
    );
    md
}

/// `tp / (tp + other)` to three decimals, `-` when both are zero.
fn ratio(tp: usize, other: usize) -> String {
    if tp + other == 0 {
        "-".to_string()
    } else {
        format!("{:.3}", tp as f64 / (tp + other) as f64)
    }
}

/// Labels and classes over time for one seed (class index as in `Motion::ALL`; -1: transition).
fn timeline_plot(
    path: &Path,
    chain: &ChainedTrajectory,
    timeline: &[(f64, Classification)],
    seed: u64,
) -> Result<(), String> {
    let index = |m: Motion| Motion::ALL.iter().position(|x| *x == m).unwrap_or(0) as f64;
    let truth = timeline
        .iter()
        .map(|(t, _)| (*t, chain.label(*t).map_or(-1.0, index)))
        .collect();
    let detected = timeline
        .iter()
        .map(|(t, c)| (*t, index(c.motion)))
        .collect();
    line_plot(
        path,
        &format!("motion monitor, chained scenario, seed {seed}"),
        "class index (docs/MONITOR.md)",
        &[
            Line {
                name: "label".into(),
                points: truth,
                dashed: false,
            },
            Line {
                name: "classified".into(),
                points: detected,
                dashed: true,
            },
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::trajectory::ChainSegment;

    #[test]
    fn scores_count_hits_misses_latency_and_false_flags() {
        let segment = |motion| ChainSegment {
            motion,
            duration: 4.0,
        };
        let config = ChainConfig {
            segments: vec![segment(Motion::Random), segment(Motion::OneAxisRotation)],
            ..ChainConfig::default()
        };
        let chain = ChainedTrajectory::new(&config).unwrap();
        let (y, x) = (Some(Vec3::y()), Some(Vec3::x()));
        // Random segment [0, 4]: one false flag at 2.0 s; transition [4, 4.5]; one-axis rotation
        // [4.5, 8.5]: random until 5.0 s, then the wrong axis (right class, not a detection), random
        // again at 5.5 s, found with its axis at 6.0 s.
        let timeline: Vec<(f64, Classification)> = (0..=85)
            .map(|i| {
                let t = f64::from(i) * 0.1;
                let (motion, axis) = match i {
                    20 => (Motion::StraightLine, None),
                    0..=49 => (Motion::Random, None),
                    50..=54 => (Motion::OneAxisRotation, x),
                    55..=59 => (Motion::Random, None),
                    _ => (Motion::OneAxisRotation, y),
                };
                (t, Classification { motion, axis })
            })
            .collect();
        let s = score(7, &chain, &timeline, 1.0, Vec3::y());
        assert_eq!((s.false_flags, s.random_samples), (1, 31));
        assert_eq!(s.latencies.len(), 1);
        let latency = s.latencies[0].1.unwrap();
        assert!((latency - 1.5).abs() < 1e-9, "{latency}");
        // 41 samples in each segment; precision and recall count the class, not the axis.
        let oar = s.all["one-axis-rotation"];
        assert_eq!((oar.tp, oar.fp, oar.fn_), (31, 0, 10));
        let random = s.all["random"];
        assert_eq!((random.tp, random.fp, random.fn_), (40, 10, 1));
        // Settled: t - 1 >= 4.5, so only the second random stretch is missed.
        assert_eq!(s.settled["one-axis-rotation"].fn_, 5);
        let md = markdown(&[s]);
        assert!(md.contains("| one-axis-rotation | 1.000 | 0.756 |"), "{md}");
    }
}
