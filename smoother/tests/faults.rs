//! The smoother on faulty sensor data (`vicalib_shared::sim::FaultConfig`): each fault is handled
//! as `run.rs` and `imu_gaps.rs` document, and for the faults it survives the final calibration
//! stays within the bounds of the clean run (`accuracy.rs`, `estimate::CLEAN_BOUNDS`).

mod support;

use support::random_with_faults;
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::{evaluate, FinalCalibrationError, CLEAN_BOUNDS};
use vicalib_shared::geometry::rotation_error;
use vicalib_shared::sim::{FaultConfig, Interval, OutlierBurst, Saturation};
use vicalib_smoother::{
    run_smoother_detailed, FaultReport, Smoother, SmootherConfig, SmootherError,
};

fn interval(start: f64, length: f64) -> Interval {
    Interval { start, length }
}

/// The final calibration errors of a run over `data` and the IMU screen's report.
fn final_errors(data: &Dataset, config: &SmootherConfig) -> (FinalCalibrationError, FaultReport) {
    let run = run_smoother_detailed(data, config).expect("the smoother survives");
    let (run, report) = (run.history, run.faults);
    let truth = data.sensor.calibration_truth.unwrap();
    let guess = data.sensor.calibration_initial.guess;
    let e = evaluate(&run, &data.groundtruth, &truth, &guess).unwrap();
    (e.final_calibration_error, report)
}

/// [`final_errors`], asserted within the clean bounds.
fn survives(data: &Dataset, config: &SmootherConfig) -> FaultReport {
    let (f, report) = final_errors(data, config);
    eprintln!("final calibration error {f:?}, {report:?}");
    f.within(CLEAN_BOUNDS).unwrap();
    report
}

#[test]
fn a_short_imu_gap_is_integrated_across_and_the_window_stays_healthy() {
    let data = random_with_faults(FaultConfig {
        imu_dropouts: vec![interval(15.0, 0.2)],
        ..FaultConfig::default()
    });
    let report = survives(&data, &SmootherConfig::default());
    assert_eq!(report.imu.gaps, 1);
    // The health check after every step around the gap (the dropout leaves no screened samples,
    // so the smoother runs on the data as given).
    let config = SmootherConfig::default();
    let mut smoother = Smoother::new(&data, &config).unwrap();
    let t0 = data.imu[0].t;
    for frame in data.frames.iter().take_while(|f| f.stamp - t0 < 17.0) {
        smoother.step(frame).unwrap();
        if frame.stamp - t0 > 14.0 {
            smoother.health().unwrap();
        }
    }
}

/// A 0.9 s gap on the random motion, integrated across with the bridge noise: the smoother stays
/// within the clean bounds with the feature gate and without it.
#[test]
fn a_gap_near_a_second_is_integrated_across_with_or_without_the_feature_gate() {
    let data = random_with_faults(FaultConfig {
        imu_dropouts: vec![interval(15.0, 0.9)],
        ..FaultConfig::default()
    });
    for config in [SmootherConfig::default(), gated()] {
        let report = survives(&data, &config);
        assert_eq!(report.imu.gaps, 1);
        assert!(report.inconsistencies.is_empty(), "{report:?}");
    }
}

/// [`gated`] with the earlier reaction to a report: the initial calibration prior removed, no
/// restart.
fn removed_only() -> SmootherConfig {
    SmootherConfig {
        restart_calibration_on_inconsistency: false,
        ..gated()
    }
}

/// The smoother with the chi-squared feature gate at 99%.
fn gated() -> SmootherConfig {
    SmootherConfig {
        feature_gate: Some(2.33),
        ..SmootherConfig::default()
    }
}

#[test]
fn a_longer_imu_gap_stops_the_run_with_an_error_naming_its_time() {
    let data = random_with_faults(FaultConfig {
        imu_dropouts: vec![interval(10.0, 1.5)],
        ..FaultConfig::default()
    });
    let result = run_smoother_detailed(&data, &SmootherConfig::default());
    let Err(SmootherError::ImuGap(gap)) = result else {
        panic!("expected an IMU gap error, got {result:?}");
    };
    let t0 = data.imu[0].t;
    assert!((gap.from - (t0 + 9.9975)).abs() < 1e-6 && (gap.to - (t0 + 11.5)).abs() < 1e-6);
    let message = SmootherError::ImuGap(gap).to_string();
    assert!(
        message.contains(&format!("from {} s to {} s", gap.from, gap.to)),
        "{message}"
    );
}

