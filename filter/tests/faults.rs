//! The filter on faulty sensor data (`vicalib_shared::sim::FaultConfig`): each fault is detected
//! and handled as `msckf.rs` documents, the health check (`health.rs`, run after every frame) never
//! fails, and for the faults the filter survives the final calibration stays within the bounds of
//! the clean run (`calibration.rs`, `vicalib_shared::estimate::CLEAN_BOUNDS`).

mod common;

use common::faulty_dataset;
use vicalib_filter::{feed_dataset, msckf::start_for, FilterError, Msckf, MsckfConfig};
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, FinalCalibrationError, RunHistory, CLEAN_BOUNDS};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::imu::{interpolate, screen_all, ImuSample};
use vicalib_shared::sim::{FaultConfig, Interval, OutlierBurst, Saturation};

/// Length of every run (s): the clean bounds are those of a 40 s run.
const DURATION: f64 = 40.0;

/// The filter after feeding the whole of `data`, and the result of the feeding.
fn run(data: &Dataset, config: &MsckfConfig) -> (Msckf, Result<(), FilterError>) {
    let start = start_for(config.init.mode, &data.imu, &data.groundtruth).unwrap();
    let mut filter = Msckf::new(config, &data.sensor, start).unwrap();
    let result = feed_dataset(&mut filter, data, |_, _| {});
    (filter, result)
}

/// Runs `data` to the end, healthy, and asserts the final calibration within the clean bounds.
fn survives(data: &Dataset, config: &MsckfConfig) -> Msckf {
    let (filter, errors) = survives_with_errors(data, config);
    eprintln!(
        "final calibration error {errors:?}, {:?}",
        filter.imu_report()
    );
    errors.within(CLEAN_BOUNDS).unwrap();
    filter
}

/// Runs `data` to the end, healthy and without a report of inconsistency: the filter and its
/// final calibration errors.
fn survives_with_errors(data: &Dataset, config: &MsckfConfig) -> (Msckf, FinalCalibrationError) {
    let (mut filter, result) = run(data, config);
    result.expect("the filter survives the fault");
    filter.health().expect("healthy at the end");
    let f = final_errors(&mut filter, data);
    let detections = filter.inconsistencies();
    assert!(
        detections.is_empty(),
        "inconsistency reported: {detections:?}"
    );
    (filter, f)
}

/// The final calibration errors of the estimates `filter` recorded (moved out) on `data`.
fn final_errors(filter: &mut Msckf, data: &Dataset) -> FinalCalibrationError {
    let samples = filter.take_estimates();
    assert_eq!(samples.len(), filter.stats().frames);
    let history = RunHistory {
        estimator: "msckf".into(),
        settings: serde_json::Value::Null,
        samples,
        wall_time_s: 0.0,
        initial_covariance: None,
        final_covariance: None,
    };
    let truth = data.sensor.calibration_truth.unwrap();
    let guess = data.sensor.calibration_initial.guess;
    evaluate(&history, &data.groundtruth, &truth, &guess)
        .unwrap()
        .final_calibration_error
}

fn interval(start: f64, length: f64) -> Interval {
    Interval { start, length }
}

#[test]
fn a_short_imu_gap_is_propagated_across() {
    let data = faulty_dataset(
        DURATION,
        FaultConfig {
            imu_dropouts: vec![interval(15.0, 0.2)],
            ..FaultConfig::default()
        },
    );
    let filter = survives(&data, &MsckfConfig::default());
    let report = filter.imu_report();
    assert_eq!(report.gaps, 1);
    assert!((report.longest_gap - 0.2025).abs() < 1e-6, "{report:?}");
}

/// A 0.9 s gap on the random motion is bridged: the line through the samples around it and the
/// bridge noise keep the state consistent with the features after it (no rejections reported), and
/// the final calibration is within the clean bounds.
#[test]
fn a_gap_near_a_second_is_bridged() {
    let data = faulty_dataset(
        DURATION,
        FaultConfig {
            imu_dropouts: vec![interval(15.0, 0.9)],
            ..FaultConfig::default()
        },
    );
    let filter = survives(&data, &MsckfConfig::default());
    let report = filter.imu_report();
    assert_eq!(report.gaps, 1);
    assert!((report.longest_gap - 0.9025).abs() < 1e-6, "{report:?}");
}

