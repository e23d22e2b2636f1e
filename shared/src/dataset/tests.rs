//! Round trips, atomic writing, and one test per class of malformed input: each asserts that the
//! message names the file, the line and the column (or key).

use super::*;
use crate::geometry::{exp_so3, rotation_from_hamilton_xyzw, Rot3, Vec3};
use crate::imu::{ImuNoise, ImuSample};
use crate::sensors::PinholeRadtan;
use crate::state::{Calibration, ImuState};
use nalgebra::Vector2;
use proptest::prelude::*;
use std::fs;
use tempfile::TempDir;

/// A generic rotation (its quaternion does not survive quaternion-matrix-quaternion bit-exactly).
fn generic_rotation(k: usize) -> Rot3 {
    let k = k as f64;
    exp_so3(&Vec3::new(0.3 * k - 1.0, -0.7 + 0.1 * k, 1.1 + 0.2 * k))
}

/// A rotation whose matrix and quaternion are exact in binary (quaternion entries 0, 1/2, 1), so
/// that quaternion-matrix-quaternion is the identity to the bit.
fn exact_rotation(k: usize) -> Rot3 {
    const QUATERNIONS: [[f64; 4]; 4] = [
        [0.0, 0.0, 0.0, 1.0],
        [0.5, 0.5, 0.5, 0.5],
        [1.0, 0.0, 0.0, 0.0],
        [-0.5, 0.5, -0.5, 0.5],
    ];
    rotation_from_hamilton_xyzw(QUATERNIONS[k % QUATERNIONS.len()]).expect("unit quaternion")
}

fn sensor(measurement: MeasurementKind, rotation: fn(usize) -> Rot3) -> SensorConfig {
    SensorConfig {
        camera: CameraConfig {
            model: PinholeRadtan {
                width: 752,
                height: 480,
                intrinsics: [458.654, 457.296, 367.215, 248.375],
                distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05],
            },
            rate_hz: 20.0,
            pixel_sigma: 1.0,
            range_sigma: 0.01,
            measurement,
        },
        imu: ImuConfig {
            rate_hz: 200.0,
            noise: ImuNoise::default(),
        },
        global_pose: Some(GlobalPoseConfig {
            rate_hz: 10.0,
            sigma_theta: 0.01,
            sigma_p: 0.05,
        }),
        calibration_truth: Some(Calibration {
            r_ci: rotation(0),
            p_ci: Vec3::new(0.01, 0.02, 0.02),
            t_d: 0.04,
        }),
        calibration_initial: CalibrationPrior {
            guess: Calibration {
                r_ci: rotation(1),
                p_ci: Vec3::new(0.05, 0.06, -0.02),
                t_d: -1.0 / 3.0,
            },
            sigma_theta: 0.035,
            sigma_p: 0.1,
            sigma_t_d: 0.02,
        },
    }
}