#[test]
fn dropped_frames_just_work() {
    let data = random_with_faults(FaultConfig {
        frame_drop_fraction: 0.2,
        frame_drop_bursts: vec![interval(20.0, 1.0)],
        ..FaultConfig::default()
    });
    survives(&data, &SmootherConfig::default());
}

/// The data of the outlier tests: 10% gross outlier tracks from 10 to 20 s.
fn outlier_burst() -> Dataset {
    random_with_faults(FaultConfig {
        outlier_bursts: vec![OutlierBurst {
            start: 10.0,
            length: 10.0,
            fraction: 0.1,
        }],
        ..FaultConfig::default()
    })
}

/// Least squares ends 1.4 deg and 0.27 m off, Huber alone 0.13 deg and 18 mm, the gate alone
/// (which screens a feature as it joins, not the later sightings of a track turned outlier) 0.38
/// deg and 0.1 m (`print_the_final_errors_of_each_handling`): the two together stay within the
/// clean bounds.
#[test]
fn a_burst_of_ten_percent_outlier_tracks_is_rejected_by_the_gate_and_the_huber_loss() {
    let data = outlier_burst();
    let robust = SmootherConfig {
        huber: Some(1.345),
        ..gated()
    };
    let report = survives(&data, &robust);
    assert!(report.gate_rejected > 100, "{report:?}");
    assert!(report.inconsistencies.is_empty(), "{report:?}");
}

/// With the gate alone the outlier burst raises reports from 11.3 s on, which restart nothing: a
/// first report after the rejection check's first full window only removes the initial calibration
/// prior (`recovery.rs`), as the calibration's marginalized information is what holds it against
/// the bad tracks (restarting there ended 32.5 deg, 40 m off).
#[test]
fn a_report_from_an_outlier_burst_does_not_restart_the_calibration() {
    let data = outlier_burst();
    let (f, report) = final_errors(&data, &gated());
    let first = report.inconsistencies.first().expect("reported");
    assert!(first.t - data.imu[0].t > 5.0, "{first:?}");
    assert!(report.calibration_restarts.is_empty(), "{report:?}");
    assert_eq!(report.prior_dropped, Some(first.t));
    assert!(f.translation_norm_m < 0.5, "{f:?}");
}

#[test]
fn saturated_and_frozen_samples_are_dropped_and_bridged() {
    let clean = random_with_faults(FaultConfig::default());
    let range = |f: fn(&vicalib_shared::imu::ImuSample) -> [f64; 3]| {
        let mut v: Vec<f64> = clean.imu.iter().flat_map(f).map(f64::abs).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() - v.len() / 500]
    };
    let (gyro_range, accel_range) = (range(|s| s.w.into()), range(|s| s.a.into()));
    let data = random_with_faults(FaultConfig {
        imu_saturation: Some(Saturation {
            start: 1.0,
            length: 40.0,
            gyro_range,
            accel_range,
        }),
        imu_frozen: vec![interval(12.0, 0.3)],
        ..FaultConfig::default()
    });
    let mut config = SmootherConfig::default();
    config.imu_checks.gyro_range = Some(gyro_range);
    config.imu_checks.accel_range = Some(accel_range);
    let report = survives(&data, &config);
    assert!(
        report.imu.saturated > 20 && report.imu.frozen == 120,
        "{report:?}"
    );
}