#[test]
fn a_longer_imu_gap_stops_the_filter_with_an_error_naming_its_time() {
    let data = faulty_dataset(
        20.0,
        FaultConfig {
            imu_dropouts: vec![interval(10.0, 1.5)],
            ..FaultConfig::default()
        },
    );
    let (filter, result) = run(&data, &MsckfConfig::default());
    let t0 = data.imu[0].t;
    let Err(FilterError::ImuGap(gap)) = result.clone() else {
        panic!("expected an IMU gap error, got {result:?}");
    };
    assert!((gap.from - (t0 + 9.9975)).abs() < 1e-6 && (gap.to - (t0 + 11.5)).abs() < 1e-6);
    let message = result.unwrap_err().to_string();
    assert!(
        message.contains(&format!("from {} s", gap.from)),
        "{message}"
    );
    // The estimates before the gap stand, and the filter stays stopped.
    let last = filter.estimates().last().expect("estimates before the gap");
    assert!(last.t <= gap.from && last.t > gap.from - 0.2);
    assert_eq!(filter.stopped(), Some(&FilterError::ImuGap(gap)));
}

#[test]
fn dropped_frames_just_work() {
    let data = faulty_dataset(
        DURATION,
        FaultConfig {
            frame_drop_fraction: 0.2,
            frame_drop_bursts: vec![interval(20.0, 1.0)],
            ..FaultConfig::default()
        },
    );
    let filter = survives(&data, &MsckfConfig::default());
    assert_eq!(filter.stats().frames, data.frames.len());
}

#[test]
fn a_burst_of_ten_percent_outlier_tracks_is_gated() {
    let faults = FaultConfig {
        outlier_bursts: vec![OutlierBurst {
            start: 10.0,
            length: 10.0,
            fraction: 0.1,
        }],
        ..FaultConfig::default()
    };
    let clean = run(
        &faulty_dataset(DURATION, FaultConfig::default()),
        &MsckfConfig::default(),
    )
    .0;
    let filter = survives(&faulty_dataset(DURATION, faults), &MsckfConfig::default());
    // Most outlier tracks already fail the triangulation; the gate takes the rest.
    let rejected = |f: &Msckf| f.stats().features.gated + f.stats().features.not_triangulated;
    let (faulty, clean) = (rejected(&filter), rejected(&clean));
    assert!(faulty > clean + 100, "rejected {faulty}, clean {clean}");
}

/// Random motion from an IMU whose range the motion's peaks exceed (the largest 0.2% of readings
/// per sensor) after the first second, and the filter's settings with that range.
fn saturated() -> (Dataset, MsckfConfig) {
    let clean = faulty_dataset(DURATION, FaultConfig::default());
    let saturation = Saturation::exceeded_by(&clean.imu, 500, (1.0, DURATION)).unwrap();
    let data = faulty_dataset(
        DURATION,
        FaultConfig {
            imu_saturation: Some(saturation),
            ..FaultConfig::default()
        },
    );
    let mut config = MsckfConfig::default();
    config.imu_checks.gyro_range = Some(saturation.gyro_range);
    config.imu_checks.accel_range = Some(saturation.accel_range);
    (data, config)
}

#[test]
fn saturated_samples_are_detected_dropped_and_bridged() {
    let (data, config) = saturated();
    let filter = survives(&data, &config);
    let report = filter.imu_report();
    assert!(report.saturated > 20, "{report:?}");
    assert!(report.gaps >= 1);
}

#[test]
fn a_frozen_imu_is_detected_dropped_and_bridged() {
    let data = faulty_dataset(
        DURATION,
        FaultConfig {
            imu_frozen: vec![interval(12.0, 0.3)],
            ..FaultConfig::default()
        },
    );
    let filter = survives(&data, &MsckfConfig::default());
    // 0.3 s at 400 Hz repeat the sample before them.
    assert_eq!(filter.imu_report().frozen, 120);
    assert_eq!(filter.imu_report().gaps, 1);
}