/// A small dataset with whole-nanosecond times and awkward floats (thirds, -0, subnormal, huge).
fn sample(measurement: MeasurementKind, rotation: fn(usize) -> Rot3) -> Dataset {
    let t = |ns: i64| ns_to_seconds(ns);
    let v = |k: usize| {
        Vec3::new(
            0.1 * k as f64,
            -1.0 / (k as f64 + 3.0),
            1e-7 * k as f64 - 2.5,
        )
    };
    let range = |r: f64| measurement.measures_range().then_some(r);
    let obs = |id: u64, u: f64, v: f64, r: f64| FeatureObservation {
        id,
        uv: Vector2::new(u, v),
        range: range(r),
    };
    Dataset {
        sensor: sensor(measurement, rotation),
        imu: vec![
            ImuSample {
                t: t(-5),
                w: v(0),
                a: Vec3::new(-0.0, 5e-324, 1e300),
            },
            ImuSample {
                t: t(4_999_999),
                w: v(1),
                a: v(2),
            },
            ImuSample {
                t: t(10_000_000_123),
                w: v(3),
                a: v(4),
            },
        ],
        frames: vec![
            Frame {
                stamp: t(-3),
                observations: vec![obs(3, 0.5, 1.0 / 7.0, 2.0), obs(1, 751.9, 0.0, 1e-3)],
            },
            Frame {
                stamp: t(50_000_001),
                observations: vec![obs(1, 10.0, 20.0, 5.5)],
            },
            Frame {
                stamp: t(100_000_000),
                observations: vec![obs(7, -1.5, 480.25, 0.1), obs(3, 2.0, 3.0, 9.0)],
            },
        ],
        global_poses: vec![
            GlobalPose {
                t: t(0),
                r_ig: rotation(2),
                p_gi: v(5),
            },
            GlobalPose {
                t: t(100_000_000),
                r_ig: rotation(3),
                p_gi: v(6),
            },
        ],
        groundtruth: (0..3)
            .map(|k| GroundTruth {
                t: t(7 + 1_000_000_000 * k as i64),
                state: ImuState {
                    r_ig: rotation(k + 4),
                    b_g: v(k),
                    v_gi: v(k + 1),
                    b_a: v(k + 2),
                    p_gi: v(k + 3),
                },
            })
            .collect(),
        landmarks: vec![
            Landmark { id: 3, p_gf: v(7) },
            Landmark { id: 1, p_gf: v(8) },
            Landmark {
                id: 7,
                p_gf: Vec3::new(1.0, 2.0, 3.0),
            },
        ],
    }
}

fn written(dataset: &Dataset) -> TempDir {
    let dir = tempfile::tempdir().expect("temporary directory");
    write_dataset(dir.path(), dataset).expect("valid dataset");
    dir
}

/// The message of reading a written sample whose `file` has had `edit` applied to its text.
fn read_error_after(dataset: &Dataset, file: &str, edit: impl FnOnce(String) -> String) -> String {
    let dir = written(dataset);
    let path = dir.path().join(file);
    let text = fs::read_to_string(&path).expect("written file");
    fs::write(&path, edit(text)).expect("edited file");
    read_dataset(dir.path())
        .expect_err("malformed dataset")
        .to_string()
}

/// Replaces line `line` (1-based) of `file` by `replacement`.
fn read_error_with_line(dataset: &Dataset, file: &str, line: usize, replacement: &str) -> String {
    read_error_after(dataset, file, |text| {
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        lines[line - 1] = replacement.to_owned();
        lines.join("\n") + "\n"
    })
}

/// Replaces the value of `key` in TOML table `[table]` of `sensor.toml`.
fn read_error_with_toml(dataset: &Dataset, table: &str, key: &str, value: &str) -> String {
    read_error_after(dataset, file_names::SENSOR, |text| {
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        let start = lines
            .iter()
            .position(|l| *l == format!("[{table}]"))
            .expect("table");
        let prefix = format!("{key} =");
        let at = start
            + lines[start..]
                .iter()
                .position(|l| l.starts_with(&prefix))
                .expect("key");
        lines[at] = format!("{key} = {value}");
        lines.join("\n") + "\n"
    })
}

/// The line of `key` in table `[table]` of the written `sensor.toml`.
fn toml_line(dataset: &Dataset, table: &str, key: &str) -> usize {
    let text = sensor_toml::format(Path::new("sensor.toml"), &dataset.sensor).expect("sensor.toml");
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .position(|l| *l == format!("[{table}]"))
        .expect("table");
    1 + start
        + lines[start..]
            .iter()
            .position(|l| l.starts_with(&format!("{key} =")))
            .expect("key")
}

#[track_caller]
fn assert_names(message: &str, parts: &[&str]) {
    for part in parts {
        assert!(message.contains(part), "'{message}' does not name {part}");
    }
}

fn bearing() -> Dataset {
    sample(MeasurementKind::Bearing, generic_rotation)
}

