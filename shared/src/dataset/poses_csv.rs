//! The pose files: `global_pose.csv` (measured), `groundtruth.csv` (true state, EuRoC order) and
//! `groundtruth_tum.txt` (true pose, TUM order, for evo).
//!
//! Every file quaternion is Hamilton of the IMU-to-global rotation `R_GI = R_IG^T`, as EuRoC and TUM
//! expect; in memory the states hold `R_IG`.

use super::csv::{read_time_series, TableWriter};
use super::error::DatasetError;
use super::time::decimal_seconds;
use super::types::{GlobalPose, GroundTruth};
use crate::geometry::{hamilton_xyzw, Rot3};
use crate::state::ImuState;
use std::path::Path;

const GLOBAL_POSE_COLUMNS: [&str; 8] = [
    "timestamp_ns",
    "p_x",
    "p_y",
    "p_z",
    "q_x",
    "q_y",
    "q_z",
    "q_w",
];

const GROUNDTRUTH_COLUMNS: [&str; 17] = [
    "timestamp_ns",
    "p_x",
    "p_y",
    "p_z",
    "q_w",
    "q_x",
    "q_y",
    "q_z",
    "v_x",
    "v_y",
    "v_z",
    "bw_x",
    "bw_y",
    "bw_z",
    "ba_x",
    "ba_y",
    "ba_z",
];

const TUM_COLUMNS: [&str; 8] = ["t", "p_x", "p_y", "p_z", "q_x", "q_y", "q_z", "q_w"];

/// The Hamilton `(x, y, z, w)` of `R_GI` for a state holding `R_IG`.
fn global_xyzw(r_ig: &Rot3) -> [f64; 4] {
    hamilton_xyzw(&r_ig.inverse())
}

/// The text of `global_pose.csv` (to be written at `path`).
pub(super) fn format_global_poses(
    path: &Path,
    poses: &[GlobalPose],
) -> Result<String, DatasetError> {
    let mut table = TableWriter::csv(path, &GLOBAL_POSE_COLUMNS);
    for pose in poses {
        let ns = table.ns(GLOBAL_POSE_COLUMNS[0], pose.t)?;
        let (p, q) = (pose.p_gi, global_xyzw(&pose.r_ig));
        table.record(&[&ns, &p.x, &p.y, &p.z, &q[0], &q[1], &q[2], &q[3]]);
    }
    Ok(table.finish())
}

/// The poses of `global_pose.csv` text read from `path`; timestamps must strictly increase.
pub(super) fn parse_global_poses(path: &Path, text: &str) -> Result<Vec<GlobalPose>, DatasetError> {
    read_time_series(path, text, &GLOBAL_POSE_COLUMNS, |t, record| {
        let p_gi = record.vec3(1)?;
        let r_gi = record.rotation([4, 5, 6, 7])?;
        Ok(GlobalPose {
            t,
            r_ig: r_gi.inverse(),
            p_gi,
        })
    })
}

/// The text of `groundtruth.csv` (to be written at `path`).
pub(super) fn format_groundtruth(
    path: &Path,
    truth: &[GroundTruth],
) -> Result<String, DatasetError> {
    let mut table = TableWriter::csv(path, &GROUNDTRUTH_COLUMNS);
    for GroundTruth { t, state: s } in truth {
        let ns = table.ns(GROUNDTRUTH_COLUMNS[0], *t)?;
        let q = global_xyzw(&s.r_ig);
        let (p, v, bw, ba) = (s.p_gi, s.v_gi, s.b_g, s.b_a);
        table.record(&[
            &ns, &p.x, &p.y, &p.z, &q[3], &q[0], &q[1], &q[2], &v.x, &v.y, &v.z, &bw.x, &bw.y,
            &bw.z, &ba.x, &ba.y, &ba.z,
        ]);
    }
    Ok(table.finish())
}

/// The states of `groundtruth.csv` text read from `path`; timestamps must strictly increase.
pub(super) fn parse_groundtruth(path: &Path, text: &str) -> Result<Vec<GroundTruth>, DatasetError> {
    read_time_series(path, text, &GROUNDTRUTH_COLUMNS, |t, record| {
        let p_gi = record.vec3(1)?;
        let r_gi = record.rotation([5, 6, 7, 4])?;
        let state = ImuState {
            r_ig: r_gi.inverse(),
            b_g: record.vec3(11)?,
            v_gi: record.vec3(8)?,
            b_a: record.vec3(14)?,
            p_gi,
        };
        Ok(GroundTruth { t, state })
    })
}

/// The text of `groundtruth_tum.txt`: a `#` header comment, then `t p_x p_y p_z q_x q_y q_z q_w`
/// per line, space separated, `t` in seconds (the exact decimal of the integer nanoseconds of
/// `groundtruth.csv`).
pub(super) fn format_tum(path: &Path, truth: &[GroundTruth]) -> Result<String, DatasetError> {
    let mut table = TableWriter::new(
        path,
        &TUM_COLUMNS,
        ' ',
        format!("# {}", TUM_COLUMNS.join(" ")),
    );
    for GroundTruth { t, state } in truth {
        let seconds = decimal_seconds(table.ns(TUM_COLUMNS[0], *t)?);
        let (p, q) = (state.p_gi, global_xyzw(&state.r_ig));
        table.record(&[&seconds, &p.x, &p.y, &p.z, &q[0], &q[1], &q[2], &q[3]]);
    }
    Ok(table.finish())
}