/// The prior 10 sigma off (40 deg, 0.87 m, 0.2 s) is reported within 3 s; each report
/// re-initializes `R_CI` and `t_d` from the angular rates (the first, with too few rates yet,
/// fails and is recorded), and the restarted calibration converges within the clean bounds, with
/// the defaults (iterated updates after the restart) and with `restart_while_converging` too
/// (which does not fire on this seed).
#[test]
fn a_calibration_prior_far_outside_its_sigma_is_reported_and_reinitialized() {
    let data = prior_10_sigma_off(DURATION);
    let (mut filter, result) = run(&data, &MsckfConfig::default());
    result.expect("the filter runs on");
    filter.health().expect("healthy");
    let t0 = data.imu[0].t;
    let detections = filter.inconsistencies().to_vec();
    let first = detections.first().expect("the inconsistency is reported");
    assert!(first.t - t0 < 3.0 && first.rejected > 0.9, "{first:?}");
    let reinitialized = filter.reinitializations().to_vec();
    assert_eq!(reinitialized.len(), detections.len());
    assert!(
        reinitialized.iter().any(|r| r.accepted()),
        "{reinitialized:?}"
    );
    let f = final_errors(&mut filter, &data);
    eprintln!(
        "final calibration error {f:?}, {} reports",
        detections.len()
    );
    f.within(CLEAN_BOUNDS).unwrap();
    // With the restarts while converging it ends within the clean bounds too (the rule does not
    // fire on this seed); on clean data nothing restarts.
    let mut converging = MsckfConfig::default();
    converging.reinitialization.restart_while_converging = true;
    let (mut filter, result) = run(&data, &converging);
    result.expect("the filter runs on");
    final_errors(&mut filter, &data)
        .within(CLEAN_BOUNDS)
        .unwrap();
    let (filter, _) = run(
        &faulty_dataset(DURATION, FaultConfig::default()),
        &converging,
    );
    assert!(filter.inconsistencies().is_empty() && filter.calibration_restarts().is_empty());
    // Without the reaction the filter only reports, and never recovers.
    let config = MsckfConfig {
        reinitialize_on_inconsistency: false,
        ..MsckfConfig::default()
    };
    let (mut filter, _) = run(&data, &config);
    assert!(filter.inconsistencies().len() >= 3 && filter.reinitializations().is_empty());
    assert!(final_errors(&mut filter, &data).rotation_deg > 10.0);
}

/// `duration` seconds with the calibration prior 10 sigma off (40 deg, 0.87 m, `t_d` 0.2 s high).
fn prior_10_sigma_off(duration: f64) -> Dataset {
    faulty_dataset(
        duration,
        FaultConfig {
            initial_calibration_offset_sigma: 10.0,
            ..FaultConfig::default()
        },
    )
}

/// The 10-sigma prior with its time offset on the other side of the truth (`t_d` 0.2 s low, the
/// rotation 40 deg and `p_CI` 0.87 m off), over `duration` seconds.
fn prior_with_t_d_low(duration: f64) -> Dataset {
    let mut data = prior_10_sigma_off(duration);
    let truth = data.sensor.calibration_truth.unwrap();
    let guess = &mut data.sensor.calibration_initial.guess;
    guess.t_d = 2.0 * truth.t_d - guess.t_d;
    data
}

/// On the prior with `t_d` 0.2 s low, `restart_while_converging` restarts the calibration again
/// after the re-initialization. With plain EKF updates after the restart that run diverged (5.2 m
/// off at 20 s; `print_the_consistency_around_the_restarts`: the first full-window update,
/// linearized at a calibration still far off, moved the IMU state out of its covariance); with
/// the iterated updates (`relinearize_updates`, the default) it ends within 1 deg, 50 mm and 5 ms,
/// a bound set before the iterated run was seen.
#[test]
fn iterated_updates_after_a_restart_keep_restart_while_converging_from_diverging() {
    let data = prior_with_t_d_low(20.0);
    let mut iterated = MsckfConfig::default();
    iterated.reinitialization.restart_while_converging = true;
    let mut plain = iterated.clone();
    plain.reinitialization.relinearize_updates = false;
    let (mut filter, result) = run(&data, &iterated);
    result.expect("the filter runs on");
    let reinitialized = filter.reinitializations().to_vec();
    let restarts = filter.calibration_restarts().to_vec();
    assert!(
        restarts.first().is_some_and(|&t| t > reinitialized[0].t),
        "{restarts:?}, {reinitialized:?}"
    );
    final_errors(&mut filter, &data)
        .within((1.0, 0.05, 5e-3))
        .unwrap();
    let (mut filter, _) = run(&data, &plain);
    let f = final_errors(&mut filter, &data);
    assert!(f.translation_norm_m > 1.0, "{f:?}");
}

