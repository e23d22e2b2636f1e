//! `fault-seeds`: the fault handling of `filter/tests/faults.rs` and `smoother/tests/faults.rs`
//! over other seeds than the tests' own (0 and 1), for docs/RELIABILITY.md ("Over other seeds").
//!
//! ```text
//! cargo run --release -p vicalib-experiments --bin fault-seeds -- \
//!     [--first-seed 2000] [--seeds 10] [--duration 40]
//! ```
//!
//! For each seed, 40 s (`--duration`) of the default simulation (random motion, 1 px, 100
//! features a frame) with the fault settings of the tests, and the default estimator settings:
//!
//! - `prior`: the initial calibration 10 prior sigmas off (40 deg, 0.87 m, 0.2 s), the MSCKF with
//!   `reinitialize_on_inconsistency` on (the default, with `reinitialization.relinearize_updates`
//!   on and `reinitialization.restart_while_converging` off), with the restarts while converging
//!   too, without the iterated updates after a restart (plain EKF updates, the default before),
//!   with plain updates and the restarts while converging, and with the reaction off;
//! - `saturated`: the IMU clipped from 1 s on at the 99.8th percentile of that seed's clean
//!   readings (per sensor, over all components), the MSCKF given that range;
//! - the smoother on `prior` with the feature gate of its test (`feature_gate = 2.33`; it restarts
//!   its calibration at the report and while it converges, `restart_calibration_on_inconsistency`,
//!   and replays the run from its start at each restart within `restart_replay_horizon`), and the
//!   same without the replay (`restart_replay_horizon = 0`);
//! - both estimators without a fault, for the seed's own clean errors.
//!
//! It prints a Markdown table, a row per seed and a column per case: the final calibration
//! errors, rotation (deg) / translation (mm) ± the estimator's own final `p_CI` sigma / |t_d|
//! (ms), in bold where at or beyond the clean bounds (0.1 deg, 5 mm, 0.5 ms), and the
//! inconsistency reports and re-initializations (accepted by the guard / attempted) with the
//! MSCKF's restarts while converging after them, or the smoother's calibration restarts; then every
//! re-initialization of the MSCKF, with the calibration's error before it, the candidate's error
//! and whether the guard accepted it, or why it failed; then, per seed, how the rate initializer alone does over the 6 s
//! windows of the clean data ([`initializer_windows`]); then the count of seeds within the clean
//! bounds per case. Seeds run in parallel (rayon), each on its own data, so the output does not
//! depend on the thread count.
//!
//! The saturation settings repeat `saturated()` of `filter/tests/faults.rs` on purpose: this
//! program checks those settings on other seeds, and test code cannot be shared with a binary.

use rayon::prelude::*;
use std::cmp::Ordering;
use vicalib_filter::reinit::Reinitialization;
use vicalib_filter::state::FilterState;
use vicalib_filter::{feed_dataset, msckf::start_for, Msckf, MsckfConfig};
use vicalib_shared::calibration_init::{bearings, RateHistory};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{
    evaluate, EstimateSample, FinalCalibrationError, RunHistory, CLEAN_BOUNDS,
};
use vicalib_shared::geometry::{rotation_error, Rot3};
use vicalib_shared::sim::{simulate, FaultConfig, Saturation, SimConfig};
use vicalib_shared::state::{index, CalibrationBlock};
use vicalib_smoother::{run_smoother_detailed, SmootherConfig};

/// Default length of every run (s), as in the fault tests (`--duration` sets another).
const DURATION: f64 = 40.0;

/// The feature gate of the smoother's wrong-prior test (a normal quantile, 99%).
const SMOOTHER_GATE: f64 = 2.33;

/// One estimator run on one seed's faulty data.
struct Outcome {
    case: &'static str,
    /// The final calibration errors, or why there are none (the estimator stopped, or ended
    /// unhealthy).
    error: Result<FinalCalibrationError, String>,
    /// [`p_ci_sigma`].
    p_sigma: Option<f64>,
    reports: usize,
    /// `(accepted by the guard, attempted)`; `None` for the smoother, which does not re-initialize.
    reinitializations: Option<(usize, usize)>,
    /// One line per re-initialization attempt (MSCKF).
    details: Vec<String>,
    /// The smoother's calibration restarts (`restart_calibration_on_inconsistency`), or the
    /// MSCKF's restarts while converging after a re-initialization (`restart_while_converging`).
    restarts: Option<usize>,
}