#[track_caller]
fn assert_rotations_close(read: &Rot3, written: &Rot3) {
    let difference = (read.matrix() - written.matrix()).amax();
    assert!(difference <= 1e-15, "rotation differs by {difference:e}");
}

/// `read` with every rotation replaced by the one of `written`, after checking they agree to 1e-15.
fn with_written_rotations(mut read: Dataset, written: &Dataset) -> Dataset {
    let mut pairs: Vec<(&mut Rot3, &Rot3)> = Vec::new();
    let (rs, ws) = (&mut read.sensor, &written.sensor);
    if let (Some(r), Some(w)) = (rs.calibration_truth.as_mut(), ws.calibration_truth.as_ref()) {
        pairs.push((&mut r.r_ci, &w.r_ci));
    }
    pairs.push((
        &mut rs.calibration_initial.guess.r_ci,
        &ws.calibration_initial.guess.r_ci,
    ));
    for (r, w) in read.global_poses.iter_mut().zip(&written.global_poses) {
        pairs.push((&mut r.r_ig, &w.r_ig));
    }
    for (r, w) in read.groundtruth.iter_mut().zip(&written.groundtruth) {
        pairs.push((&mut r.state.r_ig, &w.state.r_ig));
    }
    for (r, w) in pairs {
        assert_rotations_close(r, w);
        *r = *w;
    }
    read
}

#[test]
fn round_trip_is_exact_with_rotations_within_1e_15() {
    for measurement in [
        MeasurementKind::Bearing,
        MeasurementKind::Range,
        MeasurementKind::RangeBearing,
    ] {
        let original = sample(measurement, generic_rotation);
        let read = read_dataset(written(&original).path()).expect("readable");
        assert_eq!(with_written_rotations(read, &original), original);
    }
}

#[test]
fn writing_what_was_read_gives_identical_bytes() {
    for measurement in [MeasurementKind::Bearing, MeasurementKind::RangeBearing] {
        let original = sample(measurement, exact_rotation);
        let first = written(&original);
        let read = read_dataset(first.path()).expect("readable");
        assert_eq!(read, original, "exact rotations read back exactly");
        let second = written(&read);
        let names = |dir: &TempDir| {
            let mut names: Vec<_> = fs::read_dir(dir.path())
                .expect("dir")
                .map(|e| e.expect("entry").file_name())
                .collect();
            names.sort();
            names
        };
        assert_eq!(names(&first), names(&second));
        assert_eq!(names(&first).len(), 7);
        for name in names(&first) {
            let bytes = |dir: &TempDir| fs::read(dir.path().join(&name)).expect("file");
            assert_eq!(bytes(&first), bytes(&second), "{name:?} differs");
        }
    }
}

#[test]
fn writes_the_documented_text() {
    let dir = written(&sample(MeasurementKind::RangeBearing, exact_rotation));
    let text = |name| fs::read_to_string(dir.path().join(name)).expect("file");
    let imu = text(file_names::IMU);
    let mut lines = imu.lines();
    assert_eq!(lines.next(), Some("timestamp_ns,w_x,w_y,w_z,a_x,a_y,a_z"));
    assert!(lines
        .next()
        .expect("first sample")
        .starts_with("-5,0,-0.3333333333333333,-2.5,-0,0.000"));
    let features = text(file_names::FEATURES);
    assert_eq!(
        features.lines().nth(1),
        Some("-3,3,0.5,0.14285714285714285,2")
    );
    assert!(features.starts_with("timestamp_ns,feature_id,u,v,range\n"));
    // The first true rotation is the identity: q_GI = (w=1, x=0, y=0, z=0), w first in this file.
    let truth = text(file_names::GROUNDTRUTH);
    let first = truth.lines().nth(1).expect("row");
    assert!(
        first.starts_with("7,0.30000000000000004,-0.16666666666666666,-2.4999997,1,0,0,0,"),
        "{first}"
    );
    let tum = text(file_names::GROUNDTRUTH_TUM);
    assert_eq!(tum.lines().next(), Some("# t p_x p_y p_z q_x q_y q_z q_w"));
    assert!(tum
        .lines()
        .nth(2)
        .expect("row")
        .starts_with("1.000000007 0.4 -0.14285714285714285 "));
    let sensor = text(file_names::SENSOR);
    assert!(sensor.contains("measurement = \"range-bearing\""));
    assert!(
        sensor.contains("[calibration.truth]\nq_CI = [0.0, 0.0, 0.0, 1.0]"),
        "{sensor}"
    );
}

