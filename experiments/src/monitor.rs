//! The motion monitor's detection experiment: the chained scenario (`scenarios/monitor.toml`)
//! simulated for several seeds (with `[chain] randomize`, each seed its own chain: durations, axes,
//! rates, speeds), the MSCKF run on each, the classifier fed the noisy IMU and the MSCKF's
//! estimated orientation, velocity and biases (no ground truth), and scored against the chain.
//!
//! Per class, precision `TP / (TP + FP)` and recall `TP / (TP + FN)` over the classifier's samples
//! (one per MSCKF update), with three labelings of a sample at `t`, whose window is
//! `(t - window_s, t]`:
//!
//! - *instant*: the label of the segment `t` lies in (samples inside transitions left out);
//! - *window*: the window-truth label ([`window_truth`]: the most specific primitive the true
//!   motion satisfies over the whole window, from the chain's definitions), over every sample,
//!   those whose window truth is ambiguous left out and counted;
//! - *settled*: the instant label, only samples whose whole window lies inside the segment
//!   (`t - window_s >= segment start`).
//!
//! The three count the class; for the window labeling, the correct samples of a class with an axis
//! are also checked against the true axis ([`AXIS_TOLERANCE`], signed). Events:
//!
//! - a degenerate segment is *detected* when some sample inside it has its class and, for the
//!   classes with an axis (the rotating ones), its axis within [`AXIS_TOLERANCE`]; its latency is
//!   from its start to the first such sample;
//! - a *flagged stretch* is a run of consecutive samples of one degenerate class; it is false when
//!   none of its samples has that class as window truth (ambiguous samples match nothing);
//! - false flags: samples of random segments after their first second classified as a class with
//!   unsupported directions; with them, how many of those samples have a window whose noise-free
//!   rate turns about at most one axis at `T_rot` ([`TrueRateCheck`]), flagged or not, and the
//!   same count over the random primitive's own first 2000 s ([`RandomPrimitiveScan`]):
//!   the window truth calls every random window random, whatever its rates.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::str::FromStr;

use vicalib_filter::{run_msckf, MsckfConfig};
use vicalib_shared::atomic::write_atomic;
use vicalib_shared::dataset::{read_text, toml_error, Dataset};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::monitor::motion::rotation_axes;
use vicalib_shared::monitor::{
    monitor_history, unsupported_directions, Classification, MotionMonitorConfig,
};
use vicalib_shared::sim::{simulate_along, SimConfig};
use vicalib_shared::trajectory::window_truth::{describe, label, window_truth, WindowTruth};
use vicalib_shared::trajectory::{
    build_motion, ChainConfig, ChainedTrajectory, Motion, MotionConfig, PlannedSegment, Trajectory,
};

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
        Self::parse(
            include_str!("../scenarios/monitor.toml"),
            "built-in scenario 'monitor'",
        )
        .expect("the built-in scenario parses")
    }

    /// A scenario file in the format of `scenarios/monitor.toml` (e.g. with `randomize = false`
    /// for the fixed chain). A TOML error names the file and the line; a bad value the file and
    /// the key.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = read_text(path).map_err(|e| e.to_string())?;
        Self::parse(&text, &path.display().to_string())
    }

    fn parse(text: &str, origin: &str) -> Result<Self, String> {
        let s: Self = toml::from_str(text)
            .map_err(|e| toml_error(Path::new(origin), text, &e).to_string())?;
        if s.runs == 0 {
            return Err(format!("{origin}: key 'runs': expected at least 1"));
        }
        s.monitor.validate().map_err(|e| format!("{origin}: {e}"))?;
        ChainedTrajectory::for_seed(&s.chain, s.first_seed)
            .map_err(|e| format!("{origin}: [chain]: {e}"))?;
        Ok(s)
    }
}

/// The parts of the experiment (`--only`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MonitorPart {
    Detection,
    Protection,
}

impl FromStr for MonitorPart {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "detection" => Ok(Self::Detection),
            "protection" => Ok(Self::Protection),
            _ => Err(format!(
                "--only: unknown part `{s}` of the monitor experiment (expected detection or protection)"
            )),
        }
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

/// Counts one sample of true class `truth` classified as `class`.
fn tally(map: &mut BTreeMap<String, Counts>, truth: Motion, class: Motion) {
    if truth == class {
        map.entry(truth.name().to_string()).or_default().tp += 1;
    } else {
        map.entry(truth.name().to_string()).or_default().fn_ += 1;
        map.entry(class.name().to_string()).or_default().fp += 1;
    }
}

/// Whether a detected axis agrees with the true one (within [`AXIS_TOLERANCE`]); true when either
/// has none (e.g. `straight-line`, whose true label carries no axis).
pub fn axis_agrees(detected: Option<Vec3>, truth: Option<Vec3>) -> bool {
    match (detected, truth) {
        (Some(a), Some(k)) => a.angle(&k) < AXIS_TOLERANCE,
        _ => true,
    }
}

/// The scores of one seed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SeedScores {
    pub seed: u64,
    /// The seed's chain.
    pub chain: Vec<PlannedSegment>,
    /// Per class name: counts with the instant, window-truth and settled labels.
    pub instant: BTreeMap<String, Counts>,
    pub window: BTreeMap<String, Counts>,
    pub settled: BTreeMap<String, Counts>,
    /// Samples scored with the window-truth label, and those left out as ambiguous.
    pub window_samples: usize,
    pub ambiguous: usize,
    /// Window-truth samples and their misclassified ones, by where the window lies
    /// ([`WINDOW_PLACES`]).
    pub window_places: [(usize, usize); 3],
    /// Per class (window truth): correct samples whose class has an axis, and those of them
    /// whose axis agrees.
    pub axis: BTreeMap<String, (usize, usize)>,
    /// Per degenerate segment: (class, latency in s; `None`: never detected).
    pub latencies: Vec<(String, Option<f64>)>,
    /// Per degenerate class: flagged stretches and false ones.
    pub stretches: BTreeMap<String, (usize, usize)>,
    /// Samples of random segments after their first second with a degenerate class, and how many
    /// such samples there were.
    pub false_flags: usize,
    pub random_samples: usize,
    /// Of those samples, the ones whose window's true rate turns about at most one axis
    /// ([`TrueRateCheck`]), and the flagged ones among them.
    pub random_one_axis: usize,
    pub false_flags_one_axis: usize,
    /// The times (s) of the false flags, in order (absent from files written before the field).
    #[serde(default)]
    pub false_flag_times: Vec<f64>,
}