/// `duration` seconds of the default simulation from `seed` with `faults`.
fn dataset(seed: u64, duration: f64, faults: FaultConfig) -> Dataset {
    let config = SimConfig {
        seed,
        duration: Some(duration),
        faults,
        ..SimConfig::default()
    };
    simulate(&config).expect("the default simulation runs")
}

/// The final calibration errors of `history` on `data`.
fn final_errors(data: &Dataset, history: &RunHistory) -> Result<FinalCalibrationError, String> {
    let truth = data
        .sensor
        .calibration_truth
        .ok_or("no calibration truth")?;
    let guess = data.sensor.calibration_initial.guess;
    evaluate(history, &data.groundtruth, &truth, &guess)
        .map(|e| e.final_calibration_error)
        .ok_or_else(|| "no estimate within the ground truth".to_owned())
}

/// The estimator's own final 1-sigma of `p_CI` (m): `sqrt(trace)` of its covariance block, to set
/// against the translation error (a slow but consistent convergence has the error within a few
/// of these).
fn p_ci_sigma(history: &RunHistory) -> Option<f64> {
    let p = &history.final_covariance.as_ref()?.covariance;
    Some(
        (index::P_CI..index::P_CI + 3)
            .map(|i| p[(i, i)])
            .sum::<f64>()
            .sqrt(),
    )
}

/// One line on the re-initialization `r` on `data`, `samples` the filter's estimates: its time
/// after the first IMU sample; the calibration's error before it, and the IMU state's (gyroscope
/// bias, attitude, position) at the last estimate before it; the candidate `R_CI` and `t_d`'s
/// errors, the initializer's figures and the guard's verdict with its rate costs, or why it failed.
fn attempt(r: &Reinitialization, data: &Dataset, samples: &[EstimateSample]) -> String {
    let truth = data
        .sensor
        .calibration_truth
        .expect("simulated data has a truth");
    let degrees = |a: &Rot3, b: &Rot3| rotation_error(a, b).norm().to_degrees();
    let imu = samples[..samples.partition_point(|s| s.t <= r.t)]
        .last()
        .map_or(String::new(), |s| {
            let k = data.groundtruth.partition_point(|g| g.t < s.t);
            let g = &data.groundtruth[k.min(data.groundtruth.len() - 1)].state;
            format!(
                " (IMU: b_g {:.1} mrad/s, attitude {:.2} deg, position {:.2} m off)",
                1e3 * (s.imu.b_g - g.b_g).norm(),
                degrees(&g.r_ig, &s.imu.r_ig),
                (s.imu.p_gi - g.p_gi).norm()
            )
        });
    let before = format!(
        "{:.2} s, from {:.1} deg, {:.0} mm, {:+.0} ms off{imu}",
        r.t - data.imu[0].t,
        degrees(&truth.r_ci, &r.old.r_ci),
        1e3 * (r.old.p_ci - truth.p_ci).norm(),
        1e3 * (r.old.t_d - truth.t_d)
    );
    match &r.outcome {
        Ok((c, e, g)) => format!(
            "{before}, candidate {:.2} deg, {:+.1} ms off (correlation {:.3}, {} rate pairs, residual {:.3} rad/s), {} (rate cost {:.2e} current, {:.2e} candidate, ratio {:.2})",
            degrees(&truth.r_ci, &c.r_ci),
            1e3 * (c.t_d - truth.t_d),
            e.correlation,
            e.pairs,
            e.residual,
            if g.accepts() { "accepted" } else { "rejected" },
            g.current,
            g.candidate,
            g.current / g.candidate
        ),
        Err(e) => format!("{before}: failed, {e}"),
    }
}