#[test]
fn write_is_atomic_leaves_no_temporary_files_and_removes_stale_optional_files() {
    let mut dataset = bearing();
    let dir = written(&dataset);
    fs::write(dir.path().join("unrelated.txt"), "kept").expect("file");
    dataset.global_poses.clear();
    dataset.groundtruth.clear();
    dataset.landmarks.clear();
    write_dataset(dir.path(), &dataset).expect("valid");
    let mut names: Vec<String> = fs::read_dir(dir.path())
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["features.csv", "imu.csv", "sensor.toml", "unrelated.txt"]
    );
    let read = read_dataset(dir.path()).expect("readable");
    assert!(
        read.global_poses.is_empty() && read.groundtruth.is_empty() && read.landmarks.is_empty()
    );
}

#[test]
fn write_creates_nested_directories() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let nested = dir.path().join("a/b");
    write_dataset(&nested, &bearing()).expect("valid");
    assert!(nested.join(file_names::SENSOR).is_file());
}

#[test]
fn writer_rejects_what_the_reader_would_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let out = dir.path().join("out");
    let mut dataset = bearing();
    dataset.imu[1].t = f64::NAN;
    let message = write_dataset(&out, &dataset)
        .expect_err("NaN time")
        .to_string();
    assert_names(
        &message,
        &["imu.csv:3:", "column 'timestamp_ns'", "finite time"],
    );
    dataset.imu[1].t = dataset.imu[0].t;
    let message = write_dataset(&out, &dataset)
        .expect_err("repeated time")
        .to_string();
    assert_names(
        &message,
        &["imu.csv:3:", "column 'timestamp_ns'", "later than"],
    );
    let mut dataset = bearing();
    dataset.groundtruth[2].state.v_gi.y = f64::INFINITY;
    let message = write_dataset(&out, &dataset)
        .expect_err("infinite velocity")
        .to_string();
    assert_names(
        &message,
        &["groundtruth.csv:4:", "column 'v_y'", "finite number"],
    );
    let mut dataset = bearing();
    dataset.sensor.imu.rate_hz = 0.0;
    let message = write_dataset(&out, &dataset)
        .expect_err("zero rate")
        .to_string();
    assert_names(&message, &["sensor.toml:", "key 'imu.rate_hz'"]);
    assert!(!out.exists(), "nothing written");
}

#[test]
fn writer_requires_a_range_exactly_when_range_is_measured() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut dataset = bearing();
    dataset.frames[1].observations[0].range = Some(2.0);
    let message = write_dataset(dir.path(), &dataset)
        .expect_err("range for bearing")
        .to_string();
    assert_names(&message, &["features.csv:4:", "column 'range'", "no range"]);
    let mut dataset = sample(MeasurementKind::Range, generic_rotation);
    dataset.frames[0].observations[1].range = None;
    let message = write_dataset(dir.path(), &dataset)
        .expect_err("no range")
        .to_string();
    assert_names(&message, &["features.csv:3:", "column 'range'", "a range"]);
}

#[test]
fn writer_rejects_frames_that_would_be_read_back_as_one() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut dataset = bearing();
    dataset.frames[2].stamp = dataset.frames[1].stamp + 1e-10;
    let message = write_dataset(dir.path(), &dataset)
        .expect_err("equal stamps")
        .to_string();
    assert_names(
        &message,
        &[
            "features.csv:5:",
            "column 'timestamp_ns'",
            "previous frame's 50000001",
        ],
    );
}