/// With the gate, the smoother reports the prior 10 sigma off and restarts the calibration there,
/// and again while it converges (`restart_calibration_on_inconsistency`, `recovery.rs`); the
/// restarts, early in the run, replay it from its start at the current estimate
/// (`restart_replay_horizon`, `replay.rs`), so no data are lost to them and the run ends within the
/// clean bounds: 0.038 deg, 3.5 mm, 0.16 ms on this seed after 1 restart, replayed
/// (`print_the_final_errors_of_each_handling`). Without the replay (horizon 0) the restarts went on
/// to 12.3 s and it ended 7.4 mm off, beyond the bound; with the initial prior only removed 0.097
/// deg, 11.4 mm, 1.0 ms. (That data without a fault raise no report, the gap and outlier tests
/// with the gate assert.)
#[test]
fn a_calibration_prior_far_outside_its_sigma_is_reported_restarted_and_converges() {
    let data = random_with_faults(FaultConfig {
        initial_calibration_offset_sigma: 10.0,
        ..FaultConfig::default()
    });
    let (f, report) = final_errors(&data, &gated());
    let t0 = data.imu[0].t;
    let first = report.inconsistencies.first().expect("reported");
    assert!(first.t - t0 < 5.0, "{first:?}");
    assert_eq!(report.prior_dropped, Some(first.t));
    let restarts = &report.calibration_restarts;
    assert_eq!(restarts.first(), Some(&first.t));
    let horizon = gated().restart_replay_horizon;
    assert!(restarts.iter().all(|t| t - t0 < horizon), "{restarts:?}");
    f.within(CLEAN_BOUNDS).unwrap();
    let plain = SmootherConfig {
        restart_replay_horizon: 0.0,
        ..gated()
    };
    let (without, _) = final_errors(&data, &plain);
    assert!(without.within(CLEAN_BOUNDS).is_err(), "{without:?}");
}

/// The numbers quoted above and in docs/RELIABILITY.md ("Sensor faults"): the final calibration
/// errors of each handling of the outlier burst, the 0.9 s gap and the wrong prior. About 40 s:
/// `cargo test -p vicalib-smoother --release --test faults -- --ignored --nocapture`.
#[test]
#[ignore]
fn print_the_final_errors_of_each_handling() {
    let outliers = outlier_burst();
    let gap = random_with_faults(FaultConfig {
        imu_dropouts: vec![interval(15.0, 0.9)],
        ..FaultConfig::default()
    });
    let prior = random_with_faults(FaultConfig {
        initial_calibration_offset_sigma: 10.0,
        ..FaultConfig::default()
    });
    let huber = SmootherConfig {
        huber: Some(1.345),
        ..SmootherConfig::default()
    };
    let both = SmootherConfig {
        huber: Some(1.345),
        ..gated()
    };
    let cases = [
        (
            "outliers, least squares",
            &outliers,
            SmootherConfig::default(),
        ),
        ("outliers, Huber", &outliers, huber),
        ("outliers, gate", &outliers, gated()),
        ("outliers, gate and Huber", &outliers, both),
        ("0.9 s gap, no gate", &gap, SmootherConfig::default()),
        ("0.9 s gap, gate", &gap, gated()),
        (
            "prior 10 sigma off, no gate",
            &prior,
            SmootherConfig::default(),
        ),
        ("prior 10 sigma off, gate", &prior, gated()),
        (
            "prior 10 sigma off, gate, no replay",
            &prior,
            SmootherConfig {
                restart_replay_horizon: 0.0,
                ..gated()
            },
        ),
        (
            "prior 10 sigma off, gate, initial prior removed only",
            &prior,
            removed_only(),
        ),
        (
            "prior 10 sigma off, gate, prior kept",
            &prior,
            SmootherConfig {
                drop_prior_on_inconsistency: false,
                ..removed_only()
            },
        ),
    ];
    for (name, data, config) in cases {
        let (f, report) = final_errors(data, &config);
        println!(
            "{name}: rotation {:.3} deg, translation {:.4} m, time offset {:.2e} s; gate {}/{}, {} reports, first {:?}, prior dropped at {:?}, restarts at {:?}",
            f.rotation_deg,
            f.translation_norm_m,
            f.time_offset_s,
            report.gate_rejected,
            report.gate_tested,
            report.inconsistencies.len(),
            report
                .inconsistencies
                .first()
                .map(|d| (d.t - data.imu[0].t, d.rejected)),
            report.prior_dropped.map(|t| t - data.imu[0].t),
            report
                .calibration_restarts
                .iter()
                .map(|t| t - data.imu[0].t)
                .collect::<Vec<_>>()
        );
    }
}