/// The MSCKF with `config` over `data`: its final errors, reports and re-initializations.
fn msckf(case: &'static str, data: &Dataset, config: &MsckfConfig) -> Outcome {
    let start = start_for(config.init.mode, &data.imu, &data.groundtruth).expect("a start");
    let mut filter = Msckf::new(config, &data.sensor, start).expect("a filter");
    let fed = feed_dataset(&mut filter, data, |_, _| {})
        .map_err(|e| e.to_string())
        .and_then(|()| filter.health().map_err(|e| e.to_string()));
    let history = RunHistory {
        estimator: "msckf".into(),
        settings: serde_json::Value::Null,
        samples: filter.take_estimates(),
        wall_time_s: 0.0,
        initial_covariance: None,
        final_covariance: filter.state().map(FilterState::joint_covariance),
    };
    let details = filter
        .reinitializations()
        .iter()
        .map(|r| attempt(r, data, &history.samples))
        .collect();
    let attempts = filter.reinitializations();
    Outcome {
        case,
        error: fed.and_then(|()| final_errors(data, &history)),
        p_sigma: p_ci_sigma(&history),
        reports: filter.inconsistencies().len(),
        reinitializations: Some((
            attempts.iter().filter(|r| r.accepted()).count(),
            attempts.len(),
        )),
        details,
        restarts: Some(filter.calibration_restarts().len()),
    }
}

/// The smoother with the feature gate over `data`, replaying its restarts for the default
/// horizon or, with `replay` false, not at all (`restart_replay_horizon = 0`).
fn smoother(case: &'static str, data: &Dataset, replay: bool) -> Outcome {
    let mut config = SmootherConfig {
        feature_gate: Some(SMOOTHER_GATE),
        ..SmootherConfig::default()
    };
    if !replay {
        config.restart_replay_horizon = 0.0;
    }
    let (error, p_sigma, reports, restarts) = match run_smoother_detailed(data, &config) {
        Ok(run) => (
            final_errors(data, &run.history),
            p_ci_sigma(&run.history),
            run.faults.inconsistencies.len(),
            run.faults.calibration_restarts.len(),
        ),
        Err(e) => (Err(e.to_string()), None, 0, 0),
    };
    Outcome {
        case,
        error,
        p_sigma,
        reports,
        reinitializations: None,
        details: Vec::new(),
        restarts: Some(restarts),
    }
}

/// The saturated IMU of `faults.rs`: the range of each sensor at the 99.8th percentile of the
/// clean readings' components, clipped from 1 s on, and the filter told that range.
/// `clean` is the data of `seed` without a fault.
fn saturated(clean: &Dataset, seed: u64, duration: f64) -> (Dataset, MsckfConfig) {
    let saturation = Saturation::exceeded_by(&clean.imu, 500, (1.0, duration))
        .expect("the simulation gives readings");
    let faults = FaultConfig {
        imu_saturation: Some(saturation),
        ..FaultConfig::default()
    };
    let mut config = MsckfConfig::default();
    config.imu_checks.gyro_range = Some(saturation.gyro_range);
    config.imu_checks.accel_range = Some(saturation.accel_range);
    (dataset(seed, duration, faults), config)
}

/// Every case on `seed`, runs of `duration` seconds, and [`initializer_windows`] on its clean data.
fn seed_outcomes(seed: u64, duration: f64) -> (Vec<Outcome>, String) {
    let prior = dataset(
        seed,
        duration,
        FaultConfig {
            initial_calibration_offset_sigma: 10.0,
            ..FaultConfig::default()
        },
    );
    let off = MsckfConfig {
        reinitialize_on_inconsistency: false,
        ..MsckfConfig::default()
    };
    let mut converging = MsckfConfig::default();
    converging.reinitialization.restart_while_converging = true;
    let mut plain = MsckfConfig::default();
    plain.reinitialization.relinearize_updates = false;
    let mut plain_converging = converging.clone();
    plain_converging.reinitialization.relinearize_updates = false;
    let clean = dataset(seed, duration, FaultConfig::default());
    let (saturated_data, saturated_config) = saturated(&clean, seed, duration);
    let cases = vec![
        msckf("MSCKF, no fault", &clean, &MsckfConfig::default()),
        msckf("MSCKF, prior 10 sigma off", &prior, &MsckfConfig::default()),
        msckf(
            "MSCKF, prior 10 sigma off, restart while converging",
            &prior,
            &converging,
        ),
        msckf("MSCKF, prior 10 sigma off, plain updates", &prior, &plain),
        msckf(
            "MSCKF, prior 10 sigma off, plain updates, restart while converging",
            &prior,
            &plain_converging,
        ),
        msckf("MSCKF, prior 10 sigma off, no reaction", &prior, &off),
        msckf("MSCKF, saturated IMU", &saturated_data, &saturated_config),
        smoother("smoother (gate), no fault", &clean, true),
        smoother("smoother (gate), prior 10 sigma off", &prior, true),
        smoother(
            "smoother (gate), prior 10 sigma off, no replay",
            &prior,
            false,
        ),
    ];
    (cases, initializer_windows(&clean))
}