/// A re-initialization that raises `t_d` by more than a frame period (the prior's `t_d` 0.2 s
/// low): the frames whose IMU time `stamp - t_d` the state has then passed are dropped and
/// counted, never cloned at another time. Every frame processed is at its own IMU time, the
/// stamp minus the `t_d` the filter held when it came (the estimate before it), or at most half
/// an IMU period after it (the IMU's time resolution), the state stays healthy (checked after
/// every frame), and the filter runs to the end.
#[test]
fn frames_the_state_has_passed_after_t_d_grows_are_dropped() {
    let data = prior_with_t_d_low(20.0);
    let (mut filter, result) = run(&data, &MsckfConfig::default());
    result.expect("the filter runs on");
    filter.health().expect("healthy");
    let frame_period = 1.0 / data.sensor.camera.rate_hz;
    let raised = filter.reinitializations().iter().any(|r| {
        r.accepted() && matches!(&r.outcome, Ok((c, _, _)) if c.t_d - r.old.t_d > frame_period)
    });
    assert!(raised, "{:?}", filter.reinitializations());
    let samples = filter.take_estimates();
    let half_imu_period = 0.5 / data.sensor.imu.rate_hz;
    for pair in samples.windows(2) {
        let expected = pair[1].stamp - pair[0].calibration.t_d;
        let late = pair[1].t - expected;
        assert!(
            (-1e-9..=half_imu_period).contains(&late) && pair[1].t > pair[0].t,
            "frame {} processed at {} s, its IMU time {expected} s",
            pair[1].stamp,
            pair[1].t
        );
    }
    let behind = filter.stats().frames_behind_state;
    assert!(behind > 0, "{:?}", filter.stats());
    let processed = filter.stats().frames + filter.stats().frames_before_start + behind;
    assert_eq!(processed, data.frames.len());
    let last = samples.last().expect("estimates");
    assert!(last.stamp >= data.frames.last().unwrap().stamp - 1.0);
    eprintln!(
        "{behind} frames dropped; re-initializations {:?}",
        filter
            .reinitializations()
            .iter()
            .map(|r| (r.t - data.imu[0].t, r.old.t_d, r.accepted()))
            .collect::<Vec<_>>()
    );
}

/// With `t_d` held fixed (at the truth here) the re-initialization fits the rotation at the held
/// `t_d`, not at one it searched and does not use: every candidate keeps it, and the calibration
/// recovers from the rotation 40 deg off.
#[test]
fn with_t_d_held_fixed_the_rotation_is_refitted_at_the_held_value() {
    let mut data = prior_10_sigma_off(DURATION);
    let truth = data.sensor.calibration_truth.unwrap();
    data.sensor.calibration_initial.guess.t_d = truth.t_d;
    let mut config = MsckfConfig::default();
    config.estimate.time_offset = false;
    let (mut filter, result) = run(&data, &config);
    result.expect("the filter runs on");
    filter.health().expect("healthy");
    let attempts = filter.reinitializations().to_vec();
    assert!(attempts.iter().any(|r| r.accepted()), "{attempts:?}");
    for r in &attempts {
        if let Ok((candidate, estimate, _)) = &r.outcome {
            assert_eq!(
                (candidate.t_d, estimate.t_d),
                (truth.t_d, truth.t_d),
                "{r:?}"
            );
        }
    }
    let f = final_errors(&mut filter, &data);
    eprintln!("t_d held: {f:?}, {} reports", attempts.len());
    assert!(f.rotation_deg < 1.0 && f.time_offset_s == 0.0, "{f:?}");
}