/// The figures of docs/RELIABILITY.md on the prior 10 sigma off, with the gate, restarted (the
/// default), removed only and kept: the calibration's error and the smallest eigenvalue of each
/// calibration block's marginal information (window and prior) at the first report, over the
/// second after it and then every 2 s. About 10 s:
/// `cargo test -p vicalib-smoother --release --test faults print_the_convergence -- --ignored --nocapture`.
#[test]
#[ignore]
fn print_the_convergence_after_a_wrong_prior_is_reported() {
    let data = random_with_faults(FaultConfig {
        initial_calibration_offset_sigma: 10.0,
        ..FaultConfig::default()
    });
    let truth = data.sensor.calibration_truth.unwrap();
    let kept = SmootherConfig {
        drop_prior_on_inconsistency: false,
        ..removed_only()
    };
    let cases = [
        ("restarted", gated()),
        ("removed", removed_only()),
        ("kept", kept),
    ];
    for (name, config) in cases {
        let mut smoother = Smoother::new(&data, &config).unwrap();
        let t0 = data.imu[0].t;
        let (mut next, mut reports) = (0.0, 0);
        for frame in &data.frames {
            if smoother.step(frame).unwrap().is_none() {
                continue;
            }
            let t = frame.stamp - t0;
            let reported = smoother.inconsistencies().len() > reports;
            reports = smoother.inconsistencies().len();
            let after_first = smoother.inconsistencies().first().map(|d| d.t - t0);
            let near = after_first.is_some_and(|d| t - d < 1.2);
            if !(reported || near || t >= next) {
                continue;
            }
            next = t.floor() + 2.0;
            let c = smoother.calibration().unwrap();
            let report = smoother.inspect().unwrap().unwrap();
            let marginal: Vec<String> = report
                .with_prior
                .marginal
                .iter()
                .map(|b| format!("{} {:.3e}", b.block, b.min_eigenvalue))
                .collect();
            println!(
                "prior {name}, {t:.1} s{}: {:.3} deg, {:.1} mm, {:+.2} ms off; smallest marginal information {}",
                if reported { " (report)" } else { "" },
                rotation_error(&truth.r_ci, &c.r_ci).norm().to_degrees(),
                1e3 * (c.p_ci - truth.p_ci).norm(),
                1e3 * (c.t_d - truth.t_d),
                marginal.join(", ")
            );
        }
    }
}

/// Both faults: the prior 10 sigma off (restarted from the first report) and, once the smoother
/// has converged, the outlier burst of the test above from 20 s, with the gate alone. After a
/// restart every report restarts and the restart rule watches to the end (`recovery.rs`), so the
/// burst restarts the calibration again, past the replay's horizon (20 s), so plainly: measured
/// (seed 1, 40 s; printed with `--nocapture`) 1 restart before the burst (2.2 s, replayed) and 15
/// within it (20.4 to 26.8 s; reports at 2.2, 22.5 and 25.0 s), ending 0.050 deg, 17.5 mm, 0.20 ms
/// off (without the replay: 10 restarts before the burst, 14 within it, 0.067 deg, 29.6 mm,
/// 0.29 ms).
/// So the restarts during a burst cost accuracy but do not run away, as they did when a burst's
/// first report restarted a calibration that had not been rejected (32.5 deg, 40 m). Asserted: the
/// outlier test's bound, and that the burst did restart.
#[test]
fn a_wrong_prior_then_an_outlier_burst_restarts_within_the_burst_and_does_not_run_away() {
    let data = random_with_faults(FaultConfig {
        outlier_bursts: vec![OutlierBurst {
            start: 20.0,
            length: 10.0,
            fraction: 0.1,
        }],
        initial_calibration_offset_sigma: 10.0,
        ..FaultConfig::default()
    });
    let (f, report) = final_errors(&data, &gated());
    let t0 = data.imu[0].t;
    let since = |times: &mut dyn Iterator<Item = f64>| -> Vec<String> {
        times.map(|t| format!("{:.1}", t - t0)).collect()
    };
    eprintln!(
        "{f:?}; restarts at {:?} s, reports at {:?} s",
        since(&mut report.calibration_restarts.iter().copied()),
        since(&mut report.inconsistencies.iter().map(|d| d.t))
    );
    let burst = t0 + 20.0;
    assert!(
        report.calibration_restarts.iter().any(|t| *t > burst),
        "{report:?}"
    );
    assert!(f.translation_norm_m < 0.5 && f.rotation_deg < 1.0, "{f:?}");
}