/// The rate initializer alone on the clean data of a seed, at its best: over the window of
/// `history` seconds ending at each whole second from `history` on, with the true gyroscope bias
/// and the search centred on the true `t_d` (the filter centres it on its current estimate). The
/// count of windows whose estimate fails or lands beyond the restart sigmas, and the largest
/// errors.
fn initializer_windows(clean: &Dataset) -> String {
    let settings = MsckfConfig::default().reinitialization;
    let truth = clean
        .sensor
        .calibration_truth
        .expect("simulated data has a truth");
    let reach = settings.search_sigmas * clean.sensor.calibration_initial.sigma_t_d;
    let (sigma_theta, sigma_t_d) = (
        settings.sigma_theta.expect("a default"),
        settings.sigma_t_d.expect("a default"),
    );
    let t0 = clean.imu[0].t;
    let mut history = RateHistory::new(settings.history);
    let mut frames = clean.frames.iter().peekable();
    let (mut windows, mut beyond, mut worst_theta, mut worst_t_d) = (0, 0, 0.0f64, 0.0f64);
    let mut first_beyond = None;
    let mut next = settings.history.ceil();
    for (k, sample) in clean.imu.iter().enumerate() {
        while let Some(frame) = frames.next_if(|f| f.stamp - truth.t_d <= sample.t) {
            history.push_frame(frame.stamp, bearings(&clean.sensor.camera.model, frame));
        }
        history.push_imu(*sample);
        if sample.t - t0 < next {
            continue;
        }
        let end = next;
        next += 1.0;
        windows += 1;
        let b_g = clean.groundtruth[k.min(clean.groundtruth.len() - 1)]
            .state
            .b_g;
        let off = match history.estimate(&b_g, (truth.t_d - reach, truth.t_d + reach)) {
            Ok(e) => {
                let theta = rotation_error(&truth.r_ci, &e.r_ci).norm();
                let t_d = (e.t_d - truth.t_d).abs();
                worst_theta = worst_theta.max(theta);
                worst_t_d = worst_t_d.max(t_d);
                theta > sigma_theta || t_d > sigma_t_d
            }
            Err(_) => true,
        };
        if off {
            beyond += 1;
            first_beyond.get_or_insert(end);
        }
    }
    format!(
        "{beyond} of {windows} windows failed or beyond {:.1} deg or {:.0} ms (the first ending at {}); largest errors {:.1} deg, {:.0} ms",
        sigma_theta.to_degrees(),
        1e3 * sigma_t_d,
        first_beyond.map_or("none".to_owned(), |t| format!("{t} s")),
        worst_theta.to_degrees(),
        1e3 * worst_t_d
    )
}

/// `value` with `digits` decimals, in bold if `beyond` its clean bound.
fn marked(value: f64, digits: usize, beyond: bool) -> String {
    if beyond {
        format!("**{value:.digits$}**")
    } else {
        format!("{value:.digits$}")
    }
}