#[test]
fn frames_without_observations_are_not_written() {
    let mut dataset = bearing();
    dataset.frames.insert(
        1,
        Frame {
            stamp: 0.02,
            observations: Vec::new(),
        },
    );
    let read = read_dataset(written(&dataset).path()).expect("readable");
    assert_eq!(read.frames, bearing().frames);
}

#[test]
fn absent_optional_files_read_as_empty_and_absent_required_files_are_named() {
    let dir = written(&bearing());
    for name in [
        file_names::GLOBAL_POSE,
        file_names::GROUNDTRUTH,
        file_names::LANDMARKS,
    ] {
        fs::remove_file(dir.path().join(name)).expect("present");
    }
    let read = read_dataset(dir.path()).expect("readable");
    assert!(
        read.global_poses.is_empty() && read.groundtruth.is_empty() && read.landmarks.is_empty()
    );
    assert_eq!(read.imu, bearing().imu);
    for name in [file_names::SENSOR, file_names::IMU, file_names::FEATURES] {
        let dir = written(&bearing());
        fs::remove_file(dir.path().join(name)).expect("present");
        let error = read_dataset(dir.path()).expect_err("required");
        assert!(matches!(error, DatasetError::Missing { .. }));
        assert_names(&error.to_string(), &[name, "not found"]);
    }
    let error = read_landmarks(Path::new("/nonexistent/landmarks.csv")).expect_err("required here");
    assert!(matches!(error, DatasetError::Missing { .. }));
}

#[test]
fn text_that_is_not_utf8_is_rejected_with_its_line() {
    let dir = written(&bearing());
    let path = dir.path().join(file_names::IMU);
    let mut bytes = fs::read(&path).expect("file");
    let second_line = bytes.iter().position(|&b| b == b'\n').expect("newline") + 1;
    let third_line = second_line
        + bytes[second_line..]
            .iter()
            .position(|&b| b == b'\n')
            .expect("newline")
        + 1;
    bytes.insert(third_line + 2, 0xff);
    fs::write(&path, bytes).expect("file");
    let message = read_dataset(dir.path()).expect_err("not UTF-8").to_string();
    assert_names(&message, &["imu.csv:3:", "UTF-8", "byte 3"]);
}

#[test]
fn an_empty_file_has_no_header() {
    let message = read_error_after(&bearing(), file_names::IMU, |_| String::new());
    assert_names(
        &message,
        &[
            "imu.csv:1:",
            "column 'timestamp_ns'",
            "the header 'timestamp_ns,w_x",
        ],
    );
    let message = read_error_after(&bearing(), file_names::SENSOR, |_| String::new());
    assert_names(&message, &["sensor.toml", "missing field `camera`"]);
}

#[test]
fn a_missing_or_wrong_header_names_the_first_wrong_column() {
    let message = read_error_after(&bearing(), file_names::IMU, |text| {
        text.lines().skip(1).collect::<Vec<_>>().join("\n")
    });
    assert_names(
        &message,
        &["imu.csv:1:", "column 'timestamp_ns'", "found '-5,"],
    );
    let message = read_error_with_line(
        &bearing(),
        file_names::FEATURES,
        1,
        "timestamp_ns,feature_id,x,v",
    );
    assert_names(&message, &["features.csv:1:", "column 'u'"]);
    let message = read_error_with_line(&bearing(), file_names::LANDMARKS, 1, "feature_id,x,y,z,w");
    assert_names(
        &message,
        &["landmarks.csv:1:", "column 5 (beyond the header)"],
    );
}

#[test]
fn a_wrong_number_of_fields_names_the_missing_or_extra_column() {
    let message = read_error_with_line(&bearing(), file_names::IMU, 3, "4999999,1,2,3,4,5");
    assert_names(
        &message,
        &["imu.csv:3:", "column 'a_z'", "7 comma-separated fields"],
    );
    let message = read_error_with_line(&bearing(), file_names::GLOBAL_POSE, 2, "0,1,2,3,0,0,0,1,9");
    assert_names(
        &message,
        &["global_pose.csv:2:", "column 9 (beyond the header)"],
    );
    let message = read_error_with_line(&bearing(), file_names::FEATURES, 3, "");
    assert_names(&message, &["features.csv:3:", "column 'feature_id'"]);
}