/// The numbers quoted in docs/RELIABILITY.md ("Sensor faults") for the filter: the final
/// calibration errors after each fault, and the re-initializations after the wrong prior. About 15 s:
/// `cargo test -p vicalib-filter --release --test faults -- --ignored --nocapture`.
#[test]
#[ignore]
fn print_the_final_errors_after_each_fault() {
    let cases = [
        ("no fault", FaultConfig::default()),
        (
            "0.2 s gap",
            FaultConfig {
                imu_dropouts: vec![interval(15.0, 0.2)],
                ..FaultConfig::default()
            },
        ),
        (
            "0.9 s gap",
            FaultConfig {
                imu_dropouts: vec![interval(15.0, 0.9)],
                ..FaultConfig::default()
            },
        ),
        (
            "0.3 s frozen",
            FaultConfig {
                imu_frozen: vec![interval(12.0, 0.3)],
                ..FaultConfig::default()
            },
        ),
        (
            "20% + 1 s of frames dropped",
            FaultConfig {
                frame_drop_fraction: 0.2,
                frame_drop_bursts: vec![interval(20.0, 1.0)],
                ..FaultConfig::default()
            },
        ),
        (
            "10% outlier tracks over 10 s",
            FaultConfig {
                outlier_bursts: vec![OutlierBurst {
                    start: 10.0,
                    length: 10.0,
                    fraction: 0.1,
                }],
                ..FaultConfig::default()
            },
        ),
        (
            "prior 10 sigma off",
            FaultConfig {
                initial_calibration_offset_sigma: 10.0,
                ..FaultConfig::default()
            },
        ),
    ];
    for (name, faults) in cases {
        let data = faulty_dataset(DURATION, faults);
        let (mut filter, result) = run(&data, &MsckfConfig::default());
        let f = final_errors(&mut filter, &data);
        println!(
            "{name}: {result:?}; rotation {:.3} deg, translation {:.4} m, time offset {:.2e} s; {} reports, first (s, share) {:?}; re-initializations {:?}",
            f.rotation_deg,
            f.translation_norm_m,
            f.time_offset_s,
            filter.inconsistencies().len(),
            filter
                .inconsistencies()
                .first()
                .map(|d| (d.t - data.imu[0].t, d.rejected)),
            filter
                .reinitializations()
                .iter()
                .map(|r| (r.t - data.imu[0].t, r.accepted()))
                .collect::<Vec<_>>()
        );
    }
    let data = prior_10_sigma_off(DURATION);
    let config = MsckfConfig {
        reinitialize_on_inconsistency: false,
        ..MsckfConfig::default()
    };
    let (mut filter, _) = run(&data, &config);
    let f = final_errors(&mut filter, &data);
    let truth = data.sensor.calibration_truth.unwrap();
    println!(
        "prior 10 sigma off, no re-initialization: rotation {:.3} deg, translation {:.4} m, time offset {:.2e} s; {} reports",
        f.rotation_deg,
        f.translation_norm_m,
        f.time_offset_s,
        filter.inconsistencies().len()
    );
    let (filter, _) = run(&data, &MsckfConfig::default());
    for r in filter.reinitializations() {
        let t = r.t - data.imu[0].t;
        match &r.outcome {
            Ok((c, e, g)) => println!(
                "re-initialization at {t:.2} s {}: candidate rotation off {:.2} deg, t_d off {:.4} s (correlation {:.3}, {} rate pairs; rate cost {:.2e} current, {:.2e} candidate)",
                if g.accepts() { "accepted" } else { "rejected" },
                vicalib_shared::geometry::rotation_error(&truth.r_ci, &c.r_ci)
                    .norm()
                    .to_degrees(),
                c.t_d - truth.t_d,
                e.correlation,
                e.pairs,
                g.current,
                g.candidate
            ),
            Err(e) => println!("re-initialization at {t:.2} s failed: {e}"),
        }
    }
    let mut converging = MsckfConfig::default();
    converging.reinitialization.restart_while_converging = true;
    let cases = [
        ("prior 10 sigma off", prior_10_sigma_off(DURATION)),
        (
            "prior 10 sigma off, t_d low, 20 s",
            prior_with_t_d_low(20.0),
        ),
        ("prior 10 sigma off, t_d low", prior_with_t_d_low(DURATION)),
    ];
    for (name, data) in cases {
        for config in [&MsckfConfig::default(), &converging] {
            let (mut filter, result) = run(&data, config);
            let f = final_errors(&mut filter, &data);
            let t0 = data.imu[0].t;
            let restarts: Vec<String> = filter
                .calibration_restarts()
                .iter()
                .map(|t| format!("{:.2}", t - t0))
                .collect();
            println!(
                "{name}, restart_while_converging {}: {:.3} deg, {:.1} mm, {:.2} ms; {} reports, restarts while converging at [{}] s; {:?}",
                config.reinitialization.restart_while_converging,
                f.rotation_deg,
                1e3 * f.translation_norm_m,
                1e3 * f.time_offset_s.abs(),
                filter.inconsistencies().len(),
                restarts.join(", "),
                result.map(|()| filter.stats())
            );
        }
    }
}

