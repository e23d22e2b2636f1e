//! Properties of every reader: random valid data written then read back is the same data; arbitrary
//! text (and text shaped almost like a record) gives `Ok` or an error that names the file and a
//! line, never a panic.

use super::*;
use crate::geometry::{exp_so3, Rot3, Vec3};
use crate::state::ImuState;
use nalgebra::Vector2;
use proptest::prelude::*;

/// Any finite `f64` (all exponents, both signs, subnormals and zeros).
fn finite() -> impl Strategy<Value = f64> {
    any::<f64>().prop_filter("finite", |x| x.is_finite())
}

fn vec3() -> impl Strategy<Value = Vec3> {
    (finite(), finite(), finite()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A rotation of any angle below pi about any axis.
fn rotation() -> impl Strategy<Value = Rot3> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| exp_so3(&Vec3::new(x, y, z)))
}

/// `n` strictly increasing times (s) that are whole nanoseconds within ±2^50 ns.
fn times(n: std::ops::Range<usize>) -> impl Strategy<Value = Vec<f64>> {
    (
        -(1i64 << 50)..(1i64 << 49),
        prop::collection::vec(1i64..1 << 40, n),
    )
        .prop_map(|(start, steps)| {
            steps
                .iter()
                .scan(start, |ns, step| {
                    *ns += step;
                    Some(ns_to_seconds(*ns))
                })
                .collect()
        })
}

/// Text that is partly arbitrary and partly shaped like records of `columns` fields.
fn lines(header: &'static str) -> impl Strategy<Value = String> {
    (
        prop::collection::vec(
            prop_oneof![
                "[^\n]*",
                "[-+0-9.eEinfaN]{0,6}(,[-+0-9.eEinfaN]{0,6}){0,17}"
            ],
            0..6,
        ),
        any::<bool>(),
    )
        .prop_map(move |(lines, with_header)| {
            let mut text = if with_header {
                format!("{header}\n")
            } else {
                String::new()
            };
            for line in lines {
                text.push_str(&line);
                text.push('\n');
            }
            text
        })
}

/// An error message that starts `name:LINE:`.
fn names_a_line(message: &str, name: &str) -> bool {
    message
        .strip_prefix(name)
        .and_then(|rest| rest.strip_prefix(':'))
        .and_then(|rest| rest.split_once(':'))
        .is_some_and(|(line, _)| line.parse::<usize>().is_ok())
}

