//! The estimator output directory of INTERFACE.md: `trajectory_tum.txt`, `calibration.csv`,
//! `summary.json`, each written atomically.

use super::{Evaluation, RunHistory};
use crate::atomic::write_atomic;
use crate::dataset::seconds_to_ns;
use crate::geometry::hamilton_xyzw;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// `summary.json`: the run's identity, settings, wall time and, with ground truth, its evaluation
/// (the per-sample errors are left out: they are in the run history).
#[derive(Serialize)]
struct Summary<'a> {
    estimator: &'a str,
    /// Always true here; an interrupted run writes [`write_interrupted_summary`] instead.
    complete: bool,
    settings: &'a serde_json::Value,
    wall_time_s: f64,
    updates: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    final_calibration_error: Option<&'a super::FinalCalibrationError>,
    #[serde(skip_serializing_if = "Option::is_none")]
    initial_calibration_error: Option<&'a super::FinalCalibrationError>,
    #[serde(skip_serializing_if = "Option::is_none")]
    position_rmse_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    orientation_rmse_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    nees: Option<&'a super::metrics::MeanNees>,
}

/// The TUM trajectory (`t p_x p_y p_z q_x q_y q_z q_w`, IMU-to-global quaternion) of the estimates.
pub fn trajectory_tum(run: &RunHistory) -> String {
    let mut s = String::from("# t p_x p_y p_z q_x q_y q_z q_w\n");
    for e in &run.samples {
        let q = hamilton_xyzw(&e.imu.r_ig.inverse());
        let p = e.imu.p_gi;
        let _ = writeln!(
            s,
            "{} {} {} {} {} {} {} {}",
            e.t, p.x, p.y, p.z, q[0], q[1], q[2], q[3]
        );
    }
    s
}

/// `calibration.csv`: the estimate and 1-sigma of `R_CI`, `p_CI`, `t_d` after each update.
/// Fails when a stamp is not finite (it cannot be written as integer nanoseconds).
pub fn calibration_csv(run: &RunHistory) -> std::io::Result<String> {
    let mut s = String::from(
        "timestamp_ns,q_x,q_y,q_z,q_w,p_x,p_y,p_z,t_d,sigma_theta_x,sigma_theta_y,sigma_theta_z,sigma_p_x,sigma_p_y,sigma_p_z,sigma_t_d\n",
    );
    for e in &run.samples {
        let q = hamilton_xyzw(&e.calibration.r_ci);
        let p = e.calibration.p_ci;
        let sd = e.calibration_sigma();
        let ns = seconds_to_ns(e.stamp).ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("estimate stamp {} is not a finite time", e.stamp),
            )
        })?;
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            ns, q[0], q[1], q[2], q[3], p.x, p.y, p.z, e.calibration.t_d
        );
        for v in sd.iter() {
            let _ = write!(s, ",{v}");
        }
        s.push('\n');
    }
    Ok(s)
}

/// Writes the output directory of one run (creating it); `evaluation` when ground truth exists.
pub fn write_run_output(
    dir: &Path,
    run: &RunHistory,
    evaluation: Option<&Evaluation>,
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    write_atomic(
        &dir.join("trajectory_tum.txt"),
        trajectory_tum(run).as_bytes(),
    )?;
    write_atomic(
        &dir.join("calibration.csv"),
        calibration_csv(run)?.as_bytes(),
    )?;
    let summary = Summary {
        estimator: &run.estimator,
        complete: true,
        settings: &run.settings,
        wall_time_s: run.wall_time_s,
        updates: run.samples.len(),
        final_calibration_error: evaluation.map(|e| &e.final_calibration_error),
        initial_calibration_error: evaluation.map(|e| &e.initial_calibration_error),
        position_rmse_m: evaluation.map(|e| e.position_rmse_m),
        orientation_rmse_deg: evaluation.map(|e| e.orientation_rmse_deg),
        nees: evaluation.map(|e| &e.mean_nees),
    };
    let json = serde_json::to_string_pretty(&summary).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())
}

/// The `summary.json` of a run stopped by `signal` before its estimator finished: `complete: false`
/// and the signal's name under `interrupted`. The estimate files of an earlier run in `dir` are
/// removed, so that nothing there passes for this run's result.
pub fn write_interrupted_summary(dir: &Path, estimator: &str, signal: &str) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    for name in ["trajectory_tum.txt", "calibration.csv"] {
        match std::fs::remove_file(dir.join(name)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
    }
    let summary =
        serde_json::json!({"estimator": estimator, "complete": false, "interrupted": signal});
    let json = serde_json::to_string_pretty(&summary).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{CalibrationCovariance, EstimateSample, PoseCovariance};
    use crate::geometry::{exp_so3, Vec3};
    use crate::state::{Calibration, ImuState};

    fn run() -> RunHistory {
        let calibration = Calibration {
            r_ci: exp_so3(&Vec3::new(0.0, 0.0, 0.1)),
            p_ci: Vec3::new(0.01, 0.02, 0.03),
            t_d: 0.04,
        };
        let sample = EstimateSample {
            stamp: 1.5,
            t: 1.46,
            imu: ImuState::at_rest(exp_so3(&Vec3::new(0.2, 0.0, 0.0)), Vec3::new(1.0, 2.0, 3.0)),
            pose_covariance: PoseCovariance::identity(),
            calibration,
            calibration_covariance: CalibrationCovariance::identity() * 4.0,
        };
        RunHistory {
            estimator: "msckf".into(),
            settings: serde_json::json!({"window": 11}),
            samples: vec![sample],
            wall_time_s: 0.5,
            initial_covariance: None,
            final_covariance: None,
        }
    }

    #[test]
    fn writes_the_three_files_of_interface_md() {
        let dir = tempfile::tempdir().unwrap();
        write_run_output(dir.path(), &run(), None).unwrap();
        let cal = std::fs::read_to_string(dir.path().join("calibration.csv")).unwrap();
        let row: Vec<f64> = cal
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(row.len(), 16);
        assert_eq!(row[0], 1.5e9);
        assert_eq!(&row[5..9], &[0.01, 0.02, 0.03, 0.04]);
        assert!(row[9..].iter().all(|&s| s == 2.0));
        let tum = std::fs::read_to_string(dir.path().join("trajectory_tum.txt")).unwrap();
        let line: Vec<f64> = tum
            .lines()
            .nth(1)
            .unwrap()
            .split(' ')
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(&line[..4], &[1.46, 1.0, 2.0, 3.0]);
        // The TUM quaternion is of the IMU-to-global rotation: R_GI = Exp(0.2 x)^T, so q_x < 0.
        assert!((line[4] + (0.1f64).sin()).abs() < 1e-12);
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["estimator"], "msckf");
        assert_eq!(summary["updates"], 1);
        assert_eq!(summary["complete"], true);
        assert!(summary.get("final_calibration_error").is_none());
    }

    #[test]
    fn an_interrupted_summary_is_incomplete_and_removes_stale_estimates() {
        let dir = tempfile::tempdir().unwrap();
        write_run_output(dir.path(), &run(), None).unwrap();
        write_interrupted_summary(dir.path(), "msckf", "SIGINT").unwrap();
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names, vec!["summary.json"]);
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["complete"], false);
        assert_eq!(summary["interrupted"], "SIGINT");
    }

    #[test]
    fn a_non_finite_stamp_is_an_error_not_a_silent_zero() {
        let mut r = run();
        r.samples[0].stamp = f64::NAN;
        assert!(calibration_csv(&r).is_err());
    }
}