/// The figures of docs/RELIABILITY.md on the saturated IMU: over each gap the screen leaves longer
/// than 10 ms, the error of the integral of the readings (the line through the samples around it)
/// against the integral of the clean samples, next to the bridge's 1 sigma for the default
/// `gap_*_walk`; and the final errors with both walks scaled by 0.1, 1 and 10. About 5 s:
/// `cargo test -p vicalib-filter --release --test faults print_the_saturation_figures -- --ignored --nocapture`.
#[test]
#[ignore]
fn print_the_saturation_figures() {
    let (data, config) = saturated();
    let clean = faulty_dataset(DURATION, FaultConfig::default());
    let checks = config.imu_checks;
    let (kept, _) = screen_all(&data.imu, checks).unwrap();
    let at = |t: f64| clean.imu.partition_point(|s| s.t < t);
    for pair in kept.windows(2).filter(|p| p[1].t - p[0].t > 0.01) {
        let (s0, s1) = (pair[0], pair[1]);
        let trapezoid = |f: &dyn Fn(&ImuSample) -> Vec3, samples: &[ImuSample]| {
            samples
                .windows(2)
                .map(|w| (f(&w[0]) + f(&w[1])) * 0.5 * (w[1].t - w[0].t))
                .sum::<Vec3>()
        };
        let fine: Vec<ImuSample> = (0..=200)
            .map(|j| interpolate(&kept, s0.t + (s1.t - s0.t) * j as f64 / 200.0).unwrap())
            .collect();
        let truth = &clean.imu[at(s0.t)..=at(s1.t)];
        let error =
            |f: &dyn Fn(&ImuSample) -> Vec3| (trapezoid(f, &fine) - trapezoid(f, truth)).norm();
        let bridge = ((s1.t - s0.t).powi(3) / 12.0).sqrt();
        println!(
            "gap {:.4} s: angle error {:.2e} rad (bridge sigma {:.2e}), velocity error {:.2e} m/s (bridge sigma {:.2e})",
            s1.t - s0.t,
            error(&|s| s.w),
            checks.gap_gyro_walk * bridge,
            error(&|s| s.a),
            checks.gap_accel_walk * bridge,
        );
    }
    for scale in [0.1, 1.0, 10.0] {
        let mut scaled = config.clone();
        scaled.imu_checks.gap_gyro_walk *= scale;
        scaled.imu_checks.gap_accel_walk *= scale;
        let (mut filter, result) = run(&data, &scaled);
        let f = final_errors(&mut filter, &data);
        println!(
            "walks x {scale}: {result:?}; rotation {:.4} deg, translation {:.4} m, time offset {:.2e} s; {} reports; {:?}",
            f.rotation_deg,
            f.translation_norm_m,
            f.time_offset_s,
            filter.inconsistencies().len(),
            filter.imu_report()
        );
    }
}