#[test]
fn non_numeric_fields_are_named() {
    let message = read_error_with_line(&bearing(), file_names::IMU, 2, "-5,0,abc,0,0,0,0");
    assert_names(
        &message,
        &[
            "imu.csv:2:",
            "column 'w_y'",
            "expected a number, found 'abc'",
        ],
    );
    let message = read_error_with_line(&bearing(), file_names::IMU, 2, "-5.5,0,0,0,0,0,0");
    assert_names(
        &message,
        &[
            "imu.csv:2:",
            "column 'timestamp_ns'",
            "integer number of nanoseconds",
        ],
    );
    let message = read_error_with_line(&bearing(), file_names::FEATURES, 4, "50000001,-1,10,20");
    assert_names(
        &message,
        &[
            "features.csv:4:",
            "column 'feature_id'",
            "non-negative integer id",
        ],
    );
    let message = read_error_with_line(&bearing(), file_names::LANDMARKS, 3, "1, 2,3,4");
    assert_names(&message, &["landmarks.csv:3:", "column 'x'", "found ' 2'"]);
    let message = read_error_with_toml(&bearing(), "camera", "rate_hz", "\"fast\"");
    assert_names(
        &message,
        &["sensor.toml:", "rate_hz = \"fast\"", "invalid type"],
    );
}

#[test]
fn non_finite_numbers_are_rejected() {
    let message = read_error_with_line(&bearing(), file_names::IMU, 4, "10000000123,0,0,0,0,0,inf");
    assert_names(
        &message,
        &[
            "imu.csv:4:",
            "column 'a_z'",
            "expected a finite number, found 'inf'",
        ],
    );
    let message = read_error_with_line(
        &bearing(),
        file_names::GROUNDTRUTH,
        2,
        &format!("7,NaN{}", ",0".repeat(15)),
    );
    assert_names(
        &message,
        &["groundtruth.csv:2:", "column 'p_x'", "finite number"],
    );
    let line = toml_line(&bearing(), "calibration.initial", "t_d");
    let message = read_error_with_toml(&bearing(), "calibration.initial", "t_d", "nan");
    assert_names(
        &message,
        &[
            &format!("sensor.toml:{line}:"),
            "key 'calibration.initial.t_d'",
            "finite number",
        ],
    );
    let message = read_error_with_toml(&bearing(), "camera", "distortion", "[0.0, -inf, 0.0, 0.0]");
    assert_names(&message, &["key 'camera.distortion[1]'", "finite number"]);
}

#[test]
fn absurd_sensor_values_are_rejected_with_key_and_line() {
    let cases = [
        ("camera", "rate_hz", "0.0", "camera.rate_hz"),
        ("camera", "width", "0", "camera.width"),
        ("camera", "height", "0", "camera.height"),
        (
            "camera",
            "intrinsics",
            "[458.0, -1.0, 367.0, 248.0]",
            "camera.intrinsics[1]",
        ),
        ("camera", "pixel_sigma", "-1.0", "camera.pixel_sigma"),
        ("camera", "range_sigma", "0.0", "camera.range_sigma"),
        ("imu", "rate_hz", "-200", "imu.rate_hz"),
        ("imu", "gyro_noise_density", "0.0", "imu.gyro_noise_density"),
        ("imu", "accel_random_walk", "-3e-3", "imu.accel_random_walk"),
        ("global_pose", "sigma_p", "0.0", "global_pose.sigma_p"),
        (
            "calibration.initial",
            "sigma_t_d",
            "0.0",
            "calibration.initial.sigma_t_d",
        ),
    ];
    for (table, key, value, named) in cases {
        let line = toml_line(&bearing(), table, key);
        let message = read_error_with_toml(&bearing(), table, key, value);
        assert_names(
            &message,
            &[&format!("sensor.toml:{line}:"), &format!("key '{named}'")],
        );
    }
    let message = read_error_with_toml(&bearing(), "camera", "width", "-752");
    assert_names(&message, &["sensor.toml:", "width = -752"]);
}