/// How [`score`] judges the true motion of a random segment's window `(t - W, t]`: the
/// classifier's count of rotation axes ([`rotation_axes`], `sqrt(l_i(mean(w w^T))) > t_rot`) on
/// the chain's noise-free rate `w_I`, sampled every `dt` back from `t`. At most one axis is what
/// the rotation rule of every degenerate class of the chain asks of the rate (none or one), so such
/// a window's rates alone do not make it random, whatever the segment's label.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrueRateCheck {
    /// `T_rot` (rad/s), the classifier's.
    pub t_rot: f64,
    /// Sampling period (s), the IMU's.
    pub dt: f64,
}

impl TrueRateCheck {
    /// The rate samples of a window of `window_s`: `floor(window_s / dt)`, with a margin for the
    /// round-off of the quotient.
    fn samples(&self, window_s: f64) -> usize {
        (window_s / self.dt * (1.0 + 1e-9)).floor().max(1.0) as usize
    }

    fn at_most_one_axis(&self, rates: &[Vec3]) -> bool {
        rotation_axes(rates, self.t_rot).is_some_and(|axes| axes <= 1)
    }

    /// Whether the true rate of `trajectory` at `t, t - dt, ...` over `(t - window_s, t]` (those
    /// from the trajectory's start on) turns about at most one axis; `false` without a sample.
    fn one_axis(&self, trajectory: &dyn Trajectory, t: f64, window_s: f64) -> bool {
        let rates: Vec<Vec3> = (0..self.samples(window_s))
            .map(|j| t - j as f64 * self.dt)
            .take_while(|&s| s >= trajectory.start())
            .map(|s| trajectory.kinematics(s).w_i)
            .collect();
        self.at_most_one_axis(&rates)
    }
}

/// The random primitive's own windows ([`RandomPrimitiveScan::of`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RandomPrimitiveScan {
    /// Local time scanned (s), from 0.
    pub span_s: f64,
    /// Spacing of the window ends (s).
    pub step_s: f64,
    pub windows: usize,
    /// Windows whose rate turns about at most one axis ([`TrueRateCheck`]).
    pub one_axis: usize,
    /// The end (s, local time) of the first of them.
    pub first_one_axis: Option<f64>,
}

/// The span and spacing the experiment scans the random primitive with.
pub const RANDOM_PRIMITIVE_SPAN_S: f64 = 2000.0;
pub const RANDOM_PRIMITIVE_STEP_S: f64 = 0.1;

impl RandomPrimitiveScan {
    /// `random` with `parameters` from local time 0 to `span_s`: windows of `window_s` ending every
    /// `step_s` (a whole number of `check.dt`, rounded) from `window_s` on, each judged as in
    /// [`TrueRateCheck`] on the rate sampled at the multiples of `dt`. The chain's draws only rotate
    /// the primitive's rates (no rate magnitude or axis count changes), so a random segment that
    /// starts it at local time 0 (no `random_time_origin_s`) meets the first `duration` seconds of
    /// this scan, and one with a drawn origin another stretch of it.
    pub fn of(
        parameters: &MotionConfig,
        check: &TrueRateCheck,
        window_s: f64,
        span_s: f64,
        step_s: f64,
    ) -> Result<Self, String> {
        let primitive =
            build_motion(Motion::Random, parameters, span_s).map_err(|e| format!("random: {e}"))?;
        let last = (span_s / check.dt).floor() as usize;
        let rates: Vec<Vec3> = (0..=last)
            .map(|j| primitive.kinematics(j as f64 * check.dt).w_i)
            .collect();
        let (n, stride) = (
            check.samples(window_s),
            (step_s / check.dt).round().max(1.0) as usize,
        );
        let mut scan = Self {
            span_s,
            step_s,
            windows: 0,
            one_axis: 0,
            first_one_axis: None,
        };
        for end in (n..=last).step_by(stride) {
            scan.windows += 1;
            if check.at_most_one_axis(&rates[end + 1 - n..=end]) {
                scan.one_axis += 1;
                let t = end as f64 * check.dt;
                scan.first_one_axis = scan.first_one_axis.or(Some(t));
            }
        }
        Ok(scan)
    }

    fn markdown(&self) -> String {
        let first = self.first_one_axis.map_or_else(
            || "none does".to_string(),
            |t| format!("the first ends at {t:.1} s local time"),
        );
        format!(
            "\nThe random primitive itself (local time 0-{:.0} s, a window ending every {} s): {} of \
             {} windows ({:.1}%) turn about at most one axis at `T_rot`; {first}.\n",
            self.span_s,
            self.step_s,
            self.one_axis,
            self.windows,
            100.0 * self.one_axis as f64 / self.windows.max(1) as f64
        )
    }
}

/// Where a window lies: inside one segment; over a whole transition (both neighbours' own
/// motion in it); over part of one only (the window's oldest or newest end inside the blend,
/// where one side enters with the smooth step's small weight).
pub const WINDOW_PLACES: [&str; 3] = [
    "inside one segment",
    "over a whole transition",
    "over part of a transition",
];

/// The index in [`WINDOW_PLACES`] of the window `(from, to]` over `segments`.
fn window_place(segments: &[(Motion, f64, f64)], from: f64, to: f64) -> usize {
    if segments.iter().any(|(_, s, e)| *s <= from && to <= *e) {
        0
    } else if segments
        .windows(2)
        .any(|pair| from <= pair[0].2 && pair[1].1 <= to)
    {
        1
    } else {
        2
    }
}

/// The start of a random segment left out of its false flags (s): the issue's "no flag during
/// random segments after the first second".
pub const RANDOM_GRACE_S: f64 = 1.0;

/// Whether `t` lies in a random segment of `segments` (`ChainedTrajectory::segments`: each
/// segment alone, its transitions outside it) at least [`RANDOM_GRACE_S`] after its start.
pub fn in_random_after_grace(segments: &[(Motion, f64, f64)], t: f64) -> bool {
    segments
        .iter()
        .any(|&(m, start, end)| m == Motion::Random && t >= start + RANDOM_GRACE_S && t <= end)
}

/// Whether the class has directions it cannot support (a degenerate segment).
pub fn is_degenerate(motion: Motion) -> bool {
    let class = Classification { motion, axis: None };
    !unsupported_directions(&class, false, &vicalib_shared::geometry::Rot3::identity()).is_empty()
}

/// The true axis of a segment's own label (rotating classes; `None` otherwise).
fn segment_axis(segment: &PlannedSegment) -> Option<Vec3> {
    match label(&[describe(segment)]) {
        WindowTruth::Label { axis, .. } => axis,
        WindowTruth::Ambiguous => None,
    }
}