fn assert_rotation_close(a: &Rot3, b: &Rot3) -> Result<(), TestCaseError> {
    prop_assert!((a.matrix() - b.matrix()).abs().max() < 1e-14);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn imu_samples_survive_writing_and_reading(
        t in times(2..20), w in prop::collection::vec(vec3(), 20), a in prop::collection::vec(vec3(), 20),
    ) {
        let path = Path::new("imu.csv");
        let samples: Vec<ImuSample> = t.iter().zip(&w).zip(&a)
            .map(|((&t, &w), &a)| ImuSample { t, w, a }).collect();
        let text = imu_csv::format(path, &samples).unwrap();
        prop_assert_eq!(parse_imu(path, &text).unwrap(), samples);
    }

    #[test]
    fn frames_survive_writing_and_reading(
        t in times(1..6),
        ids in prop::collection::vec(prop::collection::btree_set(any::<u64>(), 1..5), 6),
        uv in (finite(), finite()), range in finite().prop_filter("a range", |r| *r > 0.0),
        kind in prop_oneof![Just(MeasurementKind::Bearing), Just(MeasurementKind::Range), Just(MeasurementKind::RangeBearing)],
    ) {
        let path = Path::new("features.csv");
        let frames: Vec<Frame> = t.iter().zip(&ids).map(|(&stamp, ids)| Frame {
            stamp,
            observations: ids.iter().map(|&id| FeatureObservation {
                id,
                uv: Vector2::new(uv.0, uv.1),
                range: kind.measures_range().then_some(range),
            }).collect(),
        }).collect();
        let text = features_csv::format(path, &frames, kind).unwrap();
        prop_assert_eq!(parse_features(path, &text, kind).unwrap(), frames);
    }

    #[test]
    fn poses_and_landmarks_survive_writing_and_reading(
        t in times(1..8), r in rotation(), p in vec3(), v in vec3(), id in any::<u64>(),
    ) {
        let poses: Vec<GlobalPose> = t.iter().map(|&t| GlobalPose { t, r_ig: r, p_gi: p }).collect();
        let path = Path::new("global_pose.csv");
        let text = poses_csv::format_global_poses(path, &poses).unwrap();
        for (read, written) in parse_global_poses(path, &text).unwrap().iter().zip(&poses) {
            prop_assert_eq!((read.t, read.p_gi), (written.t, written.p_gi));
            assert_rotation_close(&read.r_ig, &written.r_ig)?;
        }
        let state = ImuState { r_ig: r, b_g: v, v_gi: p, b_a: v, p_gi: p };
        let truth: Vec<GroundTruth> = t.iter().map(|&t| GroundTruth { t, state }).collect();
        let path = Path::new("groundtruth.csv");
        let text = poses_csv::format_groundtruth(path, &truth).unwrap();
        let read = parse_groundtruth(path, &text).unwrap();
        prop_assert_eq!(read.len(), truth.len());
        for (read, written) in read.iter().zip(&truth) {
            let (a, b) = (read.state, written.state);
            prop_assert_eq!((read.t, a.p_gi, a.v_gi, a.b_g, a.b_a), (written.t, b.p_gi, b.v_gi, b.b_g, b.b_a));
            assert_rotation_close(&a.r_ig, &b.r_ig)?;
        }
        let landmarks = vec![Landmark { id, p_gf: p }, Landmark { id: id ^ 1, p_gf: v }];
        let path = Path::new("landmarks.csv");
        let text = landmarks_csv::format(path, &landmarks);
        prop_assert_eq!(parse_landmarks(path, &text).unwrap(), landmarks);
    }

    #[test]
    fn arbitrary_csv_text_is_read_or_rejected_at_a_line(
        imu in lines("timestamp_ns,w_x,w_y,w_z,a_x,a_y,a_z"),
        features in lines("timestamp_ns,feature_id,u,v"),
        ranges in lines("timestamp_ns,feature_id,u,v,range"),
        poses in lines("timestamp_ns,p_x,p_y,p_z,q_x,q_y,q_z,q_w"),
        truth in lines("timestamp_ns,p_x,p_y,p_z,q_w,q_x,q_y,q_z,v_x,v_y,v_z,bw_x,bw_y,bw_z,ba_x,ba_y,ba_z"),
        landmarks in lines("feature_id,x,y,z"),
    ) {
        let check = |name: &str, result: Result<(), DatasetError>| match result {
            Ok(()) => Ok(()),
            Err(e) => {
                let message = e.to_string();
                prop_assert!(names_a_line(&message, name), "{}", message);
                Ok(())
            }
        };
        check("imu.csv", parse_imu(Path::new("imu.csv"), &imu).map(drop))?;
        for (text, kind) in [(&features, MeasurementKind::Bearing), (&ranges, MeasurementKind::RangeBearing)] {
            check("features.csv", parse_features(Path::new("features.csv"), text, kind).map(drop))?;
        }
        check("global_pose.csv", parse_global_poses(Path::new("global_pose.csv"), &poses).map(drop))?;
        check("groundtruth.csv", parse_groundtruth(Path::new("groundtruth.csv"), &truth).map(drop))?;
        check("landmarks.csv", parse_landmarks(Path::new("landmarks.csv"), &landmarks).map(drop))?;
    }

    /// TOML with the keys of `sensor.toml` and arbitrary values: `Ok` or an error naming the file
    /// (and the line, unless a key is missing, which the message names instead).
    #[test]
    fn arbitrary_sensor_toml_is_read_or_rejected_with_file_and_line_or_key(
        values in prop::collection::vec(prop_oneof!["[^\n]{0,8}", "-?[0-9]{1,3}(\\.[0-9])?", "\\[[-0-9., ]{0,12}\\]"], 8),
        drop_line in 0usize..40,
    ) {
        let defaults = crate::sim::SimConfig::default().sensor_config();
        let text = format_sensor_toml(Path::new("sensor.toml"), &defaults).unwrap();
        let mut k = 0;
        let edited: Vec<String> = text.lines().enumerate().filter(|(i, _)| *i != drop_line).map(|(_, line)| {
            match line.split_once(" = ") {
                Some((key, _)) if k < values.len() && key.len() % 2 == 0 => {
                    k += 1;
                    format!("{key} = {}", values[k - 1])
                }
                _ => line.to_owned(),
            }
        }).collect();
        if let Err(e) = parse_sensor_config(Path::new("sensor.toml"), &edited.join("\n")) {
            let message = e.to_string();
            prop_assert!(message.starts_with("sensor.toml"), "{}", message);
            prop_assert!(names_a_line(&message, "sensor.toml") || message.contains("missing field"), "{}", message);
        }
    }

    #[test]
    fn arbitrary_tum_text_is_read_or_rejected_at_a_line(text in lines("# t x y z qx qy qz qw")) {
        let text = text.replace(',', " ");
        if let Err(e) = crate::trajectory::parse_tum(&text, "t.txt") {
            prop_assert!(names_a_line(&e.to_string(), "t.txt"), "{}", e);
        }
    }
}