#[test]
fn non_unit_quaternions_are_rejected_not_normalized() {
    let message = read_error_with_line(
        &bearing(),
        file_names::GLOBAL_POSE,
        2,
        "0,1,2,3,0,0,0,1.00001",
    );
    assert_names(
        &message,
        &[
            "global_pose.csv:2:",
            "column 'q_x'",
            "unit quaternion",
            "norm 1.00001",
        ],
    );
    let message = read_error_with_line(
        &bearing(),
        file_names::GROUNDTRUTH,
        3,
        &format!("1000000007,1,2,3,0.5,0.5,0.5,0.5001{}", ",0".repeat(9)),
    );
    assert_names(
        &message,
        &["groundtruth.csv:3:", "column 'q_w'", "unit quaternion"],
    );
    let line = toml_line(&bearing(), "calibration.truth", "q_CI");
    let message = read_error_with_toml(
        &bearing(),
        "calibration.truth",
        "q_CI",
        "[0.0, 0.0, 0.0, 0.999]",
    );
    assert_names(
        &message,
        &[
            &format!("sensor.toml:{line}:"),
            "key 'calibration.truth.q_CI'",
            "unit quaternion",
        ],
    );
    // Within the tolerance the quaternion is accepted.
    let dir = written(&bearing());
    let path = dir.path().join(file_names::GLOBAL_POSE);
    let mut lines: Vec<String> = fs::read_to_string(&path)
        .expect("file")
        .lines()
        .map(str::to_owned)
        .collect();
    lines[1] = "0,1,2,3,0,0,0,1.0000005".to_owned();
    fs::write(&path, lines.join("\n")).expect("file");
    assert!(read_global_poses(&path).is_ok());
}

#[test]
fn imu_timestamps_must_strictly_increase() {
    for repeated in ["-5", "-6"] {
        let message = read_error_with_line(
            &bearing(),
            file_names::IMU,
            3,
            &format!("{repeated},0,0,0,0,0,0"),
        );
        assert_names(
            &message,
            &[
                "imu.csv:3:",
                "column 'timestamp_ns'",
                "later than the previous line's -5",
            ],
        );
    }
    let message = read_error_with_line(
        &bearing(),
        file_names::GROUNDTRUTH,
        3,
        &format!("7,0,0,0,1{}", ",0".repeat(12)),
    );
    assert_names(&message, &["groundtruth.csv:3:", "column 'timestamp_ns'"]);
}

#[test]
fn feature_rows_out_of_time_order_are_rejected() {
    let message = read_error_with_line(&bearing(), file_names::FEATURES, 4, "-4,1,10,20");
    assert_names(
        &message,
        &[
            "features.csv:4:",
            "column 'timestamp_ns'",
            "no earlier than the previous line's -3",
        ],
    );
}

#[test]
fn a_feature_observed_twice_in_a_frame_is_rejected() {
    let message = read_error_with_line(&bearing(), file_names::FEATURES, 3, "-3,3,1,1");
    assert_names(
        &message,
        &[
            "features.csv:3:",
            "column 'feature_id'",
            "not yet observed in the frame at -3 ns",
        ],
    );
}

#[test]
fn duplicate_landmark_ids_are_rejected() {
    let message = read_error_with_line(&bearing(), file_names::LANDMARKS, 4, "3,1,2,3");
    assert_names(
        &message,
        &[
            "landmarks.csv:4:",
            "column 'feature_id'",
            "not listed on an earlier line",
            "'3'",
        ],
    );
}