/// The filter's consistency after a frame, against the truth of `data`: the NEES of the IMU
/// velocity and of `[theta, b_g, v_GI, b_a]` (the error state's first 12 entries), the velocity
/// error (m/s), and the calibration's NEES (7) with its rotation (deg), translation (mm) and
/// `t_d` (ms, estimate minus truth) errors.
fn consistency(filter: &Msckf, data: &Dataset) -> [f64; 7] {
    use nalgebra::{DMatrix, DVector};
    use vicalib_shared::geometry::rotation_error;
    let s = filter.state().expect("started");
    let g = vicalib_shared::estimate::interpolate_truth(&data.groundtruth, s.t)
        .unwrap()
        .state;
    let truth = data.sensor.calibration_truth.unwrap();
    let parts = [
        rotation_error(&g.r_ig, &s.imu.r_ig),
        g.b_g - s.imu.b_g,
        g.v_gi - s.imu.v_gi,
        g.b_a - s.imu.b_a,
        rotation_error(&truth.r_ci, &s.calibration.r_ci),
        truth.p_ci - s.calibration.p_ci,
    ];
    let mut e = DVector::from_iterator(18, parts.iter().flat_map(|v| v.iter().copied()));
    e = e.push(truth.t_d - s.calibration.t_d);
    // Indices of the error state (index::THETA ... index::TD); the IMU position is not tested.
    let imu: Vec<usize> = (0..12).collect();
    let calibration: Vec<usize> = (15..22).collect();
    let nees = |idx: &[usize]| {
        let at = |i: usize| if i < 12 { i } else { i - 3 };
        let p = DMatrix::from_fn(idx.len(), idx.len(), |i, j| s.covariance[(idx[i], idx[j])]);
        let e = DVector::from_fn(idx.len(), |i, _| e[at(idx[i])]);
        p.cholesky().map_or(f64::NAN, |c| e.dot(&c.solve(&e)))
    };
    [
        nees(&[6, 7, 8]),
        nees(&imu),
        parts[2].norm(),
        nees(&calibration),
        parts[4].norm().to_degrees(),
        1e3 * parts[5].norm(),
        1e3 * (s.calibration.t_d - truth.t_d),
    ]
}

/// The figures of docs/RELIABILITY.md on why `restart_while_converging` diverges on the data of
/// `frames_the_state_has_passed_after_t_d_grows_are_dropped` (the prior's `t_d` 0.2 s low) and
/// why the reaction alone fails on seed 3003 of `fault-seeds`: after every frame in a span, the
/// consistency of the state against the truth ([`consistency`]) and the restarts so far; then the
/// largest IMU NEES of the run and the final errors. The last three cases start the filter on
/// clean data at the truth moved `k` times the error of the first re-initialization of the
/// `t_d`-low run, with the restart sigmas: the calibration NEES after the first updates grows
/// with `k`, the linearization error of updates at a calibration that far off. These cases run
/// with plain EKF updates (`relinearize_updates = false`, and `restart_while_converging` off where
/// the name says "reaction only"); two more repeat the `t_d`-low run with the rule and seed 3003
/// with the reaction alone (the defaults) with the iterated updates. About 3 s:
/// `cargo test -p vicalib-filter --release --test faults print_the_consistency_around_the_restarts -- --ignored --nocapture`.
#[test]
#[ignore]
fn print_the_consistency_around_the_restarts() {
    use vicalib_shared::geometry::{exp_so3, rotation_error};
    let seed_3003 = vicalib_shared::sim::simulate(&vicalib_shared::sim::SimConfig {
        seed: 3003,
        duration: Some(DURATION),
        faults: FaultConfig {
            initial_calibration_offset_sigma: 10.0,
            ..FaultConfig::default()
        },
        ..vicalib_shared::sim::SimConfig::default()
    })
    .unwrap();
    let t_d_low = prior_with_t_d_low(20.0);
    // The diagnosis is of the plain EKF updates; the iterated ones (the default) follow.
    let mut default = MsckfConfig::default();
    default.reinitialization.relinearize_updates = false;
    default.reinitialization.restart_while_converging = false;
    let mut rule = default.clone();
    rule.reinitialization.restart_while_converging = true;
    let mut iterated = MsckfConfig::default();
    iterated.reinitialization.restart_while_converging = true;
    let iterated_once = MsckfConfig::default();
    let no_fej = MsckfConfig {
        fej: false,
        ..rule.clone()
    };
    let (first, _) = run(&t_d_low, &MsckfConfig::default());
    let Ok((candidate, _, _)) = first.reinitializations()[0].outcome else {
        panic!("the first re-initialization has a candidate");
    };
    let truth = t_d_low.sensor.calibration_truth.unwrap();
    let moved = |k: f64| {
        let mut data = faulty_dataset(20.0, FaultConfig::default());
        let prior = &mut data.sensor.calibration_initial;
        let sigmas = vicalib_shared::restart::RESTART_SIGMAS;
        (prior.sigma_theta, prior.sigma_p, prior.sigma_t_d) = sigmas;
        prior.guess.r_ci =
            exp_so3(&(-k * rotation_error(&candidate.r_ci, &truth.r_ci))) * truth.r_ci;
        prior.guess.p_ci = truth.p_ci + k * (candidate.p_ci - truth.p_ci);
        prior.guess.t_d = truth.t_d + k * (candidate.t_d - truth.t_d);
        data
    };
    let cases = [
        ("t_d low, reaction only", &t_d_low, &default, (2.0, 10.0)),
        (
            "t_d low, restart while converging",
            &t_d_low,
            &rule,
            (2.0, 10.0),
        ),
        (
            "t_d low, restart while converging, no FEJ",
            &t_d_low,
            &no_fej,
            (2.0, 5.0),
        ),
        ("seed 3003, reaction only", &seed_3003, &default, (2.0, 5.0)),
        (
            "seed 3003, restart while converging",
            &seed_3003,
            &rule,
            (2.0, 5.0),
        ),
        (
            "t_d low, restart while converging, iterated updates",
            &t_d_low,
            &iterated,
            (2.0, 10.0),
        ),
        (
            "seed 3003, reaction only, iterated updates",
            &seed_3003,
            &iterated_once,
            (2.0, 5.0),
        ),
        (
            "clean, start 0 x the re-initialization's error",
            &moved(0.0),
            &default,
            (0.0, 1.0),
        ),
        (
            "clean, start 0.5 x the re-initialization's error",
            &moved(0.5),
            &default,
            (0.0, 1.0),
        ),
        (
            "clean, start 1 x the re-initialization's error",
            &moved(1.0),
            &default,
            (0.0, 1.0),
        ),
    ];
    for (name, data, config, span) in cases {
        print_consistency(name, data, config, span);
    }
}