/// Scores one timeline against `chain` (module doc).
pub fn score(
    seed: u64,
    chain: &ChainedTrajectory,
    timeline: &[(f64, Classification)],
    window_s: f64,
    check: &TrueRateCheck,
) -> SeedScores {
    let mut scores = SeedScores {
        seed,
        chain: chain.plan().to_vec(),
        ..SeedScores::default()
    };
    let segments = chain.segments();
    let truths: Vec<WindowTruth> = timeline
        .iter()
        .map(|(t, _)| window_truth(chain, t - window_s, *t))
        .collect();
    for (&(t, class), truth) in timeline.iter().zip(&truths) {
        match *truth {
            WindowTruth::Ambiguous => scores.ambiguous += 1,
            WindowTruth::Label { motion, axis } => {
                scores.window_samples += 1;
                tally(&mut scores.window, motion, class.motion);
                let place = &mut scores.window_places[window_place(&segments, t - window_s, t)];
                place.0 += 1;
                place.1 += usize::from(motion != class.motion);
                if motion == class.motion && axis.is_some() && class.axis.is_some() {
                    let entry = scores.axis.entry(motion.name().to_string()).or_default();
                    entry.0 += 1;
                    entry.1 += usize::from(axis_agrees(class.axis, axis));
                }
            }
        }
        let Some(&(label, start, _)) = segments.iter().find(|(_, s, e)| *s <= t && t <= *e) else {
            continue;
        };
        tally(&mut scores.instant, label, class.motion);
        if t - window_s >= start {
            tally(&mut scores.settled, label, class.motion);
        }
        if in_random_after_grace(&segments, t) {
            let (flagged, one_axis) = (
                is_degenerate(class.motion),
                check.one_axis(chain, t, window_s),
            );
            scores.random_samples += 1;
            scores.false_flags += usize::from(flagged);
            scores.random_one_axis += usize::from(one_axis);
            scores.false_flags_one_axis += usize::from(flagged && one_axis);
            if flagged {
                scores.false_flag_times.push(t);
            }
        }
    }
    for (&(motion, start, end), planned) in segments.iter().zip(chain.plan()) {
        if !is_degenerate(motion) {
            continue;
        }
        let truth_axis = segment_axis(planned);
        let first = timeline.iter().find(|(t, c)| {
            *t >= start && *t <= end && c.motion == motion && axis_agrees(c.axis, truth_axis)
        });
        scores
            .latencies
            .push((motion.name().to_string(), first.map(|(t, _)| t - start)));
    }
    let mut i = 0;
    while i < timeline.len() {
        let class = timeline[i].1.motion;
        let run = timeline[i..]
            .iter()
            .take_while(|(_, c)| c.motion == class)
            .count();
        if is_degenerate(class) {
            let matched = truths[i..i + run]
                .iter()
                .any(|w| matches!(w, WindowTruth::Label { motion, .. } if *motion == class));
            let entry = scores
                .stretches
                .entry(class.name().to_string())
                .or_default();
            entry.0 += 1;
            entry.1 += usize::from(!matched);
        }
        i += run;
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

/// The timeline of one seed (simulate the chain, run the MSCKF, classify its estimates) and the
/// check of its random segments' true motion with the same `T_rot`.
pub fn run_seed(
    scenario: &MonitorScenario,
    chain: &ChainedTrajectory,
    seed: u64,
) -> Result<(Vec<(f64, Classification)>, TrueRateCheck), String> {
    let dataset = simulate_seed(scenario, chain, seed)?;
    let history =
        run_msckf(&dataset, &MsckfConfig::default()).map_err(|e| format!("seed {seed}: {e}"))?;
    let report = monitor_history(&dataset, &history, &scenario.monitor);
    let check = TrueRateCheck {
        t_rot: report.thresholds.rotation,
        dt: 1.0 / dataset.sensor.imu.rate_hz,
    };
    Ok((report.timeline, check))
}

/// Runs the experiment (`runs` overrides the scenario's count; `only` one of its parts) and writes
/// into `out`: detection `monitor.json`, `monitor.md` and `monitor-timeline.svg` (the first seed),
/// and protection ([`run_protection_experiment`], appended to the markdown), each seed on its own
/// chain ([`ChainedTrajectory::for_seed`]; the fixed chain for every seed without
/// `[chain] randomize`). Returns the markdown.
pub fn run_monitor_experiment(
    scenario: &MonitorScenario,
    runs: Option<u32>,
    only: Option<MonitorPart>,
    out: &Path,
) -> Result<String, String> {
    scenario.monitor.validate()?;
    let runs = runs.unwrap_or(scenario.runs);
    if runs == 0 {
        return Err("monitor: --runs must be at least 1".into());
    }
    let seeds: Vec<u64> = (0..runs)
        .map(|i| scenario.first_seed.checked_add(u64::from(i)))
        .collect::<Option<_>>()
        .ok_or_else(|| {
            format!(
                "monitor: first seed {} with {runs} runs passes the largest seed, {}",
                scenario.first_seed,
                u64::MAX
            )
        })?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut md = String::new();
    let chains = seeds
        .par_iter()
        .map(|&seed| {
            ChainedTrajectory::for_seed(&scenario.chain, seed)
                .map_err(|e| format!("seed {seed}: {e}"))
        })
        .collect::<Result<Vec<_>, String>>()?;
    if only != Some(MonitorPart::Protection) {
        let runs = seeds
            .par_iter()
            .zip(&chains)
            .map(|(&seed, chain)| Ok((chain, run_seed(scenario, chain, seed)?)))
            .collect::<Result<Vec<_>, String>>()?;
        if let (Some((chain, (timeline, _))), Some(&seed)) = (runs.first(), seeds.first()) {
            timeline_plot(
                &out.join("monitor-timeline.svg"),
                chain,
                timeline,
                seed,
                scenario.monitor.window_s,
            )?;
        }
        let all: Vec<SeedScores> = seeds
            .iter()
            .zip(&runs)
            .map(|(&seed, (chain, (timeline, check)))| {
                score(seed, chain, timeline, scenario.monitor.window_s, check)
            })
            .collect();
        let json = serde_json::to_string_pretty(&all).map_err(|e| e.to_string())?;
        write_atomic(&out.join("monitor.json"), json.as_bytes())
            .map_err(|e| format!("{}: {e}", out.display()))?;
        md.push_str(&markdown(&all));
        if let Some((_, (_, check))) = runs.first() {
            let scan = RandomPrimitiveScan::of(
                &scenario.chain.motion_parameters,
                check,
                scenario.monitor.window_s,
                RANDOM_PRIMITIVE_SPAN_S,
                RANDOM_PRIMITIVE_STEP_S,
            )?;
            md.push_str(&scan.markdown());
        }
    }
    if only != Some(MonitorPart::Detection) {
        md.push_str("\n## Protection\n\n");
        md.push_str(&run_protection_experiment(scenario, &chains, &seeds, out)?);
    }
    write_atomic(&out.join("monitor.md"), md.as_bytes())
        .map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(md)
}

/// Sums a per-class map over the seeds.
fn total<T: Default + Clone>(
    scores: &[SeedScores],
    of: impl Fn(&SeedScores) -> &BTreeMap<String, T>,
    add: impl Fn(&mut T, &T),
) -> BTreeMap<String, T> {
    let mut out: BTreeMap<String, T> = BTreeMap::new();
    for s in scores {
        for (k, v) in of(s) {
            add(out.entry(k.clone()).or_default(), v);
        }
    }
    out
}

/// `a / b` to three decimals, `-` when `b` is zero.
fn fraction(a: usize, b: usize) -> String {
    if b == 0 {
        "-".to_string()
    } else {
        format!("{:.3}", a as f64 / b as f64)
    }
}

/// Tables over all seeds: per class precision and recall with the three labelings and the axis
/// agreement; per degenerate class the events (segments detected, latency mean and largest over
/// seeds, flagged stretches, false ones); ambiguous windows; false flags.
pub fn markdown(scores: &[SeedScores]) -> String {
    let add_counts = |a: &mut Counts, b: &Counts| a.add(b);
    let add_pair = |a: &mut (usize, usize), b: &(usize, usize)| {
        a.0 += b.0;
        a.1 += b.1;
    };
    let instant = total(scores, |s| &s.instant, add_counts);
    let window = total(scores, |s| &s.window, add_counts);
    let settled = total(scores, |s| &s.settled, add_counts);
    let axis = total(scores, |s| &s.axis, add_pair);
    let stretches = total(scores, |s| &s.stretches, add_pair);
    let mut latencies: BTreeMap<String, Vec<Option<f64>>> = BTreeMap::new();
    for s in scores {
        for (k, l) in &s.latencies {
            latencies.entry(k.clone()).or_default().push(*l);
        }
    }
    let durations: Vec<f64> = scores
        .iter()
        .flat_map(|s| s.chain.iter().map(|p| p.duration))
        .collect();
    let (shortest, longest) = durations
        .iter()
        .fold((f64::MAX, 0.0_f64), |(lo, hi), &d| (lo.min(d), hi.max(d)));
    let angles: Vec<f64> = scores
        .iter()
        .flat_map(|s| {
            let axes: Vec<Option<Vec3>> = s.chain.iter().map(segment_axis).collect();
            axes.windows(2)
                .filter_map(|pair| Some(pair[0]?.angle(&pair[1]?).to_degrees()))
                .collect::<Vec<_>>()
        })
        .collect();
    let adjacent = if angles.is_empty() {
        String::new()
    } else {
        let (lo, hi) = angles
            .iter()
            .fold((f64::MAX, 0.0_f64), |(lo, hi), &a| (lo.min(a), hi.max(a)));
        format!("; axes of adjacent rotating segments {lo:.0}-{hi:.0} deg apart")
    };
    let mut md = format!(
        "Seeds {}; samples at the MSCKF's updates (10 Hz); segment lengths {shortest:.2}-{longest:.2} s{adjacent}.\n\n",
        scores
            .iter()
            .map(|s| s.seed.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    md.push_str("| class | precision (instant) | recall (instant) | precision (window) | recall (window) | precision (settled) | recall (settled) | axis within 0.2 rad (window, correct samples) |\n|---|---|---|---|---|---|---|---|\n");
    let classes: std::collections::BTreeSet<&String> =
        instant.keys().chain(window.keys()).collect();
    for class in classes {
        let [i, w, s] =
            [&instant, &window, &settled].map(|m| m.get(class).copied().unwrap_or_default());
        let (checked, agreed) = axis.get(class).copied().unwrap_or_default();
        let axis_cell = if checked == 0 {
            "-".to_string()
        } else {
            format!("{agreed}/{checked}")
        };
        let _ = writeln!(
            md,
            "| {class} | {} | {} | {} | {} | {} | {} | {axis_cell} |",
            fraction(i.tp, i.tp + i.fp),
            fraction(i.tp, i.tp + i.fn_),
            fraction(w.tp, w.tp + w.fp),
            fraction(w.tp, w.tp + w.fn_),
            fraction(s.tp, s.tp + s.fp),
            fraction(s.tp, s.tp + s.fn_),
        );
    }
    md.push_str("\n| class | segments detected | latency mean (s) | latency max (s) | flagged stretches | false stretches |\n|---|---|---|---|---|---|\n");
    for (class, lat) in &latencies {
        let found: Vec<f64> = lat.iter().flatten().copied().collect();
        let (mean, max) = if found.is_empty() {
            ("-".to_string(), "-".to_string())
        } else {
            (
                format!("{:.2}", found.iter().sum::<f64>() / found.len() as f64),
                format!("{:.2}", found.iter().copied().fold(0.0, f64::max)),
            )
        };
        let (flagged, false_) = stretches.get(class).copied().unwrap_or_default();
        let _ = writeln!(
            md,
            "| {class} | {}/{} | {mean} | {max} | {flagged} | {false_} |",
            found.len(),
            lat.len()
        );
    }
    for (class, (flagged, false_)) in &stretches {
        if !latencies.contains_key(class) {
            let _ = writeln!(md, "| {class} | - | - | - | {flagged} | {false_} |");
        }
    }
    let sum = |f: fn(&SeedScores) -> usize| scores.iter().map(f).sum::<usize>();
    let (ambiguous, scored) = (sum(|s| s.ambiguous), sum(|s| s.window_samples));
    let _ = writeln!(
        md,
        "\nWindow truth ambiguous (left out of the window columns): {ambiguous} of {} samples.",
        ambiguous + scored
    );
    md.push_str("\n| window | samples (window truth) | misclassified |\n|---|---|---|\n");
    for (i, place) in WINDOW_PLACES.iter().enumerate() {
        let (n, wrong) = scores.iter().fold((0, 0), |(n, w), s| {
            (n + s.window_places[i].0, w + s.window_places[i].1)
        });
        let _ = writeln!(md, "| {place} | {n} | {wrong} ({}) |", fraction(wrong, n));
    }
    let (flags, samples) = (sum(|s| s.false_flags), sum(|s| s.random_samples));
    let (one_axis, flags_one_axis) = (sum(|s| s.random_one_axis), sum(|s| s.false_flags_one_axis));
    let _ = writeln!(
        md,
        "\nFalse flags in random segments after their first second: {flags} of {samples} samples. \
         The true rate over the window turns about at most one axis at `T_rot` (the classifier's \
         rotation-axis count on the noise-free rate) at {one_axis} of the {samples}, \
         {flags_one_axis} of the {flags} flagged.{}",
        false_flag_places(scores)
    );
    md
}

/// Where the false flags are: ` Flagged: seed S at t1, t2 s; ...` over the seeds with one, empty
/// without.
fn false_flag_places(scores: &[SeedScores]) -> String {
    let places: Vec<String> = scores
        .iter()
        .filter(|s| !s.false_flag_times.is_empty())
        .map(|s| {
            let times: Vec<String> = s
                .false_flag_times
                .iter()
                .map(|t| format!("{t:.2}"))
                .collect();
            format!("seed {} at {} s", s.seed, times.join(", "))
        })
        .collect();
    if places.is_empty() {
        String::new()
    } else {
        format!(" Flagged: {}.", places.join("; "))
    }
}

/// Labels and classes over time for one seed (class index as in `Motion::ALL`; instant label -1:
/// transition; window truth -2: ambiguous).
fn timeline_plot(
    path: &Path,
    chain: &ChainedTrajectory,
    timeline: &[(f64, Classification)],
    seed: u64,
    window_s: f64,
) -> Result<(), String> {
    let index = |m: Motion| Motion::ALL.iter().position(|x| *x == m).unwrap_or(0) as f64;
    let instant = timeline
        .iter()
        .map(|(t, _)| (*t, chain.label(*t).map_or(-1.0, index)))
        .collect();
    let window = timeline
        .iter()
        .map(|(t, _)| {
            let truth = match window_truth(chain, t - window_s, *t) {
                WindowTruth::Label { motion, .. } => index(motion),
                WindowTruth::Ambiguous => -2.0,
            };
            (*t, truth)
        })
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
                name: "instant label".into(),
                points: instant,
                dashed: false,
            },
            Line {
                name: "window truth".into(),
                points: window,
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
    use vicalib_shared::monitor::{classify_stream, MotionReport, StateSample, Thresholds};
    use vicalib_shared::trajectory::{ChainRanges, ChainSegment};

    /// The fixed chain of `motions`, 4 s each.
    fn chain_config(motions: [Motion; 2]) -> ChainConfig {
        ChainConfig {
            segments: motions
                .map(|motion| ChainSegment {
                    motion,
                    duration: 4.0,
                })
                .to_vec(),
            ..ChainConfig::default()
        }
    }

    fn chain_of(motions: [Motion; 2]) -> ChainedTrajectory {
        ChainedTrajectory::new(&chain_config(motions)).unwrap()
    }

    /// The check of the built-in scenario: `T_rot` at its 0.05 rad/s floor, a 400 Hz IMU.
    const CHECK: TrueRateCheck = TrueRateCheck {
        t_rot: 0.05,
        dt: 0.0025,
    };

    fn sample(i: i32, motion: Motion, axis: Option<Vec3>) -> (f64, Classification) {
        (f64::from(i) * 0.1, Classification { motion, axis })
    }

    #[test]
    fn scores_count_hits_misses_latency_stretches_and_false_flags() {
        let chain = chain_of([Motion::Random, Motion::OneAxisRotation]);
        let (y, x) = (Some(Vec3::y()), Some(Vec3::x()));
        // Random segment [0, 4]: one false flag at 2.0 s; transition [4, 4.5]; one-axis rotation
        // [4.5, 8.5]: random until 5.0 s, then the wrong axis (right class, not a detection), random
        // again at 5.5 s, found with its axis at 6.0 s.
        let timeline: Vec<(f64, Classification)> = (0..=85)
            .map(|i| match i {
                20 => sample(i, Motion::StraightLine, None),
                0..=49 => sample(i, Motion::Random, None),
                50..=54 => sample(i, Motion::OneAxisRotation, x),
                55..=59 => sample(i, Motion::Random, None),
                _ => sample(i, Motion::OneAxisRotation, y),
            })
            .collect();
        let s = score(7, &chain, &timeline, 1.0, &CHECK);
        assert_eq!((s.false_flags, s.random_samples), (1, 31));
        assert_eq!(s.false_flag_times.len(), 1);
        assert!((s.false_flag_times[0] - 2.0).abs() < 1e-12);
        // The random primitive's first 4 s hold no window about one axis.
        assert_eq!((s.random_one_axis, s.false_flags_one_axis), (0, 0));
        assert_eq!(s.latencies.len(), 1);
        let latency = s.latencies[0].1.unwrap();
        assert!((latency - 1.5).abs() < 1e-9, "{latency}");
        // Instant: 41 samples in each segment; precision and recall count the class, not the axis.
        let oar = s.instant["one-axis-rotation"];
        assert_eq!((oar.tp, oar.fp, oar.fn_), (31, 0, 10));
        let random = s.instant["random"];
        assert_eq!((random.tp, random.fp, random.fn_), (40, 10, 1));
        // Settled: t - 1 >= 4.5, so only the second random stretch is missed.
        assert_eq!(s.settled["one-axis-rotation"].fn_, 5);
        // Window truth: random while the window (t - 1, t] holds random or the blend (t < 5.5);
        // every sample scored (the transition's too) but the one at 0 s, whose window holds none
        // of the chain (ambiguous).
        assert_eq!((s.window_samples, s.ambiguous), (85, 1));
        let oar = s.window["one-axis-rotation"];
        assert_eq!((oar.tp, oar.fp, oar.fn_), (26, 5, 5));
        let random = s.window["random"];
        assert_eq!((random.tp, random.fp, random.fn_), (48, 5, 6));
        assert_eq!(s.axis["one-axis-rotation"], (26, 26));
        // Windows of 1 s: inside a segment for 1 <= t <= 4 and t >= 5.5; over the whole
        // transition [4, 4.5] for 4.5 <= t <= 5.0; over part of one otherwise (and before the
        // chain's start for t < 1). Misclassified: 2.0 s and 5.5-5.9 s (inside), 5.0 s (whole),
        // 5.1-5.4 s (part).
        assert_eq!(s.window_places, [(62, 6), (6, 1), (17, 4)]);
        // Stretches: straight line at 2.0 s and the wrong-axis one-axis rotation at 5.0 s cover
        // only random windows (false); the last one-axis rotation is true.
        assert_eq!(s.stretches["straight-line"], (1, 1));
        assert_eq!(s.stretches["one-axis-rotation"], (2, 1));
        assert_eq!(s.chain, chain.plan());
        let md = markdown(&[s]);
        assert!(
            md.contains(
                "| one-axis-rotation | 1.000 | 0.756 | 0.839 | 0.839 | 1.000 | 0.839 | 26/26 |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| one-axis-rotation | 1/1 | 1.50 | 1.50 | 2 | 1 |"),
            "{md}"
        );
        assert!(
            md.contains("ambiguous (left out of the window columns): 1 of 86"),
            "{md}"
        );
    }

    #[test]
    fn random_windows_whose_true_rate_turns_about_one_axis_are_counted() {
        // The random primitive's 1.5 s windows turn about at most one axis at 0.05 rad/s first
        // from local time 14.3 s on (`RandomPrimitiveScan`, below). A random segment that
        // starts its primitive at local time 12 s meets that stretch 2.3 s after its start; one
        // starting at 0 does not meet it in its 4 s.
        let chain_from = |origin: f64| {
            let config = ChainConfig {
                randomize: true,
                ranges: ChainRanges {
                    duration_s: [4.0, 4.0],
                    random_time_origin_s: [origin, origin],
                    ..ChainRanges::default()
                },
                ..chain_config([Motion::Random, Motion::OneAxisRotation])
            };
            ChainedTrajectory::for_seed(&config, 1).unwrap()
        };
        // Flags at 1.5 s (local 13.5 s) and 2.7 s (local 14.7 s).
        let timeline: Vec<(f64, Classification)> = (0..=85)
            .map(|i| match i {
                15 | 27 => sample(i, Motion::OneAxisRotation, Some(Vec3::y())),
                _ => sample(i, Motion::Random, None),
            })
            .collect();
        let s = score(1, &chain_from(12.0), &timeline, 1.5, &CHECK);
        assert_eq!((s.false_flags, s.false_flags_one_axis), (2, 1));
        // Measured: 11 samples, 2.3-3.3 s (local 14.3-15.3 s).
        assert!(
            (10..=12).contains(&s.random_one_axis),
            "{}",
            s.random_one_axis
        );
        let s = score(1, &chain_from(0.0), &timeline, 1.5, &CHECK);
        assert_eq!((s.false_flags, s.random_one_axis), (2, 0));
        let md = markdown(&[s.clone(), SeedScores { seed: 2, ..s }]);
        assert!(
            md.contains("turns about at most one axis at `T_rot` (the classifier's rotation-axis count on the noise-free rate) at 0 of the 62, 0 of the 4 flagged. \
                Flagged: seed 1 at 1.50, 2.70 s; seed 2 at 1.50, 2.70 s."),
            "{md}"
        );
    }

    #[test]
    fn the_random_primitive_turns_about_one_axis_in_a_few_percent_of_its_windows() {
        // docs/MONITOR.md, Detection: the random segments' own rates, at the scenario's defaults.
        let scenario = MonitorScenario::builtin();
        let params = &scenario.chain.motion_parameters;
        let scan = RandomPrimitiveScan::of(
            params,
            &CHECK,
            1.5,
            RANDOM_PRIMITIVE_SPAN_S,
            RANDOM_PRIMITIVE_STEP_S,
        )
        .unwrap();
        // Measured: 524 of 19986 windows (2.6%), the first ending at 14.3 s.
        println!("{scan:?}");
        assert_eq!((scan.windows, scan.one_axis), (19986, 524), "{scan:?}");
        let first = scan.first_one_axis.unwrap();
        assert!((first - 14.3).abs() < 0.05, "{first}");
        // On the chain's own sampling of the same windows (`TrueRateCheck::one_axis`).
        let primitive = build_motion(Motion::Random, params, 20.0).unwrap();
        assert!(CHECK.one_axis(&primitive, first, 1.5));
        assert!(!CHECK.one_axis(&primitive, first - 0.1, 1.5));
        let md = scan.markdown();
        assert!(
            md.contains("every 0.1 s): 524 of 19986 windows (2.6%) turn about"),
            "{md}"
        );
    }

    #[test]
    fn a_one_axis_rotation_over_the_seam_into_a_circle_about_its_axis_is_right() {
        // OAR(y) [0, 4], transition, circle(y) [4.5, 8.5]; the classifier says one-axis rotation
        // about y until 5.4 s, then circle: right by the window truth, false at the instant.
        let chain = chain_of([Motion::OneAxisRotation, Motion::CircularPlanar]);
        let timeline: Vec<(f64, Classification)> = (10..=85)
            .map(|i| match i {
                ..=54 => sample(i, Motion::OneAxisRotation, Some(Vec3::y())),
                _ => sample(i, Motion::CircularPlanar, Some(Vec3::y())),
            })
            .collect();
        let s = score(1, &chain, &timeline, 1.0, &CHECK);
        let (instant, window) = (
            s.instant["one-axis-rotation"],
            s.window["one-axis-rotation"],
        );
        assert_eq!((instant.tp, instant.fp, instant.fn_), (31, 10, 0));
        assert_eq!((window.tp, window.fp, window.fn_), (45, 0, 0));
        assert_eq!(s.window["circular-planar"].fn_, 0);
        assert_eq!(s.stretches["one-axis-rotation"], (1, 0));
    }

    /// The simulated chain of `seed` (the built-in scenario), its true states at the camera's
    /// 10 Hz, and the scenario's classifier thresholds for its IMU.
    fn seed_on_truth(
        scenario: &MonitorScenario,
        seed: u64,
    ) -> (ChainedTrajectory, Dataset, Vec<StateSample>, Thresholds) {
        let chain = ChainedTrajectory::for_seed(&scenario.chain, seed).unwrap();
        let data = simulate_seed(scenario, &chain, seed).unwrap();
        let stride = (data.sensor.imu.rate_hz / 10.0).round() as usize;
        let states: Vec<StateSample> = data
            .groundtruth
            .iter()
            .step_by(stride)
            .map(StateSample::from)
            .collect();
        let imu = &data.sensor.imu;
        let thresholds = scenario
            .monitor
            .thresholds(&imu.noise, 1.0 / imu.rate_hz, 0.1);
        (chain, data, states, thresholds)
    }

    #[test]
    fn seed_1000s_constant_rate_segment_fits_the_circle_too_and_is_called_by_the_better_fit() {
        // docs/MONITOR.md, Detection: that segment's settled windows satisfy both constant-rate
        // rules; the smaller residual (motion.rs) calls them constant-rate-accel, not circles.
        use vicalib_shared::trajectory::Trajectory;
        let scenario = MonitorScenario::builtin();
        let (chain, data, mut states, thresholds) = seed_on_truth(&scenario, 1000);
        let (motion, start, end) = chain.segments()[4];
        assert_eq!(motion, Motion::ConstantRateAccel);
        let k = Vec3::from(chain.plan()[4].parameters.axis).normalize();
        let t = 53.0;
        assert!(start + 1.5 <= t && t <= end, "[{start}, {end}]");
        let ks: Vec<_> = (0..=15)
            .map(|i| chain.kinematics(t - 1.5 + 0.1 * f64::from(i)))
            .collect();
        // v_GI within 26 deg of the rotation axis in {G}, so v_I = R_IG v_GI barely turns.
        let along = ks
            .iter()
            .map(|q| q.v_gi.normalize().dot(&(q.r_ig.inverse() * k)))
            .fold(1.0, f64::min);
        // RMS distance from the mean: at least the largest standard deviation the circle's rule
        // compares with T_v.
        let spread = |v_i: &[Vec3]| {
            let mean = v_i.iter().sum::<Vec3>() / v_i.len() as f64;
            (v_i.iter().map(|v| (v - mean).norm_squared()).sum::<f64>() / v_i.len() as f64).sqrt()
        };
        let v_i: Vec<Vec3> = ks.iter().map(|q| q.r_ig * q.v_gi).collect();
        assert!(along > 0.9, "{along}");
        assert!(
            spread(&v_i) < scenario.monitor.velocity_floor,
            "{}",
            spread(&v_i)
        );
        let truth = WindowTruth::Label {
            motion,
            axis: Some(k),
        };
        assert_eq!(window_truth(&chain, t - 1.5, t), truth);
        // Every settled window of the segment, classified on the noisy IMU and the true states
        // at the camera's 10 Hz: the circle's rule holds on each (constant v_I), and the class is
        // constant-rate-accel.
        states.retain(|s| s.t <= end);
        let settled: Vec<(f64, Classification)> =
            classify_stream(&data.imu, &states, 1.5, &thresholds)
                .into_iter()
                .filter(|(at, _)| *at - 1.5 >= start)
                .collect();
        assert!(settled.len() > 50, "{}", settled.len());
        let mut fit_the_circle = 0;
        for (at, c) in &settled {
            let v_i: Vec<Vec3> = states
                .iter()
                .filter(|s| s.t > at - 1.5 && s.t <= *at)
                .map(|s| s.state.r_ig * s.state.v_gi)
                .collect();
            fit_the_circle += usize::from(spread(&v_i) < thresholds.velocity);
            assert_eq!(c.motion, Motion::ConstantRateAccel, "{at}: {c:?}");
        }
        // Measured: 42 of the 110 settled windows on the true states (the MSCKF's estimates gave
        // 26 circles with the old row order).
        println!("{fit_the_circle} of {} fit the circle", settled.len());
        assert!(fit_the_circle >= 20, "{fit_the_circle}");
    }

    #[test]
    fn seeds_4000_and_4001_turn_about_one_axis_within_t_rot_where_random_segments_are_flagged() {
        // docs/MONITOR.md, Detection: on seeds 4000 and 4001, the two with false flags in random
        // segments (MSCKF-fed), the classifier on the noisy IMU and the true states at 10 Hz
        // flags one window each after a random segment's first second, and there the true motion
        // is a one-axis rotation within T_rot: the random primitive itself, not an estimate.
        use vicalib_shared::geometry::Mat3;
        use vicalib_shared::trajectory::Trajectory;
        let scenario = MonitorScenario::builtin();
        for seed in [4000, 4001] {
            let (chain, data, states, th) = seed_on_truth(&scenario, seed);
            let segments = chain.segments();
            let flagged: Vec<(f64, Classification)> = classify_stream(&data.imu, &states, 1.5, &th)
                .into_iter()
                .filter(|(t, c)| in_random_after_grace(&segments, *t) && is_degenerate(c.motion))
                .collect();
            // Measured: one window each, at 74.9 s and 77.3 s (14.7 s into the last random
            // segment), a one-axis rotation; true RMS rate 0.40 and 0.41 rad/s, 0.029 rad/s of it
            // off the axis.
            println!("{seed}: {flagged:?}");
            assert_eq!(flagged.len(), 1, "{seed}: {flagged:?}");
            let (t, c) = flagged[0];
            let random = WindowTruth::Label {
                motion: Motion::Random,
                axis: None,
            };
            assert_eq!(window_truth(&chain, t - 1.5, t), random, "{t}");
            assert_eq!(c.motion, Motion::OneAxisRotation, "{t}: {c:?}");
            let k = c.axis.unwrap();
            let off = Mat3::identity() - k * k.transpose();
            let rms = |f: &dyn Fn(Vec3) -> f64| {
                let n = 600;
                let sum: f64 = (0..n)
                    .map(|i| f(chain.kinematics(t - 1.5 * f64::from(i) / f64::from(n)).w_i).powi(2))
                    .sum();
                (sum / f64::from(n)).sqrt()
            };
            let (off_axis, rate) = (rms(&|w| (off * w).norm()), rms(&|w| w.norm()));
            println!("{seed} {t}: off the axis {off_axis:.4} of {rate:.3} rad/s");
            assert!(off_axis < th.rotation && rate > 5.0 * th.rotation, "{t}");
        }
    }

    #[test]
    fn the_circles_called_constant_rate_accel_with_drawn_origins_move_nearly_along_their_axis() {
        // docs/MONITOR.md, "Random segments from drawn time origins": the circles of seeds 1007,
        // 3008, 4009 and 5005 are called constant-rate-accel there. A circle keeps the body
        // velocity it entered with; on those four it lies within 21 deg of the axis, so `a_G =
        // w x v` is small and nearly constant over a window, and both constant-rate rules can
        // hold. The angle and `|a_G|` halfway through each of the 50 circles of 1000-5009:
        let mut scenario = MonitorScenario::builtin();
        scenario.chain.ranges.random_time_origin_s = [0.0, 1000.0];
        let mut circles: Vec<(f64, u64, f64)> = (1..=5)
            .flat_map(|set| (0..10).map(move |i| 1000 * set + i))
            .flat_map(|seed| {
                let chain = ChainedTrajectory::for_seed(&scenario.chain, seed).unwrap();
                let circles: Vec<(f64, u64, f64)> = chain
                    .segments()
                    .into_iter()
                    .zip(chain.plan())
                    .filter(|((m, _, _), _)| *m == Motion::CircularPlanar)
                    .map(|((_, s, e), planned)| {
                        let k = Vec3::from(planned.parameters.axis).normalize();
                        let mid = chain.kinematics(0.5 * (s + e));
                        let v_i = mid.r_ig * mid.v_gi;
                        let along = v_i.dot(&k);
                        let angle = (v_i - k * along).norm().atan2(along.abs()).to_degrees();
                        (angle, seed, mid.a_gi.norm())
                    })
                    .collect();
                circles
            })
            .collect();
        circles.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Measured: 1007 5.0 deg (|a_G| 0.06 m/s^2), 5005 7.0 (0.10), 4002 12.7 (0.21, called
        // a circle), 4009 16.3 (0.18), 3008 20.7 (0.12); then 23.5 deg and more.
        println!("{:?}", &circles[..6]);
        assert_eq!(circles.len(), 50);
        let closest: Vec<u64> = circles[..5].iter().map(|c| c.1).collect();
        assert_eq!(closest, [1007, 5005, 4002, 4009, 3008]);
        assert!(
            circles[4].0 < 21.0 && circles[5].0 > 23.0,
            "{:?}",
            &circles[..6]
        );
    }

    /// One seed of the built-in scenario with random segments from drawn time origins
    /// (0-1000 s), classified as in the evaluation: its chain, data, the MSCKF's states and the
    /// classifier's report on them.
    fn msckf_seed_with_drawn_origins(
        seed: u64,
    ) -> (ChainedTrajectory, Dataset, Vec<StateSample>, MotionReport) {
        let mut scenario = MonitorScenario::builtin();
        scenario.chain.ranges.random_time_origin_s = [0.0, 1000.0];
        let chain = ChainedTrajectory::for_seed(&scenario.chain, seed).unwrap();
        let data = simulate_seed(&scenario, &chain, seed).unwrap();
        let history = run_msckf(&data, &MsckfConfig::default()).unwrap();
        let report = monitor_history(&data, &history, &scenario.monitor);
        let states = history.samples.iter().map(StateSample::from).collect();
        (chain, data, states, report)
    }

    #[test]
    fn the_circles_called_constant_rate_accel_with_drawn_origins_fit_both_rules() {
        // docs/MONITOR.md, "Random segments from drawn time origins": which rule makes the
        // settled samples of those four circles constant-rate-accel, classified as in the
        // evaluation (noisy IMU, the MSCKF's states). Classified again with `T_a` = 0, where the
        // constant-rate-accel rule cannot hold, a window whose circle rule and its edge rule
        // hold is a circle; one where either fails falls to one-axis-rotation or above.
        let window = MonitorScenario::builtin().monitor.window_s;
        let per_seed: Vec<(u64, usize, usize)> = [1007, 3008, 4009, 5005]
            .par_iter()
            .map(|&seed| {
                let (chain, data, states, report) = msckf_seed_with_drawn_origins(seed);
                let without_accel = Thresholds {
                    acceleration: 0.0,
                    ..report.thresholds
                };
                let again = classify_stream(&data.imu, &states, window, &without_accel);
                let (_, start, end) = chain
                    .segments()
                    .into_iter()
                    .find(|s| s.0 == Motion::CircularPlanar)
                    .unwrap();
                let settled = |t: f64| t - window >= start && t <= end;
                let called: Vec<f64> = report
                    .timeline
                    .iter()
                    .filter(|(t, c)| settled(*t) && c.motion == Motion::ConstantRateAccel)
                    .map(|(t, _)| *t)
                    .collect();
                let circles = again
                    .iter()
                    .filter(|(t, c)| called.contains(t) && c.motion == Motion::CircularPlanar)
                    .count();
                (seed, called.len(), circles)
            })
            .collect();
        // Measured: every one of them is a circle again (20, 6, 4 and 11 samples, as in the
        // doc's per-seed settled counts): both rules hold there and the smaller residual picks
        // constant-rate-accel.
        println!("{per_seed:?}");
        assert_eq!(
            per_seed,
            [(1007, 20, 20), (3008, 6, 6), (4009, 4, 4), (5005, 11, 11)]
        );
    }

    #[test]
    fn random_windows_whose_true_rate_turns_about_one_axis_are_refused_by_the_sub_window_test() {
        // docs/MONITOR.md, "Random segments from drawn time origins": which rule refuses the
        // random windows whose noise-free rate turns about at most one axis at `T_rot`
        // (`TrueRateCheck`), on seeds 5000-5009 with drawn origins (the set with the most of
        // them, 70, none flagged), classified as in the evaluation. Per window: the rotation
        // axes above `T_rot` of the measured rate the classifier sees (noisy gyro, less the
        // MSCKF's bias), and the class with the edge rule's rate test switched off (a noise
        // multiple of 1e9; the thresholds and the sub-window test unchanged).
        let window = MonitorScenario::builtin().monitor.window_s;
        let per_seed: Vec<[usize; 4]> = (5000..5010u64)
            .into_par_iter()
            .map(|seed| {
                let (chain, data, states, report) = msckf_seed_with_drawn_origins(seed);
                let check = TrueRateCheck {
                    t_rot: report.thresholds.rotation,
                    dt: 1.0 / data.sensor.imu.rate_hz,
                };
                let no_rate_test = Thresholds {
                    noise_multiple: 1e9,
                    ..report.thresholds
                };
                let again = classify_stream(&data.imu, &states, window, &no_rate_test);
                let segments = chain.segments();
                // [one-axis windows, flagged, measured about one axis, flagged without the
                // rate test]
                let mut counts = [0; 4];
                for (&(t, class), &(_, without)) in report.timeline.iter().zip(&again) {
                    if !in_random_after_grace(&segments, t) || !check.one_axis(&chain, t, window) {
                        continue;
                    }
                    counts[0] += 1;
                    counts[1] += usize::from(is_degenerate(class.motion));
                    let b_g = states.iter().find(|s| s.t == t).unwrap().state.b_g;
                    let rates: Vec<Vec3> = data
                        .imu
                        .iter()
                        .filter(|s| s.t > t - window && s.t <= t)
                        .map(|s| s.w - b_g)
                        .collect();
                    counts[2] += usize::from(rotation_axes(&rates, check.t_rot) == Some(1));
                    counts[3] += usize::from(is_degenerate(without.motion));
                }
                counts
            })
            .collect();
        let total = per_seed
            .iter()
            .fold([0; 4], |acc, c| [0, 1, 2, 3].map(|k| acc[k] + c[k]));
        // Measured: all 70 have one measured axis above `T_rot`, so the one-axis rotation is a
        // candidate, and none is flagged even without the rate test. With one axis the
        // candidates are the constant-rate classes and the one-axis rotation, so the edge rule's
        // sub-window test refuses every one of them: in some 0.2 s sub-window the rate off the
        // axis is above `T_rot` (edges.rs).
        println!("{per_seed:?} {total:?}");
        assert_eq!(total, [70, 0, 70, 0]);
    }

    #[test]
    fn parts_parse_with_an_error_naming_the_choices() {
        assert_eq!(
            "detection".parse::<MonitorPart>(),
            Ok(MonitorPart::Detection)
        );
        let err = "both".parse::<MonitorPart>().unwrap_err();
        assert!(
            err.contains("`both`") && err.contains("detection or protection"),
            "{err}"
        );
    }
}