#[test]
fn unknown_and_missing_toml_keys_are_rejected() {
    let message = read_error_after(&bearing(), file_names::SENSOR, |text| {
        text.replace("[imu]\n", "[imu]\nextra = 1\n")
    });
    assert_names(
        &message,
        &["sensor.toml:", "unknown field `extra`", "extra = 1"],
    );
    let message = read_error_after(&bearing(), file_names::SENSOR, |text| {
        text.lines()
            .filter(|l| !l.starts_with("pixel_sigma"))
            .collect::<Vec<_>>()
            .join("\n")
    });
    assert_names(&message, &["sensor.toml:", "missing field `pixel_sigma`"]);
    let message = read_error_after(&bearing(), file_names::SENSOR, |text| {
        text.replace("[calibration.initial]", "[calibration.initia]")
    });
    assert_names(&message, &["sensor.toml:", "unknown field `initia`"]);
    let message = read_error_with_toml(&bearing(), "camera", "model", "\"fisheye\"");
    assert_names(
        &message,
        &[
            "sensor.toml:",
            "unknown variant `fisheye`",
            "pinhole-radtan",
        ],
    );
    let message = read_error_with_toml(&bearing(), "camera", "measurement", "\"depth\"");
    assert_names(
        &message,
        &["sensor.toml:", "unknown variant `depth`", "range-bearing"],
    );
}

#[test]
fn the_range_column_must_match_the_measurement() {
    let ranged = sample(MeasurementKind::RangeBearing, generic_rotation);
    let message = read_error_with_toml(&ranged, "camera", "measurement", "\"bearing\"");
    assert_names(
        &message,
        &[
            "features.csv:1:",
            "column 'range'",
            "does not measure range",
        ],
    );
    let message = read_error_with_toml(&bearing(), "camera", "measurement", "\"range\"");
    assert_names(
        &message,
        &[
            "features.csv:1:",
            "column 'range'",
            "timestamp_ns,feature_id,u,v,range",
            "measures range",
        ],
    );
    let message = read_error_with_line(&ranged, file_names::FEATURES, 2, "-3,3,0.5,0.25");
    assert_names(&message, &["features.csv:2:", "column 'range'"]);
}

#[test]
fn a_range_must_be_above_zero() {
    let ranged = sample(MeasurementKind::Range, generic_rotation);
    for range in ["0", "-1.5"] {
        let line = format!("0,3,0.5,0.25,{range}");
        let message = read_error_with_line(&ranged, file_names::FEATURES, 2, &line);
        assert_names(
            &message,
            &["features.csv:2:", "column 'range'", "above zero"],
        );
    }
}

#[test]
fn global_poses_need_a_global_pose_table() {
    let message = read_error_after(&bearing(), file_names::SENSOR, |text| {
        let start = text.find("[global_pose]").expect("table");
        let end = start
            + text[start..]
                .find("\n\n")
                .expect("blank line after the table");
        format!("{}{}", &text[..start], &text[end + 2..])
    });
    assert_names(
        &message,
        &[
            "global_pose.csv:2:",
            "column 'timestamp_ns'",
            "[global_pose]",
        ],
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// Arbitrary lines, and lines shaped almost like IMU records, never make the reader panic.
    #[test]
    fn arbitrary_imu_lines_never_panic(
        lines in prop::collection::vec(
            prop_oneof![".*", "[-+0-9.eEinfaN]{0,5}(,[-+0-9.eEinfaN]{0,5}){0,8}"], 0..6),
        header in prop::bool::ANY,
    ) {
        let mut text = if header { "timestamp_ns,w_x,w_y,w_z,a_x,a_y,a_z\n".to_owned() } else { String::new() };
        for line in &lines {
            text.push_str(line);
            text.push('\n');
        }
        let path = Path::new("imu.csv");
        match imu_csv::parse(path, &text) {
            Ok(samples) => prop_assert!(samples.len() <= lines.len()),
            Err(e) => prop_assert!(e.to_string().starts_with("imu.csv:")),
        }
    }
}