/// Runs `config` on `data`, printing [`consistency`] after every frame whose IMU time (from the
/// first IMU sample) is in `from..=to`, then the largest IMU NEES (with its time) and the final
/// one, the final errors (`t_d` signed, estimate minus truth) and what became of the frames.
fn print_consistency(name: &str, data: &Dataset, config: &MsckfConfig, (from, to): (f64, f64)) {
    println!("{name}:");
    let start = start_for(config.init.mode, &data.imu, &data.groundtruth).unwrap();
    let mut filter = Msckf::new(config, &data.sensor, start).unwrap();
    let (mut frames, mut seen, mut worst) = (data.frames.iter().peekable(), 0, (0.0f64, 0.0));
    let t0 = data.imu[0].t;
    for sample in &data.imu {
        while let Some(frame) = frames.next_if(|f| f.stamp <= sample.t + 1.0) {
            filter.feed_frame(frame.clone()).unwrap();
        }
        filter.feed_imu(*sample).unwrap();
        if filter.estimates().len() == seen {
            continue;
        }
        seen = filter.estimates().len();
        let c = consistency(&filter, data);
        let t = filter.state().unwrap().t - t0;
        if c[1] > worst.0 {
            worst = (c[1], t);
        }
        if (from..=to).contains(&t) {
            println!(
                "  {t:.3} s, {} clones: NEES velocity {:.1}, IMU {:.1}, velocity error {:.3} m/s; calibration NEES {:.1}, {:.2} deg, {:.0} mm, {:+.1} ms; {} re-initializations, {} restarts while converging",
                filter.state().unwrap().clones.len(),
                c[0], c[1], c[2], c[3], c[4], c[5], c[6],
                filter.reinitializations().len(),
                filter.calibration_restarts().len()
            );
        }
    }
    let last = consistency(&filter, data);
    let queued = filter.buffer_sizes().frames;
    let f = final_errors(&mut filter, data);
    println!(
        "  largest IMU NEES {:.0} at {:.2} s, final {:.1}; final {:.3} deg, {:.1} mm, {:+.2} ms; of {} frames {} processed, {} before the start, {} behind the state, {queued} still queued",
        worst.0,
        worst.1,
        last[1],
        f.rotation_deg,
        1e3 * f.translation_norm_m,
        last[6],
        data.frames.len(),
        filter.stats().frames,
        filter.stats().frames_before_start,
        filter.stats().frames_behind_state,
    );
}
