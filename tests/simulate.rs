//! `vicalib simulate` through the binary: the files of INTERFACE.md, read back with the dataset
//! reader, and the time-offset convention checked against ground truth.

use std::collections::HashMap;
use std::path::Path;
use vicalib_shared::dataset::{file_names, read_dataset, seconds_to_ns, Dataset};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::sensors::{feature_in_sensor, PoseAtMeasurement};
use vicalib_shared::sim::SimConfig;

mod support;
use support::{path, vicalib};

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// RMS per pixel axis of `features.csv` against `landmarks.csv` reprojected through
/// `groundtruth.csv` at IMU time `stamp - shift`, over the frames that have ground truth then, and
/// how many frames that is.
fn reprojection_rms(dataset: &Dataset, shift: f64) -> (f64, usize) {
    let truth: HashMap<i64, _> = dataset
        .groundtruth
        .iter()
        .map(|g| (seconds_to_ns(g.t).expect("finite"), g.state))
        .collect();
    let landmarks: HashMap<u64, Vec3> = dataset.landmarks.iter().map(|l| (l.id, l.p_gf)).collect();
    let calibration = dataset
        .sensor
        .calibration_truth
        .expect("the true calibration");
    let camera = &dataset.sensor.camera.model;
    let (mut sum, mut count, mut frames) = (0.0, 0usize, 0);
    for frame in &dataset.frames {
        let Some(state) = seconds_to_ns(frame.stamp - shift).and_then(|ns| truth.get(&ns)) else {
            continue;
        };
        frames += 1;
        let pose = PoseAtMeasurement::from_imu_state(state, &Vec3::zeros());
        for o in &frame.observations {
            let p_cf = feature_in_sensor(&pose, &calibration, &landmarks[&o.id]).p_cf;
            let (pixel, _) = camera.project(&p_cf).expect("in front of the camera");
            sum += (o.uv - pixel).norm_squared();
            count += 2;
        }
    }
    ((sum / count as f64).sqrt(), frames)
}

#[test]
fn simulate_writes_every_file_and_features_are_taken_at_imu_time_stamp_minus_t_d() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let out = dir.path().join("one-axis");
    let args = [
        "simulate",
        "--motion",
        "one-axis-rotation",
        "--duration",
        "30",
        "--seed",
        "7",
        "--out",
        path(&out),
    ];
    let output = vicalib(&args);
    assert!(output.status.success(), "{}", text(&output.stderr));
    assert!(text(&output.stdout).starts_with("wrote "));
    for name in [
        file_names::SENSOR,
        file_names::IMU,
        file_names::FEATURES,
        file_names::GROUNDTRUTH,
        file_names::GROUNDTRUTH_TUM,
        file_names::LANDMARKS,
    ] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    assert!(!out.join(file_names::GLOBAL_POSE).exists());

    let dataset = read_dataset(&out).expect("the dataset reads back");
    let t_d = dataset.sensor.calibration_truth.expect("truth").t_d;
    assert_eq!(t_d, 0.04);
    assert_eq!(dataset.imu.len(), 12_001);
    assert_eq!(dataset.frames.len(), 300);
    assert!(dataset.frames.iter().all(|f| f.observations.len() == 100));

    let pixel_sigma = dataset.sensor.camera.pixel_sigma;
    let (rms, frames) = reprojection_rms(&dataset, t_d);
    assert_eq!(
        frames,
        dataset.frames.len(),
        "ground truth at every stamp - t_d"
    );
    assert!(
        (rms / pixel_sigma - 1.0).abs() < 0.05,
        "RMS at stamp - t_d: {rms} px"
    );
    let (rms, frames) = reprojection_rms(&dataset, -t_d);
    assert!(frames + 1 >= dataset.frames.len());
    assert!(rms > 5.0 * pixel_sigma, "RMS at stamp + t_d: {rms} px");

    // The same command again writes the same bytes.
    let again = dir.path().join("again");
    let mut args = args;
    args[8] = path(&again);
    assert!(vicalib(&args).status.success());
    for name in [
        file_names::IMU,
        file_names::FEATURES,
        file_names::GROUNDTRUTH,
    ] {
        let read = |d: &Path| std::fs::read(d.join(name)).expect("written");
        assert!(read(&out) == read(&again), "{name} differs");
    }
}

#[test]
fn global_pose_and_range_add_their_file_and_column() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let out = dir.path().join("data");
    let output = vicalib(&[
        "simulate",
        "--motion",
        "random",
        "--duration",
        "3",
        "--global-pose",
        "--measurement",
        "range-bearing",
        "--out",
        path(&out),
    ]);
    assert!(output.status.success(), "{}", text(&output.stderr));
    let dataset = read_dataset(&out).expect("the dataset reads back");
    assert_eq!(dataset.global_poses.len(), 31);
    assert!(dataset.sensor.global_pose.is_some());
    let features = std::fs::read_to_string(out.join(file_names::FEATURES)).expect("features");
    assert!(features.starts_with("timestamp_ns,feature_id,u,v,range\n"));
}

#[test]
fn print_config_applies_the_config_file_and_the_flags() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let config = dir.path().join("sim.toml");
    std::fs::write(&config, "seed = 4\n[camera]\npixel_sigma = 2.5\n").expect("written");
    let output = vicalib(&[
        "simulate",
        "--config",
        path(&config),
        "--motion",
        "static",
        "--print-config",
    ]);
    assert!(output.status.success(), "{}", text(&output.stderr));
    let printed = SimConfig::from_toml_str(&text(&output.stdout), Path::new("printed"))
        .expect("the printed config reads back");
    assert_eq!(printed.seed, 4);
    assert_eq!(printed.camera.pixel_sigma, 2.5);
    assert_eq!(printed.motion.name(), "static");
    let default = vicalib(&["simulate", "--print-config"]);
    assert!(text(&default.stdout).contains("[calibration.initial]"));
}

#[test]
fn errors_are_one_line_naming_the_cause() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let out = dir.path().join("out");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[features]\nper_frame = 10\ncolour = 1\n").expect("written");
    let missing = dir.path().join("missing.txt");
    let cases: [(Vec<&str>, &[&str]); 3] = [
        (
            vec!["--config", path(&bad)],
            &["bad.toml:3:", "unknown field `colour`"],
        ),
        (
            vec!["--trajectory", path(&missing)],
            &["missing.txt", "cannot read"],
        ),
        (vec!["--duration", "-1"], &["key 'duration'", "-1"]),
    ];
    for (flags, parts) in cases {
        let mut args = vec!["simulate", "--out", path(&out)];
        args.extend(flags);
        let output = vicalib(&args);
        let stderr = text(&output.stderr);
        assert!(!output.status.success(), "{args:?} succeeded");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        for part in parts {
            assert!(stderr.contains(part), "{stderr} lacks {part}");
        }
    }
    assert!(!out.exists(), "nothing is written on error");
}