/// The table cell of `o`: `rotation (deg) / translation (mm) ± p_CI sigma / |t_d| (ms)`, each
/// error at or beyond its bound of [`CLEAN_BOUNDS`] in bold (as `FinalCalibrationError::within`),
/// then the reports and re-initializations (accepted/attempted) if any.
fn cell(o: &Outcome) -> String {
    let errors = match &o.error {
        Ok(f) => {
            let (rotation, translation, time) = CLEAN_BOUNDS;
            let at = |block, bound: f64| f.of(block).partial_cmp(&bound) != Some(Ordering::Less);
            let sigma = o
                .p_sigma
                .map_or(String::new(), |p| format!(" ± {:.1}", 1e3 * p));
            format!(
                "{} / {}{sigma} / {}",
                marked(f.rotation_deg, 3, at(CalibrationBlock::Rotation, rotation)),
                marked(
                    1e3 * f.translation_norm_m,
                    1,
                    at(CalibrationBlock::Translation, translation)
                ),
                marked(
                    1e3 * f.time_offset_s.abs(),
                    2,
                    at(CalibrationBlock::TimeOffset, time)
                ),
            )
        }
        Err(e) => format!("stopped: {e}"),
    };
    let mut notes = Vec::new();
    if o.reports > 0 {
        let plural = if o.reports == 1 { "" } else { "s" };
        notes.push(format!("{} report{plural}", o.reports));
    }
    if let Some((ok, attempts)) = o.reinitializations.filter(|r| r.1 > 0) {
        notes.push(format!("re-init {ok}/{attempts}"));
    }
    if let Some(n) = o.restarts.filter(|n| *n > 0) {
        let kind = if o.reinitializations.is_some() {
            " while converging"
        } else {
            ""
        };
        notes.push(format!("{n} restarts{kind}"));
    }
    if notes.is_empty() {
        errors
    } else {
        format!("{errors}; {}", notes.join(", "))
    }
}

/// `--first-seed N` (default 2000), `--seeds N` (default 10), `--duration S` (default 40).
fn parse_args() -> Result<(u64, u64, f64), String> {
    let mut args = std::env::args().skip(1);
    let (mut first, mut count, mut duration) = (2000, 10, DURATION);
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        let integer = || {
            value
                .parse::<u64>()
                .map_err(|_| format!("{flag}: expected a non-negative integer, found '{value}'"))
        };
        match flag.as_str() {
            "--first-seed" => first = integer()?,
            "--seeds" => {
                count = Some(integer()?)
                    .filter(|n| *n > 0)
                    .ok_or("--seeds: expected at least 1")?
            }
            "--duration" => {
                duration = value
                    .parse::<f64>()
                    .ok()
                    .filter(|d| d.is_finite() && *d > 1.0)
                    .ok_or(format!(
                        "--duration: expected seconds above 1, found '{value}'"
                    ))?
            }
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    Ok((first, count, duration))
}

fn main() {
    let (first, count, duration) = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("fault-seeds: {e}");
            std::process::exit(2);
        }
    };
    let seeds: Vec<u64> = (first..first + count).collect();
    let (outcomes, initializer): (Vec<Vec<Outcome>>, Vec<String>) = seeds
        .par_iter()
        .map(|&s| seed_outcomes(s, duration))
        .unzip();
    let cases: Vec<&str> = outcomes[0].iter().map(|o| o.case).collect();
    println!("| seed | {} |", cases.join(" | "));
    println!("|---|{}", "---|".repeat(cases.len()));
    for (seed, row) in seeds.iter().zip(&outcomes) {
        let cells: Vec<String> = row.iter().map(cell).collect();
        println!("| {seed} | {} |", cells.join(" | "));
    }
    println!();
    println!("Re-initializations (time after the first IMU sample, calibration error before, error of the candidate R_CI and t_d, the guard's verdict):");
    for (seed, cases) in seeds.iter().zip(&outcomes) {
        for o in cases.iter().filter(|o| !o.details.is_empty()) {
            println!("- {seed}, {}: {}", o.case, o.details.join("; "));
        }
    }
    println!();
    println!("The rate initializer alone on each seed's clean data (6 s windows, true b_g, search centred on the true t_d):");
    for (seed, line) in seeds.iter().zip(&initializer) {
        println!("- {seed}: {line}");
    }
    println!();
    for (k, case) in outcomes[0].iter().enumerate() {
        let within = outcomes
            .iter()
            .filter(|cases| matches!(&cases[k].error, Ok(f) if f.within(CLEAN_BOUNDS).is_ok()))
            .count();
        println!(
            "{}: within the clean bounds on {within} of {count} seeds",
            case.case
        );
    }
}
